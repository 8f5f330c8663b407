"""Seats between the vehicle body and the passenger (numpy only).

A seat is mounted on the vehicle's seat point (its *mount*, which moves with
the body, ``x`` forward, ``z`` up, from static equilibrium) and carries the
occupant's seat pan and backrest (:class:`~ridecomfort_core.occupant.OccupantModel`
with ``supports="separate"``); the occupant's floor is the vehicle body at
the seat point. Linear, about static equilibrium (the occupant's weight
compresses the cushion statically; only the dynamic part is modelled).

Coordinates of a compliant seat (``q``, [m]): the moving surface of the seat
pan (``pan.x``, ``pan.z``) and of the backrest (``backrest.x``,
``backrest.z``), each with a mass, tied to the mount by springs and dampers.
The seat-pan cushion has a vertical and a fore-aft stiffness; the backrest
a stiffness normal to its surface and one along it, rotated by the
backrest angle exactly as the occupant's backrest contacts are
(:func:`~ridecomfort_core.occupant.rotation`, ``R K R^T``). A rigid seat has
no coordinates: seat pan and backrest are the mount.

The seat's potential energy over ``[q, mount]`` is ``1/2 [q; m]^T Kf [q; m]``
with ``Kf = [[K, K_qm], [K_mq, K_mm]]`` (:meth:`SeatModel.full_matrices`,
and likewise the damping): the force the seat exerts on the body at the
mount is ``-(K_mq q + K_mm m) - (C_mq q' + C_mm m')``, the same form as the
occupant's base forces.

Parameter sets (:data:`SEAT_PRESETS`) and where their numbers come from are
in each constant's ``source``; no measured seat was at hand, so the values
of ``cushion`` are assumptions, chosen as that text says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from types import MappingProxyType

import numpy as np

from .errors import ParameterError
from .linear import PolynomialInputStepper, StateSpace
from .occupant import rotation

__all__ = [
    "CUSHION_STIFFNESS",
    "SEAT_DOFS",
    "SEAT_PARAMETER_UNITS",
    "SEAT_PRESETS",
    "SUSPENSION_STIFFNESS",
    "EndStopStepper",
    "SeatModel",
    "SeatParameters",
    "check_seat_variables",
    "cushion_parameters",
    "occupant_contact_impedance",
    "seat_contract",
    "seat_model_from_parameters",
    "seat_parameters",
    "suspension_parameters",
]

#: coordinates of a compliant seat, in this order
SEAT_DOFS = ("pan.x", "pan.z", "backrest.x", "backrest.z")


@dataclass(frozen=True)
class SeatParameters:
    """A seat's parameters.

    Attributes
    ----------
    pan_mass : float
        Moving mass of the seat-pan surface (cushion top, trim) [kg]; 0 with
        ``backrest_mass`` 0: a rigid seat.
    backrest_mass : float
        Moving mass of the backrest surface [kg].
    cushion_stiffness_z, cushion_stiffness_x : float
        Seat-pan cushion stiffness, vertical and fore-aft, between the mount
        and the seat-pan surface [N/m].
    cushion_damping_z, cushion_damping_x : float
        The cushion's damping [N.s/m].
    backrest_stiffness_normal, backrest_stiffness_tangent : float
        Backrest stiffness normal to its surface and along it [N/m].
    backrest_damping_normal, backrest_damping_tangent : float
        The backrest's damping [N.s/m].
    frame_mass : float
        Suspended mass of a suspension seat's frame (scissor top, pan,
        backrest frame) [kg]; 0: no suspension (the cushions sit on the
        mount).
    suspension_stiffness, suspension_damping : float
        Vertical suspension spring [N/m] and damper [N.s/m] between the mount
        and the frame.
    free_travel : float
        Stroke of the frame from its static ride position to either end-stop
        [m] (the frame moves freely within +-free_travel of the mount).
    end_stop_stiffness : float
        Stiffness of each end-stop beyond the free travel [N/m] (a stiff
        spring acting on the excess stroke: the force is continuous at the
        stop, its rate jumps).
    name, source : str
        Label and where the numbers come from.
    """

    pan_mass: float = 0.0
    backrest_mass: float = 0.0
    cushion_stiffness_z: float = 0.0
    cushion_stiffness_x: float = 0.0
    cushion_damping_z: float = 0.0
    cushion_damping_x: float = 0.0
    backrest_stiffness_normal: float = 0.0
    backrest_stiffness_tangent: float = 0.0
    backrest_damping_normal: float = 0.0
    backrest_damping_tangent: float = 0.0
    frame_mass: float = 0.0
    suspension_stiffness: float = 0.0
    suspension_damping: float = 0.0
    free_travel: float = 0.0
    end_stop_stiffness: float = 0.0
    name: str = "unnamed"
    source: str = ""

    def __post_init__(self):
        problems = self.problems()
        if problems:
            raise ParameterError(f"invalid seat parameters {self.name!r}:\n  " + "\n  ".join(problems))

    @property
    def moving_mass(self) -> float:
        """Seat pan, backrest and suspension frame together [kg]: the weight
        the seat adds on its mount beyond the vehicle's own."""
        return self.pan_mass + self.backrest_mass + self.frame_mass

    @property
    def rigid(self) -> bool:
        return self.pan_mass == 0.0 and self.backrest_mass == 0.0

    def problems(self) -> list:
        """Every fault, as messages naming the field, value and what would be valid."""
        out = []
        for f in fields(self):
            if f.name in ("name", "source"):
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                out.append(f"{f.name} = {v!r}: must be a finite number >= 0 {SEAT_PARAMETER_UNITS[f.name]}")
        if out:
            return out
        if (self.pan_mass == 0) != (self.backrest_mass == 0):
            out.append(
                f"pan_mass = {self.pan_mass!r} kg and backrest_mass = {self.backrest_mass!r} kg: both 0 (a rigid "
                "seat) or both > 0 (a compliant one)"
            )
        elif not self.rigid:
            for k in (
                "cushion_stiffness_z",
                "cushion_stiffness_x",
                "backrest_stiffness_normal",
                "backrest_stiffness_tangent",
            ):
                if getattr(self, k) <= 0:
                    out.append(f"{k} = {getattr(self, k)!r} N/m: a compliant seat needs a stiffness > 0 N/m")
        if self.frame_mass > 0:
            if self.rigid:
                out.append(
                    f"frame_mass = {self.frame_mass!r} kg: a suspension seat needs cushion surfaces (pan_mass > 0)"
                )
            if self.suspension_stiffness <= 0:
                out.append(f"suspension_stiffness = {self.suspension_stiffness!r} N/m: a suspension needs a spring > 0")
            if self.free_travel <= 0:
                out.append(f"free_travel = {self.free_travel!r} m: a suspension needs a free travel > 0 m")
        return out

    @property
    def suspended(self) -> bool:
        return self.frame_mass > 0.0

    def with_updates(self, **changes) -> SeatParameters:
        return replace(self, **changes)


