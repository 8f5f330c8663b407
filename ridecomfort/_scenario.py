"""Scenarios from Python: a shipped one or a file, changed by keyword and
checked as ``python -m orchestrator validate`` checks it."""

from __future__ import annotations

import copy
import math
from pathlib import Path

__all__ = ["Scenario", "scenario", "scenarios"]

#: the keyword changes :func:`scenario` and :meth:`Scenario.replace` take (docs/api.md)
CHANGES = (
    "title",
    "speed_kmh",
    "road",
    "seed",
    "vehicle",
    "seat",
    "occupant",
    "occupants",
    "start_time",
    "stop_time",
    "step",
    "record_interval",
    "experiment",
    "iso2631",
    "fmus",
)

#: the iterated seat loop a compliant seat gets when :func:`scenario` adds it (as the shipped seat scenarios:
#: fmus/seat/README.md), unless the scenario sets coupling iterations itself
SEAT_LOOP = {"coupling_iterations": 10, "coupling_tolerance": 1e-3}


def scenarios() -> list:
    """The names of the shipped scenarios (``rc.scenario(name)`` loads one)."""
    from orchestrator.apps.shipped import SCENARIO_DIR
    from ridecomfort_core.naming import shipped_names

    return shipped_names(SCENARIO_DIR)


def scenario(name_or_path=None, **changes) -> Scenario:
    """A scenario: a shipped one by name, a TOML file, or the default ride
    (``class_c_72kmh``) when ``name_or_path`` is ``None``, with ``changes``
    applied (:meth:`Scenario.replace`).

    Parameters
    ----------
    name_or_path : str or path-like, optional
        A shipped scenario's name (:func:`scenarios`) or a scenario file.
    **changes
        Keyword changes, see :meth:`Scenario.replace`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        The scenario document (after the changes) has problems; the
        message lists them as ``python -m orchestrator validate`` does.
        These are the checks of the document itself; those against the
        FMUs run in :meth:`Scenario.validate` and before every run.
    FileNotFoundError
        No such file or shipped scenario.
    """
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.common import read_toml

    path = shipped.scenario(None if name_or_path is None else str(name_or_path))
    doc = read_toml(path, scn.ScenarioError, "scenario file")
    return Scenario(doc, path).replace(**changes)


