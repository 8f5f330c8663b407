"""Scenario files (TOML): what to simulate, with which FMUs, coupled how,
recording what, evaluated how.

A scenario::

    title = "ISO 8608 class C road at 72 km/h"

    [experiment]
    start = 0.0          # s
    stop = 60.0          # s (between two steps: the last step is shortened, for FMUs that can vary it)
    step = 0.001         # s, communication step
    scheme = "gauss-seidel"            # or "jacobi"
    order = ["road", "vehicle", "occupant"]
    record_interval = 0.001            # s, a multiple of step
    step_control = "fixed"             # or "adaptive": tolerance (relative, on the link values),
    tolerance = 0.01                   #   min_step (default step / 10) and max_step (default 10 step) [s];
    min_step = 0.0001                  #   step is then the first step; record_interval a multiple of min_step
    max_step = 0.01                    #   (a built-in vehicle then extends the seat force linearly)
    coupling_iterations = 1            # > 1: repeat each step until the seat loop agrees to
    coupling_tolerance = 1e-6          #   coupling_tolerance (relative); coupling_relaxation in (0, 1];
                                       #   the built-in vehicle and occupant then read their inputs as
                                       #   end-of-step values (input_timing = "end"), so do a seat FMU
                                       #   and the occupant on it

    [fmus.road]
    fmu = "road"                       # built-in name or a path to an .fmu
    role = "road"                      # road | vehicle | occupant | other
    [fmus.road.parameters]
    mode = "iso8608"

    [fmus.vehicle]
    fmu = "full_car"                   # full_car | full_car_4seats | half_car | quarter_car | path
    role = "vehicle"

    [fmus.occupant]
    fmu = "occupant"
    role = "occupant"
    # seat_point = 1                   # on full_car_4seats: the seat point (1 driver, 2 front passenger,
                                       #   3 rear left, 4 rear right); one occupant instance per seat point,
                                       #   a seat FMU (role "seat") with the same seat_point carries it
    # ensemble = "identified"          # run once per parameter set of an ensemble (a shipped name or a
                                       #   manifest.json / its folder, relative to this file) and give
                                       #   every metric as median and 5/95 % band (orchestrator.apps.ensemble)
    [fmus.occupant.parameters]
    backrest_angle = 24.0

    [road]                             # shorthand for the road FMU's parameters
    mode = "iso8608"
    road_class = "C"
    speed_kmh = 72

    link_timing = "live"               # seat-interface links under Gauss-Seidel: "live" (default) hands
                                       # each FMU what its sources have now (classic Gauss-Seidel);
                                       # "start" always the value at t_k (then GS = Jacobi)

    connections = "standard"           # or a list: [[connections]] from = "a.x", to = "b.y", timing = "start"|"live",
                                       #   iterate = true|false (with coupling_iterations > 1: the link's end-of-step
                                       #   value is iterated to its fixed point; default: true on a loop of the
                                       #   connections, false elsewhere)

    [outputs]
    record = ["occupant.head_az", "vehicle.seat_az"]   # default: see DEFAULT_RECORD

    [iso2631]
    segments = ["head", "thorax", "abdomen", "pelvis"]
    exposure_hours = 8.0
    discard_initial = 2.0              # s of start-up transient not evaluated
    # signals = {"rig.platform_acc" = "z"}  # any recorded accelerations [m/s2] and their axes: evaluated
                                       #   instead of the occupant's; without an occupant, a vehicle or
                                       #   signals there is nothing to evaluate (summary: "skipped")

:func:`load` parses and checks the document itself; :func:`validate`
additionally opens every FMU's model description and checks every variable,
causality and unit, and returns every problem at once.
"""

from __future__ import annotations

import contextlib
import functools
import math
import re
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

from orchestrator.apps.limits import MAX_DAILY_EXPOSURE_H, MIN_STEPS_PER_PERIOD
from orchestrator.engine.limits import MAX_STEPS, fmi_integer_problem, run_size_problems
from orchestrator.engine.master import SCHEMES, STEP_CONTROLS, Link
from ridecomfort_core.vehicle import BUILTIN_VEHICLES

__all__ = [
    "BUILTIN_FMUS",
    "Scenario",
    "ScenarioError",
    "apply_static_masses",
    "ensemble_of",
    "load",
    "occupant_seat_suffix",
    "seat_of",
    "standard_links",
    "validate",
]

#: the FMUs the builder makes (orchestrator.fmubuild.builder.names()), by name: the occupant (on one seat point, or
#: on separate supports), the road, the built-in vehicles of the core and the seat
BUILTIN_FMUS = ("occupant", "occupant_supports", *BUILTIN_VEHICLES, "road", "seat", "iso2631")
ROLES = ("road", "vehicle", "seat", "occupant", "evaluator", "other")
WHEELS = ("fl", "fr", "rl", "rr")
SEGMENTS_REPORTED = ("head", "thorax", "abdomen", "pelvis")
#: String parameters of the built-in FMUs that name a file: relative to the working directory, or to the
#: FMU's resources/ when the file is there (an SSP export carries it there, orchestrator.apps.ssp)
FILE_PARAMETERS = ("profile_file",)
#: String parameters of the built-in occupant and seat FMUs that name an occupant parameter set: a set the
#: FMU ships (by name) or a TOML file (relative to the working directory); an SSP export carries such a
#: file into the FMU's own sets under a name of its own (orchestrator.apps.ssp)
SET_PARAMETERS = ("parameter_set", "occupant_parameter_set")

_TOP = {"title", "description", "experiment", "fmus", "road", "connections", "outputs", "iso2631"}
_EXPERIMENT = {
    "start",
    "stop",
    "step",
    "scheme",
    "order",
    "record_interval",
    "link_timing",
    "step_control",
    "tolerance",
    "min_step",
    "max_step",
    "coupling_iterations",
    "coupling_tolerance",
    "coupling_relaxation",
}
_FMU = {"fmu", "role", "parameters", "seat_point", "signal", "ensemble"}
_ISO = {
    "segments",
    "axes",
    "exposure_hours",
    "discard_initial",
    "weighting_z",
    "weighting_x",
    "include_seat",
    "signals",
}


class ScenarioError(ValueError):
    """A scenario is invalid; ``problems`` lists every fault found."""

    def __init__(self, problems, where="scenario"):
        self.problems = list(problems)
        super().__init__(f"{where} has {len(self.problems)} problem(s):\n  " + "\n  ".join(self.problems))


@dataclass
class FMUEntry:
    name: str
    fmu: str
    role: str
    parameters: dict
    #: the built-in FMU a file is, when known (an SSP archive's FMUs: their build information): the checks
    #: of a built-in FMU's initialisation (:func:`core_problems`) then run for it too
    kind: str | None = None
    #: an occupant's seat point on a vehicle with several (``full_car_4seats``: 1 driver, 2 front
    #: passenger, 3 rear left, 4 rear right); ``None``: the vehicle's only seat point
    seat_point: int | None = None
    #: an ISO 2631-1 evaluator's signal: ``"<instance>.<prefix>"`` (``<prefix>_a<axis>``) or a pattern with
    #: ``{axis}`` (:mod:`orchestrator.apps.evaluator`)
    signal: str | None = None
    #: an occupant's parameter ensemble: the resolved ``manifest.json`` (``ensemble = NAME|PATH`` in the
    #: scenario, :func:`ridecomfort_analysis.ensembles.resolve_ensemble`); ``None`` without one
    ensemble: str | None = None

    def builtin(self) -> str | None:
        """The built-in FMU (:data:`BUILTIN_FMUS`) this entry is, by its name or its ``kind``; else ``None``."""
        return self.fmu if self.fmu in BUILTIN_FMUS else self.kind


@dataclass
class Scenario:
    path: Path | None
    title: str
    start: float
    stop: float
    step: float
    scheme: str
    order: list
    record_every: int
    fmus: dict  # name -> FMUEntry
    connections: object  # "standard" or list of (from, to, timing)
    record: list
    iso2631: dict
    raw: dict = field(repr=False, default_factory=dict)
    link_timing: str = "live"
    step_control: str = "fixed"
    tolerance: float = 1e-2
    min_step: float | None = None
    max_step: float | None = None
    coupling_iterations: int = 1
    coupling_tolerance: float = 1e-6
    coupling_relaxation: float = 1.0

    def control(self) -> dict:
        """The step-control and iteration settings as :class:`~orchestrator.engine.master.Master` takes them."""
        return {
            "step_control": self.step_control,
            "tolerance": self.tolerance,
            "min_step": self.min_step,
            "max_step": self.max_step,
            "coupling_iterations": self.coupling_iterations,
            "coupling_tolerance": self.coupling_tolerance,
            "coupling_relaxation": self.coupling_relaxation,
        }

    def role(self, role):
        return [e.name for e in self.fmus.values() if e.role == role]

    def evaluates_iso2631(self) -> bool:
        """Whether a run of it has something to evaluate against ISO 2631-1:
        an occupant, a vehicle or ``[iso2631] signals``."""
        return bool(self.role("occupant") or self.role("vehicle") or self.iso2631.get("signals"))


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check_mounting(fmus: dict) -> list:
    """On a vehicle the occupant's seat pan, backrest and floor ride on the
    body: ``excitation = "seat"`` (backrest and floor fixed) would tie the
    body to the ground through the passenger. Refuse it, and tell the
    built-in occupant FMU it is mounted on a vehicle (it refuses the same)."""
    if not any(e.role == "vehicle" for e in fmus.values()):
        return []
    P = []
    for name, e in fmus.items():
        if e.role != "occupant":
            continue
        exc = e.parameters.get("excitation", "platform")
        if exc != "platform":
            P.append(
                f"fmus.{name}.parameters.excitation = {exc!r}: with a vehicle the seat pan, backrest and floor "
                "move together with the body; use 'platform' ('seat' is for a seat-pan-only rig without a vehicle)"
            )
        if e.fmu == "occupant" and _paired_seat(fmus, e) is not None:
            # seat pan and backrest on the seat FMU, the floor on the body: the occupant on separate supports
            # (its own FMU, so that the seat-point occupant's hot path carries no unused inputs)
            e.fmu = "occupant_supports"
            # it has neither parameter (always on a vehicle, every support driven): drop the values that
            # say so, keep any other for the FMU to refuse
            for p, implied in (("mounting", "vehicle"), ("excitation", "platform")):
                if e.parameters.get(p) == implied:
                    del e.parameters[p]
        elif e.fmu == "occupant":
            e.parameters.setdefault("mounting", "vehicle")
    for e in fmus.values():
        # the occupant on this seat (several occupants: the one on the seat's seat point)
        occupants = [x for x in fmus.values() if x.role == "occupant" and _paired_seat(fmus, x) is e]
        if e.role == "seat" and e.fmu == "seat" and len(occupants) == 1:
            # the seat steps with the occupant's contact impedance and shares its backrest angle: the same
            # values as the occupant's unless the scenario sets them
            o = occupants[0].parameters
            for mine, theirs, default in (
                ("occupant_parameter_set", "parameter_set", ""),
                ("occupant_lower_limbs", "lower_limbs", True),
                ("backrest_angle", "backrest_angle", 24.0),
            ):
                if mine in e.parameters and not _same_setting(e.parameters[mine], o.get(theirs, default)):
                    # the seat would step with another occupant than the one it carries: a silent error
                    P.append(
                        f"fmus.{e.name}.parameters.{mine} = {e.parameters[mine]!r} differs from the "
                        f"{theirs} of the occupant it carries (fmus.{occupants[0].name}: "
                        f"{o.get(theirs, default)!r}{'' if theirs in o else ', its default'}); the seat steps "
                        f"with its occupant's values: set {theirs} on the occupant and leave it out of the seat"
                    )
                elif theirs in o:
                    e.parameters.setdefault(mine, o[theirs])
    return P


