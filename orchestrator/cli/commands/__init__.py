"""CLI commands. Each module defines ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int``; ``orchestrator.cli.main`` discovers them."""

#: order in which ``--help`` lists the commands (others follow alphabetically)
ORDER = [
    "run",
    "validate",
    "response",
    "modes",
    "fit",
    "sensitivity",
    "iso2631",
    "ride-study",
    "report",
    "sweep",
    "check",
    "export-ssp",
]