class Scenario:
    """A checked scenario document (the TOML format of docs/orchestrator.md).

    Build one with :func:`scenario`; change it with :meth:`replace` (a new
    Scenario; this one is left as it is).

    Attributes
    ----------
    document : dict
        A copy of the scenario document (the TOML tables as dicts).
    path : pathlib.Path or None
        The file it came from (relative file names in it are resolved
        against it), or ``None``.
    """

    def __init__(self, document: dict, path=None):
        from orchestrator.apps import scenario as scn

        self._doc = copy.deepcopy(document)
        self.path = None if path is None else Path(path)
        self._parsed = scn.parse(self._doc, self.path)  # ScenarioError with every problem of the document

    @property
    def document(self) -> dict:
        return copy.deepcopy(self._doc)

    @property
    def title(self) -> str:
        """The scenario's title."""
        return self._parsed.title

    @property
    def stop_time(self) -> float:
        """End of the simulation [s]."""
        return self._parsed.stop

    @property
    def step(self) -> float:
        """Communication step [s]."""
        return self._parsed.step

    @property
    def instances(self) -> dict:
        """FMU instance -> ``(fmu, role)``."""
        return {n: (e.fmu, e.role) for n, e in self._parsed.fmus.items()}

    def _instance(self, role: str, what: str) -> str:
        names = self._parsed.role(role)
        if not names:
            raise ValueError(f"{what}: the scenario has no {role} FMU (instances: {', '.join(self.instances)})")
        return names[0]

    def replace(self, **changes) -> Scenario:
        """A new Scenario with ``changes`` applied to a copy of the document.

        Parameters
        ----------
        title : str
            The scenario's title.
        speed_kmh : float
            Vehicle speed on the road [km/h] (``road.speed_kmh``).
        road : str or dict
            An ISO 8608 class letter (``"A"`` ... ``"H"``: ``road.mode =
            "iso8608"``, ``road.road_class``), or a dict merged into the
            ``[road]`` table (``mode``, ``road_class``, ``speed_kmh``,
            ``seed``, ``frequency_hz``, ``amplitude_m``, ...).
        seed : int
            The synthetic road's random seed (``road.seed``).
        vehicle : str or dict
            A built-in vehicle (``"full_car"``, ``"quarter_car"``,
            ``"full_car_4seats"``, ...) or an FMU path for the vehicle
            instance, or a dict of its parameters (merged).
        seat : str, dict or None
            A seat preset (``"rigid"``, ``"cushion"``, ``"suspension"``):
            the seat FMU's ``preset``, a seat FMU added between the vehicle
            and the occupant when there is none (with the iterated seat
            loop of the shipped seat scenarios,
            ``coupling_iterations = 10``, ``coupling_tolerance = 1e-3``,
            unless the scenario sets its own); a dict of the seat's
            parameters (merged); ``None`` removes the seat FMU.
        occupant : dict
            Parameters of the (first) occupant, merged
            (``backrest_angle`` [deg], ``parameter_set``, ``lower_limbs``,
            ...).
        occupants : dict
            ``{instance: parameters}`` for scenarios with several occupants.
        start_time, stop_time : float
            Start and end of the simulation [s].
        step : float
            Communication step [s]; the record interval follows it where
            it was one step.
        record_interval : float
            Time between recorded samples [s], a multiple of the step.
        experiment, iso2631 : dict
            Merged into the ``[experiment]`` and ``[iso2631]`` tables
            (``scheme``, ``coupling_iterations``, ...; ``discard_initial``
            [s], ``exposure_hours`` [h], ``segments``, ``axes``, ...).
        fmus : dict
            ``{instance: entry}`` merged into ``[fmus]`` (an entry ``None``
            removes the instance).

        Returns
        -------
        Scenario

        Raises
        ------
        TypeError
            An unknown keyword.
        ScenarioError
            The changed scenario has problems (the ``validate`` messages).
        """
        unknown = sorted(set(changes) - set(CHANGES))
        if unknown:
            raise TypeError(f"unknown scenario change(s) {', '.join(unknown)}; valid: {', '.join(CHANGES)}")
        doc = copy.deepcopy(self._doc)
        ex = doc.setdefault("experiment", {})
        road = doc.setdefault("road", {}) if {"speed_kmh", "road", "seed"} & set(changes) else doc.get("road")
        for key, value in changes.items():
            if key == "title":
                doc["title"] = value
            elif key == "speed_kmh":
                road["speed_kmh"] = value
            elif key == "seed":
                road["seed"] = value
            elif key == "road":
                if isinstance(value, str):
                    road.update(mode="iso8608", road_class=value)
                elif isinstance(value, dict):
                    road.update(value)
                else:
                    raise TypeError(f"road: an ISO 8608 class letter or a dict of [road] keys, got {value!r}")
            elif key == "vehicle":
                entry = doc["fmus"][self._instance("vehicle", "vehicle")]
                if isinstance(value, dict):
                    entry.setdefault("parameters", {}).update(value)
                else:
                    entry["fmu"] = str(value)
            elif key == "seat":
                self._set_seat(doc, value)
            elif key == "occupant":
                _merge_parameters(doc, self._instance("occupant", "occupant"), value, "occupant")
            elif key == "occupants":
                if not isinstance(value, dict):
                    raise TypeError(f"occupants: a dict {{instance: parameters}}, got {value!r}")
                for name, pars in value.items():
                    _merge_parameters(doc, name, pars, "occupants")
            elif key == "start_time":
                ex["start"] = value
            elif key == "stop_time":
                ex["stop"] = value
            elif key == "step":
                old = ex.get("step")
                if "record_interval" not in changes and _same(ex.get("record_interval", old), old):
                    ex["record_interval"] = value
                ex["step"] = value
            elif key == "record_interval":
                ex["record_interval"] = value
            elif key in ("experiment", "iso2631"):
                doc.setdefault(key, {}).update(_table(value, key))
            elif key == "fmus":
                for name, entry in _table(value, key).items():
                    if entry is None:
                        doc["fmus"].pop(name, None)
                        if name in ex.get("order", []):
                            ex["order"] = [n for n in ex["order"] if n != name]
                    else:
                        _deep_update(doc.setdefault("fmus", {}).setdefault(name, {}), _table(entry, f"fmus.{name}"))
        if not changes:
            return Scenario(doc, self.path)
        from orchestrator.apps.scenario import ScenarioError

        try:
            return Scenario(doc, self.path)
        except ScenarioError as exc:  # the problems of the changed document, not of the file
            where = f"{self.path or 'scenario'} with {', '.join(changes)} changed"
            raise ScenarioError(exc.problems, where) from None

    def _set_seat(self, doc: dict, value) -> None:
        ex = doc["experiment"]
        seats = self._parsed.role("seat")
        if value is None:
            for s in seats:
                doc["fmus"].pop(s)
            ex["order"] = [n for n in ex.get("order", []) if n not in seats]
            return
        pars = {"preset": value} if isinstance(value, str) else _table(value, "seat")
        if seats:
            doc["fmus"][seats[0]].setdefault("parameters", {}).update(pars)
            return
        occupant = self._instance("occupant", "seat")
        self._instance("vehicle", "seat")
        name = "seat" if "seat" not in doc["fmus"] else "seat_fmu"
        fmus = {}
        for n, e in doc["fmus"].items():  # the seat's entry before its occupant's, as in the shipped seat scenarios
            if n == occupant:
                fmus[name] = {"fmu": "seat", "role": "seat", "parameters": pars}
            fmus[n] = e
        doc["fmus"] = fmus
        order = ex.get("order")
        if order and occupant in order:
            ex["order"] = [*order[: order.index(occupant)], name, *order[order.index(occupant) :]]
        if pars.get("preset", "rigid") != "rigid" and "coupling_iterations" not in ex:
            ex.update(SEAT_LOOP)

    def validate(self) -> list:
        """Every check ``python -m orchestrator validate`` makes, the FMUs'
        model descriptions included (the built-in FMUs are built once and
        cached).

        Returns
        -------
        list of str
            The plausibility warnings (empty when there are none).

        Raises
        ------
        ScenarioError
            Every problem found.
        """
        from orchestrator.apps import scenario as scn
        from orchestrator.apps.run import resolve_fmus

        warnings = []
        problems = scn.validate(self._parsed, resolve_fmus(self._parsed), warnings=warnings)
        if problems:
            raise scn.ScenarioError(problems, str(self.path or "scenario"))
        return warnings

    def to_toml(self) -> str:
        """The scenario document as TOML text (what :meth:`save` writes)."""
        return _toml(self._doc)

    def save(self, path) -> Path:
        """Write the scenario as a TOML file (atomically) and return its path.

        Relative file names in the document (``profile_file``, a
        ``parameter_set`` file) are then read relative to the new file.
        """
        from ridecomfort_analysis.atomic import atomic_write_text

        path = Path(path)
        if path.suffix.lower() != ".toml":
            raise ValueError(f"a scenario file ends in .toml, got {str(path)!r}")
        atomic_write_text(path, self.to_toml())
        return path

    def __eq__(self, other):
        return isinstance(other, Scenario) and self._doc == other._doc and self.path == other.path

    def __repr__(self) -> str:
        sc = self._parsed
        fmus = ", ".join(f"{n}={e.fmu}" for n, e in sc.fmus.items())
        road = self._doc.get("road") or {}
        ride = ""
        if road.get("mode") == "iso8608":
            ride = f", class {road.get('road_class', 'C')} road at {road.get('speed_kmh', '?')} km/h"
        elif road.get("mode"):
            ride = f", {road['mode']} road"
        return (
            f"<Scenario {sc.title!r}: {sc.start:g}-{sc.stop:g} s, step {sc.step:g} s{ride}; fmus {fmus}"
            f"{'; from ' + str(self.path) if self.path else ''}>"
        )