#: unit of every numeric field of :class:`SeatParameters`
SEAT_PARAMETER_UNITS = MappingProxyType(
    {
        f.name: (
            "kg"
            if f.name.endswith("mass")
            else "m"
            if f.name == "free_travel"
            else "N/m"
            if "stiffness" in f.name
            else "N.s/m"
        )
        for f in fields(SeatParameters)
        if f.name not in ("name", "source")
    }
)

_CUSHION_SOURCE = (
    "ASSUMPTION, no measured seat at hand. Target: the published figure that conventional (cushion-only) "
    "seats with a person on them resonate around 4 Hz and attenuate above about 6 Hz (a secondary quote of "
    "an unidentified paper, trust low; the 3.5-4.5 Hz band the tests use is our reading of 'around'; "
    "ridecomfort_analysis/data/seat_resonance_published.csv gives where it was read). The vertical cushion stiffness "
    "(43.8 kN/m) is the one at which the seat with the identified passenger on it (24 deg backrest; the set "
    "identified in its target's posture, issue 22) resonates at 4.0 Hz, seat-pan surface over floor, "
    "attenuating from 5.6 Hz: solved for, not tried (ridecomfort_analysis.seats.stiffness_for_resonance; "
    "tests/test_seat.py checks it against the shipped passenger). Until issue 22 it was 80 kN/m, chosen for "
    "the earlier passenger (fitted with backrest contacts: 3.93 Hz, attenuating from 5.3 Hz; with the "
    "refitted one 4.41 Hz and 6.29 Hz). Fore-aft cushion and backrest tangent stiffness are taken as half, "
    "the backrest normal stiffness as a third of it (assumed); every damper gives a damping ratio of 0.15 "
    "for a 50 kg load on its spring (assumed, foam); surface masses 2 kg (assumed: foam top layer and trim)."
)


