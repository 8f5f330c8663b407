"""ridecomfort orchestrator: the co-simulation master, scenarios and the CLI.

``python -m orchestrator <command>``; each command lives in
``orchestrator/commands/<name>.py``.
"""
