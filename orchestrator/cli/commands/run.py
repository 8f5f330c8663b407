"""``python -m orchestrator run [SCENARIO] [--out DIR]``: co-simulate a
scenario (a TOML file, a shipped name or an SSP 1.0 archive), write results,
summary and plots, and report ISO 2631-1 values."""

from __future__ import annotations

import sys
from pathlib import Path

NAME = "run"
HELP = "co-simulate a scenario or SSP archive (default: ISO 8608 class C road at 72 km/h) and evaluate ISO 2631-1"


def add_arguments(p):
    from orchestrator.cli.commands import _ssp

    p.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario TOML file, shipped name or SSP 1.0 archive (.ssp) (default: class_c_72kmh)",
    )
    p.add_argument("--out", default=None, help="output folder (default: out/<scenario name>)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--no-plots",
        action="store_true",
        help="write no figures (results.csv, units.json and summary.json, with every check, as with them)",
    )
    p.add_argument(
        "--verbose", action="store_true", help="show every FMU log message (by default: warnings and errors only)"
    )
    p.add_argument(
        "--standalone",
        action="store_true",
        help="run the built-in FMUs as standalone C FMUs exported for the scenario's values (cached; no Python "
        "in the FMUs)",
    )
    p.add_argument(
        "--ensemble",
        default=None,
        metavar="MANIFEST",
        help="run the scenario once per parameter set of an ensemble (a shipped one by name: identified, 50 sets "
        "about the shipped set; or a manifest.json or its folder, written by 'fit --ensemble N') for the occupant "
        "(a scenario's occupant can name one itself: ensemble = NAME|PATH), and give every ISO 2631-1 metric, SEAT and exposure time as the "
        "median and the 5/95 %% band over the members (out/<scenario>_ensemble/ensemble_summary.json, .csv)",
    )
    p.add_argument("--occupant", default=None, metavar="NAME", help="with --ensemble: the occupant instance it is for")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="ensemble runs: members run in parallel (default: CPUs)",
    )
    _ssp.add_arguments(p)


def _num(value, fmt: str) -> str:
    """A number in ``fmt``, or ``n/a`` where there is none (NaN is ``None`` in JSON)."""
    return format(value, fmt) if isinstance(value, (int, float)) else format("n/a", fmt.rstrip("f").split(".")[0] + "s")


def print_iso(iso):
    if not isinstance(iso, dict) or "error" in iso or "skipped" in iso:
        print(f"ISO 2631-1: {iso.get('error') or iso.get('skipped')}")
        return
    segs = iso.get("signals") or iso.get("segments") or {}
    if segs:
        print(
            f"{'signal':12s} {'measured at':13s} {'a_w [m/s2]':>11s} {'VDV [m/s1.75]':>14s} {'MTVV':>8s} "
            f"{'crest':>6s}  comfort"
        )
        for name, r in segs.items():
            comfort = ", ".join(r.get("comfort", [])) if isinstance(r.get("comfort"), list) else r.get("comfort", "")
            where = str(r.get("location", ""))
            print(
                f"{name:12s} {where:13s} {_num(r.get('aw'), '11.4f')} {_num(r.get('vdv'), '14.4f')} "
                f"{_num(r.get('mtvv'), '8.4f')} {_num(r.get('crest_factor'), '6.2f')}  {comfort}"
            )
            for w in r.get("warnings", []):
                print(f"{'':12s} warning: {w}")
        for name, r in segs.items():
            h = r.get("health")
            if isinstance(h, dict) and "eq_B1" in h:
                d = h.get("directive_2002_44_ec") or {}
                print(
                    f"health at the {r.get('location')} ({name}, Annex B, {h.get('exposure_hours', 8):g} h): "
                    f"B.1 {h['eq_B1'].get('zone_code')}, B.2 {h['eq_B2'].get('zone_code')}; "
                    f"Directive 2002/44/EC A(8) {_num(d.get('A8'), '.3f')} m/s2 ({d.get('A8_status', 'n/a')})"
                )
        if any(r.get("location") == "body segment" for r in segs.values()):
            print(
                "body segments: the study's method (seat-surface weightings and comfort factors on a segment's own "
                "acceleration); no health or Directive verdict, which ISO 2631-1 defines for the seat surface only"
            )


def run(args) -> int:
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.cli.commands import _ssp

    if _ssp.is_ssp(args.scenario):
        from orchestrator.apps.ssp_import import open_ssp

        path = Path(args.scenario)
        options = _ssp.options(args, path)
        if args.standalone:
            raise ValueError("--standalone: for built-in FMUs; an SSP archive runs the FMUs it carries")
        if not path.is_file():
            raise FileNotFoundError(f"SSP archive {path} does not exist")
        with open_ssp(path, **options) as sc:
            return _run(sc, path, args)
    path = shipped.scenario(args.scenario)
    _ssp.options(args, path)
    sc = scn.load(path)
    named = scn.ensemble_of(sc)  # an occupant's ensemble = ... in the scenario file
    if named is not None and args.ensemble is not None:
        raise ValueError(
            f"--ensemble {args.ensemble}: the scenario names an ensemble itself (fmus.{named[0]}.ensemble); "
            "drop --ensemble or the scenario's ensemble"
        )
    if named is not None and args.occupant is not None:
        raise ValueError(f"--occupant: the scenario names the ensemble's occupant itself (fmus.{named[0]}.ensemble)")
    if args.ensemble is not None or named is not None:
        return _run_ensemble(path, args, named)
    if args.occupant is not None or args.workers is not None:
        raise ValueError(
            "--occupant and --workers apply to ensemble runs only (--ensemble, or a scenario whose occupant "
            "names an ensemble)"
        )
    return _run(sc, path, args)


