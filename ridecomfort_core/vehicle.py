"""Vehicle ride models: the 7-DOF full car and a 2-DOF quarter car.

Both are linear, about static equilibrium, and share one assembly
(:class:`VehicleModel`): bodies and wheels joined by suspension springs and
dampers, wheels on the road through tyre springs and dampers, and a seat
point on the body where the occupant's force acts.

Conventions (SI; ``x`` forward, ``y`` left, ``z`` up, right-handed)
-------------------------------------------------------------------
Full car, ``q = [z_b, theta, phi, z_fl, z_fr, z_rl, z_rr]``:

* ``z_b`` body heave at the centre of gravity (CG) [m], up positive;
* ``theta`` pitch about ``+y`` [rad]: positive LOWERS the nose. A body point
  at ``(x, y, h)`` from the CG moves vertically by ``z_b - x theta + y phi``
  and fore-aft by ``+h theta``;
* ``phi`` roll about ``+x`` [rad]: positive lowers the RIGHT side
  (``y < 0``) and lifts the left;
* ``z_fl .. z_rr`` wheel (unsprung-mass) displacements [m], up positive.

Wheels: ``fl`` at ``(a, +t_f/2)``, ``fr`` at ``(a, -t_f/2)``, ``rl`` at
``(-b, +t_r/2)``, ``rr`` at ``(-b, -t_r/2)``.

Equations of motion::

    M q'' + C q' + K q = K_road zr + C_road vr + T^T F_seat

with ``zr``, ``vr`` the road elevation [m] and rate [m/s] under each wheel
(order fl, fr, rl, rr), ``T`` (2 x n) the seat map ``[x_seat, z_seat] = T q``
and ``F_seat = [Fx, Fz]`` [N] the force the occupant exerts ON the body at
the seat point (dynamic part, from static equilibrium). The body has no
surge DOF: ``Fx`` acts only through the pitch moment ``h_seat Fx``.

Derived quantities (state-space outputs):

* suspension travel ``d_i = (z_b - x_i theta + y_i phi) - z_i`` [m],
  positive in extension (rebound);
* dynamic tyre force ``F_i = k_t (zr_i - z_i) + c_t (vr_i - v_i)`` [N],
  positive in compression (road pushing the wheel up). The linear model
  does not detect tyre lift-off (``F_i`` below minus the static wheel load);
  :meth:`VehicleModel.tyre_contacts` and :mod:`ridecomfort_core.tyre` make
  the tyre unilateral (the built-in vehicle FMUs' default).

The quarter car has ``q = [z_b, z_fl]``, one wheel ``fl``, seat at the
body mass: ``seat_z = z_b`` and ``seat_x = 0`` always (``Fx`` does nothing).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from types import MappingProxyType

import numpy as np

from .errors import ParameterError
from .linear import SecondOrderSystem, StateSpace, frequency_response

__all__ = [
    "BUILTIN_VEHICLES",
    "CONTRACT_WHEELS",
    "FMU_PARAMETER_NAMES",
    "FOUR_SEAT_POINTS",
    "FOUR_SEAT_ROLES",
    "FULL_CAR_PARAMETER_SETS",
    "GRAVITY",
    "SEAT_OUTPUTS",
    "SET_A",
    "SET_B",
    "SET_C",
    "FullCar",
    "FullCarParameters",
    "FullCarSeats",
    "HalfCar",
    "HalfCarParameters",
    "QuarterCar",
    "QuarterCarParameters",
    "VehicleModel",
    "check_vehicle_variables",
    "contract_seats",
    "contract_wheels",
    "full_car_parameters",
    "seat_suffixes",
    "tyre_lift_off",
    "vehicle_contract",
    "vehicle_from_parameters",
    "vehicle_input_names",
    "vehicle_optional_outputs",
    "vehicle_static_loads",
]

GRAVITY = 9.81  # [m/s2] as used by the SET_A source (16975 N / 9.81)

#: seat-point outputs every vehicle model (and a third-party vehicle FMU) provides
SEAT_OUTPUTS = ("seat_x", "seat_z", "seat_vx", "seat_vz", "seat_ax", "seat_az")


def _problems_numbers(obj, positive=(), nonnegative=(), finite=()):
    probs = []
    for f in fields(obj):
        if f.name in ("name", "source"):
            continue
        v = getattr(obj, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
            probs.append(f"{f.name} must be a finite number, got {v!r}")
            continue
        if f.name in positive and not v > 0:
            probs.append(f"{f.name} must be > 0 [{_UNITS.get(f.name, '')}], got {v!r}")
        elif f.name in nonnegative and not v >= 0:
            probs.append(f"{f.name} must be >= 0 [{_UNITS.get(f.name, '')}], got {v!r}")
    return probs


_UNITS = {
    "sprung_mass": "kg",
    "pitch_inertia": "kg.m2",
    "roll_inertia": "kg.m2",
    "unsprung_mass_front": "kg",
    "unsprung_mass_rear": "kg",
    "unsprung_mass": "kg",
    "suspension_stiffness_front": "N/m",
    "suspension_stiffness_rear": "N/m",
    "suspension_stiffness": "N/m",
    "suspension_damping_front": "N.s/m",
    "suspension_damping_rear": "N.s/m",
    "suspension_damping": "N.s/m",
    "tyre_stiffness_front": "N/m",
    "tyre_stiffness_rear": "N/m",
    "tyre_stiffness": "N/m",
    "tyre_damping_front": "N.s/m",
    "tyre_damping_rear": "N.s/m",
    "tyre_damping": "N.s/m",
    "cg_to_front_axle": "m",
    "cg_to_rear_axle": "m",
    "front_track": "m",
    "rear_track": "m",
    "antiroll_stiffness_front": "N.m/rad",
    "antiroll_stiffness_rear": "N.m/rad",
    "seat_x": "m",
    "seat_y": "m",
    "seat_h": "m",
}


@dataclass(frozen=True)
class FullCarParameters:
    """Parameters of the 7-DOF full car, SI, per wheel where a corner
    quantity is meant (left and right of an axle are equal).

    Parameters
    ----------
    sprung_mass : float
        Body mass [kg].
    pitch_inertia, roll_inertia : float
        Body inertias about the CG, ``Iyy`` and ``Ixx`` [kg.m2].
    unsprung_mass_front, unsprung_mass_rear : float
        Mass of one wheel assembly [kg].
    suspension_stiffness_front, suspension_stiffness_rear : float
        One corner's suspension spring rate at the wheel [N/m].
    suspension_damping_front, suspension_damping_rear : float
        One corner's damper rate at the wheel [N.s/m].
    tyre_stiffness_front, tyre_stiffness_rear : float
        One tyre's vertical stiffness [N/m].
    tyre_damping_front, tyre_damping_rear : float
        One tyre's vertical damping [N.s/m] (>= 0).
    cg_to_front_axle, cg_to_rear_axle : float
        ``a`` and ``b``: horizontal distance from the CG to each axle [m].
    front_track, rear_track : float
        Track widths [m]; wheels at ``y = +-track/2`` (CG on the centreline).
    antiroll_stiffness_front, antiroll_stiffness_rear : float
        Anti-roll bar rate [N.m/rad] about the roll of the body relative to
        the axle (``(d_left - d_right) / track``); 0 = none.
    seat_x, seat_y, seat_h : float
        Seat point (where the occupant's force acts and whose motion drives
        the occupant) from the CG: forward, left and up [m].
    name, source : str
        Label and provenance.
    """

    sprung_mass: float
    pitch_inertia: float
    roll_inertia: float
    unsprung_mass_front: float
    unsprung_mass_rear: float
    suspension_stiffness_front: float
    suspension_stiffness_rear: float
    suspension_damping_front: float
    suspension_damping_rear: float
    tyre_stiffness_front: float
    tyre_stiffness_rear: float
    tyre_damping_front: float
    tyre_damping_rear: float
    cg_to_front_axle: float
    cg_to_rear_axle: float
    front_track: float
    rear_track: float
    antiroll_stiffness_front: float = 0.0
    antiroll_stiffness_rear: float = 0.0
    seat_x: float = -0.10
    seat_y: float = -0.37
    seat_h: float = 0.10
    name: str = "custom"
    source: str = ""

    def __post_init__(self):
        probs = self.problems()
        if probs:
            raise ParameterError(f"full-car parameters {self.name!r}: " + "; ".join(probs))

    def problems(self) -> list:
        positive = {
            "sprung_mass",
            "pitch_inertia",
            "roll_inertia",
            "unsprung_mass_front",
            "unsprung_mass_rear",
            "suspension_stiffness_front",
            "suspension_stiffness_rear",
            "tyre_stiffness_front",
            "tyre_stiffness_rear",
            "cg_to_front_axle",
            "cg_to_rear_axle",
            "front_track",
            "rear_track",
        }
        nonneg = {
            "suspension_damping_front",
            "suspension_damping_rear",
            "tyre_damping_front",
            "tyre_damping_rear",
            "antiroll_stiffness_front",
            "antiroll_stiffness_rear",
        }
        return _problems_numbers(self, positive, nonneg)

    @property
    def wheelbase(self) -> float:
        """``a + b`` [m]."""
        return self.cg_to_front_axle + self.cg_to_rear_axle

    @property
    def total_mass(self) -> float:
        """Sprung plus four unsprung masses [kg]."""
        return self.sprung_mass + 2 * (self.unsprung_mass_front + self.unsprung_mass_rear)

    def with_updates(self, **changes) -> FullCarParameters:
        """A copy with some fields changed (validated)."""
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ParameterError(
                f"unknown full-car parameter(s) {', '.join(unknown)}; valid: {', '.join(f.name for f in fields(self))}"
            )
        return replace(self, **changes)


@dataclass(frozen=True)
class QuarterCarParameters:
    """Parameters of the 2-DOF quarter car, SI.

    Parameters
    ----------
    sprung_mass : float
        Body mass carried by the corner [kg].
    unsprung_mass : float
        Wheel assembly mass [kg].
    suspension_stiffness, suspension_damping : float
        [N/m], [N.s/m].
    tyre_stiffness, tyre_damping : float
        [N/m], [N.s/m].
    """

    sprung_mass: float
    unsprung_mass: float
    suspension_stiffness: float
    suspension_damping: float
    tyre_stiffness: float
    tyre_damping: float = 0.0
    name: str = "custom"
    source: str = ""

    def __post_init__(self):
        probs = self.problems()
        if probs:
            raise ParameterError(f"quarter-car parameters {self.name!r}: " + "; ".join(probs))

    def problems(self) -> list:
        return _problems_numbers(
            self,
            {"sprung_mass", "unsprung_mass", "suspension_stiffness", "tyre_stiffness"},
            {"suspension_damping", "tyre_damping"},
        )

    @classmethod
    def from_full_car(cls, params: FullCarParameters, axle: str = "front") -> QuarterCarParameters:
        """One corner of a full car: the sprung mass is a QUARTER of the full
        car's sprung mass (the usual quarter-car convention; the static load
        share of a front corner, ``m_s b / (2 (a + b))``, would be larger for
        SET_A), wheel, suspension and tyre from the chosen axle."""
        if axle not in ("front", "rear"):
            raise ParameterError(f"axle {axle!r} unknown; valid: front, rear")
        return cls(
            sprung_mass=params.sprung_mass / 4.0,
            unsprung_mass=getattr(params, f"unsprung_mass_{axle}"),
            suspension_stiffness=getattr(params, f"suspension_stiffness_{axle}"),
            suspension_damping=getattr(params, f"suspension_damping_{axle}"),
            tyre_stiffness=getattr(params, f"tyre_stiffness_{axle}"),
            tyre_damping=getattr(params, f"tyre_damping_{axle}"),
            name=f"{params.name} {axle} quarter",
            source=f"{axle} corner of {params.name}; sprung mass = sprung_mass / 4",
        )

    def with_updates(self, **changes) -> QuarterCarParameters:
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ParameterError(
                f"unknown quarter-car parameter(s) {', '.join(unknown)}; valid: {', '.join(f.name for f in fields(self))}"
            )
        return replace(self, **changes)


@dataclass(frozen=True)
class HalfCarParameters:
    """Parameters of the 4-DOF half car (pitch plane: body heave and pitch,
    a front and a rear axle), SI. Each axle stands for both wheels of a full
    car's axle: its masses and rates are the sums over the two corners.

    Parameters
    ----------
    sprung_mass : float
        Body mass [kg].
    pitch_inertia : float
        Body pitch inertia about the CG [kg.m2].
    unsprung_mass_front, unsprung_mass_rear : float
        Mass of the front / rear axle's two wheel assemblies [kg].
    suspension_stiffness_front, suspension_stiffness_rear : float
        Spring rate of the axle (both corners) at the wheels [N/m].
    suspension_damping_front, suspension_damping_rear : float
        Damper rate of the axle [N.s/m].
    tyre_stiffness_front, tyre_stiffness_rear : float
        Vertical stiffness of the axle's two tyres [N/m].
    tyre_damping_front, tyre_damping_rear : float
        [N.s/m].
    cg_to_front_axle, cg_to_rear_axle : float
        Horizontal distances from the CG [m].
    seat_x, seat_h : float
        Seat point forward of and above the CG [m] (in the plane of symmetry).
    """

    sprung_mass: float
    pitch_inertia: float
    unsprung_mass_front: float
    unsprung_mass_rear: float
    suspension_stiffness_front: float
    suspension_stiffness_rear: float
    suspension_damping_front: float
    suspension_damping_rear: float
    tyre_stiffness_front: float
    tyre_stiffness_rear: float
    tyre_damping_front: float
    tyre_damping_rear: float
    cg_to_front_axle: float
    cg_to_rear_axle: float
    seat_x: float
    seat_h: float
    name: str = "custom"
    source: str = ""

    def __post_init__(self):
        probs = self.problems()
        if probs:
            raise ParameterError(f"half-car parameters {self.name!r}: " + "; ".join(probs))

    def problems(self) -> list:
        positive = {f.name for f in fields(self)} - {
            "name",
            "source",
            "suspension_damping_front",
            "suspension_damping_rear",
            "tyre_damping_front",
            "tyre_damping_rear",
            "seat_x",
            "seat_h",
        }
        nonneg = {"suspension_damping_front", "suspension_damping_rear", "tyre_damping_front", "tyre_damping_rear"}
        return _problems_numbers(self, positive, nonneg)

    @classmethod
    def from_full_car(cls, params: FullCarParameters) -> HalfCarParameters:
        """The pitch-plane half of a full car: per axle the two corners' masses
        and rates added, the seat moved into the plane of symmetry (its
        lateral offset dropped). For a road the same under the left and the
        right wheels and a seat on the centre line, the full car's heave,
        pitch and seat motion are exactly this half car's."""
        out = {"sprung_mass": params.sprung_mass, "pitch_inertia": params.pitch_inertia}
        for axle in ("front", "rear"):
            for q in ("unsprung_mass", "suspension_stiffness", "suspension_damping", "tyre_stiffness", "tyre_damping"):
                out[f"{q}_{axle}"] = 2.0 * getattr(params, f"{q}_{axle}")
        return cls(
            **out,
            cg_to_front_axle=params.cg_to_front_axle,
            cg_to_rear_axle=params.cg_to_rear_axle,
            seat_x=params.seat_x,
            seat_h=params.seat_h,
            name=f"{params.name} half",
            source=f"pitch-plane half of {params.name}: two corners per axle added, seat on the centre line",
        )


