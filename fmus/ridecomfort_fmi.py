"""FMI glue shared by the ridecomfort FMU scripts (copied into every FMU).

An FMU script declares its variables as a tuple of :class:`Port` and an
*engine* class that knows nothing about FMI (it wraps the physics core), and
its ``Fmi2Slave`` subclass forwards every FMI call to a :class:`SlaveAdapter`.
The adapter owns the variable values, validates inputs, builds the engine when
initialisation ends, steps it and serves outputs.

Error handling (pythonfmu 0.7)
------------------------------
pythonfmu turns a Python exception escaping from a callback into
``fmi2Fatal`` *and destroys the Python instance*; a second one in the same
process has been seen to crash the host (segmentation fault). So no exception
ever leaves the adapter. A bad call is logged, once, through the FMU logger
with status ``fmi2Error`` (category ``logStatusError``, message naming the
variable, the value and what would be valid; unexpected exceptions with their
traceback) and the instance enters an error state until ``fmi2Reset`` (which
pythonfmu implements by building a fresh instance): every Real output reads
NaN, so a host that ignores statuses records NaN rather than plausible
numbers, and every ``fmi2DoStep`` is refused (``fmi2Discard``, the only
non-fatal failure status pythonfmu 0.7 can return). Nothing more is logged
after the first error: the reason is said once, not once per step. Through
the FMUs' native loader (:func:`attach_status_cell`) every refused call and
every read of outputs in the error state returns ``fmi2Error`` from the first
``fmi2DoStep`` on (before it, ``fmi2OK`` as pythonfmu's own binary returns;
``fmus/native/fmi2_python_loader.c`` says why). A zero, negative or
non-finite step size is refused (``fmi2Discard``) without putting the
instance in the error state.

Engines
-------
An engine is built as ``Engine(settings, resources, warn)`` with the
parameter values by name, the FMU's resources folder and a callable taking
a warning message. It provides

* ``step(t, h, u)``: advance from ``t`` to ``t + h`` [s]; ``u`` is the
  numpy array of Real inputs (port order) at the start of the step; returns
  the numpy array the adapter writes the next inputs into (``u`` itself, or
  an array of the engine's own holding the same values: it saves the
  engine a copy per step);
* ``outputs(t, u)``: the Real outputs (port order) at time ``t`` for the
  current state and input values ``u``, as a list of floats;
* optionally ``extrapolate(u)``: the inputs expected at the end of the last
  step; used for outputs read after ``doStep`` and before the next
  ``setReal`` (an FMI input keeps its set value; this affects only what the
  outputs with direct feedthrough are computed from);
* optionally ``get_state()`` and ``set_state(state)``: the engine's state as
  JSON-compatible data, and its restoration (returning the array the next
  inputs go into, or ``None``), for ``fmi2GetFMUstate``/``fmi2SetFMUstate``
  and their serialisation. An engine without them has no state beyond its
  parameters (the road: a function of time).

No module-level mutable state: several FMUs share one interpreter.
"""

from __future__ import annotations

import json
import math
import operator
import traceback
from pathlib import Path
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

# imported here, not where first needed: a host may delete an FMU's unpacked folder while the
# modules stay loaded, and a later instance must not need a file from it
from ridecomfort_core import naming
from ridecomfort_core.naming import default_parameter_set
from ridecomfort_core.occupant import SEGMENTS, OccupantModel, parameters_from_mapping
from ridecomfort_core.stepping import ExactLinearStepper, InputExtension
from ridecomfort_core.textfiles import read_toml_file
from ridecomfort_core.tyre import TYRE_MODELS, UnilateralTyreStepper
from ridecomfort_core.vehicle import seat_suffixes, vehicle_from_parameters, vehicle_static_loads

__all__ = [
    "AUTHOR",
    "INPUT_TIMING",
    "OCCUPANT_PARAMS_FOLDER",
    "SEAT_FORCE_EXTENSION",
    "SEAT_STATIC_MASS",
    "TYRE",
    "WHEEL_WORDS",
    "AdapterSlave",
    "LinearEngine",
    "Port",
    "SlaveAdapter",
    "VehicleEngine",
    "default_set_name",
    "input_timing_problem",
    "occupant_model",
    "occupant_output_rows",
    "occupant_ports",
    "parameter",
    "real_in",
    "real_out",
    "state_to_bytes",
    "vehicle_input_extension",
    "vehicle_ports",
    "with_default_set",
]

AUTHOR = "ridecomfort contributors"