def _same_setting(a, b) -> bool:
    """Whether two values of one FMU setting mean the same: numbers by
    value, a parameter set's empty name and its default name alike."""
    from ridecomfort_core.naming import DEFAULT_PARAMETER_SET

    if isinstance(a, str) or isinstance(b, str):
        norm = {"": DEFAULT_PARAMETER_SET}
        return norm.get(str(a).strip(), str(a).strip()) == norm.get(str(b).strip(), str(b).strip())
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    try:
        return float(a) == float(b)
    except (TypeError, ValueError):
        return a == b


def control_defaults(fmus: dict, step_control, coupling_iterations):
    """The built-in FMUs' parameter defaults that adaptive steps and iterative
    coupling imply (each kept where the scenario sets it). Applied by
    :func:`parse`, and again by the SSP import once it knows which of an
    archive's FMUs are built-in ones."""
    if step_control == "adaptive":
        _second_order_seat_force(fmus)
    iterated = isinstance(coupling_iterations, int) and not isinstance(coupling_iterations, bool)
    iterated = iterated and coupling_iterations > 1
    _seat_loop_defaults(fmus, iterated)
    if iterated:
        _end_of_step_inputs(fmus)


#: :func:`_occupant_mass` of each parameter set file read, by its path and stamp (``_common.file_stamp``):
#: every case of a sweep parses its scenario, and most name one set
_SET_MASSES: dict = {}


def _occupant_mass(entry, path) -> float | None:
    """The total mass [kg] of a built-in occupant FMU entry's parameter set
    (a shipped name or a TOML path, relative to the working folder or to the
    scenario's), or ``None`` if it cannot be read here (the FMU then
    refuses it with the reason). Read once per version of the file in a
    process (:data:`_SET_MASSES`)."""
    import warnings

    from orchestrator.engine.files import file_stamp
    from ridecomfort_analysis.params import load_parameters, resolve

    src = entry.parameters.get("parameter_set") or None
    relative = isinstance(src, str) and path is not None and not Path(src).is_absolute()
    if relative and (Path(path).parent / src).is_file() and not Path(src).is_file():
        src = str(Path(path).parent / src)
    try:
        file = resolve(src)
        key = (str(file), file_stamp(file))
        if key[1] is not None and key in _SET_MASSES:
            return _SET_MASSES[key]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # bounds warnings: the occupant FMU gives them
            mass = float(load_parameters(file).total_mass)
    except (ValueError, OSError, TypeError):
        return None
    if key[1] is not None:
        _SET_MASSES[key] = mass
    return mass


def _seat_mass(entry) -> float | None:
    """The moving mass [kg] of a built-in seat FMU entry (seat pan, backrest
    and suspension frame: what the seat's weight adds on its mount), or
    ``None`` for parameters the seat FMU would refuse."""
    from ridecomfort_core.seat import seat_model_from_parameters

    try:
        return float(seat_model_from_parameters(entry.parameters).params.moving_mass)
    except (ValueError, TypeError):
        return None


def apply_static_masses(fmus: dict, path=None, given=None) -> dict:
    """Each seat point's static payload on a built-in vehicle: the total mass
    of every built-in occupant on it and of its seat FMU's moving parts, as
    the vehicle's ``seat_static_mass`` (``seat_static_mass_<k>`` on seat
    point ``k`` of a vehicle with several), so that its static tyre loads,
    and the load at which a wheel leaves the road, include them. Set where
    the scenario does not give the parameter itself (``given``: the
    parameter names the scenario's document gives per vehicle instance;
    default the vehicle's parameters as they are). Applied by :func:`parse`
    (so an SSP export carries the values) and again where a study changes
    an occupant's parameter set. Returns ``{vehicle: {parameter: kg}}`` as
    set."""
    out = {}
    vehicles = [e for e in fmus.values() if e.role == "vehicle" and e.builtin() in BUILTIN_VEHICLES]
    if len(vehicles) != 1:
        return out
    v = vehicles[0]
    several = v.builtin() == "full_car_4seats"
    masses = {}
    for e in fmus.values():
        if e.role != "occupant" or e.builtin() not in ("occupant", "occupant_supports"):
            continue
        if several != (e.seat_point is not None):
            continue  # a seat point the vehicle does not have: refused elsewhere
        key = f"seat_static_mass_{e.seat_point}" if several else "seat_static_mass"
        m = _occupant_mass(e, path)
        seat = _paired_seat(fmus, e)
        if seat is not None and seat.builtin() == "seat":
            ms = _seat_mass(seat)
            m = None if m is None or ms is None else m + ms
        if m is not None:
            masses[key] = masses.get(key, 0.0) + m
    keep = set(v.parameters) if given is None else set(given.get(v.name, ()))
    for key, m in masses.items():
        if key not in keep:
            v.parameters[key] = m
            out.setdefault(v.name, {})[key] = m
    return out


def _given_parameters(raw_fmus) -> dict:
    """Per instance, the parameter names a scenario document gives."""
    out = {}
    for name, e in (raw_fmus or {}).items():
        pars = e.get("parameters") if isinstance(e, dict) else None
        out[name] = set(pars) if isinstance(pars, dict) else set()
    return out


def _compliant_seat_loops(fmus: dict) -> list:
    """The entries of each compliant built-in seat and of the occupant on it."""
    out = []
    for e in fmus.values():
        if e.role == "seat" and e.builtin() == "seat" and e.parameters.get("preset", "rigid") != "rigid":
            out += [e, *(x for x in fmus.values() if x.role == "occupant" and _paired_seat(fmus, x) is e)]
    return out


def _seat_loop_defaults(fmus: dict, iterated: bool):
    """A compliant built-in seat and the occupant on it: in one pass, the
    quadratic Taylor input extension on both sides (stable at 1-5 ms; the
    Hermite quintic extrapolated over the step diverges at 5 ms); iterated,
    the Hermite quintic between both ends of the step (``input_timing =
    "end"``, set by :func:`_end_of_step_inputs`), which interpolates and so
    is stable (fmus/seat/README.md)."""
    for x in _compliant_seat_loops(fmus):
        x.parameters.setdefault("input_extension", "hermite5" if iterated else "taylor2")


def other_host_parameters(sc: Scenario, name: str) -> tuple:
    """``(values, own)``: the parameters of instance ``name`` for another
    host, which hands inputs at the start of the step in one pass (an SSP
    export), and those of them only this orchestrator's iterating master
    uses, which it sets again (``own``): ``input_timing = "end"`` is left
    out, and a compliant seat loop's Hermite quintic, which needs it, is the
    quadratic Taylor extension of one pass."""
    e = sc.fmus[name]
    values, own = dict(e.parameters), {}
    if values.get("input_timing") == "end":
        own["input_timing"] = values.pop("input_timing")
        if values.get("input_extension") == "hermite5" and any(x is e for x in _compliant_seat_loops(sc.fmus)):
            own["input_extension"], values["input_extension"] = "hermite5", "taylor2"
    return values, own


#: experiment keys only adaptive steps use (``min_step`` and ``max_step`` with fixed steps are refused by parse)
ADAPTIVE_ONLY = ("tolerance",)
#: experiment keys only iterated coupling (``coupling_iterations > 1``) uses
ITERATED_ONLY = ("coupling_tolerance", "coupling_relaxation")


def applies(key: str, step_control: str, coupling_iterations) -> bool:
    """Whether experiment setting ``key`` is used with these step control and
    iteration settings (one rule for the warning below and the SSP export,
    which carries only the settings that apply)."""
    if key in ADAPTIVE_ONLY or key in ("min_step", "max_step"):
        return step_control == "adaptive"
    if key in ITERATED_ONLY:
        return isinstance(coupling_iterations, int) and coupling_iterations > 1
    return True


def short_record_warnings(sc) -> list:
    """A warning when the part of the run that ISO 2631-1 evaluates (stop -
    start - ``iso2631.discard_initial``) is shorter than the standard's 1 s
    running r.m.s. window: the run itself works, but its evaluation (and
    every case of a sweep on it) ends in a refusal to read an MTVV."""
    from ridecomfort_analysis.iso2631 import RUNNING_RMS_WINDOW

    span = sc.stop - sc.start - float(sc.iso2631.get("discard_initial", 0.0))
    if not sc.evaluates_iso2631() or not 0 < span < RUNNING_RMS_WINDOW:
        return []
    return [
        f"the record ISO 2631-1 evaluates is {span:g} s (experiment stop - start - iso2631.discard_initial), "
        f"shorter than the standard's {RUNNING_RMS_WINDOW:g} s running r.m.s. window (clause 6.3.1): the run gives "
        f"no ISO 2631-1 results; give at least {RUNNING_RMS_WINDOW:g} s after the discarded part"
    ]


