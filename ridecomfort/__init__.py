"""ridecomfort: whole-body-vibration ride comfort from Python (the API is
being built; the command line is ``python -m orchestrator``)."""