# --- named parameter sets (ridecomfort_analysis/data/full_car_7dof_parameter_sets.csv) ---------

_CSV = "full_car_7dof_parameter_sets.csv (ridecomfort_analysis/data, copied from the project's reference data)"

#: SET_A, the default: sample full-car model of B. P. Minaker, *Fundamentals of
#: Vehicle Dynamics and Modelling* (Wiley 2019), public repository
#: BPMinaker/EoM_samples, ``models/input_ex_full_car.jl``; sprung mass
#: 16975 N / 9.81 m/s2. No tyre damping given (0). Confidence high (CSV).
#: The seat point is the project's choice (see docs/vehicle.md): front
#: passenger of a left-hand-drive car, 0.10 m behind, 0.37 m right of and
#: 0.10 m above the CG.
SET_A = FullCarParameters(
    sprung_mass=16975.0 / GRAVITY,  # 1730.38 kg
    pitch_inertia=3267.0,
    roll_inertia=818.0,
    unsprung_mass_front=35.0,
    unsprung_mass_rear=30.0,
    suspension_stiffness_front=17000.0,
    suspension_stiffness_rear=19000.0,
    suspension_damping_front=1000.0,
    suspension_damping_rear=1200.0,
    tyre_stiffness_front=180000.0,
    tyre_stiffness_rear=180000.0,
    tyre_damping_front=0.0,
    tyre_damping_rear=0.0,
    cg_to_front_axle=1.189,
    cg_to_rear_axle=1.696,
    front_track=1.595,
    rear_track=1.631,
    name="SET_A",
    source=f"Minaker 2019, EoM_samples input_ex_full_car.jl, via {_CSV}; seat point chosen by the project",
)

