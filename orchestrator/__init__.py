"""ridecomfort orchestrator: FMI 2.0 co-simulation and the ride-comfort
applications built on it, in four subpackages, lowest first:

- :mod:`orchestrator.engine`: a general FMI 2.0 co-simulation master (FMU
  hosting, log routing, Gauss-Seidel and Jacobi coupling, adaptive steps,
  the C loop for standalone FMUs, size limits); usable with any FMUs and
  knowing nothing of ride comfort;
- :mod:`orchestrator.fmubuild`: building the project's FMUs (pythonfmu, the
  native loader, standalone C export) and checking FMUs (compliance
  suite, vehicle and seat contracts);
- :mod:`orchestrator.apps`: the ride-comfort applications: scenarios, run,
  sweeps and their executors, ensembles, the ISO 2631-1 evaluator, the
  monolithic reference, the ride study, the report, SSP export and import,
  the host matrix;
- :mod:`orchestrator.cli`: ``python -m orchestrator <command>``; each
  command lives in ``orchestrator/cli/commands/<name>.py``.

Each may import the ones above it in this list, never one below
(``tests/test_layers.py``). The Python API for notebooks and scripts is
the package :mod:`ridecomfort`.
"""