#: the metrics printed for every signal of an ensemble run (all are in ensemble_summary.csv)
_ENSEMBLE_PRINTED = ("aw", "vdv", "mtvv")


def print_ensemble(doc) -> None:
    """Median and 5/95 % band of the ISO 2631-1 metrics of an ensemble run."""
    for g in doc["groups"]:
        head = ", ".join(f"{k} = {v}" for k, v in g["group"].items())
        print(
            f"ensemble of {g['members']} occupant parameter sets{' (' + head + ')' if head else ''}: median "
            f"[{doc['band_percent'][0]:g} % - {doc['band_percent'][1]:g} %]"
        )
        m = g["metrics"]
        signals = sorted({c.rsplit(".", 1)[0] for c in m if c.count(".") == 2 and c.rsplit(".", 1)[1] == "aw"})
        for sig in signals:
            parts = [
                f"{k} {m[f'{sig}.{k}']['median']:.4f} [{m[f'{sig}.{k}']['p5']:.4f} - {m[f'{sig}.{k}']['p95']:.4f}]"
                for k in _ENSEMBLE_PRINTED
                if f"{sig}.{k}" in m
            ]
            print(f"  {sig:10s} " + ", ".join(parts))
        for c in sorted(c for c in m if c.startswith("seats.") and c.endswith(("rms_percent", "vdv_percent"))):
            print(f"  {c}: {m[c]['median']:.2f} [{m[c]['p5']:.2f} - {m[c]['p95']:.2f}] %")
        for c in sorted(c for c in m if c.endswith(("hours_to_A8_action", "hours_to_A8_limit", "exposure_h"))):
            print(f"  {c}: {m[c]['median']:.4g} [{m[c]['p5']:.4g} - {m[c]['p95']:.4g}] h")
    print(f"note: {doc['what_the_band_is']}")
    print(f"summary: {doc['summary_json']}, {doc['summary_csv']}; every case: {doc['cases_table']}")
    if doc.get("plots"):
        print(f"figures: {', '.join(doc['plots'])}")


def _run_ensemble(path, args, named=None) -> int:
    from orchestrator.apps.ensemble import run_ensemble
    from orchestrator.apps.executors import make_executor

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    ex = make_executor("local", args.workers, None)
    out = Path(args.out) if args.out else Path("out") / f"{path.stem}_ensemble"
    which = args.ensemble if named is None else f"{named[1]} (fmus.{named[0]}.ensemble)"
    print(f"scenario: {path}; ensemble: {which}; executor: {ex.describe()}; output: {out}")
    doc = run_ensemble(
        path, args.ensemble, out, ex, occupant=args.occupant, progress=not args.quiet, standalone=args.standalone
    )
    print_ensemble(doc)
    if doc["failed"]:
        print(f"{doc['failed']} member(s) failed; see {doc['cases_table']}", file=sys.stderr)
        return 1
    return 0


def _run(sc, path, args) -> int:
    from orchestrator.apps.run import run as run_scenario

    out = Path(args.out) if args.out else Path("out") / path.stem
    print(f"scenario: {sc.title} ({path})")
    res, summary = run_scenario(
        sc,
        out,
        progress=not args.quiet,
        echo="all" if args.verbose else True,
        standalone=args.standalone,
        plots=not args.no_plots,
    )
    for w in summary.get("input_warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    status = "complete" if res.complete else ("INTERRUPTED" if res.interrupted else "INCOMPLETE")
    print(f"{status}: {res.steps} steps of {sc.step:g} s in {res.wall_time:.2f} s wall time")
    if not res.complete:
        print(f"{'interrupted' if res.interrupted else 'error'}: {res.error}", file=sys.stderr)
        print(f"partial results kept in {out / summary['results_file']}", file=sys.stderr)
        return 130 if res.interrupted else 1
    for w in summary.get("build_warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    if summary.get("tyre_lift_off"):
        print(f"warning: {summary['tyre_lift_off']['message']}", file=sys.stderr)
    if (summary.get("tyre_contact") or {}).get("message"):
        print(summary["tyre_contact"]["message"])
    if summary.get("occupants"):  # several occupants: each one's results and coupling error
        for name, o in summary["occupants"].items():
            print(f"occupant {name} (seat point {o['seat_point']}):")
            print_iso(o["iso2631"])
            errors = o.get("coupling_error")
            if errors:
                listed = ", ".join(f"{s} {100 * e['relative_error']:+.3f} %" for s, e in errors.items())
                print(f"coupling error against the monolithic reference (weighted r.m.s., vertical): {listed}")
            else:
                print(f"coupling error: {o.get('coupling_error_note')}")
    else:
        print_iso(summary["iso2631"])
    print(f"note: {summary['data_note']}")
    figures = f", plots: {out / 'plots.png'}" if summary.get("plots") else " (no figures)"
    print(f"results: {out / 'results.csv'}, summary: {out / 'summary.json'}{figures}")
    return 0