def _damping(k, ratio=0.15, load=50.0):
    """Damper rate giving ``ratio`` for ``load`` [kg] on a spring ``k`` [N/m] -> [N.s/m]."""
    return 2.0 * ratio * float(np.sqrt(k * load))


_SUSPENSION_SOURCE = (
    "ASSUMPTION, no measured seat at hand: a driver's suspension seat as commonly described (a sprung "
    "frame under the cushion, a vertical spring and damper, bump stops at the ends of the stroke). Frame "
    "mass 15 kg, free travel +-40 mm about the ride position, end-stop rate 200 kN/m and damper 600 N.s/m "
    "assumed. The suspension spring (2.53 kN/m) is the one at which the seat with the identified passenger "
    "(24 deg backrest, issue 22's refit) resonates at 2.25 Hz, seat-pan surface over floor: solved for "
    "(ridecomfort_analysis.seats.stiffness_for_resonance). The design aim is a resonance near 2 Hz, which this "
    "passenger cannot reach: its feet stay on the floor, so its legs tie the frame to the seat point, and "
    "even with no spring the seat resonates at 2.07 Hz; 2.25 Hz lies between that and the top of the "
    "1.5-2.5 Hz band the tests read 'near 2 Hz' as (assumed), isolating from 3.5 Hz. Until issue 22 the spring was "
    "12 kN/m, chosen for 2.07 Hz with the earlier passenger (2.70 Hz with the refitted one). No published "
    "resonance frequency of a suspension seat was found (ridecomfort_analysis/data/seat_resonance_published.csv, "
    "which also says why an abstract's 1.13 Hz for off-road machine seats is not used). The cushion and "
    "backrest on the frame are the cushion preset's."
)

#: vertical cushion stiffness of the ``cushion`` preset [N/m] (derived for a 4.0 Hz resonance, see _CUSHION_SOURCE)
CUSHION_STIFFNESS = 43800.0
#: suspension spring of the ``suspension`` preset [N/m] (derived for a 2.25 Hz resonance, see _SUSPENSION_SOURCE)
SUSPENSION_STIFFNESS = 2530.0


def cushion_parameters(stiffness_z: float, name: str = "cushion", source: str = _CUSHION_SOURCE) -> SeatParameters:
    """The ``cushion`` preset's form for a vertical cushion stiffness.

    Parameters
    ----------
    stiffness_z : float
        Vertical seat-pan cushion stiffness [N/m]; the others follow in the
        preset's fixed ratios (fore-aft cushion and backrest tangent half of
        it, backrest normal a third), every damper for a damping ratio of
        0.15 with 50 kg on its spring, surface masses 2 kg (all assumed, see
        ``SEAT_PRESETS["cushion"].source``).
    name, source : str
        Label and provenance of the result.

    Returns
    -------
    SeatParameters
    """
    k = float(stiffness_z)
    return SeatParameters(
        pan_mass=2.0,
        backrest_mass=2.0,
        cushion_stiffness_z=k,
        cushion_stiffness_x=k / 2,
        cushion_damping_z=_damping(k),
        cushion_damping_x=_damping(k / 2),
        backrest_stiffness_normal=k / 3,
        backrest_stiffness_tangent=k / 2,
        backrest_damping_normal=_damping(k / 3),
        backrest_damping_tangent=_damping(k / 2),
        name=name,
        source=source,
    )