#: SET_B: Jazar, *Vehicle Dynamics: Theory and Application*, worked example,
#: as transcribed in a public MATLAB script (confidence medium, CSV). The
#: source's asymmetric half tracks (left 0.70 m, right 0.75 m) are
#: represented by their sum (1.45 m) centred on the CG.
SET_B = FullCarParameters(
    sprung_mass=840.0,
    pitch_inertia=1100.0,
    roll_inertia=820.0,
    unsprung_mass_front=53.0,
    unsprung_mass_rear=76.0,
    suspension_stiffness_front=10000.0,
    suspension_stiffness_rear=13000.0,
    suspension_damping_front=5000.0,
    suspension_damping_rear=5000.0,
    tyre_stiffness_front=200000.0,
    tyre_stiffness_rear=200000.0,
    tyre_damping_front=0.0,
    tyre_damping_rear=0.0,
    cg_to_front_axle=1.4,
    cg_to_rear_axle=1.47,
    front_track=1.45,
    rear_track=1.45,
    antiroll_stiffness_front=10000.0,
    antiroll_stiffness_rear=0.0,
    name="SET_B",
    source=f"Jazar worked example via {_CSV} (anti-roll bar assigned to the front axle by the project)",
)

#: SET_C: "Ikenaga et al. (ACC 2000)"-type set; sprung mass, Ixx, a, b and
#: tracks NOT verified (confidence low, CSV).
SET_C = FullCarParameters(
    sprung_mass=1460.0,
    pitch_inertia=2460.0,
    roll_inertia=460.0,
    unsprung_mass_front=40.0,
    unsprung_mass_rear=35.5,
    suspension_stiffness_front=19960.0,
    suspension_stiffness_rear=17500.0,
    suspension_damping_front=1290.0,
    suspension_damping_rear=1620.0,
    tyre_stiffness_front=175500.0,
    tyre_stiffness_rear=175500.0,
    tyre_damping_front=0.0,
    tyre_damping_rear=0.0,
    cg_to_front_axle=1.011,
    cg_to_rear_axle=1.803,
    front_track=1.522,
    rear_track=1.522,
    name="SET_C",
    source=f"Ikenaga-type set via {_CSV}; ms, Ixx, a, b, tracks unverified",
)

FULL_CAR_PARAMETER_SETS = MappingProxyType({"SET_A": SET_A, "SET_B": SET_B, "SET_C": SET_C})


def full_car_parameters(name: str = "SET_A", **changes) -> FullCarParameters:
    """A named set (``SET_A``, ``SET_B``, ``SET_C``), optionally with fields
    changed, e.g. ``full_car_parameters("SET_A", seat_x=0.3)``."""
    if name not in FULL_CAR_PARAMETER_SETS:
        raise ParameterError(f"vehicle parameter set {name!r} unknown; valid: {', '.join(FULL_CAR_PARAMETER_SETS)}")
    p = FULL_CAR_PARAMETER_SETS[name]
    return p.with_updates(**changes) if changes else p