def unused_setting_warnings(sc) -> list:
    """One warning for each experiment setting the scenario gives that its
    step control or iteration does not use (they were ignored without a
    word): ``tolerance`` with fixed steps, ``coupling_tolerance`` and
    ``coupling_relaxation`` in one pass per step. Warned, not refused: an
    archive's or a study's coupling_iterations is often overridden to 1."""
    ex = sc.raw.get("experiment") if isinstance(sc.raw, dict) else None
    ex = ex if isinstance(ex, dict) else {}
    out = []
    for key in ADAPTIVE_ONLY:
        if key in ex and not applies(key, sc.step_control, sc.coupling_iterations):
            out.append(
                f"experiment.{key} = {ex[key]!r} is not used: it is for step_control = 'adaptive' (step_control is "
                f"{sc.step_control!r}); set step_control = 'adaptive' or leave it out"
            )
    unused = [k for k in ITERATED_ONLY if k in ex and not applies(k, sc.step_control, sc.coupling_iterations)]
    if unused:
        given = ", ".join(f"{k} = {ex[k]!r}" for k in unused)
        out.append(
            f"experiment.{given} {'is' if len(unused) == 1 else 'are'} not used: "
            f"{'it is' if len(unused) == 1 else 'they are'} for iterated coupling and coupling_iterations is "
            f"{sc.coupling_iterations!r} (one pass per step); set coupling_iterations > 1 or leave "
            f"{'it' if len(unused) == 1 else 'them'} out"
        )
    return out


def seat_loop_problems(sc) -> tuple:
    """``(problems, warnings)`` of the controlled loop with a seat FMU.
    Iterated, every seat and the occupant on it must read their inputs as
    the values at the end of the step (``input_timing = "end"``, the default
    of the built-in ones then): one that reads them at the start of the step
    would get the same inputs in every pass, and the loop through it would
    not be iterated (refused). Adaptive steps in one pass run, but their
    estimate misses most of this loop's error (a warning with the figures)."""
    seats = [n for n, e in sc.fmus.items() if e.role == "seat"]
    if not seats:
        return [], []
    P, W = [], []
    if sc.coupling_iterations > 1:
        for st in seats:
            on = [o for o, e in sc.fmus.items() if e.role == "occupant" and seat_of(sc, o) == st]
            for n in [st, *on]:
                e = sc.fmus[n]
                if e.parameters.get("input_timing") != "end":
                    P.append(
                        f"experiment.coupling_iterations = {sc.coupling_iterations} with the seat FMU {st!r}: "
                        f"fmus.{n} reads its inputs at the start of the step, so every pass would hand it the same "
                        "values and the loop through the seat would not be iterated; give it input_timing = 'end' "
                        "(the built-in seat and occupant_supports FMUs have it: with input_extension = 'hermite5', "
                        "the default when iterating) or use coupling_iterations = 1"
                    )
    if sc.step_control == "adaptive" and sc.coupling_iterations == 1:
        W.append(
            f"step_control = 'adaptive' with the seat FMU {seats[0]!r} in one pass: the step's error estimate misses "
            "most of the seat loop's coupling error (the seat holds the occupant's forces over a step); set "
            "coupling_iterations > 1 (the seat loop then interpolates between both ends of the step, and the "
            "estimate covers it)"
        )
    return P, W


def _second_order_seat_force(fmus: dict):
    """Adaptive steps: a built-in vehicle extends the occupant's force along
    the line through its last two values (``seat_force_extension =
    "linear"``) unless the scenario says otherwise. The step controller's
    error estimate is the gap between a coupling variable's end value and its
    linear extrapolation, which is then the error the vehicle makes in the
    force; with the held force (first order) the estimate would miss most of
    it (docs/orchestrator.md, "Adaptive communication step")."""
    for e in fmus.values():
        hermite = e.parameters.get("input_extension", "hermite3") == "hermite3"
        if e.role == "vehicle" and e.builtin() in BUILTIN_VEHICLES and hermite:
            e.parameters.setdefault("seat_force_extension", "linear")


def _end_of_step_inputs(fmus: dict):
    """Iterative coupling: the built-in vehicle, occupants (on a seat point
    or on a seat's separate supports) and seats read their inputs as the
    values at the END of the step (``input_timing =
    "end"``, the vehicle's seat force as the line between its two ends)
    unless the scenario says otherwise or their input extension cannot
    interpolate. Each pass then hands them the end values of the pass
    before, and the converged step interpolates the seat loop between its
    two ends instead of extrapolating it (docs/orchestrator.md, "Iterative
    coupling")."""
    for e in fmus.values():
        kind = e.builtin()
        if e.role == "vehicle" and kind in BUILTIN_VEHICLES:
            ok = e.parameters.get("input_extension", "hermite3") == "hermite3"
            ok = ok and e.parameters.get("seat_force_extension", "linear") == "linear"
            if ok and e.parameters.setdefault("input_timing", "end") == "end":
                e.parameters.setdefault("seat_force_extension", "linear")
        elif (
            e.role == "occupant" and kind in ("occupant", "occupant_supports") or e.role == "seat" and kind == "seat"
        ) and e.parameters.get("input_extension", "hermite5") == "hermite5":
            e.parameters.setdefault("input_timing", "end")


def _paired_seat(fmus: dict, occupant):
    """The seat FMU entry the occupant entry sits on: the one seat of a
    single-seat scenario (neither names a seat point), else the seat on the
    occupant's seat point; ``None`` when it sits directly on the vehicle."""
    seats = [e for e in fmus.values() if e.role == "seat"]
    if occupant.seat_point is None:
        return seats[0] if len(seats) == 1 and seats[0].seat_point is None else None
    return next((e for e in seats if e.seat_point == occupant.seat_point), None)


def seat_of(sc: Scenario, occupant: str) -> str | None:
    """The seat FMU instance the occupant sits on (:func:`_paired_seat`), or ``None``."""
    e = _paired_seat(sc.fmus, sc.fmus[occupant])
    return None if e is None else e.name


def _check_seats(fmus: dict) -> list:
    """Several seats, or a seat on a numbered seat point: each seat FMU on
    the seat point of one occupant (``seat_point``), one seat per point."""
    seats = [e for e in fmus.values() if e.role == "seat"]
    occ = [e for e in fmus.values() if e.role == "occupant"]
    numbered = len(seats) > 1 or len(occ) > 1 or any(e.seat_point is not None for e in seats + occ)
    if not seats or not numbered:
        return []
    P = []
    points = {e.seat_point for e in occ}
    taken = {}
    for e in seats:
        if e.seat_point is None:
            P.append(
                f"fmus.{e.name}.seat_point is missing: with several occupants or seats each seat FMU names the "
                "seat point of the occupant it carries"
            )
        elif e.seat_point not in points:
            P.append(f"fmus.{e.name}.seat_point = {e.seat_point}: no occupant sits on seat point {e.seat_point}")
        else:
            taken.setdefault(e.seat_point, []).append(e.name)
    for k, names in sorted(taken.items()):
        if len(names) > 1:
            P.append(f"seat_point {k} has more than one seat FMU: {', '.join(names)}")
    return P


def _check_occupants(fmus: dict) -> list:
    """Several occupants: each on its own seat point of a vehicle with
    several (``seat_point``), directly or on a seat FMU of its own
    (:func:`_check_seats`)."""
    occ = [e for e in fmus.values() if e.role == "occupant"]
    if len(occ) < 2:
        return _check_seats(fmus)
    P = []
    missing = [e.name for e in occ if e.seat_point is None]
    if missing:
        P.append(
            f"{len(occ)} FMUs have role 'occupant' ({', '.join(e.name for e in occ)}): each needs its own "
            f"seat_point on a vehicle with several seat points (full_car_4seats: 1 driver, 2 front passenger, "
            f"3 rear left, 4 rear right); missing for {', '.join(missing)}"
        )
    taken = {}
    for e in occ:
        if e.seat_point is not None:
            taken.setdefault(e.seat_point, []).append(e.name)
    for k, names in sorted(taken.items()):
        if len(names) > 1:
            P.append(f"seat_point {k} is taken by more than one occupant: {', '.join(names)}")
    return P + _check_seats(fmus)


def _ensemble_entry(name, e, fmu, role, pars, path, P) -> str | None:
    """``fmus.<name>.ensemble``: the resolved manifest of a built-in occupant's
    ensemble (a shipped name or a path relative to the scenario file), or
    ``None`` with the problem appended to ``P``."""
    from ridecomfort_analysis.ensembles import EnsembleError, load_ensemble, resolve_ensemble

    value = e["ensemble"]
    if role != "occupant" or fmu not in ("occupant", "occupant_supports"):
        P.append(
            f"fmus.{name}.ensemble is for a built-in occupant (fmu = 'occupant' or 'occupant_supports', role "
            f"'occupant'), whose parameter_set each member sets; fmus.{name} is fmu = {e.get('fmu')!r}, role {role!r}"
        )
        return None
    if not isinstance(value, str) or not value.strip():
        P.append(f"fmus.{name}.ensemble must be a shipped ensemble name or a manifest path (a string), got {value!r}")
        return None
    if "parameter_set" in pars:
        P.append(
            f"fmus.{name}: ensemble = {value!r} and parameters.parameter_set = {pars['parameter_set']!r} both "
            "choose the occupant's parameters; each member of the ensemble is a parameter set: keep one of them"
        )
        return None
    rel = Path(path).parent if path is not None else None
    try:
        manifest = resolve_ensemble(value, relative_to=rel)
        load_ensemble(manifest)  # a manifest, every member file there
        return str(manifest.resolve())
    except EnsembleError as exc:
        P.append(f"fmus.{name}.ensemble: {exc}")
        return None


def ensemble_of(sc: Scenario):
    """``(occupant, manifest)`` of the scenario's occupant that names an
    ensemble (``fmus.<occupant>.ensemble``), or ``None``."""
    return next(((n, e.ensemble) for n, e in sc.fmus.items() if e.ensemble is not None), None)


