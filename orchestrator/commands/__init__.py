"""CLI commands. Each module defines ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int``; ``orchestrator.cli`` discovers them."""