def suspension_parameters(
    stiffness: float, cushion: SeatParameters | None = None, source: str = _SUSPENSION_SOURCE
) -> SeatParameters:
    """The ``suspension`` preset's form for a suspension spring.

    Parameters
    ----------
    stiffness : float
        Vertical suspension spring between the seat point and the frame [N/m].
    cushion : SeatParameters, optional
        The cushion and backrest on the frame (default: the ``cushion``
        preset).
    source : str
        Provenance of the result.

    Returns
    -------
    SeatParameters
        Frame 15 kg, damper 600 N.s/m, free travel +-40 mm, end-stops
        200 kN/m (assumed, see ``SEAT_PRESETS["suspension"].source``).
    """
    return replace(
        cushion_parameters(CUSHION_STIFFNESS) if cushion is None else cushion,
        frame_mass=15.0,
        suspension_stiffness=float(stiffness),
        suspension_damping=600.0,
        free_travel=0.04,
        end_stop_stiffness=200000.0,
        name="suspension",
        source=source,
    )


#: named seats: ``rigid`` (today's behaviour: seat pan and backrest are the vehicle's seat point),
#: ``cushion`` (a car seat) and ``suspension`` (a driver's suspension seat); assumed values, see each source
SEAT_PRESETS = MappingProxyType(
    {
        "rigid": SeatParameters(name="rigid", source="seat pan and backrest move with the seat point (no seat model)"),
        "cushion": cushion_parameters(CUSHION_STIFFNESS),
        "suspension": suspension_parameters(SUSPENSION_STIFFNESS),
    }
)


def seat_parameters(preset: str = "rigid", **changes) -> SeatParameters:
    """A preset of :data:`SEAT_PRESETS` with ``changes`` (field -> value)."""
    if preset not in SEAT_PRESETS:
        raise ParameterError(f"seat preset {preset!r} is unknown; valid: {', '.join(SEAT_PRESETS)}")
    unknown = sorted(set(changes) - set(SEAT_PARAMETER_UNITS))
    if unknown:
        raise ParameterError(f"unknown seat parameter(s) {unknown}; valid: {', '.join(SEAT_PARAMETER_UNITS)}")
    return SEAT_PRESETS[preset].with_updates(**changes) if changes else SEAT_PRESETS[preset]


def seat_model_from_parameters(values) -> SeatModel:
    """The seat of a seat FMU's parameter values (name -> value; missing:
    the FMU's defaults): ``preset`` (``rigid``), every field of
    :class:`SeatParameters` (negative or missing: the preset's) and
    ``backrest_angle`` [deg] (24). The one reading of them: the seat FMU, the
    monolithic reference and the run summary use it."""
    changes = {}
    for f in SEAT_PARAMETER_UNITS:
        v = values.get(f)
        if v is not None and float(v) >= 0:
            changes[f] = float(v)
    return SeatModel(
        seat_parameters(str(values.get("preset", "rigid")), **changes),
        backrest_angle=float(values.get("backrest_angle", 24.0)),
    )