def occupant_seat_suffix(sc: Scenario, occupant: str) -> str:
    """The suffix of the vehicle's seat ports the occupant sits on: ``""``
    on a single-seat vehicle, ``"_<k>"`` on seat point ``k``
    (:func:`ridecomfort_core.vehicle.seat_suffixes`)."""
    k = sc.fmus[occupant].seat_point
    return "" if k is None else f"_{k}"


#: what an FMU instance may be called: it names result columns (``<instance>.<variable>``),
#: figures and temporary folders, so no '.', '/', space or control character
INSTANCE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]{0,63}")


#: characters no text value may hold: C0 controls but tab, line feed and carriage return (XML 1.0 cannot
#: carry them: an SSP export would be malformed), DEL and C1 controls, and the noncharacters U+FFFE, U+FFFF
CONTROL_CHARACTERS = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ufffe\uffff\ud800-\udfff]")


def control_character_problems(doc, where: str = "") -> list:
    """One message for each key or string value of ``doc`` (nested tables
    and lists) that holds a control character (:data:`CONTROL_CHARACTERS`),
    naming its dotted path and the character."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        path = f"{where}[{k}]" if isinstance(k, int) else f"{where}.{k}" if where else str(k)
        for text, what in ((k, "key"), (v, "value")):
            m = CONTROL_CHARACTERS.search(text) if isinstance(text, str) else None
            if m:
                out.append(
                    f"{path}: the {what} holds the control character {m.group()!r} at position {m.start()}; "
                    "text values are printable (tab and line breaks allowed)"
                )
        if isinstance(v, (dict, list)):
            out += control_character_problems(v, path)
    return out


def parse(doc: dict, path=None, collect=None) -> Scenario:
    """Check the document's own structure (no FMU opened).

    Raises :class:`ScenarioError` listing every problem; with ``collect`` (a
    list), appends the problems to it instead and returns a best-effort
    scenario, so that a validator can go on to check the FMUs too."""
    P = []
    where = str(path) if path else "scenario"
    if not isinstance(doc, dict):
        raise ScenarioError(["expected a TOML table"], where)
    for k in sorted(set(doc) - _TOP):
        P.append(f"unknown top-level key {k!r}; valid: {', '.join(sorted(_TOP))}")
    P += control_character_problems(doc)
    ex, start, stop, step, scheme, link_timing, record_every, control = _parse_experiment(doc, P)
    fm, fmus = _parse_fmus(doc, path, P)
    _apply_road_table(doc, fmus, P)
    order = _parse_order(ex, fmus, P)
    conns = _parse_connections(doc, ex, fmus, control, P)
    record = _parse_record(doc, fmus, P)
    P += _run_size_problems(start, stop, step, record_every, record, control)
    iso = _parse_iso2631(doc, start, stop, record, P)

    if P and collect is None:
        raise ScenarioError(P, where)
    if collect is not None:
        collect.extend(P)
        start = start if _num(start) else 0.0
        stop = stop if _num(stop) else start + 1.0
        step = step if _num(step) and step > 0 else 1e-3
        if not isinstance(order, list) or sorted(order) != sorted(fmus):
            order = list(fmus)
        if not isinstance(conns, (list, str)):
            conns = []
    control_defaults(fmus, control.get("step_control"), control.get("coupling_iterations"))
    apply_static_masses(fmus, path, _given_parameters(fm))
    return Scenario(
        path=Path(path) if path else None,
        title=str(doc.get("title", Path(path).stem if path else "scenario")),
        start=float(start),
        stop=float(stop),
        step=float(step),
        scheme=scheme,
        order=list(order),
        record_every=record_every,
        fmus=fmus,
        connections=conns,
        record=list(record),
        iso2631=iso,
        raw=doc,
        link_timing=link_timing,
        **control,
    )


def _parse_experiment(doc: dict, P: list) -> tuple:
    """The ``[experiment]`` table: ``(table, start, stop, step, scheme,
    link_timing, record_every, control settings)``, its problems appended
    to ``P``."""
    ex = doc.get("experiment")
    if not isinstance(ex, dict):
        P.append("missing [experiment] table (start, stop, step)")
        ex = {}
    for k in sorted(set(ex) - _EXPERIMENT):
        P.append(f"experiment: unknown key {k!r}; valid: {', '.join(sorted(_EXPERIMENT))}")
    start = ex.get("start", 0.0)
    stop = ex.get("stop")
    step = ex.get("step")
    if not _num(start):
        P.append(f"experiment.start must be a number of seconds, got {start!r}")
    if stop is None:
        P.append("experiment.stop is missing (s)")
    elif not _num(stop):
        P.append(f"experiment.stop must be a number of seconds, got {stop!r}")
    if step is None:
        P.append("experiment.step is missing (communication step, s)")
    elif not _num(step) or step <= 0:
        P.append(f"experiment.step must be a positive number of seconds, got {step!r}")
    if _num(start) and _num(stop) and stop <= start:
        P.append(f"experiment.stop ({stop}) must be greater than experiment.start ({start})")
    scheme = ex.get("scheme", "gauss-seidel")
    # adaptive steps: every link at t_k (a live link's lead of one step is consistent only at a constant step)
    link_timing = ex.get("link_timing", "start" if ex.get("step_control") == "adaptive" else "live")
    if ex.get("step_control") == "adaptive" and link_timing == "live":
        P.append(
            "experiment.link_timing = 'live' with step_control = 'adaptive': a live link hands the FMU the seat "
            "motion of t_k+1 as that of t_k, a lead of one step that the FMUs' input extension can follow only "
            "at a constant step; use link_timing = 'start' (the default with adaptive steps)"
        )
    if link_timing not in ("start", "live"):
        P.append(f"experiment.link_timing must be 'start' or 'live', got {link_timing!r}")
    if scheme not in SCHEMES:
        P.append(f"experiment.scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    rec_int = ex.get("record_interval", step)
    record_every = 1
    if rec_int is not None and _num(step) and step > 0:
        if not _num(rec_int) or rec_int <= 0:
            P.append(f"experiment.record_interval must be a positive number of seconds, got {rec_int!r}")
        else:
            ratio = rec_int / step
            if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
                P.append(f"experiment.record_interval ({rec_int}) must be a whole multiple of experiment.step ({step})")
            else:
                record_every = int(round(ratio))
    control = _control_settings(ex, step, rec_int, P)

    return ex, start, stop, step, scheme, link_timing, record_every, control


def _parse_fmus(doc: dict, path, P: list) -> tuple:
    """The ``[fmus.<instance>]`` tables: ``(the raw tables, {instance:
    FMUEntry})``, each checked alone and then together (roles, ensembles,
    occupants, mounting, evaluator places), problems appended to ``P``."""
    fm = doc.get("fmus")
    fmus = {}
    if not isinstance(fm, dict) or not fm:
        P.append("missing [fmus.<instance>] tables (at least one FMU)")
        fm = {}
    for name, e in fm.items():
        entry = _parse_fmu_entry(name, e, path, P)
        if entry is not None:
            fmus[name] = entry
    for role in ("road", "vehicle"):
        have = [n for n, e in fmus.items() if e.role == role]
        if len(have) > 1:
            P.append(f"more than one FMU has role {role!r}: {have}")
    with_ensemble = [n for n, e in fmus.items() if e.ensemble is not None]
    if len(with_ensemble) > 1:
        P.append(
            f"{len(with_ensemble)} occupants name an ensemble ({', '.join(with_ensemble)}): one ensemble per "
            "scenario (its members are run one by one); keep ensemble on one occupant"
        )
    P += _check_occupants(fmus)
    P += _check_mounting(fmus)
    from orchestrator.apps import evaluator

    P += evaluator.location_defaults(fmus)  # an evaluator's place from its signal's name, unless given

    return fm, fmus


def _parse_fmu_entry(name, e, path, P: list):
    """One ``[fmus.<name>]`` table as an :class:`FMUEntry`, or ``None`` when
    it cannot be read at all (its problems appended to ``P``)."""
    if not INSTANCE_NAME.fullmatch(str(name)):  # it names columns (<instance>.<variable>) and temp folders
        P.append(
            f"fmus.{name!r}: an instance name is a letter or '_' then letters, digits, '_' or '-' "
            "(at most 64 characters; no '.', '/', space or control character), e.g. 'rear_passenger'"
        )
        return None
    if not isinstance(e, dict):
        P.append(f"fmus.{name} must be a table with fmu = ..., role = ...")
        return None
    for k in sorted(set(e) - _FMU):
        P.append(f"fmus.{name}: unknown key {k!r}; valid: {', '.join(sorted(_FMU))}")
    f = e.get("fmu")
    if not isinstance(f, str) or not f:
        P.append(f"fmus.{name}.fmu is missing: a built-in name ({', '.join(BUILTIN_FMUS)}) or a path to an .fmu")
        f = ""
    elif f not in BUILTIN_FMUS:
        fp = Path(f)
        if path is not None and not fp.is_absolute():
            fp = Path(path).parent / fp
        if fp.suffix != ".fmu":
            P.append(f"fmus.{name}.fmu = {f!r} is neither a built-in ({', '.join(BUILTIN_FMUS)}) nor an .fmu path")
        elif not fp.is_file():
            P.append(f"fmus.{name}.fmu: file {fp} does not exist")
        f = str(fp)
    role = e.get(
        "role",
        "vehicle"
        if e.get("fmu") in BUILTIN_VEHICLES
        else {
            "road": "road",
            "occupant": "occupant",
            "occupant_supports": "occupant",
            "seat": "seat",
            "iso2631": "evaluator",
        }.get(e.get("fmu"), "other"),
    )
    if role not in ROLES:
        P.append(f"fmus.{name}.role must be one of {', '.join(ROLES)}, got {role!r}")
    pars = e.get("parameters", {})
    if not isinstance(pars, dict):
        P.append(f"fmus.{name}.parameters must be a table")
        pars = {}
    point = e.get("seat_point")
    if point is not None and (isinstance(point, bool) or not isinstance(point, int) or point < 1):
        P.append(f"fmus.{name}.seat_point must be a seat-point number >= 1, got {point!r}")
        point = None
    elif point is not None and role not in ("occupant", "seat"):
        P.append(
            f"fmus.{name}.seat_point is for an occupant or a seat (role 'occupant' or 'seat'), not for role {role!r}"
        )
        point = None
    signal = e.get("signal")
    if signal is not None and (not isinstance(signal, str) or "." not in signal or signal.startswith(".")):
        P.append(
            f"fmus.{name}.signal = {signal!r} must be '<instance>.<prefix>' (the outputs <prefix>_ax, _ay, "
            "_az, e.g. 'occupant.head') or a pattern with {axis} ('vehicle.seat_a{axis}_1')"
        )
        signal = None
    elif signal is not None and role != "evaluator":
        P.append(f"fmus.{name}.signal is for an ISO 2631-1 evaluator (role 'evaluator'), not for role {role!r}")
        signal = None
    ens = _ensemble_entry(name, e, f, role, pars, path, P) if "ensemble" in e else None
    return FMUEntry(name, f, role, dict(pars), seat_point=point, signal=signal, ensemble=ens)


def _apply_road_table(doc: dict, fmus: dict, P: list) -> None:
    """``[road]``: parameters of the road FMU (``speed_kmh`` as ``speed``
    [m/s]), unless its own table gives them."""
    road = doc.get("road")
    if road is not None:
        roads = [n for n, e in fmus.items() if e.role == "road"]
        if not isinstance(road, dict):
            P.append("[road] must be a table of road-FMU parameters")
        elif not roads:
            P.append("[road] is given but no FMU has role 'road'")
        else:
            road = dict(road)
            if "speed_kmh" in road:
                v = road.pop("speed_kmh")
                if not _num(v) or v <= 0:
                    P.append(f"road.speed_kmh must be a positive number, got {v!r}")
                else:
                    road["speed"] = v / 3.6
            for k, v in road.items():
                fmus[roads[0]].parameters.setdefault(k, v)


def _parse_order(ex: dict, fmus: dict, P: list):
    """``experiment.order``: the instances in stepping order (default: by role)."""
    order = ex.get("order")
    if order is None:
        order = [n for r in ROLES for n, e in fmus.items() if e.role == r]
    elif not isinstance(order, list) or sorted(order) != sorted(fmus):
        P.append(f"experiment.order must list every FMU instance exactly once ({', '.join(fmus)}), got {order!r}")
    return order


def _parse_connections(doc: dict, ex: dict, fmus: dict, control: dict, P: list):
    """``connections``: ``"standard"`` (the roles' standard links, made when
    the FMUs are read) or the listed links ``(from, to, timing, iterate)``."""
    conns = doc.get("connections", "standard")
    if conns == "standard":
        for role in ("vehicle", "occupant"):
            if not any(e.role == role for e in fmus.values()):
                P.append(f"connections = 'standard' needs an FMU with role {role!r}")
    elif isinstance(conns, list):
        parsed = []
        for i, c in enumerate(conns):
            if not isinstance(c, dict) or "from" not in c or "to" not in c:
                P.append(f"connections[{i}] must be a table with from = 'instance.variable', to = 'instance.variable'")
                continue
            bad = [k for k in c if k not in ("from", "to", "timing", "iterate")]
            if bad:
                P.append(f"connections[{i}]: unknown key(s) {bad}; valid: from, to, timing, iterate")
            timing = c.get("timing", "start")
            if timing not in ("start", "live"):
                P.append(f"connections[{i}].timing must be 'start' or 'live', got {timing!r}")
            iterate = c.get("iterate")
            if iterate is not None and not isinstance(iterate, bool):
                P.append(f"connections[{i}].iterate must be true or false, got {iterate!r}")
                iterate = None
            its = ex.get("coupling_iterations", 1)
            if iterate and not (isinstance(its, int) and its > 1):
                P.append(
                    f"connections[{i}].iterate = true repeats each step until the link agrees: it needs "
                    f"experiment.coupling_iterations > 1 (got {its!r})"
                )
            ok = True
            for end in ("from", "to"):
                s = c[end]
                if not isinstance(s, str) or "." not in s:
                    P.append(f"connections[{i}].{end} = {s!r} must be 'instance.variable'")
                    ok = False
                elif s.split(".", 1)[0] not in fmus:
                    P.append(
                        f"connections[{i}].{end}: unknown instance {s.split('.', 1)[0]!r}; instances: {', '.join(fmus)}"
                    )
                    ok = False
            if ok:
                parsed.append((c["from"], c["to"], timing, iterate))
        conns = _iterated_by_default(parsed, control.get("coupling_iterations"))
    else:
        P.append("connections must be 'standard' or a list of [[connections]] tables")
        conns = []
    return conns


def _parse_record(doc: dict, fmus: dict, P: list) -> list:
    """``[outputs] record``: the recorded ``instance.variable`` names (default:
    :func:`default_record`)."""
    outs = doc.get("outputs", {})
    record = None
    if not isinstance(outs, dict):
        P.append("[outputs] must be a table with record = [...]")
    else:
        for k in sorted(set(outs) - {"record"}):
            P.append(f"outputs: unknown key {k!r}; valid: record")
        record = outs.get("record")
        if record is not None:
            if not isinstance(record, list) or not all(isinstance(r, str) and "." in r for r in record):
                P.append("outputs.record must be a list of 'instance.variable' strings")
                record = None
            else:
                for r in record:
                    if r.split(".", 1)[0] not in fmus:
                        P.append(f"outputs.record: unknown instance in {r!r}; instances: {', '.join(fmus)}")
    if record is None:
        record = default_record(fmus)
    return record


def _run_size_problems(start, stop, step, record_every: int, record: list, control: dict) -> list:
    """The run's size against the limits (:func:`run_size_problems`), and the
    steps an adaptive run may take down to ``min_step``."""
    P = []
    if _num(start) and _num(stop) and _num(step) and step > 0 and stop > start:
        P += run_size_problems(int(round((stop - start) / step)), record_every, len(record))
        shortest = control.get("min_step") or step / 10  # an adaptive run may take steps down to min_step
        if control.get("step_control") == "adaptive" and _num(shortest) and 0 < shortest < step:
            most = (stop - start) / shortest
            if most > MAX_STEPS >= (stop - start) / step:
                P.append(
                    f"experiment: adaptive steps down to min_step = {shortest:g} s may take (stop - start) / "
                    f"min_step = {most:.6g} communication steps, more than the {MAX_STEPS:.6g} allowed "
                    "(MAX_STEPS); give a longer min_step or a shorter run"
                )
    return P


def _parse_iso2631(doc: dict, start, stop, record: list, P: list) -> dict:
    """``[iso2631]``: the evaluation's settings with their defaults."""
    iso = doc.get("iso2631", {})
    if not isinstance(iso, dict):
        P.append("[iso2631] must be a table")
        iso = {}
    for k in sorted(set(iso) - _ISO):
        P.append(f"iso2631: unknown key {k!r}; valid: {', '.join(sorted(_ISO))}")
    iso = {
        "segments": list(SEGMENTS_REPORTED),
        "axes": ["z", "x"],
        "exposure_hours": 8.0,
        "discard_initial": 0.0,
        "weighting_z": "Wk",
        "weighting_x": "Wd",
        "include_seat": True,
        **iso,
    }
    if not _num(iso["exposure_hours"]) or iso["exposure_hours"] <= 0:
        P.append(f"iso2631.exposure_hours must be a positive number of hours, got {iso['exposure_hours']!r}")
    elif iso["exposure_hours"] > MAX_DAILY_EXPOSURE_H:
        P.append(
            f"iso2631.exposure_hours = {iso['exposure_hours']!r} h: a daily exposure is at most "
            f"{MAX_DAILY_EXPOSURE_H:g} h (MAX_DAILY_EXPOSURE_H)"
        )
    if not _num(iso["discard_initial"]) or iso["discard_initial"] < 0:
        P.append(f"iso2631.discard_initial must be >= 0 s, got {iso['discard_initial']!r}")
    elif _num(start) and _num(stop) and stop > start and iso["discard_initial"] >= stop - start:
        P.append(
            f"iso2631.discard_initial ({iso['discard_initial']} s) leaves nothing of the {stop - start} s run to evaluate"
        )
    from ridecomfort_core.occupant import SEGMENTS

    for s in iso["segments"]:
        if s not in SEGMENTS:
            P.append(f"iso2631.segments: unknown segment {s!r}; valid: {', '.join(SEGMENTS)}")
    for a in iso["axes"]:
        if a not in ("x", "z"):
            P.append(f"iso2631.axes: {a!r} is not 'x' or 'z'")
    named = iso.get("signals", {})
    if not isinstance(named, dict) or not all(
        isinstance(k, str) and "." in k and v in ("x", "y", "z") for k, v in named.items()
    ):
        P.append(
            f"iso2631.signals must be a table of recorded accelerations and their axes, "
            f'{{"instance.variable" = "z"}} (x, y or z), got {named!r}'
        )
        iso["signals"] = {}
    else:
        for col in named:
            if record is not None and col not in record:
                P.append(f"iso2631.signals: {col!r} is not recorded; add it to [outputs] record")
    return iso


