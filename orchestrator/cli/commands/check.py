"""``python -m orchestrator check [FMU ...]``: the FMU compliance suite.

Each FMU (a path, or the name of a ridecomfort FMU: occupant, road, full_car,
quarter_car; none = all of them, built first if missing or stale) gets every
check of :mod:`orchestrator.fmubuild.compliance`, run in a child process so that a
crashing FMU is reported rather than taking the checker down. Prints one
PASS/FAIL line per check with the problems found; exit code 1 if any check
failed.
"""

from __future__ import annotations

import time
from pathlib import Path

NAME = "check"
HELP = "run the FMU compliance suite on FMUs (paths or built names) and report"


def add_arguments(p):
    p.add_argument(
        "fmus",
        nargs="*",
        metavar="FMU",
        help="FMU files or ridecomfort FMU names (default: every ridecomfort FMU, built if needed)",
    )
    p.add_argument(
        "--only",
        action="append",
        metavar="CHECK",
        help="run only this check (repeatable): model-description, lifecycle, two-instances, "
        "fmu-state, fmpy-simulate, bad-inputs, random-calls, vehicle-contract",
    )
    p.add_argument(
        "--standalone",
        action="store_true",
        help="check the standalone C FMUs of the named ridecomfort FMUs (exported with their start values)",
    )
    p.add_argument(
        "--no-isolate",
        action="store_true",
        help="run the checks in this process (faster; a crash then ends the checker)",
    )


def resolve(items, standalone: bool = False) -> list:
    """FMU paths for command-line items (files or ridecomfort FMU names);
    ``standalone``: names resolve to their standalone C FMUs
    (:mod:`orchestrator.fmubuild.standalone`, exported with their start values)."""
    from orchestrator.fmubuild import builder

    if standalone:
        from orchestrator.fmubuild import standalone as sa

        items = list(items) or builder.names()
        names = [i for i in items if not (Path(i).suffix == ".fmu" or Path(i).exists())]
        jobs = {sa.default_out_dir() / f"{n}.fmu": (n, {}) for n in names}
        sa.build(jobs)
        items = [str(sa.default_out_dir() / f"{i}.fmu") if i in names else i for i in items]
    if not items:
        return list(builder.build().values())
    out = []
    names = []
    for item in items:
        p = Path(item)
        if p.suffix == ".fmu" or p.exists():
            if not p.is_file():
                raise FileNotFoundError(f"FMU {item!r} does not exist")
            out.append(p)
        else:
            names.append(item)
    if names:
        out.extend(builder.build(names).values())  # ValueError lists the known names
    return out


def run(args) -> int:
    from fmpy import read_model_description

    from orchestrator.fmubuild import compliance

    valid = list(compliance.CHECKS) + ["vehicle contract"]
    canonical = {c.lower(): c for c in valid}
    if args.only:
        given = [c.replace("-", " ").replace("_", " ").strip().lower() for c in args.only]
        bad = [c for c in given if c not in canonical]
        args.only = [canonical[c] for c in given if c in canonical]
        if bad:
            raise ValueError(f"unknown check(s) {', '.join(map(repr, bad))}; valid: {', '.join(valid)}")
    paths = resolve(args.fmus, standalone=args.standalone)
    n_checks = n_failed = 0
    t0 = time.perf_counter()
    for path in paths:
        try:
            md = read_model_description(str(path), validate=False)
            label = f"{md.modelName} {md.version or ''}".strip()
            results = compliance.run_checks(path, isolate=not args.no_isolate, names=args.only)
        except Exception as exc:  # noqa: BLE001 - not an FMU at all: one failed check, then the next FMU
            label = "not a readable FMU"
            results = {
                "model description": [
                    f"cannot read it as an FMU ({type(exc).__name__}: {exc}); an FMU is a zip archive "
                    "with a modelDescription.xml at its root"
                ]
            }
        print(f"{path}  ({label})")
        for check, problems in results.items():
            n_checks += 1
            if problems:
                n_failed += 1
                print(f"  FAIL  {check}")
                for p in problems:
                    print(f"        - {p}")
            else:
                print(f"  PASS  {check}")
    dt = time.perf_counter() - t0
    verdict = "OK" if n_failed == 0 else "FAILED"
    print(f"{verdict}: {len(paths)} FMU(s), {n_checks} check(s), {n_failed} failed ({dt:.1f} s)")
    return 0 if n_failed == 0 else 1
