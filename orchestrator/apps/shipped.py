"""What ships inside the package and how a command line names it: a file
path, or the name of a shipped scenario, study or FMU source.

The shipped scenarios and studies are the package data folders
``orchestrator.scenarios`` and ``orchestrator.studies`` (the checkout's
``scenarios/`` and ``studies/``), found through :mod:`importlib.resources`,
so an installed wheel finds them as an editable checkout does."""

from __future__ import annotations

from pathlib import Path

from orchestrator.engine.files import package_folder
from ridecomfort_core.naming import resolve_named_file, shipped_names

__all__ = [
    "DEFAULT_SCENARIO",
    "SCENARIO_DIR",
    "STUDY_DIR",
    "scenario",
    "scenario_or_study",
    "study",
]


SCENARIO_DIR = package_folder("orchestrator.scenarios")
STUDY_DIR = package_folder("orchestrator.studies")
#: the scenario ``run`` uses when none is named
DEFAULT_SCENARIO = SCENARIO_DIR / "class_c_72kmh.toml"


def scenario(name, relative_to=None) -> Path:
    """A scenario file (relative paths tried against ``relative_to`` first),
    or the name of a shipped scenario; ``None`` is the default scenario."""
    if name is None:
        return DEFAULT_SCENARIO
    return resolve_named_file(name, SCENARIO_DIR, "scenario", relative_to=relative_to)


def study(name) -> Path:
    """A study file or the name of a shipped study."""
    return resolve_named_file(name, STUDY_DIR, "study")


def scenario_or_study(name) -> Path:
    """A file, or a shipped scenario or study name (a scenario wins a tie)."""
    p = Path(str(name))
    if p.is_file():
        return p
    if str(name) in shipped_names(STUDY_DIR) and str(name) not in shipped_names(SCENARIO_DIR):
        return study(name)
    return scenario(name)