def _iterated_by_default(conns: list, iterations) -> list:
    """``(from, to, timing, iterate)`` with ``iterate`` decided where the
    scenario leaves it out: with ``coupling_iterations > 1`` a connection on
    a loop of the connection graph (its destination's outputs lead back to
    its source: an algebraic loop, or a feedback through states) is
    iterated, every other one not; with one pass none is."""
    iterated = isinstance(iterations, int) and not isinstance(iterations, bool) and iterations > 1
    edges = {}
    for frm, to, _timing, _it in conns:
        edges.setdefault(to.split(".", 1)[0], set()).add(frm.split(".", 1)[0])  # dst -> its sources

    def reaches(a, b):  # does a's output lead to b's input? (b depends on a, through the edges)
        seen, todo = set(), [b]
        while todo:
            n = todo.pop()
            for m in edges.get(n, ()):
                if m == a:
                    return True
                if m not in seen:
                    seen.add(m)
                    todo.append(m)
        return False

    out = []
    for frm, to, timing, it in conns:
        src, dst = frm.split(".", 1)[0], to.split(".", 1)[0]
        if it is None:
            it = iterated and (src == dst or reaches(dst, src))
        out.append((frm, to, timing, it))
    return out


def _control_settings(ex: dict, step, rec_int, P: list) -> dict:
    """``experiment.step_control`` and the iteration keys, checked (problems to ``P``)."""
    out = {
        "step_control": ex.get("step_control", "fixed"),
        "tolerance": ex.get("tolerance", 1e-2),
        "min_step": ex.get("min_step"),
        "max_step": ex.get("max_step"),
        "coupling_iterations": ex.get("coupling_iterations", 1),
        "coupling_tolerance": ex.get("coupling_tolerance", 1e-6),
        "coupling_relaxation": ex.get("coupling_relaxation", 1.0),
    }
    if out["step_control"] not in STEP_CONTROLS:
        P.append(f"experiment.step_control must be one of {', '.join(STEP_CONTROLS)}, got {out['step_control']!r}")
    it = out["coupling_iterations"]
    if isinstance(it, bool) or not isinstance(it, int) or it < 1:
        P.append(f"experiment.coupling_iterations must be an integer >= 1, got {it!r}")
    if not _num(out["coupling_tolerance"]) or out["coupling_tolerance"] < 0:
        P.append(f"experiment.coupling_tolerance must be a number >= 0, got {out['coupling_tolerance']!r}")
    w = out["coupling_relaxation"]
    if not _num(w) or not 0 < w <= 1:
        P.append(f"experiment.coupling_relaxation must be in (0, 1], got {w!r}")
    if not _num(out["tolerance"]) or out["tolerance"] <= 0:
        P.append(f"experiment.tolerance must be a positive number (relative), got {out['tolerance']!r}")
    for key in ("min_step", "max_step"):
        v = out[key]
        if v is not None and (not _num(v) or v <= 0):
            P.append(f"experiment.{key} must be a positive number of seconds, got {v!r}")
            out[key] = None
    if out["step_control"] == "adaptive" and _num(step) and step > 0:
        lo = out["min_step"] if out["min_step"] is not None else step / 10
        hi = out["max_step"] if out["max_step"] is not None else step * 10
        if not lo <= step <= hi:
            P.append(f"experiment.step ({step:g} s) must lie in [min_step, max_step] = [{lo:g}, {hi:g}] s")
        if _num(rec_int) and rec_int > 0:
            r = rec_int / lo
            if abs(r - round(r)) > 1e-9 * max(1.0, r):
                P.append(f"experiment.record_interval ({rec_int:g} s) must be a whole multiple of min_step ({lo:g} s)")
    elif out["step_control"] == "fixed":
        for key in ("min_step", "max_step"):
            if key in ex:
                P.append(f"experiment.{key} is for step_control = 'adaptive' (step_control is 'fixed')")
    return out


