"""``python -m orchestrator export-ssp SCENARIO OUT.ssp``."""

from __future__ import annotations

from orchestrator.cli.options import add_force_argument, check_output_path

NAME = "export-ssp"
HELP = "write a scenario as an SSP 1.0 archive (system structure, FMUs, parameter values)"


def add_arguments(p):
    p.add_argument("scenario", help="scenario TOML file or shipped name")
    p.add_argument("out", help="output archive, e.g. ride.ssp")
    p.add_argument(
        "--standalone",
        action="store_true",
        help="with standalone C FMUs exported for the scenario's values (refused for a component that has none)",
    )
    add_force_argument(p)


def run(args) -> int:
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.run import resolve_fmus
    from orchestrator.apps.ssp import export_ssp, standalone_refusals

    if not args.out.endswith(".ssp"):
        raise ValueError(f"the output archive must end in .ssp, got {args.out!r}")
    check_output_path(args.out, "OUT", (".ssp",), args.force)  # before the FMUs are built or exported
    sc = scn.load(shipped.scenario(args.scenario))
    named = scn.ensemble_of(sc)
    if named is not None:
        raise ValueError(
            f"export-ssp: fmus.{named[0]}.ensemble names an ensemble of parameter sets; an SSP archive is one "
            "system with one set per component: export the scenario without it (or with parameter_set = a member)"
        )
    if args.standalone:
        refused = standalone_refusals(sc)
        if refused:
            raise ValueError("export-ssp --standalone: " + "; ".join(refused))
    paths = resolve_fmus(sc, standalone=args.standalone)
    problems = scn.validate(sc, paths)
    if problems:
        raise scn.ScenarioError(problems, str(sc.path))
    out = export_ssp(sc, paths, args.out)
    print(f"wrote {out} ({len(paths)} FMUs)")
    return 0