def _same(a, b) -> bool:
    return isinstance(a, (int, float)) and isinstance(b, (int, float)) and math.isclose(a, b)


def _table(value, what: str) -> dict:
    if not isinstance(value, dict):
        raise TypeError(f"{what}: a dict of keys, got {value!r}")
    return value


def _merge_parameters(doc: dict, instance: str, pars, what: str) -> None:
    if instance not in doc.get("fmus", {}):
        raise ValueError(f"{what}: no FMU instance {instance!r} (instances: {', '.join(doc.get('fmus', {}))})")
    doc["fmus"][instance].setdefault("parameters", {}).update(_table(pars, what))


def _deep_update(target: dict, changes: dict) -> None:
    for k, v in changes.items():
        if isinstance(v, dict) and isinstance(target.get(k), dict):
            _deep_update(target[k], v)
        else:
            target[k] = copy.deepcopy(v)


def _toml_value(v) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string is JSON's escaping
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"a scenario value TOML cannot hold: {v!r}")


def _toml_key(k: str) -> str:
    import re

    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(str(k))


def _toml(doc: dict, prefix: str = "") -> str:
    """TOML text of a document of tables, arrays of tables and values."""
    lines, tables = [], []
    for k, v in doc.items():
        name = f"{prefix}{_toml_key(k)}"
        if isinstance(v, dict):
            tables.append(f"\n[{name}]\n" + _toml(v, name + "."))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables += [f"\n[[{name}]]\n" + _toml(x, name + ".") for x in v]
        else:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}\n")
    return "".join(lines) + "".join(tables)