def default_record(fmus) -> list:
    rec = []
    occ = [n for n, e in fmus.items() if e.role == "occupant"]
    veh = [n for n, e in fmus.items() if e.role == "vehicle"]
    road = [n for n, e in fmus.items() if e.role == "road"]
    for o in occ:
        for s in SEGMENTS_REPORTED:
            rec += [f"{o}.{s}_az", f"{o}.{s}_ax"]
        rec += [f"{o}.force_total_z", f"{o}.force_total_x", f"{o}.force_seat_pan_z"]
    for st in (n for n, e in fmus.items() if e.role == "seat"):
        rec += [f"{st}.seat_pan_az", f"{st}.seat_pan_ax", f"{st}.seat_force_z", f"{st}.suspension_stroke_z"]
        rec += [f"{st}.end_stop_events"]
    points = sorted({fmus[o].seat_point for o in occ if fmus[o].seat_point is not None})
    for v in veh:
        for suffix in [f"_{k}" for k in points] or [""]:
            rec += [f"{v}.seat_az{suffix}", f"{v}.seat_ax{suffix}", f"{v}.seat_z{suffix}"]
        # the built-in vehicles' total tyre loads and time off the road (run's summary: tyre_contact;
        # with tyre = "linear" it warns when a load goes tensile)
        wheels = {"full_car": WHEELS, "full_car_4seats": WHEELS, "half_car": ("fl", "rl"), "quarter_car": ("fl",)}
        wheels = wheels.get(fmus[v].builtin(), ())
        rec += [f"{v}.tyre_load_{w}" for w in wheels]
        rec += [f"{v}.airborne_time_{w}" for w in wheels]
    for r in road:
        rec += [f"{r}.zr_fl"]
    return rec


def load(path) -> Scenario:
    from orchestrator.apps.common import read_toml

    path = Path(path)
    return parse(read_toml(path, ScenarioError, "scenario file"), path)


def standard_links(sc: Scenario, variables: dict) -> list:
    """Road -> vehicle -> occupant -> vehicle by the fixed port names.

    ``variables``: instance -> {name: Variable}; only ports that exist on
    both sides are linked (a quarter car takes the front-left wheel only).
    """
    links = []
    sos = sc.link_timing == "start"
    road = sc.role("road")
    veh = sc.role("vehicle")
    occ = sc.role("occupant")
    if road and veh:
        r, v = road[0], veh[0]
        for w in WHEELS:
            for q in ("zr", "vr"):
                name = f"{q}_{w}"
                if name in variables[r] and name in variables[v]:
                    links.append(Link(r, name, v, name, True, rate=q == "vr"))  # the road is exogenous: always t_k
    if veh:
        v = veh[0]
        for o in occ:  # each occupant on its seat point (several: seat_point k, the ports suffixed _k)
            k = occupant_seat_suffix(sc, o)
            st = seat_of(sc, o)
            if st is not None:  # on a seat FMU of its own
                links += seat_links(sc, v, st, o, sos, k)
                continue
            for q in _MOTION:
                links.append(Link(v, f"seat_{q}{k}", o, f"seat_{q}", sos, rate=q[0] in "va"))
            # the seat force closes the loop: iterative coupling repeats the step until it agrees
            links.append(Link(o, "force_total_x", v, f"seat_force_x{k}", sos, iterate=True))
            links.append(Link(o, "force_total_z", v, f"seat_force_z{k}", sos, iterate=True))
    return links


_MOTION = ("x", "z", "vx", "vz", "ax", "az")


def seat_links(sc: Scenario, v: str, st: str, o: str, sos: bool, point: str = "") -> list:
    """Vehicle -> seat -> occupant (seat pan and backrest) with the floor
    from the vehicle, and the forces back (the seat contract,
    :func:`ridecomfort_core.seat.seat_contract`). A ``rigid`` seat passes
    its inputs through unchanged, so the vehicle takes the occupant's total
    force directly (the value the seat would hand on one step later under
    Gauss-Seidel): the loop is then exactly today's single seat point.
    ``point``: the suffix of the vehicle's seat ports (seat point ``k``: ``_<k>``)."""
    links = [Link(v, f"seat_{q}{point}", st, f"seat_{q}", sos, rate=q[0] in "va") for q in _MOTION]
    for base in ("seat_pan", "backrest"):
        links += [Link(st, f"{base}_{q}", o, f"{base}_{q}", sos, rate=q[0] in "va") for q in _MOTION]
    links += [Link(v, f"seat_{q}{point}", o, f"floor_{q}", sos, rate=q[0] in "va") for q in _MOTION]
    for base in ("seat_pan", "backrest"):
        links += [Link(o, f"still_force_{base}_{ax}", st, f"still_force_{base}_{ax}", sos) for ax in "xz"]
    links += [Link(o, f"force_floor_{ax}", st, f"force_floor_{ax}", sos) for ax in "xz"]
    rigid = sc.fmus[st].fmu == "seat" and sc.fmus[st].parameters.get("preset", "rigid") == "rigid"  # the FMU's default
    src, name = (o, "force_total_") if rigid else (st, "seat_force_")
    links += [Link(src, f"{name}{ax}", v, f"seat_force_{ax}{point}", sos) for ax in "xz"]
    return links


def links_for(sc: Scenario, variables: dict) -> list:
    from orchestrator.apps import evaluator

    if sc.connections == "standard":
        out = standard_links(sc, variables)
    else:
        out = []
        for frm, to, timing, iterate in sc.connections:
            a, av = frm.split(".", 1)
            b, bv = to.split(".", 1)
            # an iterated link hands its destination the source's end-of-step value (live where the source
            # has stepped in this pass, else the last pass's): the fixed point of the step's loop
            out.append(Link(a, av, b, bv, timing == "start" and not iterate, end_of_step=bool(iterate)))
    out += evaluator.links(sc, variables)  # an ISO 2631-1 evaluator on its signal
    # into an FMU that reads its inputs at the end of the step: end-of-step links (live where their source
    # has stepped, else iterated; never the start value)
    ends = {n for n, e in sc.fmus.items() if e.parameters.get("input_timing") == "end"}
    return [replace(ln, start_of_step=False, end_of_step=True) if ln.dst in ends else ln for ln in out]


def fmu_settings(variables: dict, overrides: dict) -> dict:
    """Parameter values an FMU starts from: the start values of its model
    description (``{name: Variable}``), typed, overlaid with ``overrides``
    (the scenario's); what the FMU's own initialisation sees."""
    s = {}
    for v in variables.values():
        if v.causality != "parameter" and not v.constant:  # constants: a standalone FMU's values fixed at export
            continue
        start = v.start
        if v.type == "Real":
            start = float(start)
        elif v.type in ("Integer", "Enumeration"):
            start = int(start)
        elif v.type == "Boolean":
            start = start in (True, "true", "1", 1)
        s[v.name] = start
    s.update(overrides)
    return s


