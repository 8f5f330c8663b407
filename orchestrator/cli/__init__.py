"""The command line: ``python -m orchestrator <command>`` (or the
``ridecomfort`` console script). :mod:`~orchestrator.cli.main` parses the
command line and dispatches to ``orchestrator/cli/commands/<name>.py``;
:mod:`~orchestrator.cli.options` holds the options and checks commands
share.

May import everything below it: :mod:`orchestrator.apps`,
:mod:`orchestrator.fmubuild`, :mod:`orchestrator.engine`,
``ridecomfort_analysis``, ``ridecomfort_core``.
"""