def _fmu_parameter_names(cls) -> MappingProxyType:
    """Model parameter field -> FMU parameter name: the field's own name,
    but ``seat_position_<x|y|h>`` for the seat position (``seat_x`` is also
    the seat-motion output)."""
    return MappingProxyType(
        {
            f.name: (f"seat_position_{f.name[5:]}" if f.name.startswith("seat_") else f.name)
            for f in fields(cls)
            if f.name not in ("name", "source")
        }
    )


#: the four seat points of ``full_car_4seats`` (``FullCarSeats``), ``(x, y, h)`` forward, left and up
#: of the CG [m]. Estimates, not measured data (the sources give no seat positions, docs/vehicle.md):
#: 2, the front passenger of a left-hand-drive car, is the single-seat car's default seat point; 1, the
#: driver, is its mirror image on the left; 3 and 4, rear left and rear right, are 0.85 m behind the
#: front row (an assumed front-to-rear H-point distance of a mid-size saloon) at the same lateral
#: offsets and height.
FOUR_SEAT_POINTS = (
    (-0.10, 0.37, 0.10),
    (-0.10, -0.37, 0.10),
    (-0.95, 0.37, 0.10),
    (-0.95, -0.37, 0.10),
)
#: the seat points' roles, in order
FOUR_SEAT_ROLES = ("driver (front left)", "front passenger (front right)", "rear left", "rear right")


def _seats_parameter_names() -> MappingProxyType:
    """The four-seat car's FMU parameters: the full car's without its seat
    point, then ``seat_position_<x|y|h>_<k>`` for seat points 1..4."""
    names = {f: n for f, n in _fmu_parameter_names(FullCarParameters).items() if not f.startswith("seat_")}
    for k in range(1, len(FOUR_SEAT_POINTS) + 1):
        for q in "xyh":
            names[f"seat_{q}_{k}"] = f"seat_position_{q}_{k}"
    return MappingProxyType(names)


#: unit and description of each body parameter of the full car (``FullCarParameters`` without its
#: seat point), as both full-car FMUs declare them
FULL_CAR_PARAMETER_TEXT = MappingProxyType(
    {
        "sprung_mass": ("kg", "body (sprung) mass"),
        "pitch_inertia": ("kg.m2", "body pitch inertia about the CG (Iyy)"),
        "roll_inertia": ("kg.m2", "body roll inertia about the CG (Ixx)"),
        "unsprung_mass_front": ("kg", "mass of one front wheel assembly"),
        "unsprung_mass_rear": ("kg", "mass of one rear wheel assembly"),
        "suspension_stiffness_front": ("N/m", "front suspension spring rate at the wheel, per corner"),
        "suspension_stiffness_rear": ("N/m", "rear suspension spring rate at the wheel, per corner"),
        "suspension_damping_front": ("N.s/m", "front damper rate at the wheel, per corner"),
        "suspension_damping_rear": ("N.s/m", "rear damper rate at the wheel, per corner"),
        "tyre_stiffness_front": ("N/m", "front tyre vertical stiffness"),
        "tyre_stiffness_rear": ("N/m", "rear tyre vertical stiffness"),
        "tyre_damping_front": ("N.s/m", "front tyre vertical damping"),
        "tyre_damping_rear": ("N.s/m", "rear tyre vertical damping"),
        "cg_to_front_axle": ("m", "horizontal distance from the CG to the front axle (a)"),
        "cg_to_rear_axle": ("m", "horizontal distance from the CG to the rear axle (b)"),
        "front_track": ("m", "front track width"),
        "rear_track": ("m", "rear track width"),
        "antiroll_stiffness_front": ("N.m/rad", "front anti-roll bar rate (0 = none)"),
        "antiroll_stiffness_rear": ("N.m/rad", "rear anti-roll bar rate (0 = none)"),
    }
)

#: the FMU parameter names of each built-in vehicle model (``field -> FMU name``)
FMU_PARAMETER_NAMES = MappingProxyType(
    {
        "full_car": _fmu_parameter_names(FullCarParameters),
        "full_car_4seats": _seats_parameter_names(),
        "half_car": _fmu_parameter_names(HalfCarParameters),
        "quarter_car": _fmu_parameter_names(QuarterCarParameters),
    }
)
#: the built-in vehicle models, by the name of their FMU
BUILTIN_VEHICLES = tuple(FMU_PARAMETER_NAMES)


def vehicle_from_parameters(kind: str, values) -> VehicleModel:
    """The built-in vehicle ``kind`` (one of :data:`BUILTIN_VEHICLES`) for
    FMU parameter values ``values`` (a mapping by FMU parameter name, as the
    vehicle FMU holds them): one mapping for the FMU and the monolithic
    reference, so the two cannot drift apart."""
    if kind not in FMU_PARAMETER_NAMES:
        raise ParameterError(f"vehicle {kind!r} unknown; built-in: {', '.join(FMU_PARAMETER_NAMES)}")
    names = FMU_PARAMETER_NAMES[kind]
    missing = [n for n in names.values() if n not in values]
    if missing:
        raise ParameterError(f"{kind}: parameter value(s) missing: {', '.join(missing)}")
    if kind == "full_car_4seats":
        car = {f: float(values[n]) for f, n in names.items() if not f.startswith("seat_")}
        seats = [
            tuple(float(values[names[f"seat_{q}_{k}"]]) for q in "xyh") for k in range(1, len(FOUR_SEAT_POINTS) + 1)
        ]
        return FullCarSeats(FullCarParameters(**car, name="FMU", source=f"{kind} FMU parameters"), seats)
    cls, model = {
        "full_car": (FullCarParameters, FullCar),
        "half_car": (HalfCarParameters, HalfCar),
        "quarter_car": (QuarterCarParameters, QuarterCar),
    }[kind]
    params = cls(**{f: float(values[n]) for f, n in names.items()}, name="FMU", source=f"{kind} FMU parameters")
    return model(params)


def vehicle_static_loads(model: VehicleModel, values) -> np.ndarray:
    """Each wheel's static tyre load [N] of a built-in vehicle FMU's
    parameter values (``seat_static_mass`` [kg], or ``seat_static_mass_<k>``
    per seat point): the one reading for the FMU and the monolithic
    reference."""
    masses = [float(values.get(f"seat_static_mass{s}", 0.0)) for s in seat_suffixes(model.n_seats)]
    return model.static_wheel_loads(masses[0] if model.n_seats == 1 else masses)


def seat_suffixes(n_seats: int = 1) -> tuple:
    """The suffix of each seat point's port names: ``("",)`` for one seat
    (``seat_force_z``, ``seat_az``), ``("_1", ..., "_n")`` for several
    (``seat_force_z_1``, ``seat_az_1``, ...)."""
    return ("",) if n_seats == 1 else tuple(f"_{k}" for k in range(1, n_seats + 1))


