"""Building and checking FMUs.

:mod:`~orchestrator.fmubuild.builder` builds the project's pythonfmu FMUs
(with :mod:`~orchestrator.fmubuild.native_loader`, the C shim native hosts
load), :mod:`~orchestrator.fmubuild.standalone` exports them as standalone
C FMUs, :mod:`~orchestrator.fmubuild.compliance` is the FMU compliance
suite and :mod:`~orchestrator.fmubuild.contract` the vehicle and seat
contracts an FMU must meet to stand in for a built-in one;
:mod:`~orchestrator.fmubuild.buildinfo` reads and writes what an archive
records of its build.

May import: :mod:`orchestrator.engine`, ``ridecomfort_analysis``,
``ridecomfort_core`` and installed packages; not :mod:`orchestrator.apps`
or :mod:`orchestrator.cli`.
"""
