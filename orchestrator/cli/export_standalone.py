"""``python build_fmus.py --standalone [NAME ...] [--scenario SCENARIO]
[--set NAME.PARAMETER=VALUE ...] [--out DIR] [--force]`` (the same as
``python -m orchestrator.cli.export_standalone``): export standalone C FMUs
(:mod:`orchestrator.fmubuild.standalone`) into ``<FMU folder>/standalone/``,
each with its start values and the ``--set`` values, or every built-in FMU
of a scenario with the scenario's values."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from orchestrator.apps import scenario as scn
from orchestrator.apps import shipped
from orchestrator.fmubuild import builder
from orchestrator.fmubuild.builder import BuildError
from orchestrator.fmubuild.standalone import NOT_EXPORTED, _export_jobs, _names, default_out_dir, export_values
from ridecomfort_analysis.atomic import refuse_shipped

#: [Hz] the evaluator's sample rate when every FMU is exported and none is given: 1 / the shipped scenarios' step
DEFAULT_EVALUATOR_RATE = 1000.0


def _parse_set(items) -> dict:
    """``["occupant.backrest_angle=10", ...]`` -> ``{"occupant": {"backrest_angle": "10"}}``."""
    out = {}
    for item in items or ():
        target, eq, value = item.partition("=")
        name, dot, param = target.partition(".")
        if not eq or not dot or not name or not param:
            raise ValueError(f"--set {item!r}: expected NAME.PARAMETER=VALUE, e.g. occupant.backrest_angle=10")
        out.setdefault(name.strip(), {})[param.strip()] = value.strip()
    return out


def scenario_jobs(scenario, out_dir: Path) -> dict:
    """``{dest: (name, values)}`` for every built-in FMU of a scenario with
    the instance's parameter values (``<fmu>.fmu``; ``<fmu>_<instance>.fmu``
    when the scenario has that FMU twice)."""
    sc = scn.load(shipped.scenario(scenario))
    entries = [(inst, e) for inst, e in sc.fmus.items() if e.fmu in scn.BUILTIN_FMUS and e.fmu not in NOT_EXPORTED]
    count = {}
    for _, e in entries:
        count[e.fmu] = count.get(e.fmu, 0) + 1
    jobs = {}
    for inst, e in entries:
        stem = e.fmu if count[e.fmu] == 1 else f"{e.fmu}_{inst}"
        jobs[out_dir / f"{stem}.fmu"] = (e.fmu, export_values(e.fmu, e.parameters, sc.step))
    return jobs


def command(names, out=None, scenario=None, sets=None, force=False) -> int:
    """``build_fmus.py --standalone``: export into ``<FMU folder>/standalone/``
    (or ``out``): every FMU (or ``names``) with its start values and the
    ``--set`` values, or with ``scenario`` every built-in FMU of a scenario
    with its values."""
    t0 = time.perf_counter()
    try:
        out_dir = Path(out) if out else default_out_dir()
        out_dir = out_dir if out_dir.is_absolute() else Path.cwd() / out_dir
        refuse_shipped(out_dir, f"standalone FMU folder (--out or ${builder.ENV_OUT})")  # before any work
        sets = _parse_set(sets)
        if scenario:
            jobs = scenario_jobs(scenario, out_dir)
            if names:
                jobs = {p: j for p, j in jobs.items() if j[0] in names}
            for n, v in jobs.values():
                v.update(sets.get(n, {}))
        else:
            selected = _names(names or None)
            unknown = sorted(set(sets) - set(selected))
            if unknown:
                raise ValueError(f"--set names FMU(s) {', '.join(unknown)} that are not exported here")
            if not names and "iso2631" in selected and "sample_rate" not in sets.get("iso2631", {}):
                # every FMU: the evaluator's filters need a rate; that of the shipped scenarios' 1 ms step
                sets.setdefault("iso2631", {})["sample_rate"] = DEFAULT_EVALUATOR_RATE
                print(
                    f"iso2631: exported for sample_rate = {DEFAULT_EVALUATOR_RATE:g} Hz (a 1 ms communication step); "
                    "--set iso2631.sample_rate=R for another"
                )
            jobs = {out_dir / f"{n}.fmu": (n, sets.get(n, {})) for n in selected}
        builder.build(sorted({n for n, _ in jobs.values()}))
        paths = _export_jobs(jobs, force, verbose=True)
    except (BuildError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        print(f"standalone FMU export: FAILED after {time.perf_counter() - t0:.2f} s", file=sys.stderr)
        return 1
    print(f"standalone FMU export: {len(paths)} FMU(s) OK in {time.perf_counter() - t0:.2f} s")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Export standalone C FMUs (see orchestrator/cli/export_standalone.py)")
    ap.add_argument("names", nargs="*", help=f"FMUs to export (default: all of {', '.join(builder.names())})")
    ap.add_argument("--out", default=None, help=f"output folder (default: {default_out_dir()})")
    ap.add_argument("--scenario", default=None, help="export the scenario's built-in FMUs with its parameter values")
    ap.add_argument("--set", action="append", default=[], metavar="NAME.PARAMETER=VALUE", help="a parameter value")
    ap.add_argument("--force", action="store_true", help="export even if up to date")
    args = ap.parse_args(argv)
    return command(args.names, args.out, args.scenario, args.set, args.force)


if __name__ == "__main__":
    sys.exit(main())
