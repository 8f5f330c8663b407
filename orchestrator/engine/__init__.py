"""The co-simulation engine: a general FMI 2.0 co-simulation master.

:class:`~orchestrator.engine.master.Master` couples any FMI 2.0
co-simulation FMUs by links between their variables (Gauss-Seidel or
Jacobi, fixed or adaptive steps, iterations with state restore);
:mod:`~orchestrator.engine.fmuhost` hosts one FMU instance (unpacking, FMI
calls by name, log routing through :mod:`~orchestrator.engine.fmilog`,
clean-up); :mod:`~orchestrator.engine.native_loop` runs the same fixed-step
pass in C for standalone C FMUs; :mod:`~orchestrator.engine.limits` bounds
what a run may allocate; :mod:`~orchestrator.engine.files` holds the file
and cache helpers.

May import: the standard library, numpy and FMPy. Nothing of ride comfort
(no ``ridecomfort_core``, ``ridecomfort_analysis``, and no other
subpackage of ``orchestrator``).
"""
