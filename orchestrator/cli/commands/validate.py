"""``python -m orchestrator validate SCENARIO``: list every problem at once
(a scenario, a study or an SSP 1.0 archive)."""

from __future__ import annotations

import sys
from pathlib import Path

NAME = "validate"
HELP = "check a scenario (or a study, or an SSP archive) and list every problem at once"


def add_arguments(p):
    from orchestrator.cli.commands import _ssp

    p.add_argument("file", help="scenario or study TOML file, a shipped scenario name or an SSP 1.0 archive (.ssp)")
    _ssp.add_arguments(p)


def run(args) -> int:
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.run import resolve_fmus
    from orchestrator.cli.commands import _ssp

    if _ssp.is_ssp(args.file):
        return _validate_ssp(Path(args.file), _ssp.options(args, args.file))
    path = shipped.scenario_or_study(args.file)
    _ssp.options(args, path)
    from ridecomfort_core.errors import InputFileError
    from ridecomfort_core.textfiles import read_toml_file

    try:
        doc = read_toml_file(path, "file")
    except (InputFileError, OSError) as exc:  # unreadable, not text or not TOML: reported, exit 1
        print(f"{path}: {exc}", file=sys.stderr)
        return 1
    warnings = []
    if "study" in doc:
        try:
            from orchestrator.apps import study
        except ImportError:
            print(f"{path}: studies are not supported by this version", file=sys.stderr)
            return 1
        problems = study.validate_file(path, warnings=warnings)
    else:
        problems = []
        sc = scn.parse(doc, path, collect=problems)
        usable = {n: e for n, e in sc.fmus.items() if e.fmu and (e.fmu in scn.BUILTIN_FMUS or Path(e.fmu).is_file())}
        if usable and len(usable) == len(sc.fmus):
            # the checks run does before anything starts (scenario.validate, core checks included)
            fmu_problems = scn.validate(sc, resolve_fmus(sc), warnings=warnings)
            problems += [p for p in fmu_problems if p not in problems]
    return _report(path, problems, warnings)


def _validate_ssp(path, options) -> int:
    """The archive read as a scenario (:func:`orchestrator.apps.ssp_import.read_ssp`), then the checks ``run`` makes."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import resolve_fmus
    from orchestrator.apps.ssp_import import SSPError, open_ssp

    if not path.is_file():
        raise FileNotFoundError(f"SSP archive {path} does not exist")
    warnings = []
    try:
        with open_ssp(path, **options) as sc:
            problems = scn.validate(sc, resolve_fmus(sc), warnings=warnings)
    except SSPError as exc:
        problems = exc.problems
    return _report(path, problems, warnings)


def _report(path, problems, warnings) -> int:
    for w in warnings:
        print(f"{path}: warning: {w}", file=sys.stderr)
    if problems:
        print(f"{path}: {len(problems)} problem(s)", file=sys.stderr)
        for p in problems:
            print(f"  - {p}", file=sys.stderr)
        return 1
    print(f"{path}: OK")
    return 0
