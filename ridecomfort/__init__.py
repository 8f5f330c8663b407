"""ridecomfort from Python: scenarios, runs, sweeps and the passenger model
for notebooks and scripts (the command line is ``python -m orchestrator``).

>>> import ridecomfort as rc
>>> sc = rc.scenario("class_c_72kmh", speed_kmh=90, stop_time=10)
>>> result = rc.run(sc, standalone=True)
>>> result.iso            # ISO 2631-1 metrics per evaluated signal (pandas)

Importing this package is cheap: FMPy, matplotlib, scipy and pandas load
when a function that needs them is first called. Every public name is listed
in ``__all__`` and documented in ``docs/api.md``.

This is the top layer: it may import :mod:`orchestrator.apps` and everything
below it, never :mod:`orchestrator.cli` (and the command line never imports
it; ``tests/test_layers.py``).
"""

from __future__ import annotations

import importlib

#: public name -> (module, attribute): loaded on first use (PEP 562), so that ``import ridecomfort`` stays cheap
_LAZY = {
    "Scenario": ("ridecomfort._scenario", "Scenario"),
    "scenario": ("ridecomfort._scenario", "scenario"),
    "scenarios": ("ridecomfort._scenario", "scenarios"),
    "RunResult": ("ridecomfort._run", "RunResult"),
    "run": ("ridecomfort._run", "run"),
    "sweep": ("ridecomfort._sweep", "sweep"),
    "ensemble": ("ridecomfort._sweep", "ensemble"),
    "EnsembleResult": ("ridecomfort._sweep", "EnsembleResult"),
    "Response": ("ridecomfort._model", "Response"),
    "response": ("ridecomfort._model", "response"),
    "Modes": ("ridecomfort._model", "Modes"),
    "modes": ("ridecomfort._model", "modes"),
    "Fit": ("ridecomfort._model", "Fit"),
    "fit": ("ridecomfort._model", "fit"),
    "load_parameters": ("ridecomfort_analysis.params", "load_parameters"),
    # the library's errors, re-exported: each carries the message the command line prints
    "ScenarioError": ("orchestrator.apps.scenario", "ScenarioError"),
    "StudyError": ("orchestrator.apps.study", "StudyError"),
    "EvaluationError": ("orchestrator.apps.run", "EvaluationError"),
    "CosimError": ("orchestrator.engine.fmuhost", "CosimError"),
    "BuildError": ("orchestrator.fmubuild.builder", "BuildError"),
    "ExecutorError": ("orchestrator.apps.executors", "ExecutorError"),
    "EnsembleError": ("ridecomfort_analysis.ensembles", "EnsembleError"),
    "OutputFolderError": ("ridecomfort_analysis.outputs", "OutputFolderError"),
    "ParameterError": ("ridecomfort_core.errors", "ParameterError"),
    "TargetError": ("ridecomfort_analysis.targets", "TargetError"),
}

__all__ = [
    "BuildError",
    "CosimError",
    "EnsembleError",
    "EnsembleResult",
    "EvaluationError",
    "ExecutorError",
    "Fit",
    "Modes",
    "OutputFolderError",
    "ParameterError",
    "Response",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "StudyError",
    "TargetError",
    "ensemble",
    "fit",
    "load_parameters",
    "modes",
    "response",
    "run",
    "scenario",
    "scenarios",
    "sweep",
]


def __getattr__(name):
    try:
        module, attribute = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'ridecomfort' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # the next access is a plain attribute
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