def core_problems(sc: Scenario, variables: dict, warnings: list, fmu_paths=None) -> list:
    """What a built-in FMU's initialisation would refuse, found before the
    run: the core builds the road (:func:`ridecomfort_core.road.road_from_parameters`,
    reading ``profile_file``), the vehicle
    (:func:`ridecomfort_core.vehicle.vehicle_from_parameters`) and the
    occupant (its ``parameter_set`` read and the model assembled) from the
    values the FMU would get. Then the road is checked against the
    experiment: its highest excitation frequency against the communication
    step (refused above the Nyquist frequency ``1 / (2 step)``, warned
    above ``1 / (MIN_STEPS_PER_PERIOD step)``) and a measured profile's
    extent against the distance driven. Plausibility warnings (the
    occupant's mass) go to ``warnings``. ``variables``: instance ->
    ``{name: Variable}`` of the instances to check; ``fmu_paths``: their
    files, where a relative ``profile_file`` is first looked for in the
    FMU's ``resources/`` as the road FMU does (an SSP export carries it there)."""
    from ridecomfort_core.road import ProfileRoad, road_from_parameters
    from ridecomfort_core.vehicle import FMU_PARAMETER_NAMES, vehicle_from_parameters

    P = []
    for name, vs in variables.items():
        e = sc.fmus[name]
        kind = e.builtin()
        s = fmu_settings(vs, e.parameters)
        try:
            if kind == "road":
                fmu = (fmu_paths or {}).get(name)
                # a folder for the copies only where a relative file may be carried (a sweep's ride names none)
                with (
                    tempfile.TemporaryDirectory(prefix="rc_carried_")
                    if fmu and _relative_files(s)
                    else _NO_FOLDER as tmp
                ):
                    carried, copies = _with_carried_files(s, fmu, tmp) if tmp else (s, {})
                    try:
                        road = _road_for_check(carried, road_from_parameters)
                    except (ValueError, OSError) as exc:  # named as the scenario names the file, not the copy
                        text = str(exc)
                        for copy, value in copies.items():
                            text = text.replace(copy, f"{value} (in the FMU's resources/)")
                        raise ValueError(text) from None
                P += _road_problems(sc, name, s, road, ProfileRoad, warnings)
            elif kind in FMU_PARAMETER_NAMES:
                _finite_vehicle(vehicle_from_parameters(kind, s), s)
            elif kind in ("occupant", "occupant_supports"):
                supports = "separate" if kind == "occupant_supports" else "seat_point"
                warnings += [f"fmus.{name}: {w}" for w in _check_occupant(s, supports)]
            elif kind == "iso2631":  # the evaluator's own check, on the tables it carries
                from ridecomfort_analysis.iso2631 import axis_factor_table
                from ridecomfort_core.iso2631_meter import evaluation_plan

                evaluation_plan(s, axis_factor_table())
            elif kind == "seat":  # the seat FMU's own checks at initialisation (SeatParameters.problems)
                from ridecomfort_core.seat import seat_model_from_parameters

                P += _unused_seat_parameters(name, e.parameters, seat_model_from_parameters(s).params)
        except (ValueError, OSError) as exc:
            P.append(f"fmus.{name}: {exc}")
    return P


#: ISO 8608 roads built for :func:`core_problems`, by their settings other than the seed (a sweep over seeds
#: builds one); the last few kept
_CHECKED_ROADS: dict = {}


def _road_for_check(settings: dict, build):
    """``build(settings)``: the road the road FMU would build, for
    :func:`core_problems` to check. An ISO 8608 road with a valid seed
    (``int(seed) >= 0``, the core's rule) is built once per process for
    every seed: what the checks read of it (its highest frequency, speed
    times ``n_max``; no ends, the profile is periodic) and whether it builds
    at all (the seed only draws the phases) do not depend on the seed, and
    the inverse FFTs of a full profile cost tens of milliseconds per case."""
    import json

    try:
        memo = settings.get("mode") == "iso8608" and int(settings.get("seed")) >= 0
    except (TypeError, ValueError):
        memo = False
    if not memo:
        return build(settings)
    key = json.dumps({k: v for k, v in settings.items() if k != "seed"}, sort_keys=True, default=str)
    road = _CHECKED_ROADS.get(key)
    if road is None:
        road = build(settings)
        while len(_CHECKED_ROADS) >= 8:
            _CHECKED_ROADS.pop(next(iter(_CHECKED_ROADS)))
        _CHECKED_ROADS[key] = road
    return road


#: the seat parameters a seat without a suspension (frame_mass = 0) does not use
_SUSPENSION_PARAMETERS = ("suspension_stiffness", "suspension_damping", "free_travel", "end_stop_stiffness")


def _unused_seat_parameters(name: str, given: dict, params) -> list:
    """Seat parameters the scenario sets (>= 0: a negative value means the
    preset's) that the resulting seat does not use: any on a rigid seat, the
    suspension's on a seat without one. They were silently ignored."""
    from ridecomfort_core.seat import SEAT_PARAMETER_UNITS

    def set_here(f):
        v = given.get(f)
        return isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0

    if params.rigid:
        unused = [f for f in SEAT_PARAMETER_UNITS if set_here(f)]
        why = "a rigid seat (pan_mass = backrest_mass = 0) has no cushion or suspension"
    elif not params.suspended:
        unused = [f for f in _SUSPENSION_PARAMETERS if set_here(f)]
        why = "a seat without a suspension (frame_mass = 0) has none"
    else:
        unused = []
    if not unused:
        return []
    return [
        f"fmus.{name}.parameters: {', '.join(unused)} would be ignored: {why}; choose the preset that has "
        "them ('cushion', 'suspension') or leave them out"
    ]


def _finite_vehicle(model, settings) -> None:
    """The vehicle FMU's own finite-value check, before the run: its
    state-space matrices and static tyre loads must be finite numbers (a
    mass of 1e308 kg or 5e-324 kg passes every sign check but overflows,
    and the FMU stops at t = 0 with non-finite outputs); ValueError naming
    the parameters of extreme magnitude otherwise."""
    import warnings

    import numpy as np

    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            ss = model.state_space()
            values = [ss.A, ss.B, ss.Cy, ss.Dy, model.static_wheel_loads(np.zeros(model.n_seats))]
            finite = all(np.all(np.isfinite(v)) for v in values)
        except (ArithmeticError, np.linalg.LinAlgError, ValueError):
            finite = False
    if not finite:
        extreme = [
            f"{k} = {v!r}"
            for k, v in settings.items()
            if isinstance(v, float) and v != 0 and (abs(v) > 1e100 or abs(v) < 1e-100)
        ]
        raise ValueError(
            "the vehicle's state-space matrices or static tyre loads are not finite (overflow): "
            + (", ".join(extreme) + " " if extreme else "a parameter ")
            + "is far outside the model's range and the FMU would stop at t = 0; give physical values"
        )


_NO_FOLDER = contextlib.nullcontext(None)


def _relative_files(settings: dict) -> list:
    """The file parameters (:data:`FILE_PARAMETERS`) whose value is a
    relative path: those :func:`_with_carried_files` may find in an FMU."""
    return [
        p
        for p in FILE_PARAMETERS
        if isinstance(settings.get(p), str) and settings[p].strip() and not Path(settings[p].strip()).is_absolute()
    ]


def _with_carried_files(settings: dict, fmu_path, folder) -> tuple:
    """``(settings, {copy: value})``: ``settings`` with each relative file
    parameter (:data:`FILE_PARAMETERS`) that names a file
    inside the FMU's ``resources/`` replaced by a copy of that file in
    ``folder`` (the file the FMU itself reads)."""
    import posixpath
    import zipfile

    from orchestrator.engine.files import ZIP_READ_ERRORS

    out, copies = dict(settings), {}
    try:
        with zipfile.ZipFile(fmu_path) as z:
            names = set(z.namelist())
            for p in _relative_files(out):
                value = out[p]
                member = posixpath.normpath(f"resources/{value.strip()}")
                if member.startswith("resources/") and member in names:
                    copy = Path(folder) / f"{p}{Path(member).suffix}"
                    copy.write_bytes(z.read(member))
                    out[p] = str(copy)
                    copies[str(copy)] = value
    except ZIP_READ_ERRORS:
        pass  # an unreadable FMU is reported by validate on its own
    return out, copies


#: occupant checks passed, by their settings and the parameter set file's stamp: their warnings (a sweep's
#: cases check the same occupant); the last few kept
_CHECKED_OCCUPANTS: dict = {}


def _check_occupant(s, supports="seat_point") -> list:
    """The occupant FMU's initialisation on the host; returns its warnings.
    Once per process for the same settings and parameter set file (the same
    file: its inode, size and times), which the check only reads."""
    import json

    from orchestrator.engine.files import file_stamp
    from ridecomfort_analysis.params import resolve

    path = resolve(s.get("parameter_set") or None)
    stamp = file_stamp(path)
    if stamp is None:  # not a file to read: the check says why
        return _occupant_check(s, supports, path)
    key = json.dumps([s, supports, str(path), stamp], sort_keys=True, default=str)
    if key not in _CHECKED_OCCUPANTS:
        warns = _occupant_check(s, supports, path)  # raises what the FMU would refuse: nothing kept
        while len(_CHECKED_OCCUPANTS) >= 8:
            _CHECKED_OCCUPANTS.pop(next(iter(_CHECKED_OCCUPANTS)))
        _CHECKED_OCCUPANTS[key] = warns
    return list(_CHECKED_OCCUPANTS[key])


def _occupant_check(s, supports, path) -> list:
    from ridecomfort_core.occupant import OccupantModel, parameters_from_mapping
    from ridecomfort_core.textfiles import read_toml_file

    params, warns = parameters_from_mapping(read_toml_file(path, "parameter_set"), where=f"parameter_set {str(path)!r}")
    expected = float(s.get("expected_total_mass", 0.0))
    if expected > 0 and abs(params.total_mass - expected) > 1e-6:
        raise ValueError(
            f"parameter_set {str(path)!r}: total mass is {params.total_mass!r} kg but "
            f"expected_total_mass = {expected!r} kg (difference above 1e-6 kg)"
        )
    OccupantModel(
        params,
        backrest_angle=float(s["backrest_angle"]),
        lower_limbs=bool(s["lower_limbs"]),
        excitation=str(s.get("excitation", "platform")),
        supports=supports,
    )
    return [f"parameter_set {path.name}: {w}" for w in warns]