def vehicle_input_names(wheels, n_seats: int = 1) -> tuple:
    """``(zr_<w>..., vr_<w>..., seat_force_x, seat_force_z)``; with several
    seat points ``seat_force_x_1, seat_force_z_1, seat_force_x_2, ...``."""
    forces = [f"seat_force_{ax}{s}" for s in seat_suffixes(n_seats) for ax in "xz"]
    return tuple([f"zr_{w}" for w in wheels] + [f"vr_{w}" for w in wheels] + forces)


# --- common assembly ----------------------------------------------------------------------


class VehicleModel:
    """Linear vehicle: ``nb`` body DOFs and one DOF per wheel.

    Built from the corner map ``G`` (``nw x nb``: vertical displacement of
    each suspension's body attachment per body DOF), the body mass matrix,
    wheel masses, per-wheel suspension and tyre rates, anti-roll pairs and
    the seat map on the body DOFs. Subclasses only supply these.

    Attributes
    ----------
    system : SecondOrderSystem
        ``M, C, K`` (n x n) with DOF names.
    K_road, C_road : ndarray (n, nw)
        Road elevation [N/m] and rate [N.s/m] input matrices.
    T : ndarray (2, n)
        Seat map ``[x_seat, z_seat] = T q``.
    S : ndarray (nw, n)
        Suspension travel map ``d = S q`` [m] (extension positive).
    U : ndarray (nw, n)
        Wheel displacement selector ``z_wheels = U q``.
    wheels : tuple of str
    """

    body_output_names: tuple = ()

    def __init__(
        self,
        body_mass_matrix,
        wheel_masses,
        corner_map,
        suspension_stiffness,
        suspension_damping,
        tyre_stiffness,
        tyre_damping,
        seat_map_body,
        body_dof_names,
        wheels,
        antiroll=(),
    ):
        Mb = np.atleast_2d(np.asarray(body_mass_matrix, dtype=float))
        G = np.atleast_2d(np.asarray(corner_map, dtype=float))
        nb, nw = Mb.shape[0], len(wheels)
        n = nb + nw
        self.wheels = tuple(wheels)
        self.nb, self.nw = nb, nw
        S = np.hstack([G, -np.eye(nw)])
        U = np.hstack([np.zeros((nw, nb)), np.eye(nw)])
        ks, cs = np.diag(suspension_stiffness), np.diag(suspension_damping)
        kt, ct = np.diag(tyre_stiffness), np.diag(tyre_damping)
        K = S.T @ ks @ S + U.T @ kt @ U
        C = S.T @ cs @ S + U.T @ ct @ U
        for i, j, track, k_bar in antiroll:  # roll of body relative to axle: (d_i - d_j) / track
            r = (S[i] - S[j]) / track
            K = K + k_bar * np.outer(r, r)
        M = np.zeros((n, n))
        M[:nb, :nb] = Mb
        M[nb:, nb:] = np.diag(wheel_masses)
        T = np.zeros((2, n))
        T[:, :nb] = seat_map_body
        self.system = SecondOrderSystem(M, C, K, tuple(body_dof_names) + tuple(f"wheel_{w}.z" for w in wheels))
        self.K_road = U.T @ kt
        self.C_road = U.T @ ct
        self.T = T
        self.seat_maps = (T,)  # one 2 x n map per seat point (FullCarSeats: several)
        self.S = S
        self.U = U
        self.tyre_stiffness = np.asarray(tyre_stiffness, dtype=float)
        self.tyre_damping = np.asarray(tyre_damping, dtype=float)
        self._ss = None

    # matrices --------------------------------------------------------------------
    @property
    def M(self) -> np.ndarray:
        return self.system.M

    @property
    def C(self) -> np.ndarray:
        return self.system.C

    @property
    def K(self) -> np.ndarray:
        return self.system.K

    @property
    def n(self) -> int:
        return self.system.n

    @property
    def dof_names(self) -> tuple:
        return self.system.dof_names

    @property
    def n_seats(self) -> int:
        return len(self.seat_maps)

    @property
    def input_names(self) -> tuple:
        return vehicle_input_names(self.wheels, self.n_seats)

    @property
    def output_names(self) -> tuple:
        return self.state_space().output_names

    def input_matrix(self) -> np.ndarray:
        """``F = [K_road, C_road, T^T]`` (n x (2 nw + 2)): generalised force
        per input ``w = [zr, vr, Fx, Fz]``; with several seat points one
        ``T_k^T`` per seat (the forces add up on the body)."""
        return np.hstack([self.K_road, self.C_road, *(T.T for T in self.seat_maps)])

    # analyses ------------------------------------------------------------------------
    def static_deflection(self, seat_force_x: float = 0.0, seat_force_z: float = 0.0, road=None) -> np.ndarray:
        """``q`` [m, rad] under constant seat force [N] and road elevation [m]
        (``K q = K_road zr + T^T F``)."""
        rhs = self.T.T @ np.array([seat_force_x, seat_force_z], dtype=float)
        if road is not None:
            rhs = rhs + self.K_road @ np.asarray(road, dtype=float)
        return np.linalg.solve(self.K, rhs)

    def static_wheel_loads(self, seat_mass: float = 0.0, gravity: float = GRAVITY) -> np.ndarray:
        """Static tyre load of each wheel [N], compression positive: the
        vehicle's own weight (body and wheels, ``gravity`` [m/s2] along -z)
        plus the weight of ``seat_mass`` [kg] resting on the seat point,
        shared out by the linear springs (``K q = f_g``; the load is
        ``-k_t z_wheel`` with the road at rest). With anti-roll bars and four
        wheels the split is statically indeterminate; the springs decide it.

        The total tyre load is this plus the dynamic ``tyre_force_<w>``; where
        it would be negative the linear tyre pulls on the road: the wheel
        would lift off (see :func:`tyre_lift_off`). With several seat points
        ``seat_mass`` is one mass per seat point."""
        masses = np.atleast_1d(np.asarray(seat_mass, dtype=float))
        if masses.shape != (self.n_seats,) or not (np.all(np.isfinite(masses)) and np.all(masses >= 0)):
            raise ParameterError(
                f"seat_mass must be {self.n_seats} finite mass(es) >= 0 kg (one per seat point), got {seat_mass!r}"
            )
        r = np.zeros(self.n)
        r[0] = 1.0  # body heave (the first body DOF of every vehicle here)
        r[self.nb :] = 1.0  # the wheels
        f = -gravity * (self.M @ r)
        for T, m in zip(self.seat_maps, masses):
            f = f + T.T @ np.array([0.0, -gravity * float(m)])
        q = np.linalg.solve(self.K, f)
        return -self.tyre_stiffness * (self.U @ q)

    def state_space(self) -> StateSpace:
        """State ``x = [q, q']``; inputs ``zr_<w>`` [m], ``vr_<w>`` [m/s],
        ``seat_force_x``, ``seat_force_z`` [N]; outputs (units):

        ``seat_x, seat_z`` [m], ``seat_vx, seat_vz`` [m/s], ``seat_ax,
        seat_az`` [m/s2]; the body DOFs (``heave`` [m], and for the full car
        ``pitch, roll`` [rad]) with ``_rate`` [m/s, rad/s] and ``_acc``
        [m/s2, rad/s2]; ``suspension_travel_<w>`` [m]; ``tyre_force_<w>``
        [N]. Accelerations have direct feedthrough from the inputs.
        """
        if self._ss is None:
            self._ss = self._state_space(wheel_forces=False)
        return self._ss

    def _state_space(self, wheel_forces: bool) -> StateSpace:
        """:meth:`state_space`; with ``wheel_forces`` one more input per
        wheel after the others, ``wheel_force_<w>`` [N]: an extra upward force
        on the wheel, which also counts in its ``tyre_force_<w>`` (the
        unilateral tyre's correction, :meth:`tyre_contacts`)."""
        n, nw = self.n, self.nw
        M, C, K = self.M, self.C, self.K
        Minv = np.linalg.inv(M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ K
        A[n:, n:] = -Minv @ C
        F = self.input_matrix()
        m0 = F.shape[1]
        if wheel_forces:
            F = np.hstack([F, self.U.T])
        m = F.shape[1]
        B = np.zeros((2 * n, m))
        B[n:] = Minv @ F
        zero_n, zero_m = np.zeros(n), np.zeros(m)
        rows_C, rows_D, names = [], [], []

        def pos(name, p):
            rows_C.append(np.concatenate([p, zero_n]))
            rows_D.append(zero_m)
            names.append(name)

        def vel(name, p):
            rows_C.append(np.concatenate([zero_n, p]))
            rows_D.append(zero_m)
            names.append(name)

        def acc(name, p):
            rows_C.append(p @ A[n:])
            rows_D.append(p @ B[n:])
            names.append(name)

        for suffix, T in zip(seat_suffixes(self.n_seats), self.seat_maps):
            for axis, row in (("x", 0), ("z", 1)):
                pos(f"seat_{axis}{suffix}", T[row])
            for axis, row in (("x", 0), ("z", 1)):
                vel(f"seat_v{axis}{suffix}", T[row])
            for axis, row in (("x", 0), ("z", 1)):
                acc(f"seat_a{axis}{suffix}", T[row])
        I = np.eye(n)
        body = self.body_output_names
        for i, b in enumerate(body):
            pos(b, I[i])
        for i, b in enumerate(body):
            vel(f"{b}_rate", I[i])
        for i, b in enumerate(body):
            acc(f"{b}_acc", I[i])
        for i, w in enumerate(self.wheels):
            pos(f"suspension_travel_{w}", self.S[i])
        kt, ct = self.tyre_stiffness, self.tyre_damping
        for i, w in enumerate(self.wheels):
            d = np.zeros(m)
            d[i] = kt[i]
            d[nw + i] = ct[i]
            if wheel_forces:
                d[m0 + i] = 1.0
            rows_C.append(np.concatenate([-kt[i] * self.U[i], -ct[i] * self.U[i]]))
            rows_D.append(d)
            names.append(f"tyre_force_{w}")
        state_names = tuple(self.dof_names) + tuple(f"der({d})" for d in self.dof_names)
        inputs = self.input_names + (tuple(f"wheel_force_{w}" for w in self.wheels) if wheel_forces else ())
        return StateSpace(A, B, np.array(rows_C), np.array(rows_D), inputs, tuple(names), state_names)

    def tyre_contacts(self, static_loads=None):
        """The tyres as unilateral contacts of :meth:`state_space`
        (:class:`~ridecomfort_core.tyre.TyreContacts`): each wheel's total
        load is ``static_loads`` [N] (default :meth:`static_wheel_loads`
        with no payload) plus its ``tyre_force_<w>``, and a tyre that would
        pull (load below 0) carries none; the state space's response to an
        extra force on each wheel is what removes it."""
        from .tyre import TyreContacts

        W = self.static_wheel_loads(np.zeros(self.n_seats)) if static_loads is None else static_loads
        return TyreContacts.from_state_spaces(self.state_space(), self._state_space(wheel_forces=True), self.wheels, W)

    def frequency_response(self, f, outputs=None, inputs=None) -> np.ndarray:
        """``H(j 2 pi f)`` of shape ``(nf, n_outputs, n_inputs)``; ``f`` in Hz;
        ``outputs``/``inputs`` optional lists of names (default all)."""
        ss = self.state_space()
        H = frequency_response(ss, f)
        if outputs is not None:
            H = H[:, [ss.output_index(o) for o in outputs], :]
        if inputs is not None:
            H = H[:, :, [ss.input_index(i) for i in inputs]]
        return H

    def road_frequency_response(self, f, elevation_gain, outputs=None) -> np.ndarray:
        """Response to a road ``zr = elevation_gain * e^{j omega t}`` with the
        consistent rate ``vr = j omega zr``: ``(nf, n_outputs)``.
        ``elevation_gain`` (nw,) complex weights per wheel [m/m]."""
        f = np.atleast_1d(np.asarray(f, dtype=float))
        g = np.asarray(elevation_gain, dtype=complex)
        if g.shape != (self.nw,):
            raise ParameterError(f"elevation_gain needs one value per wheel {self.wheels}, got shape {g.shape}")
        H = self.frequency_response(f, outputs)
        nw = self.nw
        jw = 2j * np.pi * f
        return H[:, :, :nw] @ g + jw[:, None] * (H[:, :, nw : 2 * nw] @ g)

    def modes(self) -> dict:
        """Damped modes: natural frequencies [Hz] and damping ratios [-] from
        the eigenvalues of ``A``, sorted by frequency (one per complex pair)."""
        lam = self.state_space().poles()
        lam = lam[np.imag(lam) > 0]
        lam = lam[np.argsort(np.abs(lam))]
        wn = np.abs(lam)
        return {"frequency": wn / (2 * np.pi), "damping_ratio": -np.real(lam) / wn}


class FullCar(VehicleModel):
    """7-DOF full car: ``q = [z_b, theta, phi, z_fl, z_fr, z_rl, z_rr]``
    (see the module docstring for signs)."""

    body_output_names = ("heave", "pitch", "roll")

    def __init__(self, params: FullCarParameters = SET_A):
        if not isinstance(params, FullCarParameters):
            raise ParameterError(f"FullCar needs FullCarParameters, got {type(params).__name__}")
        p = params
        self.params = p
        a, b = p.cg_to_front_axle, p.cg_to_rear_axle
        yf, yr = p.front_track / 2, p.rear_track / 2
        self.corner_positions = np.array([[a, yf], [a, -yf], [-b, yr], [-b, -yr]])  # (x, y) [m]
        G = np.column_stack([np.ones(4), -self.corner_positions[:, 0], self.corner_positions[:, 1]])
        seat = np.array([[0.0, p.seat_h, 0.0], [1.0, -p.seat_x, p.seat_y]])
        super().__init__(
            body_mass_matrix=np.diag([p.sprung_mass, p.pitch_inertia, p.roll_inertia]),
            wheel_masses=[p.unsprung_mass_front] * 2 + [p.unsprung_mass_rear] * 2,
            corner_map=G,
            suspension_stiffness=[p.suspension_stiffness_front] * 2 + [p.suspension_stiffness_rear] * 2,
            suspension_damping=[p.suspension_damping_front] * 2 + [p.suspension_damping_rear] * 2,
            tyre_stiffness=[p.tyre_stiffness_front] * 2 + [p.tyre_stiffness_rear] * 2,
            tyre_damping=[p.tyre_damping_front] * 2 + [p.tyre_damping_rear] * 2,
            seat_map_body=seat,
            body_dof_names=("body.z", "body.pitch", "body.roll"),
            wheels=("fl", "fr", "rl", "rr"),
            antiroll=[
                (0, 1, p.front_track, p.antiroll_stiffness_front),
                (2, 3, p.rear_track, p.antiroll_stiffness_rear),
            ],
        )


class FullCarSeats(FullCar):
    """The 7-DOF full car with several seat points (``full_car_4seats``:
    four), each with its own occupant force input and motion outputs, the
    forces summed into the body (``T_1^T F_1 + ... + T_n^T F_n``). ``seats``:
    ``(x, y, h)`` of each seat point from the CG [m] (forward, left, up;
    default :data:`FOUR_SEAT_POINTS`); ``params``' own seat point is
    replaced by seat 1's, so ``T`` (and :func:`couple`) is seat 1's. Port
    names carry the seat number (:func:`seat_suffixes`): ``seat_force_z_1``,
    ``seat_az_3``. A seat without an occupant has zero force."""

    def __init__(self, params: FullCarParameters = SET_A, seats=FOUR_SEAT_POINTS):
        if not isinstance(params, FullCarParameters):
            raise ParameterError(f"FullCarSeats needs FullCarParameters, got {type(params).__name__}")
        pts = []
        for k, s in enumerate(seats, 1):
            try:
                x, y, h = (float(c) for c in s)
            except (TypeError, ValueError):
                raise ParameterError(f"seat point {k} must be (x, y, h) in m, got {s!r}") from None
            if not all(np.isfinite([x, y, h])):
                raise ParameterError(f"seat point {k} must be finite (x, y, h) in m, got {s!r}")
            pts.append((x, y, h))
        if not pts:
            raise ParameterError("FullCarSeats needs at least one seat point")
        super().__init__(params.with_updates(seat_x=pts[0][0], seat_y=pts[0][1], seat_h=pts[0][2]))
        self.seat_points = tuple(pts)
        maps = []
        for x, y, h in pts:
            T = np.zeros((2, self.n))
            T[:, :3] = [[0.0, h, 0.0], [1.0, -x, y]]  # FullCar's seat map at this point
            maps.append(T)
        self.seat_maps = tuple(maps)
        self._ss = None


class QuarterCar(VehicleModel):
    """2-DOF quarter car ``q = [z_b, z_fl]``, one wheel ``fl``; the seat is
    the body mass (``seat_z = z_b``, ``seat_x = 0``). Default parameters:
    the front corner of SET_A with a quarter of its sprung mass."""

    body_output_names = ("heave",)

    def __init__(self, params: QuarterCarParameters | None = None):
        if params is None:
            params = QuarterCarParameters.from_full_car(SET_A, "front")
        if isinstance(params, FullCarParameters):
            params = QuarterCarParameters.from_full_car(params, "front")
        if not isinstance(params, QuarterCarParameters):
            raise ParameterError(f"QuarterCar needs QuarterCarParameters, got {type(params).__name__}")
        p = params
        self.params = p
        super().__init__(
            body_mass_matrix=[[p.sprung_mass]],
            wheel_masses=[p.unsprung_mass],
            corner_map=[[1.0]],
            suspension_stiffness=[p.suspension_stiffness],
            suspension_damping=[p.suspension_damping],
            tyre_stiffness=[p.tyre_stiffness],
            tyre_damping=[p.tyre_damping],
            seat_map_body=[[0.0], [1.0]],
            body_dof_names=("body.z",),
            wheels=("fl",),
        )


class HalfCar(VehicleModel):
    """4-DOF half car ``q = [z_b, theta, z_f, z_r]`` in the pitch plane: the
    front axle is wheel ``fl``, the rear axle ``rl`` (driven by the left
    track's road; the signs are the full car's, see the module docstring)."""

    body_output_names = ("heave", "pitch")

    def __init__(self, params: HalfCarParameters | None = None):
        if params is None:
            params = HalfCarParameters.from_full_car(SET_A)
        if isinstance(params, FullCarParameters):
            params = HalfCarParameters.from_full_car(params)
        if not isinstance(params, HalfCarParameters):
            raise ParameterError(f"HalfCar needs HalfCarParameters, got {type(params).__name__}")
        p = params
        self.params = p
        a, b = p.cg_to_front_axle, p.cg_to_rear_axle
        super().__init__(
            body_mass_matrix=np.diag([p.sprung_mass, p.pitch_inertia]),
            wheel_masses=[p.unsprung_mass_front, p.unsprung_mass_rear],
            corner_map=[[1.0, -a], [1.0, b]],
            suspension_stiffness=[p.suspension_stiffness_front, p.suspension_stiffness_rear],
            suspension_damping=[p.suspension_damping_front, p.suspension_damping_rear],
            tyre_stiffness=[p.tyre_stiffness_front, p.tyre_stiffness_rear],
            tyre_damping=[p.tyre_damping_front, p.tyre_damping_rear],
            seat_map_body=[[0.0, p.seat_h], [1.0, -p.seat_x]],
            body_dof_names=("body.z", "body.pitch"),
            wheels=("fl", "rl"),
        )


def tyre_lift_off(time, tyre_loads, wheels) -> dict | None:
    """The first instant a total tyre load (static plus dynamic [N],
    compression positive; ``(n_t, n_wheels)``) goes tensile, i.e. the linear
    tyre would pull on the road: ``{"time_s", "wheel", "load_n",
    "wheels"}`` (``wheels``: every wheel that goes tensile at some time, with
    its first time [s]), or ``None`` if every load stays >= 0."""
    t = np.asarray(time, dtype=float)
    if t.size == 0:  # nothing recorded (a run that failed at its start): nothing went tensile
        return None
    L = np.asarray(tyre_loads, dtype=float).reshape(len(t), -1)
    if L.shape[1] != len(wheels):
        raise ParameterError(f"tyre loads have {L.shape[1]} columns, wheels {tuple(wheels)} need {len(wheels)}")
    neg = L < 0.0
    if not neg.any():
        return None
    first = {}
    for j, w in enumerate(wheels):
        if neg[:, j].any():
            first[w] = float(t[int(np.argmax(neg[:, j]))])
    k = int(np.argmax(neg.any(axis=1)))
    j = int(np.argmax(neg[k]))
    return {"time_s": float(t[k]), "wheel": wheels[j], "load_n": float(L[k, j]), "wheels": first}


# --- the vehicle interface contract (docs/vehicle.md) ---------------------------------------

_CONTRACT_SEAT = {
    "seat_force_x": ("input", "N", "fore-aft force the occupant exerts ON the body at the seat point, +x forward"),
    "seat_force_z": ("input", "N", "vertical force the occupant exerts ON the body at the seat point, +z up"),
    "seat_x": ("output", "m", "fore-aft seat-point displacement from static equilibrium, +x forward"),
    "seat_z": ("output", "m", "vertical seat-point displacement from static equilibrium, +z up"),
    "seat_vx": ("output", "m/s", "fore-aft seat-point velocity"),
    "seat_vz": ("output", "m/s", "vertical seat-point velocity"),
    "seat_ax": ("output", "m/s2", "fore-aft seat-point acceleration (no gravity)"),
    "seat_az": ("output", "m/s2", "vertical seat-point acceleration (no gravity)"),
}


#: the wheels a vehicle FMU with 1, 2 or 4 wheels has (a half car's axles are its left wheels)
CONTRACT_WHEELS = MappingProxyType({1: ("fl",), 2: ("fl", "rl"), 4: ("fl", "fr", "rl", "rr")})


def vehicle_contract(wheels: int = 4, seats: int = 1) -> dict:
    """Required variables of a vehicle FMU: ``{name: (causality, unit,
    description)}``. ``wheels=4`` (full car: fl, fr, rl, rr), ``2`` (half
    car: fl, rl, one per axle) or ``1`` (quarter car: fl only). ``seats``:
    seat points; with several, every seat variable once per seat with the
    seat's suffix (:func:`seat_suffixes`: ``seat_force_z_1``, ...). All are
    continuous Reals in SI units."""
    if wheels not in CONTRACT_WHEELS:
        raise ParameterError(f"a vehicle has 1 (quarter car), 2 (half car) or 4 wheels, got {wheels!r}")
    if isinstance(seats, bool) or not isinstance(seats, int) or seats < 1:
        raise ParameterError(f"a vehicle has at least one seat point, got seats = {seats!r}")
    names = CONTRACT_WHEELS[wheels]
    out = {}
    for w in names:
        out[f"zr_{w}"] = ("input", "m", f"road elevation under wheel {w}, +z up, from the static reference")
    for w in names:
        out[f"vr_{w}"] = ("input", "m/s", f"road elevation rate under wheel {w} (time derivative of zr_{w})")
    for k, suffix in enumerate(seat_suffixes(seats), 1):
        for name, (causality, unit, text) in _CONTRACT_SEAT.items():
            out[name + suffix] = (causality, unit, text if seats == 1 else f"{text} (seat point {k})")
    return out


def contract_seats(variables) -> int:
    """How many seat points a vehicle with these variable names has: ``n``
    when it has ``seat_force_z_1`` .. ``seat_force_z_n`` (several seat
    points, :func:`seat_suffixes`), else 1."""
    n = 0
    while f"seat_force_z_{n + 1}" in variables:
        n += 1
    return max(1, n)


def contract_wheels(variables) -> int:
    """How many wheels (1, 2 or 4; :data:`CONTRACT_WHEELS`) a vehicle with
    these variable names has: 4 with ``zr_fr`` or ``zr_rr``, 2 with
    ``zr_rl``, 1 otherwise."""
    if any(f"zr_{w}" in variables for w in ("fr", "rr")):
        return 4
    return 2 if "zr_rl" in variables else 1


def vehicle_optional_outputs(wheels: int = 4) -> dict:
    """Outputs a vehicle FMU may provide beyond :func:`vehicle_contract`,
    ``{name: (causality, unit, description)}``; where present they must match,
    and ``run`` uses them (time in the air, the linear tyre's lift-off warning)."""
    names = CONTRACT_WHEELS[wheels]
    out = {}
    for w in names:
        out[f"tyre_load_{w}"] = ("output", "N", f"total tyre load of wheel {w} (static plus dynamic), compression +")
    for w in names:
        out[f"lift_off_{w}"] = ("output", "1", f"1 while wheel {w} is off the road (a linear tyre: in tension), else 0")
    for w in names:
        out[f"airborne_time_{w}"] = ("output", "s", f"time wheel {w} has spent off the road so far")
    return out


def check_vehicle_variables(variables, wheels: int | None = None, seats: int | None = None) -> list:
    """Problems with a vehicle FMU's variables against :func:`vehicle_contract`.

    ``variables`` maps name -> ``(causality, unit)`` (unit may be ``None``
    or ``""`` if the FMU declares none). ``seats=None``: inferred by
    :func:`contract_seats`. ``wheels=None``: inferred by
    :func:`contract_wheels`. Returns a list of
    readable messages (empty = the FMU satisfies the contract).
    """
    if wheels is None:
        wheels = contract_wheels(variables)
    if seats is None:
        seats = contract_seats(variables)
    problems = []
    for name, (causality, unit, description) in vehicle_contract(wheels, seats).items():
        if name not in variables:
            problems.append(f"missing required {causality} {name!r} [{unit}]: {description}")
            continue
        got_causality, got_unit = variables[name]
        if got_causality != causality:
            problems.append(f"{name!r} has causality {got_causality!r}, the contract requires {causality!r}")
        if got_unit and got_unit != unit:
            problems.append(f"{name!r} has unit {got_unit!r}, the contract requires {unit!r}")
        elif not got_unit:
            problems.append(f"{name!r} declares no unit; the contract requires {unit!r}")
    for name, (causality, unit, _) in vehicle_optional_outputs(wheels).items():
        if name in variables:
            got_causality, got_unit = variables[name]
            if got_causality != causality or (got_unit or "") not in (unit, ""):
                problems.append(
                    f"optional {name!r} is ({got_causality!r}, {got_unit!r}); where present it must be "
                    f"({causality!r}, {unit!r})"
                )
    return problems
