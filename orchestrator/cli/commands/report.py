"""``python -m orchestrator report``: one self-contained HTML report of the
whole study (model, fit, sensitivity, transmissibility, harmonic ride,
random-road ride with ISO 2631-1, the study's claims against ours)."""

from __future__ import annotations

NAME = "report"
HELP = "build one self-contained HTML report of the whole study (figures embedded)"
DESCRIPTION = (
    "Compute every section (model and topology; identified parameters and their fit against the named, "
    "possibly SYNTHETIC, target; sensitivity; segmental transmissibility; harmonic ride study with the "
    "co-simulation check; ISO 8608 class C ride at 72 km/h through the three FMUs with every ISO 2631-1 "
    "result; the study's claims against ours) and write DIR/report.html with the figures embedded as "
    "base64 PNG, viewable without network. Prints progress and the build time."
)


def add_arguments(p):
    p.add_argument("--out", metavar="DIR", default="build/report", help="output folder (default build/report)")
    p.add_argument(
        "--params",
        metavar="FILE",
        default=None,
        help="occupant parameter set name or TOML file (default: the shipped identified set)",
    )
    p.add_argument(
        "--target",
        metavar="CSV",
        default=None,
        help="identification target CSV shown with the fit (default: the shipped synthetic target)",
    )
    p.add_argument(
        "--ensemble",
        metavar="NAME|MANIFEST",
        default=None,
        help="also run the random ride and the cushion seat's ride once per parameter set of an occupant ensemble "
        "(a shipped one by name: identified; or a manifest.json or its folder, written by 'fit --ensemble N') and "
        "show every ISO 2631-1 metric, SEAT and exposure time as median and 5/95 %% band, with the figures' bands",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="with --ensemble: members run in parallel (default: CPUs)",
    )
    p.add_argument(
        "--standalone",
        action="store_true",
        help="with --ensemble: the random ride's built-in FMUs as standalone C FMUs (the seat has none)",
    )
    p.add_argument(
        "--fast",
        action="store_true",
        help="same report with shorter runs (10 s random ride, 8 co-simulation frequencies); for tests",
    )


def run(args) -> int:
    from orchestrator.apps.report import build_report

    if args.ensemble is None and (args.workers is not None or args.standalone):
        raise ValueError("--workers and --standalone apply to --ensemble only")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    res = build_report(
        args.out,
        fast=args.fast,
        params=args.params,
        target=args.target,
        ensemble=args.ensemble,
        workers=args.workers,
        standalone=args.standalone,
    )
    agree = sum(c["agrees"] for c in res.claims)
    print(f"claims: {agree} of {len(res.claims)} agree with the study")
    print(f"total build time {res.seconds:.1f} s (target < 120 s)")
    return 0