def _road_problems(sc, name, s, road, profile_class, warnings) -> list:
    P = []
    f = road.highest_frequency()
    where = f"fmus.{name}"
    if f > 0.5 / sc.step:
        P.append(
            f"{where}: the road excites up to {f:.6g} Hz ({road.excitation_note()}), above the "
            f"{0.5 / sc.step:.6g} Hz a communication step of {sc.step:g} s can resolve (Nyquist, 1 / (2 step)); "
            f"take a step of at most {0.5 / f:.3g} s or lower the excitation"
        )
    elif f * MIN_STEPS_PER_PERIOD * sc.step > 1.0:
        warnings.append(
            f"{where}: the road excites up to {f:.6g} Hz ({road.excitation_note()}), fewer than "
            f"{MIN_STEPS_PER_PERIOD} communication steps of {sc.step:g} s per period (MIN_STEPS_PER_PERIOD): "
            f"the response there is inaccurate; a step of {1 / (MIN_STEPS_PER_PERIOD * f):.3g} s resolves it"
        )
    extent = road.profile_extent() if isinstance(road, profile_class) else None
    if extent is not None and s.get("mode") == "csv":
        lo, hi = extent
        front_end = float(road.front_position(sc.stop))
        rear_start = float(road.front_position(sc.start)) - road.wheelbase
        label = f"{where}: profile_file {s.get('profile_file')!r} covers road distance {lo:g} to {hi:g} m"
        if front_end > hi + 1e-9 * max(1.0, abs(hi)):
            last = sc.start + (hi - float(road.front_position(sc.start))) / road.speed if road.speed > 0 else sc.stop
            P.append(
                f"{label}, but the front axle reaches {front_end:g} m at experiment.stop = {sc.stop:g} s "
                f"(speed {road.speed:g} m/s): the rest of the ride would run on the profile's last value held "
                f"flat; set experiment.stop to at most {last:.6g} s, lower the speed or give a longer profile"
            )
        if rear_start < lo - 1e-9 * max(1.0, abs(lo)):
            P.append(
                f"{label}, but the rear axle starts at {rear_start:g} m (start_position minus wheelbase): it would "
                f"run on the profile's first value held flat; set start_position to at least {lo + road.wheelbase:g} m "
                "(or 0 for the default)"
            )
    return P


def _string_choices(path) -> dict:
    """The valid values of an FMU's String parameters where it lists them
    (the ridecomfort FMUs: ``resources/build_info.json``); ``{}`` otherwise.
    Read once per file version in a process (a sweep validates every case)."""
    from orchestrator.engine.files import file_stamp

    got = _string_choices_of(str(path), file_stamp(path))
    return {k: list(v) for k, v in got.items()}


@functools.lru_cache(maxsize=32)
def _string_choices_of(path: str, _stamp) -> dict:
    from orchestrator.fmubuild.buildinfo import read_build_info

    got = read_build_info(path).get("string_choices")
    return {k: tuple(str(c) for c in v) for k, v in got.items()} if isinstance(got, dict) else {}


def seat_point_problems(sc: Scenario, v: str, file: str, variables) -> list:
    """The occupants' ``seat_point`` against the vehicle ``v``'s seat points
    (:func:`ridecomfort_core.vehicle.contract_seats` of its ``variables``):
    on a vehicle with several, every occupant names one of them (no seat
    FMU); on a single-seat vehicle none does."""
    from ridecomfort_core.vehicle import contract_seats

    n = contract_seats(variables)
    occ = sc.role("occupant")
    P = []
    if n == 1:
        for o in occ + sc.role("seat"):
            if sc.fmus[o].seat_point is not None:
                P.append(
                    f"fmus.{o}.seat_point = {sc.fmus[o].seat_point}: fmus.{v} ({file}) has one seat point; "
                    "seat_point is for a vehicle with several (full_car_4seats)"
                )
        return P
    for o in occ + sc.role("seat"):
        k = sc.fmus[o].seat_point
        if k is None:
            P.append(f"fmus.{o}.seat_point is missing: fmus.{v} ({file}) has seat points 1..{n}; name one")
        elif k > n:
            P.append(f"fmus.{o}.seat_point = {k}: fmus.{v} ({file}) has seat points 1..{n}")
    return P


def validate(sc: Scenario, fmu_paths: dict, warnings=None) -> list:
    """Every problem with the scenario against the FMUs' model descriptions:
    unknown variables, causality, units, parameter names and values (types,
    the 32-bit range of an FMI Integer, the declared ``min``/``max``, and
    String values the FMU lists); then, for the built-in FMUs, the checks
    their own initialisation runs (:func:`core_problems`: the core builds the
    road, vehicle and occupant from the same values, reading profile and
    parameter-set files) and the road's resolution by the communication step.
    Plausibility warnings go to ``warnings`` (a list) when given."""
    from orchestrator.engine.fmuhost import (
        binary_problem,
        constant_problem,
        python_code_problem,
        read_variables,
        reading_warnings,
    )
    from orchestrator.engine.master import Master, shortened_step_problem, split_steps

    P = []
    W = [] if warnings is None else warnings
    variables = {}
    for name, path in fmu_paths.items():
        try:
            md, vs = read_variables(path)
        except Exception as exc:  # noqa: BLE001 - any unreadable FMU is one listed problem
            P.append(f"fmus.{name}: cannot read {path}: {exc}")
            continue
        variables[name] = vs
        W += [f"fmus.{name} ({Path(path).name}): {w}" for w in reading_warnings(md)]
        missing = binary_problem(path, md)
        if missing:
            P.append(f"fmus.{name}: {missing}")
        broken = None if sc.fmus[name].fmu in BUILTIN_FMUS else python_code_problem(path)  # built from our sources
        if broken:
            P.append(f"fmus.{name}: {broken}")
        bounds = {v.name: (v.min, v.max) for v in md.modelVariables if v.type in ("Real", "Integer")}
        choices = _string_choices(path)
        for pname, value in sc.fmus[name].parameters.items():
            var = vs.get(pname)
            if var is None:
                params = sorted(k for k, x in vs.items() if x.causality == "parameter" or x.constant)
                P.append(
                    f"fmus.{name}.parameters: {pname!r} is not a variable of {Path(path).name}; parameters: {', '.join(params)}"
                )
                continue
            if var.constant:
                if not var.is_start(value):
                    P.append(constant_problem(f"fmus.{name}.parameters.{pname}", var, value))
                continue  # a standalone FMU's value fixed at export: nothing to set or check
            if var.causality not in ("parameter", "input"):
                P.append(f"fmus.{name}.parameters.{pname}: causality is {var.causality!r}, only parameters can be set")
            expected = {
                "Real": (int, float),
                "Integer": (int,),
                "Enumeration": (int,),
                "Boolean": (bool,),
                "String": (str,),
            }[var.type]
            if var.type != "Boolean" and isinstance(value, bool) or not isinstance(value, expected):
                P.append(f"fmus.{name}.parameters.{pname} = {value!r}: expected a {var.type}")
            elif var.type in ("Integer", "Enumeration") and fmi_integer_problem("", value):
                P.append(fmi_integer_problem(f"fmus.{name}.parameters.{pname}", value))
            elif var.type == "Real" and not math.isfinite(value):
                P.append(f"fmus.{name}.parameters.{pname} = {value!r} is not finite")
            elif var.type in ("Real", "Integer") and pname in bounds:
                lo, hi = (None if b in (None, "") else float(b) for b in bounds[pname])
                if lo is not None and value < lo or hi is not None and value > hi:
                    unit = f" {var.unit}" if var.unit else ""
                    P.append(
                        f"fmus.{name}.parameters.{pname} = {value!r}{unit} is outside the FMU's range "
                        f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]{unit}"
                    )
            elif var.type == "String" and pname in choices and value not in choices[pname]:
                P.append(f"fmus.{name}.parameters.{pname} = {value!r} is not valid; valid: {', '.join(choices[pname])}")
    if len(variables) < len(fmu_paths):
        return P  # an FMU could not be read: its variables cannot be checked
    bad = {p.split(".")[1] for p in P if p.startswith("fmus.")}
    P += core_problems(sc, {n: vs for n, vs in variables.items() if n not in bad}, W, fmu_paths)

    class _MD:  # light stand-in for FMUInstance in Master.check_links
        def __init__(self, vs):
            self.variables = vs

    if sc.role("vehicle"):
        from ridecomfort_core.vehicle import check_vehicle_variables

        v = sc.role("vehicle")[0]
        have = {k: (x.causality, x.unit) for k, x in variables[v].items()}
        P += [
            f"fmus.{v} ({Path(fmu_paths[v]).name}) does not satisfy the vehicle contract: {m}"
            for m in check_vehicle_variables(have)
        ]
        P += seat_point_problems(sc, v, Path(fmu_paths[v]).name, have)
    from orchestrator.apps import evaluator

    P += evaluator.problems(sc, variables)
    if split_steps(sc.start, sc.stop, sc.step)[1] is not None:  # a shortened last step (the master's tolerance)
        for name, path in fmu_paths.items():
            cs = read_variables(path)[0].coSimulation
            adaptive = sc.step_control == "adaptive"
            if cs is not None and not cs.canHandleVariableCommunicationStepSize and not adaptive:
                P.append(f"fmus.{name}: " + shortened_step_problem(name, Path(path).name, sc.start, sc.stop, sc.step))
    links = links_for(sc, variables)
    P += Master.check_links({n: _MD(vs) for n, vs in variables.items()}, links, W)
    if sc.coupling_iterations > 1 and not any(ln.iterate or ln.end_of_step for ln in links):
        W.append(
            f"experiment.coupling_iterations = {sc.coupling_iterations}, but no connection is iterated (none "
            "marked iterate = true, none on a loop of the connections): every step is one pass"
        )
    for r in sc.record:
        inst, var = r.split(".", 1)
        vs = variables.get(inst, {})
        if var not in vs:
            outs = sorted(k for k, x in vs.items() if x.causality == "output")
            P.append(f"outputs.record: {inst} has no variable {var!r}; outputs: {', '.join(outs)}")
    seat_p, seat_w = seat_loop_problems(sc)
    P += seat_p
    W += seat_w
    if not P:
        from orchestrator.apps.stability import stability_problems, stability_warnings

        settings = {n: fmu_settings(vs, sc.fmus[n].parameters) for n, vs in variables.items()}
        P += stability_problems(sc, fmu_paths, variables, links, settings)
        W += stability_warnings(sc, fmu_paths, variables, links, settings)
    W += unused_setting_warnings(sc) + short_record_warnings(sc)
    return P
