"""``python -m orchestrator sweep STUDY [--out DIR] [--workers N]
[--executor local|dask] [--scheduler ADDRESS]``: run a parameter study."""

from __future__ import annotations

import sys
from pathlib import Path

NAME = "sweep"
HELP = "run a parameter study (grid, list of cases or random sampling) on a process pool or a Dask cluster"
DESCRIPTION = (
    HELP + ". Finished cases in DIR/cases/ are skipped (resume); each case's record is written "
    "atomically; the table DIR/cases.csv and the plots are written at the end."
)


def add_arguments(p):
    p.add_argument("study", help="study TOML file or shipped study name (studies/*.toml)")
    p.add_argument("--out", default=None, help="output folder (default: out/<study name>)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel cases (default: the number of CPUs; for --scheduler: ignored)",
    )
    p.add_argument(
        "--executor",
        choices=("local", "dask"),
        default=None,
        help="local process pool (default) or dask.distributed (the default with --scheduler)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (tcp://host:8786); without it --executor dask starts a LocalCluster",
    )
    p.add_argument("--retry-failed", action="store_true", help="re-run cases recorded as failed")
    p.add_argument("--no-plots", action="store_true", help="write the table only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--standalone",
        action="store_true",
        help="run the built-in FMUs as standalone C FMUs exported for each case's values (cached)",
    )


def run(args) -> int:
    from orchestrator.apps.executors import make_executor, run_study

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    kind = args.executor or ("dask" if args.scheduler else "local")
    ex = make_executor(kind, args.workers, args.scheduler)
    if hasattr(ex, "prepare"):  # the local fork server imports its libraries while this process reads the study
        ex.prepare()
    from orchestrator.apps import shipped
    from orchestrator.apps.study import load

    path = shipped.study(args.study)
    st = load(path)
    out = Path(args.out) if args.out else Path("out") / path.stem
    print(f"study: {st.title} ({path}): {len(st.cases)} case(s), {st.mode}, varying {', '.join(st.parameters)}")
    print(f"executor: {ex.describe()}; output: {out}")
    s = run_study(
        st,
        out,
        ex,
        retry_failed=args.retry_failed,
        progress=not args.quiet,
        plots=not args.no_plots,
        standalone=args.standalone,
    )
    rate = s["ran"] / s["wall_time_s"] * 60 if s["ran"] and s["wall_time_s"] > 0 else float("nan")
    print(
        f"{s['ok']} ok, {s['failed']} failed, {s['pending']} pending of {s['cases']}; "
        f"this run: {s['ran']} case(s) in {s['wall_time_s']:.1f} s ({rate:.1f} cases/min), "
        f"{s['skipped']} skipped as finished"
    )
    if s.get("fmu_sets", 0) > 1:
        print(
            f"note: the finished cases were computed with {s['fmu_sets']} different sets of FMUs (a resume across "
            "an FMU rebuild); the SHA-256 of each case's FMUs is in its record",
            file=sys.stderr,
        )
    print(f"table: {s['table']}")
    for p in s["plots"]:
        print(f"plot: {p}")
    if st.ensemble is not None:  # [study.ensemble]: median and band over the members, per case of the rest
        from orchestrator.apps.ensemble import plot_ensemble, summarise_study
        from orchestrator.cli.commands.run import print_ensemble

        doc = summarise_study(st, out, s["table"])
        # one group (the members of one scenario): the band figures, as run draws them
        doc["plots"] = plot_ensemble(st, out, doc) if not args.no_plots and doc["ok"] else []
        print_ensemble(doc)
    if s["failed"]:
        print(
            f"{s['failed']} case(s) failed; their errors are in {out / 'cases'} and in the table's error column",
            file=sys.stderr,
        )
        return 1
    return 0