_TYPES = MappingProxyType({"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String})


class Port(NamedTuple):
    """One FMI variable.

    ``type``: ``Real``, ``Integer``, ``Boolean`` or ``String``;
    ``causality``: ``input``, ``output`` or ``parameter``; ``unit``: FMI unit
    of a Real (``m/s2``, ``N.s/m``, ``1`` for dimensionless); ``start``: start
    value of inputs and parameters; ``depends``: for outputs, the inputs they
    depend on directly (direct feedthrough), ``()`` for none, ``None`` for
    all; ``choices``: valid values of a String parameter; ``minimum``,
    ``maximum``: bounds of a Real or Integer parameter (inclusive; written
    into the model description as ``min``/``max``).
    """

    name: str
    type: str
    causality: str
    description: str
    unit: str = ""
    start: object = None
    depends: tuple | None = ()
    choices: tuple = ()
    minimum: float | None = None
    maximum: float | None = None


def real_in(name, unit, description, start=0.0):
    return Port(name, "Real", "input", description, unit, float(start))


def real_out(name, unit, description, depends=()):
    return Port(name, "Real", "output", description, unit, None, tuple(depends) if depends is not None else None)


def parameter(name, type_, description, start, unit="", choices=(), minimum=None, maximum=None):
    return Port(name, type_, "parameter", description, unit, start, (), tuple(choices), minimum, maximum)


# --- shared by the vehicle FMUs -------------------------------------------------------------

#: how a vehicle FMU extends the occupant's seat force over a step
SEAT_FORCE_EXTENSION = parameter(
    "seat_force_extension",
    "String",
    "occupant force within a step: hold = its value at the start of the step; linear = the line "
    "through its values at the start of this and the previous step (needs input_extension "
    "hermite3; with the Jacobi scheme this makes the seat coupling second order)",
    "hold",
    choices=("hold", "linear"),
)


#: when the inputs set before fmi2DoStep apply: the start of the step (FMI's reading, the default) or its end
INPUT_TIMING = parameter(
    "input_timing",
    "String",
    "start = inputs set before a step are the values at its start, extended over it through this and the "
    "previous step; end = they are the values at the END of the step (for a master that iterates the "
    "step, e.g. the ridecomfort orchestrator's coupling_iterations > 1), interpolated between the two "
    "ends; the values at the start time are those set during initialisation",
    "start",
    choices=("start", "end"),
)


def input_timing_problem(settings, extension_name, hermite_name):
    """The reason end timing cannot be used with these settings, or ``None``."""
    if settings["input_timing"] == "end" and settings[extension_name] != hermite_name:
        return (
            f"input_timing = 'end' interpolates between the two ends of a step: it needs {extension_name} = "
            f"{hermite_name!r}, got {settings[extension_name]!r}"
        )
    return None


def vehicle_input_extension(n_wheels, settings, n_seats=1):
    """The :class:`InputExtension` of a vehicle FMU whose raw inputs are, in
    this order, ``zr_<w>`` and ``vr_<w>`` for ``n_wheels`` wheels and
    ``seat_force_x``, ``seat_force_z`` per seat point (``n_seats``; the
    state-space input order of ``ridecomfort_core.vehicle``): each road
    elevation extended with its rate, the seat forces held or, with
    ``seat_force_extension = "linear"``, each a channel of its own (the line
    through two steps). A linear force without the Hermite road extension is
    refused with the reason."""
    nw, nf = int(n_wheels), 2 * int(n_seats)
    hermite = settings["input_extension"] == "hermite3"
    channels = [(i, nw + i) for i in range(nw)]
    forces = [("held", 2 * nw + j) for j in range(nf)]
    if settings["seat_force_extension"] == "linear":
        if not hermite:
            raise ValueError(
                "seat_force_extension = 'linear' needs input_extension = 'hermite3' (the line goes through this "
                f"and the previous step's force), got input_extension = {settings['input_extension']!r}"
            )
        channels += [(2 * nw + j,) for j in range(nf)]
        forces = [(nw + j, 0) for j in range(nf)]
    stepper_inputs = [(i, 0) for i in range(nw)] + [(i, 1) for i in range(nw)] + forces
    return InputExtension(2 * nw + nf, channels, stepper_inputs, hermite=hermite)


#: the passenger's (or any payload's) weight on the seat point, for the static tyre loads
SEAT_STATIC_MASS = parameter(
    "seat_static_mass",
    "Real",
    "mass whose weight rests on the seat point, added to the vehicle's own weight in the static tyre "
    "loads (the ridecomfort orchestrator sets it to the occupant's and seat's mass; the start value 0: "
    "nothing beyond the sprung mass, for a host that does not set it)",
    0.0,
    "kg",
    minimum=0.0,
)

#: the tyre model of a built-in vehicle FMU
TYRE = parameter(
    "tyre",
    "String",
    "unilateral = the tyre pushes on the road and never pulls: a wheel whose load would go negative leaves "
    "the road and lands again (event located within the step); linear = the linear tyre, which pulls on "
    "the road (tyre_load_<w> negative, lift_off_<w> 1) and never leaves it",
    TYRE_MODELS[0],
    choices=TYRE_MODELS,
)

#: the wheels of the vehicle contract in words
WHEEL_WORDS = MappingProxyType({"fl": "front-left", "fr": "front-right", "rl": "rear-left", "rr": "rear-right"})
_SEAT_FORCES = ("seat_force_x", "seat_force_z")


def _seat_ports(suffix, k, seat_words, forces):
    """One seat point's force inputs and motion outputs (``k``: its number,
    ``None`` for the single seat point; ``forces``: the inputs the
    accelerations depend on directly)."""
    at = "the seat point" if k is None else f"seat point {k}"
    inputs = (
        real_in(
            f"seat_force_x{suffix}",
            "N",
            f"{seat_words[0]} force the occupant exerts ON the body at {at}, +x forward (held over the step)",
        ),
        real_in(
            f"seat_force_z{suffix}",
            "N",
            f"{seat_words[1]} force the occupant exerts ON the body at {at}, +z up, dynamic part (held over the step)",
        ),
    )
    name = "seat-point" if k is None else f"seat-point {k}"
    outputs = []
    for ax, word in zip("xz", seat_words):
        outputs.append(real_out(f"seat_{ax}{suffix}", "m", f"{word} {name} displacement from static equilibrium"))
    for ax, word in zip("xz", seat_words):
        outputs.append(real_out(f"seat_v{ax}{suffix}", "m/s", f"{word} {name} velocity"))
    for ax, word in zip("xz", seat_words):
        text = f"{word} {name} acceleration (gravity not included)"
        outputs.append(real_out(f"seat_a{ax}{suffix}", "m/s2", text, forces))
    return inputs, tuple(outputs)


def vehicle_ports(wheels, parameters, body, wheel_words=WHEEL_WORDS, seat_words=("fore-aft", "vertical"), seats=1):
    """The ports of a vehicle FMU that satisfies the vehicle contract, in the
    state-space order of ``ridecomfort_core.vehicle`` (inputs ``zr_<w>``,
    ``vr_<w>``, ``seat_force_x``, ``seat_force_z``), then ``parameters``
    (the model's :class:`Port` parameters), the road and seat-force input
    extensions, the seat-point motion, the body outputs ``body`` (``(name,
    unit, acceleration unit, description)`` each, with ``<name>_acc``),
    suspension travel and dynamic tyre force per wheel. One definition for
    every built-in vehicle FMU. ``seats`` > 1: that many seat points, each
    with the seat ports' names suffixed ``_<k>`` (``seat_force_z_1``,
    ``seat_az_1``, ...) and a ``seat_static_mass_<k>``."""
    if seats != 1:
        return _several_seats_ports(wheels, parameters, body, wheel_words, seat_words, seats)
    ports = []
    for w in wheels:
        text = f"road elevation under the {wheel_words[w]} wheel, up positive, at the start of the step"
        ports.append(real_in(f"zr_{w}", "m", text))
    for w in wheels:
        text = (
            f"road elevation rate under the {wheel_words[w]} wheel (time derivative of zr_{w}) at the start of the step"
        )
        ports.append(real_in(f"vr_{w}", "m/s", text))
    seat_inputs, seat_outputs = _seat_ports("", None, seat_words, _SEAT_FORCES)
    ports.extend(seat_inputs)
    ports.extend(parameters)
    ports.append(
        parameter(
            "input_extension",
            "String",
            "road inputs within a step: hermite3 = cubic through elevation and rate at the start of "
            "this and the previous step; linear = zr + vr t",
            "hermite3",
            choices=("hermite3", "linear"),
        )
    )
    ports.append(SEAT_FORCE_EXTENSION)
    ports.append(INPUT_TIMING)
    ports.append(SEAT_STATIC_MASS)
    ports.append(TYRE)
    ports.extend(seat_outputs)
    for name, unit, _acc_unit, text in body:
        ports.append(real_out(name, unit, text))
    for name, _unit, acc_unit, text in body:
        ports.append(real_out(f"{name}_acc", acc_unit, f"{text.split(',')[0]}: acceleration", _SEAT_FORCES))
    for w in wheels:
        ports.append(real_out(f"suspension_travel_{w}", "m", f"{wheel_words[w]} suspension travel, extension positive"))
    for w in wheels:
        text = f"{wheel_words[w]} dynamic tyre force, compression positive"
        ports.append(real_out(f"tyre_force_{w}", "N", text, (f"zr_{w}", f"vr_{w}")))
    for w in wheels:
        text = (
            f"{wheel_words[w]} total tyre load: static (vehicle weight and seat_static_mass) plus dynamic, "
            "compression positive; 0 while the wheel is off the road (tyre = linear: negative where the tyre "
            "pulls on the road)"
        )
        ports.append(real_out(f"tyre_load_{w}", "N", text, (f"zr_{w}", f"vr_{w}")))
    for w in wheels:
        text = (
            f"1 while the {wheel_words[w]} wheel is off the road (tyre = linear: while its total tyre load is "
            "negative, the linear tyre pulling on the road), else 0"
        )
        ports.append(real_out(f"lift_off_{w}", "1", text, (f"zr_{w}", f"vr_{w}")))
    for w in wheels:
        text = f"time the {wheel_words[w]} wheel has spent off the road so far (tyre = linear: always 0)"
        ports.append(real_out(f"airborne_time_{w}", "s", text))
    return tuple(ports)


def _several_seats_ports(wheels, parameters, body, wheel_words, seat_words, seats):
    """:func:`vehicle_ports` for ``seats`` seat points; the same order with
    each seat point's force inputs, static mass and motion outputs in turn."""
    suffixes = seat_suffixes(seats)
    forces = tuple(f"seat_force_{ax}{s}" for s in suffixes for ax in "xz")
    per_seat = [_seat_ports(s, k, seat_words, forces) for k, s in enumerate(suffixes, 1)]
    ports = [
        real_in(
            f"zr_{w}", "m", f"road elevation under the {wheel_words[w]} wheel, up positive, at the start of the step"
        )
        for w in wheels
    ]
    for w in wheels:
        text = (
            f"road elevation rate under the {wheel_words[w]} wheel (time derivative of zr_{w}) at the start of the step"
        )
        ports.append(real_in(f"vr_{w}", "m/s", text))
    for inputs, _ in per_seat:
        ports.extend(inputs)
    ports.extend(parameters)
    ports.append(next(p for p in vehicle_ports(wheels[:1], (), ()) if p.name == "input_extension"))
    ports.append(SEAT_FORCE_EXTENSION)
    ports.append(INPUT_TIMING)
    ports.append(TYRE)
    for k, suffix in enumerate(suffixes, 1):
        ports.append(
            SEAT_STATIC_MASS._replace(
                name=f"seat_static_mass{suffix}",
                description=f"mass whose weight rests on seat point {k}, added to the vehicle's own weight in "
                "the static tyre loads (the ridecomfort orchestrator sets it to its occupant's and seat's mass; "
                "the start value 0: none, for a host that does not set it)",
            )
        )
    for _, outputs in per_seat:
        ports.extend(outputs)
    for name, unit, _acc_unit, text in body:
        ports.append(real_out(name, unit, text))
    for name, _unit, acc_unit, text in body:
        ports.append(real_out(f"{name}_acc", acc_unit, f"{text.split(',')[0]}: acceleration", forces))
    for p in vehicle_ports(wheels, (), ()):
        if p.name.startswith(("suspension_travel_", "tyre_force_", "tyre_load_", "lift_off_", "airborne_time_")):
            ports.append(p._replace(description=p.description.replace("seat_static_mass", "the seat_static_mass_<k>")))
    return tuple(ports)


#: tag of the FMU states this glue writes (fmi2GetFMUstate); bumped when their layout changes
STATE_FORMAT = "ridecomfort-fmu-state/1"

#: marker: the end-of-step inputs are not computed yet
_PENDING = object()
_STEPPED = object()  # _y after a step: outputs to be computed, from the extrapolated inputs
_INF = math.inf
_isfinite = math.isfinite


class _Refused(ValueError):
    """A call the adapter refuses; the message is logged, no traceback."""


class SlaveAdapter:
    """Forwards FMI calls of ``slave`` (a pythonfmu ``Fmi2Slave``) to an engine.

    Parameters
    ----------
    slave : Fmi2Slave
        The instance; variables are registered on it in ``ports`` order, so
        value reference ``i`` is ``ports[i]``.
    ports : tuple of Port
    engine_class : type
        See the module docstring.
    resources : str
        The FMU's resources folder (pythonfmu passes it to the slave).
    """

    def __init__(self, slave, ports, engine_class, resources):
        self.slave = slave
        self.ports = tuple(ports)
        self._port_names = [p.name for p in self.ports]  # in every FMU state (checked on restore)
        self.engine_class = engine_class
        self.resources = resources
        self.values = {p.name: p.start for p in self.ports if p.causality != "output"}
        self.input_names = tuple(p.name for p in self.ports if p.causality == "input" and p.type == "Real")
        self.output_names = tuple(p.name for p in self.ports if p.causality == "output")
        self.u = np.array([float(self.values[n]) for n in self.input_names])
        self._u_index = {n: i for i, n in enumerate(self.input_names)}
        self._y_index = {n: i for i, n in enumerate(self.output_names)}
        # per value reference: (kind, key): kind "u" input slot, "y" output slot, "p" parameter name
        self._slot = []
        for p in self.ports:
            if p.causality == "output":
                self._slot.append(("y", self._y_index[p.name]))
            elif p.causality == "input" and p.type == "Real":
                self._slot.append(("u", self._u_index[p.name]))
            else:
                self._slot.append(("p", p.name))
        self.engine = None
        self.failed = None  # message of the error that stopped the instance
        self.initialised = False
        self._in_init = False
        self.time = 0.0
        self._y = None  # cached outputs
        self._u_eval = None  # extrapolated inputs after a step, until the next setReal
        self._ready = False  # initialised, engine built, not failed: doStep takes the hot path
        self._engine_step = None
        self._pickers = {}  # get_real: tuple of value references -> picker (see _picker)
        self._putters = {}  # set_real: tuple of value references -> putter (see _putter)
        self.status_cell = None  # the native loader's status cell (attach_status_cell), if any
        for p in self.ports:
            self._register(p)

    # --- registration ----------------------------------------------------------------

    def _register(self, p: Port):
        cls = _TYPES[p.type]
        causality = getattr(Fmi2Causality, p.causality)
        kw = {"causality": causality, "description": p.description}
        if p.causality == "parameter":
            kw["variability"] = Fmi2Variability.fixed
        elif p.causality == "output":
            kw["variability"] = Fmi2Variability.continuous if p.type == "Real" else Fmi2Variability.discrete
        else:
            kw["variability"] = Fmi2Variability.continuous if p.type == "Real" else Fmi2Variability.discrete
        vr = len(self.slave.vars)
        kind, key = self._slot[vr]
        if kind == "y":
            getter = lambda i=key: self._outputs()[i]
            setter = None
        elif kind == "u":
            getter = lambda i=key: float(self.u[i])
            setter = lambda v, n=p.name: self._set(n, v)
        else:
            getter = lambda n=key: self.values[n]
            setter = lambda v, n=key: self._set(n, v)
        self.slave.register_variable(cls(p.name, getter=getter, setter=setter, **kw))

    # --- logging and guarding ------------------------------------------------------------

    def log_error(self, msg):
        self.slave.log(msg, Fmi2Status.error)
        if self.failed is not None:
            self._refuse_call()

    def log_warning(self, msg):
        self.slave.log(msg, Fmi2Status.warning)

    def _refuse_call(self):
        """The current FMI call returns ``fmi2Error`` (through the native loader)."""
        if self.status_cell is not None:
            report_error_status(self.status_cell)

    def _fail(self, what, exc):
        """Enter the error state with this reason, logged; an error after the
        first one only refuses its call (the reason was said)."""
        self._ready = False
        self._y = None  # outputs read NaN from now on (_outputs)
        if self.failed is not None:
            self._refuse_call()
            return
        if isinstance(exc, (ValueError, OSError)):  # user errors: the message says it all
            msg = f"{what}: {exc}"
        else:
            msg = f"{what}: unexpected {type(exc).__name__}: {exc}\n{traceback.format_exc()}"
        self.failed = msg
        self.log_error(msg)

    # --- variable access ---------------------------------------------------------------------

    def _set(self, name, value):
        """Validate and store one value; raises _Refused."""
        p = self.ports[self._port_index(name)]
        if p.causality == "output":
            raise _Refused(f"{name} is an output and cannot be set")
        if p.causality == "parameter" and self.initialised:
            raise _Refused(f"parameter {name} is fixed and cannot be changed after initialisation (reset first)")
        if p.type == "Real":
            v = float(value)
            if not math.isfinite(v):
                raise _Refused(f"{p.causality} {name} = {value!r} is not a finite number of {p.unit}")
            if p.minimum is not None and v < p.minimum or p.maximum is not None and v > p.maximum:
                raise _Refused(f"parameter {name} = {v!r} {p.unit} is outside [{p.minimum}, {p.maximum}] {p.unit}")
        elif p.type == "Integer":
            v = int(value)
            if p.minimum is not None and v < p.minimum or p.maximum is not None and v > p.maximum:
                raise _Refused(f"parameter {name} = {v!r} is outside [{p.minimum}, {p.maximum}]")
        elif p.type == "Boolean":
            v = bool(value)
        else:
            v = str(value)
            if p.choices and v not in p.choices:
                raise _Refused(f"parameter {name} = {v!r} is not valid; valid: {', '.join(p.choices)}")
        if p.causality == "input" and p.type == "Real":
            self.u[self._u_index[name]] = v
            self._u_eval = None
            self._y = None
        else:
            self.values[name] = v
            if p.causality == "parameter":
                self.engine = None
                self._ready = False
                self._y = None

    def _port_index(self, name):
        for i, p in enumerate(self.ports):
            if p.name == name:
                return i
        raise _Refused(f"unknown variable {name!r}")

    def set_values(self, vrs, values, type_):
        for vr, value in zip(vrs, values):
            try:
                if not 0 <= vr < len(self.ports) or self.ports[vr].type != type_:
                    raise _Refused(f"value reference {vr} is not a {type_} variable of this FMU")
                p = self.ports[vr]
                if p.type == "Real" and p.causality == "input":
                    v = float(value)
                    if not math.isfinite(v):
                        raise _Refused(f"input {p.name} = {value!r} is not a finite number of {p.unit}")
                    self.u[self._slot[vr][1]] = v
                    self._u_eval = None
                    self._y = None
                else:
                    self._set(p.name, value)
            except Exception as exc:  # noqa: BLE001 - never let an exception reach pythonfmu
                name = self.ports[vr].name if isinstance(vr, int) and 0 <= vr < len(self.ports) else vr
                self._fail(f"fmi2Set{type_}({name})", exc)

    def set_real(self, vrs, values):
        """``fmi2SetReal``. Fast path: a request of distinct Real inputs only
        (what a master sends every step) whose values are all finite (their
        sum is: a NaN or an infinity makes it so, as does an overflow, which
        then takes the checked path) is written into the input array at once,
        by one putter per distinct request, built once; anything else value
        by value (:meth:`set_values`), which validates, logs and refuses."""
        try:
            key = tuple(vrs)
            put = self._putters.get(key)
            if put is None:
                put = self._putter(key)
            if put is not False and _isfinite(sum(values)):
                put(self.u, values)
                self._u_eval = None
                self._y = None
                return
        except Exception:  # noqa: BLE001, S110 - the checked path below says what was wrong
            pass
        self.set_values(vrs, values, "Real")

    def _putter(self, vrs):
        """A function ``(u, values) -> None`` writing ``values`` into the
        input slots of ``vrs``, for a request of distinct Real inputs;
        ``False`` for any other request."""
        idx = self._slots_of(vrs, "u")
        if not idx or len(set(idx)) != len(idx):
            put = False  # (a value set twice in one call: the last one counts, value by value)
        elif idx == list(range(idx[0], idx[0] + len(idx))):
            a, b = idx[0], idx[0] + len(idx)

            def put(u, values, a=a, b=b):
                u[a:b] = values

        else:
            where = np.array(idx)

            def put(u, values, where=where):
                u[where] = values

        if len(self._putters) >= 64:  # a master sends a few distinct requests; keep memory bounded
            self._putters.clear()
        self._putters[vrs] = put
        return put

    def get_values(self, vrs, type_):
        out = []
        for vr in vrs:
            try:
                if not 0 <= vr < len(self.ports) or self.ports[vr].type != type_:
                    raise _Refused(f"value reference {vr} is not a {type_} variable of this FMU")
                kind, key = self._slot[vr]
                if kind == "y":
                    v = self._outputs()[key]
                elif kind == "u":
                    v = self.u.item(key)
                else:
                    v = self.values[key]
            except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
                self._fail(f"fmi2Get{type_}({vr})", exc)
                v = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}[type_]
            out.append(v)
        return out

    def get_real(self, vrs):
        # fast path: a request for outputs only (what a master asks every step) is answered by one
        # picker per distinct request, built once; anything else by the loop below
        try:
            key = tuple(vrs)
            pick = self._pickers.get(key)
            if pick is None:
                pick = self._picker(key)
            if pick is not False:
                return pick(self._outputs())
            y = None
            out = []
            slot = self._slot
            for vr in vrs:
                kind, key = slot[vr]
                if kind == "y":
                    if y is None:
                        y = self._outputs()
                    out.append(y[key])
                elif kind == "u":
                    out.append(self.u.item(key))
                else:
                    out.append(float(self.values[key]))
            return out
        except Exception:  # noqa: BLE001 - the slow path logs what went wrong
            return [float(v) for v in self.get_values(vrs, "Real")]

    def _slots_of(self, vrs, kind):
        """The ``kind`` slots (``"u"``: Real inputs, ``"y"``: outputs) of the
        value references ``vrs``, or ``None`` if one is not a valid reference
        of that kind."""
        n = len(self.ports)
        idx = []
        for vr in vrs:
            if not (isinstance(vr, int) and 0 <= vr < n) or self._slot[vr][0] != kind:
                return None
            idx.append(self._slot[vr][1])
        return idx

    def _picker(self, vrs):
        """A function ``y -> [y[i] ...]`` for a request of Real outputs only;
        ``False`` for any other request (inputs, parameters, a bad reference)."""
        idx = self._slots_of(vrs, "y")
        if idx is None:
            pick = False
        elif len(idx) == 1:
            pick = lambda y, i=idx[0]: [y[i]]
        elif idx:
            pick = lambda y, g=operator.itemgetter(*idx): list(g(y))
        else:
            pick = lambda y: []
        if len(self._pickers) >= 64:  # a master asks a few distinct requests; keep memory bounded
            self._pickers.clear()
        self._pickers[vrs] = pick
        return pick

    # --- engine and outputs ---------------------------------------------------------------------

    def _ensure_engine(self):
        if self.engine is None and self.failed is None:
            try:
                self.engine = self.engine_class(dict(self.values), self.resources, self.log_warning)
            except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
                self._fail("initialisation", exc)
        return self.engine

    def _outputs(self):
        y = self._y
        if y is not None:
            if y is not _STEPPED:
                return y
            self._u_eval = _PENDING  # a step was taken: outputs at the end of it, inputs extrapolated
        if self.failed is not None:
            return self._failed_outputs()
        if not self.initialised and self.engine is None and not self._in_init:
            return [0.0] * len(self.output_names)  # before initialisation: nothing to compute yet
        engine = self._ensure_engine()
        if engine is None:
            return self._failed_outputs()  # it failed to build
        try:
            u = self._u_eval
            if u is _PENDING:  # the inputs extrapolated to the end of the last step, computed when first needed
                ex = getattr(engine, "extrapolate", None)
                u = self._u_eval = ex(self.u) if ex is not None else None
            if u is None:
                u = self.u
            y = engine.outputs(self.time, u)
        except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
            self._fail(f"outputs at t = {self.time!r} s", exc)
            return self._failed_outputs()
        if not math.isfinite(sum(y)):  # overflow: the instance stops
            self._fail(
                f"outputs at t = {self.time!r} s",
                ValueError(
                    "the model's outputs are no longer finite (overflow): inputs or parameters far outside the "
                    f"model's range; inputs now {dict(zip(self.input_names, np.asarray(u).tolist()))}"
                ),
            )
            return self._failed_outputs()
        self._y = y
        return y

    def _failed_outputs(self):
        """What outputs read in the error state: NaN, and the read fails
        (never cached, so each read is refused)."""
        self._refuse_call()
        return [math.nan] * len(self.output_names)

    # --- FMI lifecycle -------------------------------------------------------------------------------

    def setup_experiment(self, start_time):
        try:
            t = float(start_time)
            if not math.isfinite(t):
                raise _Refused(f"start time {start_time!r} is not a finite number of seconds")
            self.time = t
        except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
            self._fail("fmi2SetupExperiment", exc)

    def enter_initialization_mode(self):
        self._in_init = True

    def exit_initialization_mode(self):
        try:
            self._in_init = False
            engine = self._ensure_engine()
            seed = getattr(engine, "seed", None)
            if seed is not None:  # the inputs at the start time (an engine with end timing starts from them)
                seed(self.u)
            self.initialised = True
            self._y = None
            if self.failed is not None:  # FMI 2.0: after fmi2Error the instance cannot go on (said once, before)
                self._refuse_call()
        except Exception as exc:  # noqa: BLE001  # pragma: no cover - _ensure_engine guards itself
            self._fail("fmi2ExitInitializationMode", exc)

    def do_step(self, current_time, step_size, _inf=_INF):
        try:
            # hot path: a healthy, initialised instance and a sane step (_inf: a local, not a global lookup)
            if 0.0 < step_size < _inf and self._ready and -_inf < current_time < _inf:
                self.u = self._engine_step(current_time, step_size, self.u)
                self.time = current_time + step_size
                self._y = _STEPPED  # outputs stale, inputs to be extrapolated when first read
                return True
            return self._do_step_checked(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
            self._fail(f"doStep at t = {current_time!r} s", exc)
            self._ready = False
            return False

    def _do_step_checked(self, current_time, step_size):
        """The refusals, each with its logged reason; else one step."""
        if self.failed is not None:  # the reason was logged when it happened; a step per line would bury it
            self._refuse_call()
            return False
        h = float(step_size)
        t = float(current_time)
        if not (math.isfinite(h) and h > 0):
            self.log_error(
                f"doStep refused: communication step size must be a positive finite number of "
                f"seconds, got {step_size!r}"
            )
            return False
        if not math.isfinite(t):
            self.log_error(f"doStep refused: current time {current_time!r} is not finite")
            return False
        if not self.initialised:
            self.log_error("doStep refused: call fmi2ExitInitializationMode first")
            return False
        engine = self._ensure_engine()
        if engine is None:
            return False
        self._engine_step = engine.step
        self._ready = self.failed is None
        self.u = engine.step(t, h, self.u)
        self.time = t + h
        self._y = _STEPPED
        return True

    # --- FMU state (fmi2GetFMUstate / fmi2SetFMUstate / serialisation) ------------------------------

    def get_state(self):
        """The instance's whole state (pythonfmu keeps it for fmi2SetFMUstate):
        JSON-compatible data but for numpy arrays, which are copies of the
        buffers and become lists only when the state is serialised
        (:func:`state_to_bytes`): taking a state is the adaptive master's
        per-step cost."""
        try:
            engine = None
            if self.engine is not None:
                engine = self.engine.get_state() if hasattr(self.engine, "get_state") else {}
            return {
                "format": STATE_FORMAT,
                "fmu": type(self.slave).__name__,
                "variables": self._port_names,
                "values": dict(self.values),
                "u": self.u.copy(),
                "time": self.time,
                "initialised": self.initialised,
                "in_init": self._in_init,
                "failed": self.failed,
                # outputs read now use the inputs extrapolated to the end of the last step
                "after_step": self._y is _STEPPED or self._u_eval is not None,
                "engine": engine,
            }
        except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
            self._fail("fmi2GetFMUstate", exc)
            return {"format": STATE_FORMAT, "invalid": f"the state could not be taken: {exc}"}

    def set_state(self, state):
        """Restore a state of :meth:`get_state` (possibly taken by another
        instance of the same FMU, in another process). A state that does not
        fit is refused with a logged error and stops the instance."""
        try:
            self._check_state(state)
            values = state["values"]
            # the same values as now (a master repeating a step): the parameters too, no port-by-port look
            rebuild = self.engine is None or (
                values != self.values
                and any(values[p.name] != self.values.get(p.name) for p in self.ports if p.causality == "parameter")
            )
            self.values = dict(values)
            self.time = float(state["time"])
            self.initialised = bool(state["initialised"])
            self._in_init = bool(state["in_init"])
            self.failed = None
            self._ready = False  # the next doStep takes the checked path and re-binds the engine
            self._engine_step = None
            self._y = self._u_eval = None
            if rebuild:
                self.engine = None
            if state["engine"] is None:
                self.engine = None
                self.u = np.array(state["u"], dtype=float)
            else:
                engine = self._ensure_engine()
                if engine is None:
                    return  # logged by _ensure_engine
                inputs = engine.set_state(state["engine"]) if hasattr(engine, "set_state") else None
                if inputs is not None:
                    self.u = inputs
                self.u[...] = state["u"]
            if state["after_step"]:
                self._y = _STEPPED
            self.failed = state["failed"]  # restored last: a failed state keeps its engine and values readable
        except Exception as exc:  # noqa: BLE001 - pythonfmu would turn it into fmi2Fatal
            self._fail("fmi2SetFMUstate", exc)

    def _check_state(self, state):
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            got = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise _Refused(f"not an FMU state of this FMU (format {got!r}, expected {STATE_FORMAT!r})")
        if "invalid" in state:
            raise _Refused(f"the FMU state is unusable: {state['invalid']}")
        if state.get("fmu") != type(self.slave).__name__:
            raise _Refused(f"the FMU state belongs to {state.get('fmu')!r}, not to {type(self.slave).__name__!r}")
        if list(state.get("variables", ())) != self._port_names:
            raise _Refused("the FMU state was taken from another version of this FMU (its variables differ)")
        missing = [
            k
            for k in ("values", "u", "time", "initialised", "in_init", "failed", "after_step", "engine")
            if k not in state
        ]
        if missing:
            raise _Refused(f"the FMU state lacks {', '.join(missing)}")
        if len(state["u"]) != len(self.input_names) or set(state["values"]) != set(self.values):
            raise _Refused("the FMU state does not match this FMU's inputs and parameters")

    def terminate(self):
        pass


# --- status channel of the native loader (fmus/native/fmi2_python_loader.c) ---------------

#: value reference (outside every FMU's variables) on which the native loader gives an instance the
#: address of its status cell, once after fmi2Instantiate and after each fmi2Reset (fmi2SetString)
STATUS_CHANNEL_VR = 0x7FFFFF00
STATUS_CHANNEL_PREFIX = "ridecomfort-status-cell:"


def attach_status_cell(adapter, vrs, values):
    """``True`` if ``fmi2SetString(vrs, values)`` was the loader's status
    channel, now attached to ``adapter``: pythonfmu 0.7 cannot return
    ``fmi2Error``, so the loader clears an int of its own before every call
    it forwards and returns ``fmi2Error`` if the glue set it during the call
    (:func:`report_error_status`). Anything else (another value reference,
    a malformed value) is ``False`` and goes the usual way."""
    if len(vrs) != 1 or vrs[0] != STATUS_CHANNEL_VR or not str(values[0]).startswith(STATUS_CHANNEL_PREFIX):
        return False
    try:
        import ctypes

        address = int(str(values[0])[len(STATUS_CHANNEL_PREFIX) :])
        adapter.status_cell = ctypes.c_int.from_address(address) if address > 0 else None
    except (ImportError, ValueError, OverflowError):  # no ctypes here: statuses as pythonfmu gives them
        adapter.status_cell = None
    return True


def report_error_status(cell):
    """The current FMI call returns ``fmi2Error`` (through the loader)."""
    cell.value = 1


class AdapterSlave(Fmi2Slave):
    """An ``Fmi2Slave`` whose every FMI call is forwarded to a
    :class:`SlaveAdapter`. An FMU script subclasses it and sets ``PORTS`` and
    ``ENGINE`` (and the usual ``author``, ``description``,
    ``default_experiment``); :meth:`ports` may adapt the ports to the
    instance (e.g. a start value that depends on the resources folder).
    pythonfmu picks the subclass with the longest hierarchy, i.e. the
    script's class."""

    PORTS: tuple = ()
    ENGINE = None

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.adapter = SlaveAdapter(self, self.ports(), self.ENGINE, self.resources)
        # what pythonfmu calls each step, bound on the instance: no forwarding frame (unless a script overrides it)
        for name in ("do_step", "set_real", "get_real"):
            if getattr(type(self), name) is getattr(AdapterSlave, name):
                setattr(self, name, getattr(self.adapter, name))

    def ports(self):
        return self.PORTS

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.adapter.setup_experiment(start_time)

    def enter_initialization_mode(self):
        self.adapter.enter_initialization_mode()

    def exit_initialization_mode(self):
        self.adapter.exit_initialization_mode()

    def do_step(self, current_time, step_size):
        return self.adapter.do_step(current_time, step_size)

    def terminate(self):
        self.adapter.terminate()

    def get_real(self, vrs):
        return self.adapter.get_real(vrs)

    def set_real(self, vrs, values):
        self.adapter.set_real(vrs, values)

    def get_integer(self, vrs):
        return self.adapter.get_values(vrs, "Integer")

    def set_integer(self, vrs, values):
        self.adapter.set_values(vrs, values, "Integer")

    def get_boolean(self, vrs):
        return self.adapter.get_values(vrs, "Boolean")

    def set_boolean(self, vrs, values):
        self.adapter.set_values(vrs, values, "Boolean")

    def get_string(self, vrs):
        return self.adapter.get_values(vrs, "String")

    def set_string(self, vrs, values):
        if attach_status_cell(self.adapter, vrs, values):
            return
        self.adapter.set_values(vrs, values, "String")

    # FMU state: pythonfmu calls these for fmi2GetFMUstate / fmi2SetFMUstate and (de)serialisation

    def _get_fmu_state(self):
        return self.adapter.get_state()

    def _set_fmu_state(self, state):
        self.adapter.set_state(state)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        try:
            return json.loads(bytes(data).decode("utf-8"))
        except Exception as exc:  # noqa: BLE001 - set_state refuses it with this reason
            return {"format": STATE_FORMAT, "invalid": f"the serialised FMU state cannot be read ({exc})"}


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} in an FMU state")


def state_to_bytes(state) -> bytes:
    """An FMU state of :meth:`SlaveAdapter.get_state` as UTF-8 JSON (numpy
    arrays as lists; :meth:`SlaveAdapter.set_state` takes either)."""
    return json.dumps(state, default=_jsonable).encode("utf-8")


class LinearEngine:
    """Base of the engines that step a linear core model exactly: a subclass
    builds its state space, input extension and output rows and calls
    :meth:`bind`; stepping, outputs and the end-of-step input extrapolation
    are then the :class:`ExactLinearStepper`'s."""

    def bind(self, ss, extension, rows, end_timing=False, contacts=None):
        """``contacts``: unilateral tyres (``ridecomfort_core.tyre.TyreContacts``), stepped with event location."""
        if contacts is None:
            self.stepper = ExactLinearStepper(ss, extension, rows, end_timing=end_timing)
        else:
            self.stepper = UnilateralTyreStepper(ss, extension, rows, contacts, end_timing=end_timing)
        self.seed = self.stepper.seed
        self.step = self.stepper.step  # step(t, h, u): no forwarding call on the hot path

    def outputs(self, t, u):
        return self.stepper.outputs(u)

    def extrapolate(self, u):
        return self.stepper.u_end

    def get_state(self):
        return self.stepper.get_state()

    def set_state(self, state):
        return self.stepper.set_state(state)


class VehicleEngine(LinearEngine):
    """A built-in vehicle (``KIND``, a key of
    ``ridecomfort_core.vehicle.FMU_PARAMETER_NAMES``) stepped exactly for the
    extended road inputs and the held (or linear) seat force.

    A subclass in an FMU script must define a function of its own (its
    ``__init__`` calling this one). Seen with pythonfmu 0.7: in a script
    module that defines no function, the namespace's reference count drops
    to zero in the first ``fmi2Instantiate`` and the host crashes in the
    second; with one function it stays put over any number of instances.
    The compliance check "two instances" catches it (found that way)."""

    KIND = ""
    PORTS = ()

    def __init__(self, settings, resources, warn):
        model = vehicle_from_parameters(self.KIND, settings)
        ss = model.state_space()
        outs = [p.name for p in self.PORTS if p.causality == "output"]

        def row(name):  # the total load and the flag start from the dynamic tyre force
            if name.startswith("airborne_time_"):
                return -1  # set in outputs()
            for prefix in ("tyre_load_", "lift_off_"):
                if name.startswith(prefix):
                    return ss.output_index("tyre_force_" + name[len(prefix) :])
            return ss.output_index(name)

        n_wheels = sum(1 for p in self.PORTS if p.causality == "input" and p.name.startswith("zr_"))
        n_seats = model.n_seats
        problem = input_timing_problem(settings, "input_extension", "hermite3")
        if problem is None and settings["input_timing"] == "end" and settings["seat_force_extension"] != "linear":
            problem = (
                "input_timing = 'end' needs seat_force_extension = 'linear' (the line between the occupant's "
                f"force at the two ends of the step), got {settings['seat_force_extension']!r}"
            )
        if problem is not None:
            raise ValueError(problem)
        end = settings["input_timing"] == "end"
        static = vehicle_static_loads(model, settings)
        #: unilateral (the wheels can leave the road) or linear
        self.tyre = str(settings.get("tyre", "linear"))
        if self.tyre not in TYRE_MODELS:
            raise ValueError(f"tyre = {self.tyre!r} is not a tyre model; valid: {', '.join(TYRE_MODELS)}")
        contacts = model.tyre_contacts(static) if self.tyre == "unilateral" else None
        self.bind(
            ss,
            vehicle_input_extension(n_wheels, settings, n_seats),
            [row(n) for n in outs],
            end_timing=end,
            contacts=contacts,
        )
        wheels = [(i, w) for i, w in enumerate(model.wheels) if f"tyre_load_{w}" in outs]
        self._airborne = tuple(
            (outs.index(f"airborne_time_{w}"), outs.index(f"lift_off_{w}"), i)
            for i, w in wheels
            if contacts is not None and f"airborne_time_{w}" in outs
        )
        self._loads = tuple((outs.index(f"tyre_load_{w}"), float(static[i])) for i, w in wheels)
        self._flags = tuple(
            (outs.index(f"lift_off_{w}"), outs.index(f"tyre_load_{w}"), w, float(static[i]))
            for i, w in wheels
            if f"lift_off_{w}" in outs
        )
        self._warn = warn
        self._lifted = set()  # wheels whose lift-off was logged (once each)

    def outputs(self, t, u):
        """The state space's outputs with the static load added to each
        ``tyre_load_<w>`` and the flags set from them; the first lift-off of
        each wheel is logged once as a warning."""
        y = self.stepper.outputs(u)
        for i, static in self._loads:
            y[i] += static
        if self._airborne:  # the unilateral tyre: its own contact state, nothing to warn about
            air, time_in_air = self.stepper.airborne, self.stepper.airborne_time
            for i, j, c in self._airborne:
                y[i] = float(time_in_air[c])
                y[j] = 1.0 if air[c] else 0.0
            return y
        for i, j, w, static in self._flags:
            tensile = y[j] < 0.0
            y[i] = 1.0 if tensile else 0.0
            if tensile and w not in self._lifted:
                self._lifted.add(w)
                self._warn(
                    f"tyre lift-off: wheel {w} at t = {t:.6g} s, total tyre load {y[j]:.6g} N (static "
                    f"{static:.6g} N): the linear tyre pulls on the road, results from here on are not physical"
                )
        return y


# --- shared by the occupant FMUs (occupant: one seat point; occupant_supports: seat pan, backrest, floor) ---

#: folder of the shipped parameter sets inside an occupant FMU's resources
OCCUPANT_PARAMS_FOLDER = "params"

_OCCUPANT_FORCES = (
    ("seat_pan", "seat pan"),
    ("backrest", "backrest"),
    ("floor", "floor"),
    ("total", "seat pan, backrest and floor together"),
)


def default_set_name(resources) -> str:
    """The default parameter set: the one shipped in the FMU's resources."""
    return default_parameter_set(Path(resources or ".") / OCCUPANT_PARAMS_FOLDER)


def with_default_set(ports, resources, name: str = "parameter_set") -> tuple:
    """``ports`` with the start value of the String port ``name`` set to the
    default parameter set shipped in the FMU's resources
    (:func:`default_set_name`)."""
    return tuple(p._replace(start=default_set_name(resources)) if p.name == name else p for p in ports)


def occupant_ports(inputs, options, depends):
    """An occupant FMU's variables, value reference = position: ``inputs``
    (its Real inputs), the parameters every occupant FMU has with
    ``options`` (parameter ports of this FMU alone) after ``lower_limbs``,
    then the outputs: the forces on every base and every segment's motion;
    forces and accelerations depend directly on ``depends`` (input names)."""
    ports = [
        *inputs,
        parameter(
            "parameter_set",
            "String",
            "occupant parameter set: a shipped set name (identified, initial) or a path to a TOML file",
            None,
        ),
        parameter("backrest_angle", "Real", "backrest recline from vertical", 24.0, "deg", minimum=-10.0, maximum=60.0),
        parameter("lower_limbs", "Boolean", "model thighs, legs and feet (false: the 20-DOF model)", True),
        *options,
        parameter(
            "input_extension",
            "String",
            "how the seat inputs are extended over a step: hermite5 = quintic through the displacement, "
            "velocity and acceleration at the start of this and of the previous step; taylor2 = quadratic "
            "Taylor polynomial of the start values only",
            "hermite5",
            choices=("hermite5", "taylor2"),
        ),
        parameter(
            "expected_total_mass",
            "Real",
            "refuse a parameter set whose total mass differs from this by more than 1e-6 kg (0: no check)",
            0.0,
            "kg",
            minimum=0.0,
        ),
    ]
    for base, label in _OCCUPANT_FORCES:
        for ax, word in (("x", "fore-aft"), ("z", "vertical")):
            text = f"{word} force the occupant exerts on the vehicle body at the {label}"
            ports.append(real_out(f"force_{base}_{ax}", "N", text, depends))
    for seg in SEGMENTS:
        label = seg.replace("_", " ")
        ports.append(real_out(f"{seg}_x", "m", f"fore-aft displacement of the {label} from static equilibrium"))
        ports.append(real_out(f"{seg}_z", "m", f"vertical displacement of the {label} from static equilibrium"))
        ports.append(real_out(f"{seg}_ax", "m/s2", f"fore-aft acceleration of the {label}", depends))
        ports.append(real_out(f"{seg}_az", "m/s2", f"vertical acceleration of the {label}", depends))
    return tuple(ports)


def occupant_model(settings, resources, warn, supports="seat_point"):
    """The occupant model of an occupant FMU's parameter values: its
    parameter set read (a shipped name or a TOML path) and checked against
    ``expected_total_mass``, warnings through ``warn``."""
    path = naming.resolve_parameter_set(
        settings["parameter_set"] or "", Path(resources or ".") / OCCUPANT_PARAMS_FOLDER
    )
    data = read_toml_file(path, "parameter_set")  # the host's reader: BOM, encoding, syntax alike
    params, warnings = parameters_from_mapping(data, where=f"parameter_set {str(path)!r}")
    for w in warnings:
        warn(f"parameter_set {path.name}: {w}")
    expected = float(settings["expected_total_mass"])
    if expected > 0 and abs(params.total_mass - expected) > 1e-6:
        raise ValueError(
            f"parameter_set {str(path)!r}: total mass is {params.total_mass!r} kg but "
            f"expected_total_mass = {expected!r} kg (difference above 1e-6 kg)"
        )
    excitation = str(settings.get("excitation", "platform"))
    if settings.get("mounting", "vehicle") == "vehicle" and excitation != "platform":
        # a fixed backrest and floor would tie the vehicle body to the ground through the passenger
        raise ValueError(
            f"excitation = {excitation!r} with mounting = 'vehicle': on a vehicle body the "
            "seat pan, backrest and floor move together; use excitation = 'platform' "
            "(or mounting = 'rig' for a seat-pan-only test rig)"
        )
    return OccupantModel(
        params,
        backrest_angle=float(settings["backrest_angle"]),
        lower_limbs=bool(settings["lower_limbs"]),
        excitation=excitation,
        supports=supports,
    )


def occupant_output_rows(ss, ports):
    """The state-space output row of every output port (``-1``: a segment
    absent from the model, lower limbs off, stays 0)."""
    rows = []
    for p in ports:
        if p.causality != "output":
            continue
        key = naming.signal_name(p.name)  # the one mapping between the core's and the FMU's names
        rows.append(ss.output_names.index(key) if key in ss.output_names else -1)
    return rows
