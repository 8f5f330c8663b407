"""The ride-comfort applications on the engine.

:mod:`~orchestrator.apps.scenario` reads and checks a scenario (road,
vehicle, seats, occupants, links, settings); :mod:`~orchestrator.apps.run`
runs one and writes its outputs; :mod:`~orchestrator.apps.study`,
:mod:`~orchestrator.apps.executors` and :mod:`~orchestrator.apps.ensemble`
run parameter studies and occupant ensembles (local pool, Dask, standalone
FMUs); :mod:`~orchestrator.apps.reference` is the monolithic reference;
:mod:`~orchestrator.apps.evaluator` links the ISO 2631-1 evaluator FMU;
:mod:`~orchestrator.apps.ride_study` and :mod:`~orchestrator.apps.report`
are the study's frequency-domain and published comparisons;
:mod:`~orchestrator.apps.ssp` and :mod:`~orchestrator.apps.ssp_import`
export and import SSP 1.0; :mod:`~orchestrator.apps.hosts` and
:mod:`~orchestrator.apps.libcosim` run the FMUs in third-party hosts.

May import: :mod:`orchestrator.engine`, :mod:`orchestrator.fmubuild`,
``ridecomfort_analysis``, ``ridecomfort_core`` and installed packages; not
:mod:`orchestrator.cli`.
"""
