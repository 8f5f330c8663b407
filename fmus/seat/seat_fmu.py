"""Seat FMU: a seat between the vehicle's seat point and the occupant's
seat pan and backrest (``ridecomfort_core.seat``), an FMI 2.0 co-simulation
slave (built by ``build_fmus.py``; documented in ``fmus/seat/README.md``).

Inputs, values at the START of each communication step (``input_timing =
"start"``, FMI's reading and the default):

* the seat point's (the seat's mount on the vehicle body) displacement
  ``seat_x``, ``seat_z`` [m], velocity ``seat_vx``, ``seat_vz`` [m/s] and
  acceleration ``seat_ax``, ``seat_az`` [m/s2] (the vehicle's outputs of
  the same names), extended over the step as the occupant extends its
  inputs (``input_extension``: ``hermite5`` or ``taylor2``);
* the forces the occupant exerts on the seat pan and backrest were they
  held still, ``still_force_seat_pan_x`` ... ``still_force_backrest_z``, and
  on the floor, ``force_floor_x``, ``force_floor_z`` [N] (the occupant's
  outputs of the same names), held over the step.

With ``input_timing = "end"`` (a master that iterates each step) the inputs
are the values at the END of the step: the seat-point motion is the quintic
between both ends (``hermite5`` needed), every force the line between its
values at both ends; the values at the start time are those set during
initialisation.

Outputs: the seat-pan and backrest surface motion ``seat_pan_x`` ...
``backrest_az`` (the occupant's separate-support inputs), the cushion's
vertical stroke ``cushion_stroke_z`` [m], and ``seat_force_x``,
``seat_force_z`` [N]: the force of the seat and of the occupant's feet on
the vehicle body at the seat point (the vehicle's seat-force inputs; the
floor is the body at the seat point).

``preset``: ``rigid`` (seat pan and backrest are the seat point: the
surfaces' motion is the input motion and the force on the body the sum of
the occupant's, both passed through unchanged with no state), ``cushion``
(a car seat's foam cushion and backrest, linear, stepped exactly) or
``suspension`` (a suspended frame with end-stops under the cushion). Every
field of ``ridecomfort_core.seat.SeatParameters`` is a parameter; a negative
value (the start, -1) takes the preset's.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
from pythonfmu import DefaultExperiment
from ridecomfort_fmi import (
    AUTHOR,
    INPUT_TIMING,
    AdapterSlave,
    InputExtension,
    LinearEngine,
    input_timing_problem,
    occupant_model,
    parameter,
    real_in,
    real_out,
    with_default_set,
)

from ridecomfort_core.seat import (
    SEAT_PARAMETER_UNITS,
    SEAT_PRESETS,
    EndStopStepper,
    occupant_contact_impedance,
    seat_model_from_parameters,
)

_MOUNT = ("seat_x", "seat_z", "seat_vx", "seat_vz", "seat_ax", "seat_az")
#: the occupant's forces: on the seat pan and backrest were they held still (its still_force_* outputs, no
#: direct feedthrough: the seat adds the occupant's contact impedance times its surfaces' motion), and on
#: the floor (passed on to the body)
_FORCES = tuple(f"still_force_{b}_{ax}" for b in ("seat_pan", "backrest") for ax in ("x", "z")) + (
    "force_floor_x",
    "force_floor_z",
)
_SURFACES = (("seat_pan", "seat-pan surface"), ("backrest", "backrest surface"))
_MOTION = (("", "displacement", "m"), ("v", "velocity", "m/s"), ("a", "acceleration", "m/s2"))

_FIELD_TEXT = MappingProxyType(
    {
        "pan_mass": "moving mass of the seat-pan surface",
        "backrest_mass": "moving mass of the backrest surface",
        "cushion_stiffness_z": "seat-pan cushion stiffness, vertical",
        "cushion_stiffness_x": "seat-pan cushion stiffness, fore-aft",
        "cushion_damping_z": "seat-pan cushion damping, vertical",
        "cushion_damping_x": "seat-pan cushion damping, fore-aft",
        "backrest_stiffness_normal": "backrest stiffness normal to its surface",
        "backrest_stiffness_tangent": "backrest stiffness along its surface",
        "backrest_damping_normal": "backrest damping normal to its surface",
        "backrest_damping_tangent": "backrest damping along its surface",
        "frame_mass": "suspended frame mass of a suspension seat (0: no suspension)",
        "suspension_stiffness": "suspension spring between the seat point and the frame, vertical",
        "suspension_damping": "suspension damper between the seat point and the frame, vertical",
        "free_travel": "frame stroke from the ride position to either end-stop",
        "end_stop_stiffness": "stiffness of each end-stop on the stroke beyond the free travel",
    }
)


def _ports():
    ports = []
    for name in _MOUNT:
        q = name.split("_")[1]
        what, unit = {"": ("displacement", "m"), "v": ("velocity", "m/s"), "a": ("acceleration", "m/s2")}[q[:-1]]
        axis = "fore-aft" if q.endswith("x") else "vertical"
        ports.append(
            real_in(name, unit, f"{axis} {what} of the seat point (the seat's mount) at the start of the step")
        )
    for name in _FORCES:
        base = name.split("force_")[1][:-2].replace("_", " ")
        axis = "fore-aft" if name.endswith("x") else "vertical"
        still = " were it held still (the occupant's output of the same name)" if name.startswith("still") else ""
        ports.append(real_in(name, "N", f"{axis} force the occupant exerts on the {base}{still}, held over the step"))
    ports.append(
        parameter(
            "preset",
            "String",
            "seat: rigid (no seat model: seat pan and backrest are the seat point), cushion (a car seat) or "
            "suspension (a driver's suspension seat with end-stops)",
            "rigid",
            choices=tuple(SEAT_PRESETS),
        )
    )
    for f, unit in SEAT_PARAMETER_UNITS.items():
        text = f"{_FIELD_TEXT[f]} (negative: the preset's value)"
        ports.append(parameter(f, "Real", text, -1.0, unit, minimum=-1.0, maximum=1e7))
    ports.append(
        parameter(
            "backrest_angle",
            "Real",
            "backrest recline from vertical (the occupant's)",
            24.0,
            "deg",
            minimum=-10.0,
            maximum=60.0,
        )
    )
    ports.append(
        parameter(
            "occupant_parameter_set",
            "String",
            "the occupant on this seat (its parameter_set): the seat carries its contact stiffness and damping "
            "on the seat pan and backrest, so that the occupant's force follows the surfaces within a step",
            None,
        )
    )
    ports.append(
        parameter(
            "occupant_lower_limbs", "Boolean", "the occupant on this seat has lower limbs (its lower_limbs)", True
        )
    )
    ports.append(
        parameter(
            "input_extension",
            "String",
            "seat-point motion within a step: hermite5 = quintic through displacement, velocity and "
            "acceleration at the start of this and the previous step; taylor2 = quadratic Taylor polynomial",
            "hermite5",
            choices=("hermite5", "taylor2"),
        )
    )
    ports.append(INPUT_TIMING)
    for base, label in _SURFACES:
        for q, what, unit in _MOTION:
            for ax, word in (("x", "fore-aft"), ("z", "vertical")):
                # the rigid preset hands the mount's motion straight through (the cushion does not): declared
                # for every preset, as FMI 2.0's structure cannot depend on a parameter
                depends = _MOUNT[:4] if q != "a" else _MOUNT + _FORCES
                ports.append(real_out(f"{base}_{q}{ax}", unit, f"{word} {what} of the {label}", depends))
    ports.append(
        real_out("cushion_stroke_z", "m", "seat-pan surface minus seat point, vertical (cushion extension)", _MOUNT[:4])
    )
    ports.append(
        real_out(
            "suspension_stroke_z",
            "m",
            "suspension seat: frame minus seat point, vertical; the end-stops are at +-free_travel (0 without "
            "a suspension)",
            _MOUNT[:4],
        )
    )
    ports.append(
        real_out(
            "end_stop_events",
            "1",
            "suspension seat: how many times the frame has run into or out of an end-stop so far",
        )
    )
    for ax, word in (("x", "fore-aft"), ("z", "vertical")):
        text = f"{word} force of seat and occupant's feet ON the vehicle body at the seat point, dynamic part"
        ports.append(real_out(f"seat_force_{ax}", "N", text, _MOUNT[:4] + _FORCES))
    return tuple(ports)


#: the FMU's variables, value reference = position
PORTS = _ports()
_OUTPUTS = tuple(p.name for p in PORTS if p.causality == "output")


class RigidSeatEngine:
    """No state: the surfaces are the seat point; the force on the body is
    the occupant's, its still forces plus the contact impedance times the
    seat point's motion, and the floor's (nothing to extrapolate)."""

    def __init__(self, impedance):
        Ku, Cu = impedance
        S = np.zeros((4, 2))
        S[0, 0] = S[2, 0] = S[1, 1] = S[3, 1] = 1.0  # (pan x, z, backrest x, z) from the seat point (x, z)
        mount = {n: i for i, n in enumerate(_MOUNT)}
        # seat_force = F_still (summed per axis) + [Ku S, Cu S] [m, m'] + F_floor
        G = np.zeros((2, 12))
        for r, ax in enumerate("xz"):
            sel = [0 + r, 2 + r]  # the pan's and the backrest's rows of this axis
            G[r, [mount["seat_x"], mount["seat_z"]]] = (Ku @ S)[sel].sum(axis=0)
            G[r, [mount["seat_vx"], mount["seat_vz"]]] = (Cu @ S)[sel].sum(axis=0)
            for i, n in enumerate(_FORCES):
                if n.endswith(ax):
                    G[r, 6 + i] = 1.0
        pick = []
        for name in _OUTPUTS:
            if name.startswith(("seat_pan_", "backrest_")):
                pick.append(("u", mount["seat_" + name.rsplit("_", 1)[1]]))
            elif name.startswith("seat_force_"):
                pick.append(("f", "xz".index(name[-1])))
            else:
                pick.append(("0", None))  # no stroke, no end-stop
        self._pick = tuple(pick)
        self._G = G

    def step(self, t, h, u):
        return u

    def outputs(self, t, u):
        f = self._G @ u
        out = []
        for kind, key in self._pick:
            out.append(float(u[key]) if kind == "u" else float(f[key]) if kind == "f" else 0.0)
        return out


def _output_rows(ss, frame: bool) -> list:
    """The row of ``ss``'s outputs behind each of the FMU's outputs
    (:data:`_OUTPUTS`), -1 for one it does not give: the suspension stroke
    where there is no frame (``frame`` False), and the end-stop event count,
    which the engine counts itself."""
    rows = []
    for name in _OUTPUTS:
        if name == "cushion_stroke_z":
            rows.append(ss.output_index("stroke(pan.z)"))
        elif name == "suspension_stroke_z" and frame:
            rows.append(ss.output_index("stroke(frame.z)"))
        elif name in ("suspension_stroke_z", "end_stop_events"):
            rows.append(-1)
        elif name.startswith("seat_force_"):
            rows.append(ss.output_index(f"force(body.{name[-1]})"))
        else:
            base, q = name.rsplit("_", 1)
            kind = {"": "pos", "v": "vel", "a": "acc"}[q[:-1]]
            rows.append(ss.output_index(f"{kind}({'pan' if base == 'seat_pan' else 'backrest'}.{q[-1]})"))
    return rows


def _extension(settings):
    """The input extension: the seat-point motion a channel per axis
    (displacement, velocity, acceleration), the six forces held over the
    step; with end timing each force a channel of its own (the line between
    its values at both ends of the step)."""
    channels = [(0, 2, 4), (1, 3, 5)]
    forces = [("held", 6 + i) for i in range(6)]
    if settings["input_timing"] == "end":
        channels += [(6 + i,) for i in range(6)]
        forces = [(2 + i, 0) for i in range(6)]
    stepper_inputs = [(0, 0), (1, 0), (0, 1), (1, 1)] + forces
    return InputExtension(12, channels, stepper_inputs, hermite=settings["input_extension"] == "hermite5")


class CushionSeatEngine(LinearEngine):
    """The compliant seat with the occupant's contact impedance ``(Ku,
    Cu)`` on its surfaces (:meth:`ridecomfort_core.seat.SeatModel.state_space`),
    stepped exactly for the extended seat-point motion and the occupant's
    still forces, held (end timing: interpolated between both ends)."""

    def __init__(self, model, impedance, settings):
        ss = model.state_space(impedance)
        rows = _output_rows(ss, frame=False)
        self.bind(ss, _extension(settings), rows, end_timing=settings["input_timing"] == "end")
        self.step = self._step
        self._acc = [i for i, name in enumerate(_OUTPUTS) if name.startswith(("seat_pan_a", "backrest_a"))]
        self._v_prev = None  # the surfaces' velocity at the start of the last step, and its size
        self._h = None

    def _step(self, t, h, u):
        self._v_prev, self._h = self.stepper.x[4:8].copy(), h
        return self.stepper.step(t, h, u)

    def outputs(self, t, u):
        """The state space's outputs, but the surfaces' acceleration after a
        step is their mean over it, ``(v(t) - v(t - h)) / h`` from the exact
        step, not the force balance at ``t``: the light surfaces' force
        balance is a small difference of large contact forces, and with the
        occupant's force from another instant (one step apart under
        Gauss-Seidel) it was off by about 1 m/s2 on a class C road."""
        y = self.stepper.outputs(u)
        if self._v_prev is not None:
            a = (self.stepper.x[4:8] - self._v_prev) / self._h
            for i, v in zip(self._acc, a):  # pan x, z, backrest x, z: the outputs' and the state's order
                y[i] = float(v)
        return y

    def get_state(self):
        v = None if self._v_prev is None else self._v_prev.copy()
        return {"stepper": self.stepper.get_state(), "v_prev": v, "h": self._h}

    def set_state(self, state):
        v = state["v_prev"]
        self._v_prev, self._h = (None if v is None else np.array(v, dtype=float)), state["h"]
        return self.stepper.set_state(state["stepper"])


class SuspensionSeatEngine:
    """A suspension seat with end-stops (piecewise linear in its stroke),
    stepped by :class:`ridecomfort_core.seat.EndStopStepper`: exact in each
    regime for the extended seat-point motion and the held still forces,
    with the switching times located within the step. Outputs as the
    cushion's (the surfaces' acceleration after a step their mean over it);
    ``suspension_stroke_z`` and ``end_stop_events`` besides."""

    def __init__(self, model, impedance, settings):
        self.ext = _extension(settings)
        self.end_timing = settings["input_timing"] == "end"
        self.stepper = EndStopStepper(model, impedance, degree=self.ext.degree)
        self.n = model.n
        self._S = self.ext.current_map()  # stepper inputs (without preload) from the raw inputs
        self._rows = {}
        for reg, ss in self.stepper.ss.items():
            rows = _output_rows(ss, frame=True)
            C = np.array([ss.Cy[r] if r >= 0 else 0 * ss.Cy[0] for r in rows])
            D = np.array([ss.Dy[r] if r >= 0 else 0 * ss.Dy[0] for r in rows])
            self._rows[reg] = (C, D)
        self._acc = [i for i, name in enumerate(_OUTPUTS) if name.startswith(("seat_pan_a", "backrest_a"))]
        self._events = _OUTPUTS.index("end_stop_events")
        self._u_prev, self._h_prev, self._t_next = None, None, float("nan")
        self._v_prev, self._h = None, None
        self._u_end = None
        self._maps = {}  # (h, h_prev) -> the extension's maps

    def _w(self, u):
        return np.concatenate([self._S @ u, [1.0]])

    def seed(self, u):
        """End timing: ``u`` are the inputs at the start time (those set during
        initialisation), the start values of the first step."""
        if self.end_timing:
            self._u_prev = np.array(u, dtype=float)

    def step(self, t, h, u):
        if self.end_timing:
            # u: the values at t + h; the step interpolates from the last step's end values (or the seed's;
            # neither: u held)
            if self._u_prev is None:
                self._u_prev = np.array(u, dtype=float)
            h_prev = -h
        else:
            consecutive = abs(t - self._t_next) <= 1e-9 * max(1.0, abs(t))
            h_prev = self._h_prev if self.ext.hermite and consecutive and self._u_prev is not None else None
        key = (h, h_prev)
        maps = self._maps.get(key)
        if maps is None:
            if len(self._maps) > 8:
                self._maps.clear()
            maps = self._maps[key] = self.ext.maps(h, h_prev)
        W, E = maps
        if self.end_timing:  # the expansion point is the start of the step, the other point its end
            z = np.concatenate([self._u_prev, u])
        else:
            z = np.concatenate([u, self._u_prev if h_prev is not None else np.zeros_like(u)])
        Wj = [np.concatenate([Wm @ z, [1.0 if j == 0 else 0.0]]) for j, Wm in enumerate(W)]
        self._v_prev, self._h = self.stepper.x[self.n : self.n + 4].copy(), h
        self.stepper.step(h, Wj)
        self._u_end = E @ z
        self._u_prev, self._h_prev, self._t_next = np.array(u, dtype=float), h, t + h
        return u

    def extrapolate(self, u):
        return self._u_end

    def outputs(self, t, u):
        w = self._w(u)
        x = self.stepper.x
        reg = self.stepper.regime(self.stepper.stroke(x, w))
        C, D = self._rows[reg]
        y = C @ x + D @ w
        if self._v_prev is not None:
            a = (x[self.n : self.n + 4] - self._v_prev) / self._h
            y[self._acc] = a
        y[self._events] = float(self.stepper.events)
        return [float(v) for v in y]

    def get_state(self):
        def arr(a):
            return None if a is None else [float(v) for v in a]

        return {
            "x": arr(self.stepper.x),
            "events": self.stepper.events,
            "u_prev": arr(self._u_prev),
            "h_prev": self._h_prev,
            "t_next": self._t_next,
            "v_prev": arr(self._v_prev),
            "h": self._h,
            "u_end": arr(self._u_end),
        }

    def set_state(self, state):
        def arr(a):
            return None if a is None else np.array(a, dtype=float)

        self.stepper.x = arr(state["x"])
        self.stepper.events = int(state["events"])
        self._u_prev, self._h_prev, self._t_next = arr(state["u_prev"]), state["h_prev"], float(state["t_next"])
        self._v_prev, self._h, self._u_end = arr(state["v_prev"]), state["h"], arr(state["u_end"])


def _impedance(settings, resources):
    """The contact impedance of the occupant named by the seat's parameters."""
    occupant = {
        "parameter_set": settings["occupant_parameter_set"],
        "expected_total_mass": 0.0,
        "backrest_angle": settings["backrest_angle"],
        "lower_limbs": settings["occupant_lower_limbs"],
    }
    # the occupant FMU logs the parameter set's warnings; here they would be repeated
    return occupant_contact_impedance(occupant_model(occupant, resources, lambda msg: None, "separate"))


def make_engine(settings, resources, warn):
    """The engine of the preset (a function of this module: pythonfmu 0.7
    needs one, see ``VehicleEngine``)."""
    problem = input_timing_problem(settings, "input_extension", "hermite5")
    if problem is not None:
        raise ValueError(problem)
    model = seat_model_from_parameters(settings)
    impedance = _impedance(settings, resources)
    if model.params.rigid:
        return RigidSeatEngine(impedance)
    if model.params.suspended:
        return SuspensionSeatEngine(model, impedance, settings)
    return CushionSeatEngine(model, impedance, settings)


class RidecomfortSeat(AdapterSlave):
    """A seat on the vehicle's seat point carrying the occupant's seat pan and backrest."""

    author = AUTHOR
    description = (
        "Seat between the vehicle's seat point and the occupant's seat pan and backrest: rigid, a car "
        "seat's cushion or a suspension seat with end-stops; seat-point motion and occupant forces in, "
        "seat-surface motion and the force on the body out"
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.001)

    PORTS = PORTS
    ENGINE = staticmethod(make_engine)

    def ports(self):
        # the default occupant is the default parameter set shipped in this FMU's resources
        return with_default_set(PORTS, self.resources, "occupant_parameter_set")