class SeatModel:
    """The assembled seat.

    Parameters
    ----------
    params : SeatParameters
    backrest_angle : float
        Backrest recline from vertical [deg] (give the occupant's).
    """

    def __init__(self, params: SeatParameters, backrest_angle: float = 24.0):
        if not isinstance(params, SeatParameters):
            raise ParameterError(f"params must be SeatParameters, got {type(params).__name__}")
        if not np.isfinite(backrest_angle) or not (-10.0 <= backrest_angle <= 60.0):
            raise ParameterError(f"backrest angle must be within -10..60 deg from vertical, got {backrest_angle!r}")
        self.params = params
        self.backrest_angle = float(backrest_angle)
        self.dof_names = () if params.rigid else SEAT_DOFS + (("frame.z",) if params.suspended else ())
        self.n = n = len(self.dof_names)
        p = params
        if p.rigid:
            self.M = np.zeros((0, 0))
            self.Kf = np.zeros((2, 2))
            self.Cf = np.zeros((2, 2))
            return
        self.M = np.diag([p.pan_mass, p.pan_mass, p.backrest_mass, p.backrest_mass] + [p.frame_mass] * (n - 4))
        R = rotation(self.backrest_angle)
        Kb = R @ np.diag([p.backrest_stiffness_normal, p.backrest_stiffness_tangent]) @ R.T
        Cb = R @ np.diag([p.backrest_damping_normal, p.backrest_damping_tangent]) @ R.T
        Kp = np.diag([p.cushion_stiffness_x, p.cushion_stiffness_z])
        Cp = np.diag([p.cushion_damping_x, p.cushion_damping_z])

        def point(*idx):  # (2, n + 2) selector of a point (x, z) from [q, mount x, z]
            S = np.zeros((2, n + 2))
            S[0, idx[0]] = S[1, idx[1]] = 1.0
            return S

        # the cushions sit on the frame (x: the mount's, the suspension is vertical) or on the mount
        anchor = point(n, 4) if p.suspended else point(n, n + 1)
        self.Kf, self.Cf = np.zeros((n + 2, n + 2)), np.zeros((n + 2, n + 2))
        for i, (Ke, Ce) in enumerate(((Kp, Cp), (Kb, Cb))):  # surface i (2 i, 2 i + 1) to the anchor
            D = point(2 * i, 2 * i + 1) - anchor
            self.Kf += D.T @ Ke @ D
            self.Cf += D.T @ Ce @ D
        if p.suspended:
            #: the suspension stroke r = frame.z - mount.z as a row over [q, mount]
            self.stroke_row = np.zeros(n + 2)
            self.stroke_row[4], self.stroke_row[n + 1] = 1.0, -1.0
            self.Kf += p.suspension_stiffness * np.outer(self.stroke_row, self.stroke_row)
            self.Cf += p.suspension_damping * np.outer(self.stroke_row, self.stroke_row)

    def surface_map(self) -> np.ndarray:
        """``(4, n + 2)``: seat-pan and backrest surface displacement
        ``(pan x, z, backrest x, z)`` from ``[q, mount x, z]``."""
        S = np.zeros((4, self.n + 2))
        if self.params.rigid:
            S[0, 0] = S[2, 0] = S[1, 1] = S[3, 1] = 1.0
        else:
            S[:, :4] = np.eye(4)
        return S

    def state_space(self, impedance=None, end_stop: int = 0) -> StateSpace:
        """State ``[q, q']`` of a compliant seat; inputs the mount's
        displacement ``mount.x, mount.z`` [m] and velocity ``v(mount.x)``,
        ``v(mount.z)`` [m/s], the forces the occupant exerts on the seat pan
        and backrest ``force(pan.x)`` ... ``force(backrest.z)`` [N] and on the
        floor ``force(floor.x)``, ``force(floor.z)`` [N] (passed through:
        the floor is the body at the mount). Outputs ``pos``, ``vel``,
        ``acc`` of each coordinate [m, m/s, m/s2], ``stroke(pan.z)`` (seat-pan
        surface minus mount, vertical [m]) and ``force(body.x)``,
        ``force(body.z)`` [N]: the force of seat and floor on the body at the
        mount.

        ``impedance``: ``None``, or ``(Ku, Cu)`` (4 x 4 each, [N/m], [N.s/m]),
        the part of the occupant's force on the surfaces that depends directly
        on their own displacement and velocity
        (:func:`occupant_contact_impedance`): the seat then carries the
        occupant's contact springs and dampers on its surfaces, and the force
        inputs ``force(pan.x)`` ... ``force(backrest.z)`` are the occupant's
        force on them *held still* (``still_force(<base>)`` of the occupant's
        state space), the part from its body's motion. Held over a step, this
        keeps the stiff, strongly damped contact inside the seat's exact step
        (what makes the seat-occupant co-simulation stable,
        ``fmus/seat/README.md``). The physics is the same for any
        ``impedance``; only what is held over a step differs.

        A suspension seat (``frame_mass > 0``) has the frame's ``frame.z``
        after the surfaces, the output ``stroke(frame.z)`` (frame minus mount
        [m]) and one more input, ``preload`` (always 1): ``end_stop`` 0 is
        the free travel; +1 (-1) the upper (lower) end-stop engaged, which
        adds its stiffness on the stroke beyond ``+free_travel``
        (``-free_travel``) and, through ``preload``, the constant part of its
        force. Piecewise linear: :class:`EndStopStepper` steps it."""
        if self.params.rigid:
            raise ParameterError("a rigid seat has no state: its surfaces are the mount (surface_map)")
        n = self.n
        Kf = self.Kf.copy()
        g = np.zeros(n + 2)  # constant generalised force of an engaged end-stop over [q, mount]
        if end_stop not in (-1, 0, 1) or (end_stop and not self.params.suspended):
            raise ParameterError(f"end_stop must be -1, 0 or 1 (1 and -1 for a suspension seat), got {end_stop!r}")
        if end_stop:
            ke, d = self.params.end_stop_stiffness, self.params.free_travel
            Kf += ke * np.outer(self.stroke_row, self.stroke_row)
            g = end_stop * ke * d * self.stroke_row  # -ke Sr^T (r - s d) = -ke Sr^T Sr [q; m] + s ke d Sr^T
        n_in = 10 + (1 if self.params.suspended else 0)
        K, Kqm, Kmq, Kmm = Kf[:n, :n], Kf[:n, n:], Kf[n:, :n], Kf[n:, n:]
        C, Cqm, Cmq, Cmm = self.Cf[:n, :n], self.Cf[:n, n:], self.Cf[n:, :n], self.Cf[n:, n:]
        Minv = np.linalg.inv(self.M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ K
        A[n:, n:] = -Minv @ C
        if impedance is not None:
            Ku, Cu = (np.asarray(m, dtype=float) for m in impedance)
            if Ku.shape != (4, 4) or Cu.shape != (4, 4):
                raise ParameterError(f"impedance must be two 4 x 4 matrices, got {Ku.shape} and {Cu.shape}")
            A[n:, :4] += Minv[:, :4] @ Ku  # on the surfaces (the first four coordinates) only
            A[n:, n : n + 4] += Minv[:, :4] @ Cu
        B = np.zeros((2 * n, n_in))
        B[n:, 0:2] = -Minv @ Kqm
        B[n:, 2:4] = -Minv @ Cqm
        B[n:, 4:8] = Minv[:, :4]  # the occupant's forces act on the surfaces
        if n_in > 10:
            B[n:, 10] = Minv @ g[:n]
        rows_C, rows_D, names = [], [], []
        for i, d in enumerate(self.dof_names):
            rows_C.append(np.eye(2 * n)[i])
            rows_D.append(np.zeros(n_in))
            names.append(f"pos({d})")
        for i, d in enumerate(self.dof_names):
            rows_C.append(np.eye(2 * n)[n + i])
            rows_D.append(np.zeros(n_in))
            names.append(f"vel({d})")
        for i, d in enumerate(self.dof_names):
            rows_C.append(A[n + i])
            rows_D.append(B[n + i])
            names.append(f"acc({d})")
        stroke = np.zeros(n_in)
        stroke[1] = -1.0
        rows_C.append(np.eye(2 * n)[1])
        rows_D.append(stroke)
        names.append("stroke(pan.z)")
        if self.params.suspended:
            rows_C.append(np.eye(2 * n)[4])
            rows_D.append(stroke)
            names.append("stroke(frame.z)")
        for r, ax in enumerate("xz"):
            d = np.zeros(n_in)
            d[0:2] = -Kmm[r]
            d[2:4] = -Cmm[r]
            d[8 + r] = 1.0
            if n_in > 10:
                d[10] = g[n + r]
            rows_C.append(np.concatenate([-Kmq[r], -Cmq[r]]))
            rows_D.append(d)
            names.append(f"force(body.{ax})")
        inputs = (
            "mount.x",
            "mount.z",
            "v(mount.x)",
            "v(mount.z)",
            "force(pan.x)",
            "force(pan.z)",
            "force(backrest.x)",
            "force(backrest.z)",
            "force(floor.x)",
            "force(floor.z)",
        ) + (("preload",) if n_in > 10 else ())
        return StateSpace(A, B, np.array(rows_C), np.array(rows_D), inputs, tuple(names))


def occupant_contact_impedance(occupant) -> tuple:
    """``(Ku, Cu)``: the force an occupant on separate supports
    (:class:`~ridecomfort_core.occupant.OccupantModel`) exerts on the seat-pan
    and backrest surfaces per unit of their own displacement [N/m] and
    velocity [N.s/m], with its body held still: the direct-feedthrough block
    of :meth:`~ridecomfort_core.occupant.OccupantModel.base_force_matrices`
    over ``(pan.x, pan.z, backrest.x, backrest.z)`` (the order of
    :data:`SEAT_DOFS`)."""
    F = occupant.base_force_matrices()
    idx = [occupant.base_names.index(b) for b in ("seat_pan.x", "seat_pan.z", "backrest.x", "backrest.z")]
    return F.u[np.ix_(idx, idx)].copy(), F.uv[np.ix_(idx, idx)].copy()


def _shift(W, tau):
    """Derivative coefficients of ``w(t0 + tau + s) = sum_j W'_j s^j / j!``
    from those about ``t0``: the Taylor shift of a polynomial."""
    return [sum(W[i] * (tau ** (i - j) / math.factorial(i - j)) for i in range(j, len(W))) for j in range(len(W))]


def _value_at(W, tau):
    """``w(t0 + tau)`` of the polynomial with derivative coefficients ``W`` about ``t0``."""
    return sum(W[i] * (tau**i / math.factorial(i)) for i in range(len(W)))


class EndStopStepper:
    """Exact stepping of a suspension seat (:class:`SeatModel` with
    ``frame_mass > 0``), which is piecewise linear in its stroke ``r`` (frame
    minus mount): free within ``+-free_travel``, an end-stop spring beyond.

    :meth:`step` takes the inputs of :meth:`SeatModel.state_space` as a
    polynomial over the step (derivative coefficients ``W_j`` at its start,
    ``preload`` included, as for
    :class:`~ridecomfort_core.linear.PolynomialInputStepper`) and advances in
    the regime at the start of the step, exactly. It looks for a change of
    regime at ``checks`` equally spaced times of the rest of the step (the
    exact solution there; skipped when the stroke at both ends of the step
    is within half the free travel: coming to a stop and back within the
    step would need a stroke rate above ``free_travel / h``); at the first
    one it brackets the crossing of the
    stop by bisection to ``time_tol`` [s], takes the state at the end of the
    bracket (already in the new regime), re-expands the input polynomial
    about that time and goes on in the new regime. The end-stop force is
    continuous in ``r`` (only its rate jumps), so an error ``dt`` in the
    switching time changes the state by ``O(ke dt^2 |r'| / m)``: at
    ``time_tol`` = 1e-10 s nothing measurable. Not seen: an excursion into
    a stop and back out between two checks (shorter than ``h / checks``;
    an end-stop contact of the shipped preset lasts about 25 ms).
    ``events`` counts the switches."""

    def __init__(self, model: SeatModel, impedance=None, degree: int = 2, checks: int = 8, time_tol: float = 1e-10):
        if not model.params.suspended:
            raise ParameterError("an EndStopStepper needs a suspension seat (frame_mass > 0)")
        self.model = model
        self.ss = {s: model.state_space(impedance, end_stop=s) for s in (-1, 0, 1)}
        self.degree = int(degree)
        self.checks = int(checks)
        self.time_tol = float(time_tol)
        self.n = model.n
        self.x = np.zeros(2 * model.n)
        self.events = 0
        self._frame = model.dof_names.index("frame.z")
        self._cache = {}

    def stroke(self, x, w) -> float:
        """Frame minus mount [m] for state ``x`` and inputs ``w``."""
        return float(x[self._frame] - w[1])

    def regime(self, r: float) -> int:
        d = self.model.params.free_travel
        return 1 if r > d else -1 if r < -d else 0

    def _propagate(self, s, tau, x, W):
        key = (s, tau)
        st = self._cache.get(key)
        if st is None:
            st = PolynomialInputStepper(self.ss[s], tau, degree=self.degree)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = st
        return st.Phi @ x + sum(G @ w for G, w in zip(st.Gammas, W))

    def step(self, h: float, W) -> np.ndarray:
        W = [np.asarray(w, dtype=float) for w in W]
        x = self.x
        t0 = 0.0
        while True:
            rest = h - t0
            r0 = self.stroke(x, W[0])
            s = self.regime(r0)
            xe = self._propagate(s, rest, x, W)
            re = self.stroke(xe, _value_at(W, rest))
            if s == 0 and max(abs(r0), abs(re)) < 0.5 * self.model.params.free_travel:
                # far from both stops at both ends: reaching one and coming back within the step would need
                # a stroke rate above free_travel / h (40 m/s for the preset at 1 ms)
                self.x = xe
                return self.x
            prev, hit = 0.0, None
            for i in range(1, self.checks + 1):
                tau = rest if i == self.checks else rest * i / self.checks
                xi = self._propagate(s, tau, x, W)
                if self.regime(self.stroke(xi, _value_at(W, tau))) != s:
                    hit = (prev, tau)
                    break
                prev = tau
            if hit is None:
                self.x = xi
                return self.x
            a, b = hit
            while b - a > self.time_tol:
                mid = 0.5 * (a + b)
                if self.regime(self.stroke(self._propagate(s, mid, x, W), _value_at(W, mid))) != s:
                    b = mid
                else:
                    a = mid
            x = self._propagate(s, b, x, W)
            W = _shift(W, b)
            t0 += b
            self.events += 1
            if rest - b <= self.time_tol:
                self.x = x
                return self.x


# --- the seat FMU contract ------------------------------------------------------------------------

_AXES = (("x", "fore-aft"), ("z", "vertical"))
_MOTION = (("", "m", "displacement"), ("v", "m/s", "velocity"), ("a", "m/s2", "acceleration"))


def seat_contract() -> dict:
    """The variables a seat FMU must have for the standard links (name ->
    ``(causality, unit, meaning)``): the seat point's motion in (the
    vehicle's outputs of the same names), the occupant's forces on seat pan
    and backrest held still and on the floor in (the occupant's outputs of
    the same names, ``occupant_supports.fmu``), the surfaces' motion out
    (the occupant's separate-support inputs) and the force on the body out
    (the vehicle's seat-force inputs). Values from static equilibrium,
    vehicle axes, SI units."""
    out = {}
    for q, unit, what in _MOTION:
        for ax, word in _AXES:
            out[f"seat_{q}{ax}"] = ("input", unit, f"{word} {what} of the seat point (the seat's mount)")
    for base in ("seat_pan", "backrest"):
        for ax, word in _AXES:
            out[f"still_force_{base}_{ax}"] = (
                "input",
                "N",
                f"{word} force the occupant would exert on the {base.replace('_', ' ')} were it held still",
            )
    for ax, word in _AXES:
        out[f"force_floor_{ax}"] = ("input", "N", f"{word} force the occupant exerts on the floor")
    for base in ("seat_pan", "backrest"):
        for q, unit, what in _MOTION:
            for ax, word in _AXES:
                out[f"{base}_{q}{ax}"] = ("output", unit, f"{word} {what} of the {base.replace('_', ' ')} surface")
    for ax, word in _AXES:
        out[f"seat_force_{ax}"] = (
            "output",
            "N",
            f"{word} force of seat and occupant's feet on the body at the seat point",
        )
    return out


def check_seat_variables(variables) -> list:
    """Every way ``variables`` (name -> ``(causality, unit)``) falls short of
    :func:`seat_contract`, as messages."""
    problems = []
    for name, (causality, unit, meaning) in seat_contract().items():
        got = variables.get(name)
        if got is None:
            problems.append(f"missing required {causality} {name!r} [{unit}]: {meaning}")
            continue
        if got[0] != causality:
            problems.append(f"{name!r} has causality {got[0]!r}, the seat contract requires {causality!r}")
        if (got[1] or "") != unit:
            problems.append(f"{name!r} has unit {got[1] or '(none)'!r}, the seat contract requires {unit!r}")
    return problems
