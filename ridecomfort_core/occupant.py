"""The 32-DOF seated-passenger model of the source study.

Sixteen segments, each with a fore-aft ``x`` and a vertical ``z`` coordinate
(SI units, ``z`` up, ``x`` forward, measured from static equilibrium), joined
by 26 connections. Every connection carries a 2x2 stiffness
``[[kxx, kxz], [kzx, kzz]]`` [N/m] and a 2x2 damping matrix [N.s/m] (the
study's Eqs. (1)-(4)); ``kxz = kzx`` and ``cxz = czx`` (Eq. (9)).

Seat pan, backrest and floor belong to the vehicle body. Their motion is the
model's input; the force the occupant exerts on each of them is an output.

Backrest contacts (connections 11, 12 and 25) are written in the backrest's
own frame: local ``x`` is the normal to the backrest surface (pointing
forward, into the occupant) and local ``z`` the tangent (pointing up along
the backrest). For a backrest reclined by ``theta`` from vertical, the normal
is ``(cos theta, sin theta)`` and the tangent ``(-sin theta, cos theta)`` in
the vehicle's x-z plane, and the matrices are rotated as ``R K R^T``. At
``theta = 0`` the local frame is the vehicle frame.

Left and right segments and connections share values (the study's symmetry
constraint): :class:`OccupantParameters` stores each pair once.

The topology (the study's figure of it is not available) is the one fixed in
the project's foundation issue: see :data:`CONNECTIONS`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from .errors import ModelError, ParameterError
from .linear import SecondOrderSystem, StateSpace


class BaseForceMatrices(NamedTuple):
    """``F_u = q @ body displacement + v @ body velocity + u @ base
    displacement + uv @ base velocity`` [N/m, N.s/m]: the force the
    occupant exerts on its six base DOFs (:meth:`OccupantModel.base_force_matrices`)."""

    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    uv: np.ndarray


__all__ = [
    "BASES",
    "CONNECTIONS",
    "CONNECTION_GROUPS",
    "DAMPING_BOUNDS",
    "DEFAULT_TOTAL_MASS",
    "FEET",
    "HANDS",
    "LOWER_LIMB_SEGMENTS",
    "MASS_GROUPS",
    "SEGMENTS",
    "SEGMENT_GROUP",
    "STIFFNESS_BOUNDS",
    "SUPPORTS",
    "BaseForceMatrices",
    "ContactParameters",
    "OccupantModel",
    "OccupantParameters",
    "Posture",
    "parse_posture",
    "rotation",
]

DEFAULT_TOTAL_MASS = 77.3  # [kg] the study's passenger

#: Segments in the study's numbering (index + 1 = study number).
SEGMENTS = (
    "head",
    "thorax",
    "abdomen",
    "pelvis",
    "left_upper_arm",
    "left_forearm",
    "left_hand",
    "right_upper_arm",
    "right_forearm",
    "right_hand",
    "left_thigh",
    "left_leg",
    "left_foot",
    "right_thigh",
    "right_leg",
    "right_foot",
)

#: Mass groups: one mass per group, shared by left and right.
MASS_GROUPS = ("head", "thorax", "abdomen", "pelvis", "upper_arm", "forearm", "hand", "thigh", "leg", "foot")

SEGMENT_GROUP = {s: (s.split("_", 1)[1] if s.startswith(("left_", "right_")) else s) for s in SEGMENTS}

LOWER_LIMB_SEGMENTS = frozenset(s for s in SEGMENTS if SEGMENT_GROUP[s] in ("thigh", "leg", "foot"))

#: Parts of the vehicle body the occupant touches.
BASES = ("seat_pan", "backrest", "floor")

#: How the bases are driven in the time domain (:meth:`OccupantModel.state_space`): ``seat_point``, one
#: point of the vehicle body moving all three (through ``excitation``); ``separate``, each base its own input.
SUPPORTS = ("seat_point", "separate")


@dataclass(frozen=True)
class Connection:
    number: int  # the study's / issue's connection number, 1..26
    a: str  # a segment
    b: str  # a segment or a base
    group: str  # parameter group (left/right share one)
    study_group: int  # the lowest connection number of the group (names kzz4 etc.)

    @property
    def to_base(self) -> bool:
        return self.b in BASES

    @property
    def on_backrest(self) -> bool:
        return self.b == "backrest"


def _c(number, a, b, group, study_group=None):
    return Connection(number, a, b, group, study_group or number)


#: The 26 connections (numbering of the foundation issue).
CONNECTIONS = (
    _c(1, "head", "thorax", "neck"),
    _c(2, "thorax", "abdomen", "thorax_abdomen"),
    _c(3, "abdomen", "pelvis", "abdomen_pelvis"),
    _c(4, "pelvis", "seat_pan", "pelvis_seat"),
    _c(5, "thorax", "left_upper_arm", "shoulder"),
    _c(6, "left_upper_arm", "left_forearm", "elbow"),
    _c(7, "left_forearm", "left_hand", "wrist"),
    _c(8, "thorax", "right_upper_arm", "shoulder", 5),
    _c(9, "right_upper_arm", "right_forearm", "elbow", 6),
    _c(10, "right_forearm", "right_hand", "wrist", 7),
    _c(11, "thorax", "backrest", "thorax_backrest"),
    _c(12, "abdomen", "backrest", "lumbar_backrest"),
    _c(13, "pelvis", "left_thigh", "hip"),
    _c(14, "left_thigh", "left_leg", "knee"),
    _c(15, "left_leg", "left_foot", "ankle"),
    _c(16, "pelvis", "right_thigh", "hip", 13),
    _c(17, "right_thigh", "right_leg", "knee", 14),
    _c(18, "right_leg", "right_foot", "ankle", 15),
    _c(19, "left_thigh", "seat_pan", "thigh_seat"),
    _c(20, "right_thigh", "seat_pan", "thigh_seat", 19),
    _c(21, "left_foot", "floor", "foot_floor"),
    _c(22, "right_foot", "floor", "foot_floor", 21),
    _c(23, "left_hand", "left_thigh", "hand_thigh"),
    _c(24, "right_hand", "right_thigh", "hand_thigh", 23),
    _c(25, "pelvis", "backrest", "pelvis_backrest"),
    _c(26, "thorax", "pelvis", "thorax_pelvis"),
)

#: Parameter groups in order of first appearance (17 of them).
CONNECTION_GROUPS = tuple(dict.fromkeys(c.group for c in CONNECTIONS))
GROUP_STUDY_NUMBER = {c.group: c.study_group for c in CONNECTIONS if c.number == c.study_group}
GROUP_CONNECTIONS = {g: tuple(c.number for c in CONNECTIONS if c.group == g) for g in CONNECTION_GROUPS}

#: total mass [kg] of a plausible seated person; a set outside it loads with a warning
PLAUSIBLE_TOTAL_MASS_KG = (20.0, 250.0)
#: Eq. (9) bounds on direct stiffness [N/m] and damping [N.s/m] entries.
STIFFNESS_BOUNDS = (100.0, 300000.0)
DAMPING_BOUNDS = (100.0, 300000.0)

CONTACT_FIELDS = ("kxx", "kxz", "kzz", "cxx", "cxz", "czz")
CONTACT_UNITS = {"kxx": "N/m", "kxz": "N/m", "kzz": "N/m", "cxx": "N.s/m", "cxz": "N.s/m", "czz": "N.s/m"}


#: the backrest's admissible recline from vertical [deg]
BACKREST_ANGLE_RANGE = (-10.0, 60.0)
#: where the feet are: ``supported`` (on the floor, connections 21-22) or ``free`` (touching nothing)
FEET = ("supported", "free")
#: where the hands are: ``lap`` (resting on the thighs, connections 23-24) or ``free`` (touching nothing)
HANDS = ("lap", "free")
#: connection groups each posture choice removes
_BACKREST_GROUPS = frozenset(c.group for c in CONNECTIONS if c.on_backrest)
_FEET_GROUPS = frozenset(c.group for c in CONNECTIONS if c.b == "floor")
_HAND_GROUPS = frozenset(c.group for c in CONNECTIONS if SEGMENT_GROUP.get(c.a) == "hand" and c.b.endswith("thigh"))
#: what a posture names that the model cannot build, and why (for the refusal message)
_CANNOT_BUILD = {
    ("hands", "steering wheel"): "the model has no hand-to-steering-wheel contact (hands: lap or free)",
    ("hands", "steering_wheel"): "the model has no hand-to-steering-wheel contact (hands: lap or free)",
    ("feet", "footrest"): "the model's feet rest on the floor or on nothing (feet: supported or free)",
}


def _check_backrest_angle(angle) -> float:
    lo, hi = BACKREST_ANGLE_RANGE
    if isinstance(angle, bool) or not isinstance(angle, (int, float, np.floating)) or not np.isfinite(angle):
        raise ParameterError(f"backrest angle must be a number of degrees from vertical, got {angle!r}")
    if not lo <= angle <= hi:
        raise ParameterError(f"backrest angle must be within {lo:g}..{hi:g} deg from vertical, got {angle!r}")
    return float(angle)


@dataclass(frozen=True)
class Posture:
    """How the passenger sits, as far as the model's contacts go.

    Attributes
    ----------
    backrest_angle : float or None
        Recline of the backrest the back leans on, from vertical [deg];
        ``None``: no backrest contact at all (connections 11, 12 and 25 are
        left out of the model, not softened).
    feet : {"supported", "free"}
        ``supported``: the feet rest on the floor (connections 21, 22);
        ``free``: no foot contact.
    hands : {"lap", "free"}
        ``lap``: the hands rest on the thighs (connections 23, 24); ``free``:
        no hand contact.

    The default is the car passenger the project has always built (backrest
    at 24 deg, feet on the floor, hands in the lap).
    """

    backrest_angle: float | None = 24.0
    feet: str = "supported"
    hands: str = "lap"

    def __post_init__(self):
        if self.backrest_angle is not None:
            object.__setattr__(self, "backrest_angle", _check_backrest_angle(self.backrest_angle))
        if self.feet not in FEET:
            raise ParameterError(f"posture feet must be one of {', '.join(FEET)}, got {self.feet!r}")
        if self.hands not in HANDS:
            raise ParameterError(f"posture hands must be one of {', '.join(HANDS)}, got {self.hands!r}")

    @property
    def backrest(self) -> bool:
        """True when the back leans on a backrest."""
        return self.backrest_angle is not None

    @property
    def absent_groups(self) -> frozenset:
        """Connection groups this posture leaves out of the model."""
        out = set()
        if not self.backrest:
            out |= _BACKREST_GROUPS
        if self.feet == "free":
            out |= _FEET_GROUPS
        if self.hands == "free":
            out |= _HAND_GROUPS
        return frozenset(out)

    def keeps(self, connection) -> bool:
        """Whether a connection (of :data:`CONNECTIONS`) exists in this posture."""
        return connection.group not in self.absent_groups

    @property
    def rotation_angle(self) -> float:
        """The angle backrest contacts are rotated by [deg] (0 without a backrest: none to rotate)."""
        return 0.0 if self.backrest_angle is None else self.backrest_angle

    def text(self) -> str:
        """The header form :func:`parse_posture` reads: ``backrest = none; feet = supported; hands = lap``."""
        back = "none" if self.backrest_angle is None else f"{self.backrest_angle:g} deg"
        return f"backrest = {back}; feet = {self.feet}; hands = {self.hands}"

    @property
    def label(self) -> str:
        """In words: ``no backrest, feet supported, hands in lap``."""
        back = "no backrest" if self.backrest_angle is None else f"backrest {self.backrest_angle:g} deg"
        hands = "hands in lap" if self.hands == "lap" else "hands free"
        return f"{back}, feet {self.feet}, {hands}"


def resolve_posture(posture, backrest_angle=None) -> Posture:
    """The posture a model is built in: ``posture`` if given (and
    ``backrest_angle``, if also given, must be its angle), else a backrest
    at ``backrest_angle`` (24 deg if None) with feet and hands as default."""
    if posture is None:
        return Posture(24.0 if backrest_angle is None else _check_backrest_angle(backrest_angle))
    if not isinstance(posture, Posture):
        raise ParameterError(f"posture must be a Posture, got {type(posture).__name__}")
    if backrest_angle is not None and posture.backrest_angle != _check_backrest_angle(backrest_angle):
        raise ParameterError(
            f"backrest angle {backrest_angle:g} deg does not match the posture ({posture.label}); give one of them"
        )
    return posture


def model_topology(lower_limbs: bool, posture: Posture) -> tuple:
    """``(segments, connections)`` of a model with or without lower limbs in
    ``posture``: the one rule both the single and the batched model use."""
    segments = tuple(s for s in SEGMENTS if lower_limbs or s not in LOWER_LIMB_SEGMENTS)
    connections = tuple(
        c
        for c in CONNECTIONS
        if (lower_limbs or (c.a not in LOWER_LIMB_SEGMENTS and c.b not in LOWER_LIMB_SEGMENTS)) and posture.keeps(c)
    )
    return segments, connections


_POSTURE_FORM = "backrest = none | <angle> deg; feet = supported | free; hands = lap | free"


def parse_posture(text: str, where: str = "posture") -> Posture:
    """A :class:`Posture` from its written form, e.g. ``backrest = none;
    feet = supported; hands = lap`` or ``backrest = 24 deg; ...`` (items
    separated by ``;`` or ``,``, keys and values case-insensitive). All three
    items are needed; a value the model cannot build (hands on a steering
    wheel) is refused with the reason."""
    items = {}
    problems = []
    for part in re.split(r"[;,]", str(text)):
        if not part.strip():
            continue
        key, sep, value = part.partition("=")
        if not sep:
            key, sep, value = part.partition(":")
        key, value = key.strip().lower(), value.strip().lower()
        if not sep or not key or not value:
            problems.append(f"{part.strip()!r} is not 'key = value'")
        elif key not in ("backrest", "feet", "hands"):
            problems.append(f"unknown item {key!r} (items: backrest, feet, hands)")
        elif key in items:
            problems.append(f"{key!r} given twice")
        else:
            items[key] = value
    problems += [f"{k!r} is missing" for k in ("backrest", "feet", "hands") if k not in items and not problems]
    for (k, v), why in _CANNOT_BUILD.items():
        if items.get(k) == v:
            problems.append(f"{k} = {v}: cannot be built, {why}")
    if problems:
        raise ParameterError(f"{where}: " + "; ".join(problems) + f"; expected '{_POSTURE_FORM}'")
    back = items["backrest"]
    if back in ("none", "no", "without"):
        angle = None
    else:
        m = re.fullmatch(r"([-+]?\d+(?:\.\d*)?)\s*(?:deg|degrees?|°)?", back)
        if not m:
            raise ParameterError(
                f"{where}: backrest = {back!r} is neither 'none' nor an angle like '24 deg'; expected '{_POSTURE_FORM}'"
            )
        angle = float(m.group(1))
    try:
        return Posture(angle, items["feet"], items["hands"])
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}; expected '{_POSTURE_FORM}'") from None


def rotation(theta_deg: float) -> np.ndarray:
    """Columns: backrest normal and tangent in the vehicle x-z plane for a
    backrest reclined by ``theta_deg`` from vertical."""
    t = np.deg2rad(theta_deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


@dataclass(frozen=True)
class ContactParameters:
    """Stiffness [N/m] and damping [N.s/m] of one connection, symmetric
    cross-coupling (``kxz = kzx``, ``cxz = czx``)."""

    kxx: float
    kxz: float
    kzz: float
    cxx: float
    cxz: float
    czz: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.kxx, self.kxz], [self.kxz, self.kzz]], dtype=float)

    @property
    def C(self) -> np.ndarray:
        return np.array([[self.cxx, self.cxz], [self.cxz, self.czz]], dtype=float)

    def problems(self, where: str) -> list:
        """Errors (PSD, finiteness, negative direct terms) as messages."""
        out = []
        for name in CONTACT_FIELDS:
            v = getattr(self, name)
            if not np.isfinite(v):
                out.append(f"{where}: {name} = {v} is not a finite number")
        if out:
            return out
        for kind, (a, b, c), unit in (
            ("stiffness", (self.kxx, self.kxz, self.kzz), "N/m"),
            ("damping", (self.cxx, self.cxz, self.czz), "N.s/m"),
        ):
            if a < 0 or c < 0:
                out.append(f"{where}: direct {kind} entries must be >= 0 {unit}, got xx={a:g}, zz={c:g}")
            elif b * b > a * c * (1 + 1e-12):
                out.append(
                    f"{where}: {kind} matrix is not positive semidefinite "
                    f"(xz^2 = {b * b:.6g} > xx*zz = {a * c:.6g}); |xz| must be <= sqrt(xx*zz) = {np.sqrt(a * c):.6g} {unit}"
                )
        return out

    def bound_warnings(self, where: str) -> list:
        """Direct entries outside the Eq. (9) bounds, as messages."""
        out = []
        for name, (lo, hi), unit in (
            ("kxx", STIFFNESS_BOUNDS, "N/m"),
            ("kzz", STIFFNESS_BOUNDS, "N/m"),
            ("cxx", DAMPING_BOUNDS, "N.s/m"),
            ("czz", DAMPING_BOUNDS, "N.s/m"),
        ):
            v = getattr(self, name)
            if not (lo <= v <= hi):
                out.append(f"{where}: {name} = {v:g} {unit} is outside the Eq. (9) bounds [{lo:g}, {hi:g}] {unit}")
        return out


@dataclass(frozen=True)
class OccupantParameters:
    """A complete, validated parameter set of the 32-DOF passenger.

    Attributes
    ----------
    masses : mapping group -> kg
        One mass per :data:`MASS_GROUPS` entry (left and right share).
    contacts : mapping group -> ContactParameters
        One per :data:`CONNECTION_GROUPS` entry.
    name, source : str
        Label and provenance, carried into outputs.
    """

    masses: dict
    contacts: dict
    name: str = "unnamed"
    source: str = ""
    notes: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        problems = self.problems()
        if problems:
            raise ParameterError("invalid occupant parameters:\n  " + "\n  ".join(problems))
        object.__setattr__(self, "masses", MappingProxyType({g: float(self.masses[g]) for g in MASS_GROUPS}))
        object.__setattr__(self, "contacts", MappingProxyType({g: self.contacts[g] for g in CONNECTION_GROUPS}))

    def problems(self) -> list:
        out = []
        unknown = set(self.masses) - set(MASS_GROUPS)
        missing = [g for g in MASS_GROUPS if g not in self.masses]
        if unknown:
            out.append(f"unknown mass group(s) {sorted(unknown)}; valid: {', '.join(MASS_GROUPS)}")
        if missing:
            out.append(f"missing mass group(s) {missing}")
        for g in MASS_GROUPS:
            if g in self.masses:
                m = self.masses[g]
                if not (np.isfinite(m) and m > 0):
                    out.append(f"mass of {g} must be a positive finite number of kg, got {m!r}")
        unknown = set(self.contacts) - set(CONNECTION_GROUPS)
        missing = [g for g in CONNECTION_GROUPS if g not in self.contacts]
        if unknown:
            out.append(f"unknown connection group(s) {sorted(unknown)}; valid: {', '.join(CONNECTION_GROUPS)}")
        if missing:
            out.append(f"missing connection group(s) {missing}")
        for g in CONNECTION_GROUPS:
            if g in self.contacts:
                c = self.contacts[g]
                if not isinstance(c, ContactParameters):
                    out.append(f"connection {g}: expected ContactParameters, got {type(c).__name__}")
                else:
                    out.extend(c.problems(f"connection {g} ({_group_label(g)})"))
        return out

    def bound_warnings(self) -> list:
        out = []
        for g in CONNECTION_GROUPS:
            out.extend(self.contacts[g].bound_warnings(f"connection {g} ({_group_label(g)})"))
        return out

    @property
    def total_mass(self) -> float:
        return float(sum(self.segment_mass(s) for s in SEGMENTS))

    def segment_mass(self, segment: str) -> float:
        return self.masses[SEGMENT_GROUP[segment]]

    # --- flat vector view (identification, sensitivity) ------------------

    def to_vector(self) -> np.ndarray:
        """10 masses then 17 x (kxx, kxz, kzz, cxx, cxz, czz)."""
        v = [self.masses[g] for g in MASS_GROUPS]
        for g in CONNECTION_GROUPS:
            c = self.contacts[g]
            v.extend(getattr(c, f) for f in CONTACT_FIELDS)
        return np.array(v, dtype=float)

    @classmethod
    def from_vector(cls, v, name="unnamed", source="", notes=None) -> OccupantParameters:
        v = np.asarray(v, dtype=float)
        n = len(MASS_GROUPS) + 6 * len(CONNECTION_GROUPS)
        if v.shape != (n,):
            raise ParameterError(f"parameter vector must have {n} entries, got shape {v.shape}")
        masses = dict(zip(MASS_GROUPS, v[: len(MASS_GROUPS)]))
        contacts = {}
        for i, g in enumerate(CONNECTION_GROUPS):
            o = len(MASS_GROUPS) + 6 * i
            contacts[g] = ContactParameters(*v[o : o + 6])
        return cls(masses, contacts, name=name, source=source, notes=notes or {})

    def with_updates(self, **kw) -> OccupantParameters:
        return replace(self, **kw)


def vector_labels() -> list:
    """Study-style labels of :meth:`OccupantParameters.to_vector` entries:
    ``m4`` (pelvis), ``kzz4`` (pelvis-seat pan), ``cxz11`` ..."""
    labels = []
    for g in MASS_GROUPS:
        first = next(i for i, s in enumerate(SEGMENTS) if SEGMENT_GROUP[s] == g) + 1
        labels.append(f"m{first}")
    for g in CONNECTION_GROUPS:
        n = GROUP_STUDY_NUMBER[g]
        labels.extend(f"{f}{n}" for f in CONTACT_FIELDS)
    return labels


def _group_label(g: str) -> str:
    nums = GROUP_CONNECTIONS[g]
    parts = []
    for c in CONNECTIONS:
        if c.number in nums:
            parts.append(f"{c.number}: {c.a}-{c.b}")
    return "; ".join(parts)


class OccupantModel:
    """The assembled passenger: matrices, base coupling, frequency response,
    modes and state space.

    Parameters
    ----------
    params : OccupantParameters
    backrest_angle : float
        Backrest recline from vertical [deg]; the study uses 0, 18, 21, 24
        (default 24, or the posture's).
    lower_limbs : bool
        False drops thighs, legs and feet and every connection touching them
        (the study's 20-DOF comparison model); their mass leaves the model.
    excitation : {"platform", "seat"}
        ``platform``: seat pan, backrest and floor move together with the seat
        point (rigid vehicle body, the default). ``seat``: only the seat pan
        moves; backrest and floor are fixed.
    supports : {"seat_point", "separate"}
        Inputs of :meth:`state_space`: ``seat_point`` (default), the motion of
        one seat point spread over the bases by :attr:`E`; ``separate``, the
        motion of seat pan, backrest and floor each (x and z), e.g. a
        compliant seat under the seat pan and backrest and the vehicle floor
        under the feet. The frequency responses (:meth:`response`) are always
        per unit seat-point motion through :attr:`E`.
    posture : Posture, optional
        Which contacts exist (:class:`Posture`): without a backrest, with the
        feet or the hands free, those connections are left out. Default: a
        backrest at ``backrest_angle``, feet on the floor, hands in the lap.
        Give either ``posture`` or ``backrest_angle`` (or both, agreeing).
    """

    def __init__(
        self,
        params: OccupantParameters,
        backrest_angle: float | None = None,
        lower_limbs: bool = True,
        excitation: str = "platform",
        supports: str = "seat_point",
        posture: Posture | None = None,
    ):
        if not isinstance(params, OccupantParameters):
            raise ParameterError(f"params must be OccupantParameters, got {type(params).__name__}")
        posture = resolve_posture(posture, backrest_angle)
        backrest_angle = posture.rotation_angle
        if excitation not in ("platform", "seat"):
            raise ParameterError(f"excitation must be 'platform' or 'seat', got {excitation!r}")
        if supports not in SUPPORTS:
            raise ParameterError(f"supports must be one of {', '.join(SUPPORTS)}, got {supports!r}")
        if supports == "separate" and excitation != "platform":
            raise ParameterError(
                f"supports = 'separate' drives each base by its own input; excitation = {excitation!r} "
                "(which fixes backrest and floor) applies only to supports = 'seat_point'"
            )
        self.supports = supports
        self.params = params
        self.posture = posture
        #: the angle backrest contacts are rotated by [deg] (0 without a backrest)
        self.backrest_angle = float(backrest_angle)
        self.lower_limbs = bool(lower_limbs)
        self.excitation = excitation
        self.segments, self.connections = model_topology(lower_limbs, posture)
        self.dof_names = tuple(f"{s}.{ax}" for s in self.segments for ax in ("x", "z"))
        self.base_names = tuple(f"{b}.{ax}" for b in BASES for ax in ("x", "z"))
        self._assemble()

    # --- assembly ----------------------------------------------------------

    def _assemble(self):
        n = 2 * len(self.segments)
        nb = 2 * len(BASES)
        idx = {s: 2 * i for i, s in enumerate(self.segments)}
        bidx = {b: n + 2 * i for i, b in enumerate(BASES)}
        Kf = np.zeros((n + nb, n + nb))
        Cf = np.zeros((n + nb, n + nb))
        R = rotation(self.backrest_angle)
        for c in self.connections:
            p = self.params.contacts[c.group]
            Kc, Cc = p.K, p.C
            if c.on_backrest:
                Kc, Cc = R @ Kc @ R.T, R @ Cc @ R.T
            i = idx[c.a]
            j = bidx[c.b] if c.to_base else idx[c.b]
            for A, Ac in ((Kf, Kc), (Cf, Cc)):
                A[i : i + 2, i : i + 2] += Ac
                A[j : j + 2, j : j + 2] += Ac
                A[i : i + 2, j : j + 2] -= Ac
                A[j : j + 2, i : i + 2] -= Ac
        m = np.repeat([self.params.segment_mass(s) for s in self.segments], 2)
        self.M = np.diag(m)
        self.K = Kf[:n, :n]
        self.C = Cf[:n, :n]
        #: coupling to the bases: rows = body DOFs, columns = base DOFs
        self.K_qu = Kf[:n, n:]
        self.C_qu = Cf[:n, n:]
        self.K_uu = Kf[n:, n:]
        self.C_uu = Cf[n:, n:]
        if self.excitation == "platform":
            E = np.vstack([np.eye(2)] * len(BASES))
        else:
            E = np.vstack([np.eye(2), np.zeros((2 * (len(BASES) - 1), 2))])
        #: map from seat-point motion (x, z) to base motion (6)
        self.E = E
        #: map from the state space's input displacements to base motion: E, or the identity (separate)
        self.input_map = E if self.supports == "seat_point" else np.eye(2 * len(BASES))
        self.n = n
        # Left/right symmetry: the seat point moves in the sagittal plane and the
        # model is symmetric about it, so the response lies in the subspace where
        # each left DOF equals its right twin. T_sym spans it (one column per
        # mass group and axis); projecting onto it is exact and makes the
        # frequency solves 20 x 20 instead of 32 x 32.
        groups = list(dict.fromkeys(SEGMENT_GROUP[s] for s in self.segments))
        T = np.zeros((n, 2 * len(groups)))
        for i, seg in enumerate(self.segments):
            g = groups.index(SEGMENT_GROUP[seg])
            T[2 * i, 2 * g] = 1.0
            T[2 * i + 1, 2 * g + 1] = 1.0
        self._T_sym = T
        self._M_sym = T.T @ self.M @ T
        self._K_sym = T.T @ self.K @ T
        self._C_sym = T.T @ self.C @ T

    @property
    def system(self) -> SecondOrderSystem:
        """Body DOFs with the bases held fixed."""
        return SecondOrderSystem(self.M, self.C, self.K, self.dof_names)

    @property
    def total_mass(self) -> float:
        return float(np.trace(self.M) / 2.0)

    def dof(self, segment: str, axis: str = "z") -> int:
        try:
            return self.dof_names.index(f"{segment}.{axis}")
        except ValueError:
            raise ModelError(f"no DOF {segment}.{axis} in this model; segments: {', '.join(self.segments)}") from None

    # --- frequency domain ----------------------------------------------------

    def base_response(self, f, direction: str = "z"):
        """Body and base motion for unit seat-point displacement.

        Returns ``(Q, U, omega)``: ``Q`` complex (nf, n) body displacement per
        metre of seat displacement in ``direction`` (``"x"`` or ``"z"``), ``U``
        the (6,) base motion vector, ``omega`` [rad/s]. ``f`` in Hz.
        """
        f = np.atleast_1d(np.asarray(f, dtype=float))
        if f.ndim != 1 or np.any(~np.isfinite(f)) or np.any(f < 0):
            raise ModelError("frequencies must be a 1-D array of finite values >= 0 Hz")
        col = {"x": 0, "z": 1}[direction]
        U = self.E[:, col]
        w = 2 * np.pi * f
        T = self._T_sym
        Z = self._K_sym[None] - (w**2)[:, None, None] * self._M_sym[None] + 1j * w[:, None, None] * self._C_sym[None]
        rhs = -(T.T @ self.K_qu @ U)[None, :] - 1j * w[:, None] * (T.T @ self.C_qu @ U)[None, :]
        Q = np.linalg.solve(Z, rhs[..., None])[..., 0] @ T.T
        return Q, U, w

    def base_force_matrices(self) -> BaseForceMatrices:
        """The force the occupant exerts on its bases (seat pan, backrest,
        floor; x and z each, ordered as :attr:`base_names`) as linear maps of
        the body motion ``q, q'`` and the base motion ``u, u'``:

        ``F_u = -(K_uq q + K_uu u) - (C_uq q' + C_uu u')``
        ``    = P q + V q' + U u + W u'``.

        The one home of this formula: the frequency response
        (:meth:`base_forces`), the state space's force outputs and the coupled
        occupant-vehicle system (:func:`ridecomfort_core.coupled.couple`) all
        use it."""
        return BaseForceMatrices(-self.K_qu.T, -self.C_qu.T, -self.K_uu, -self.C_uu)

    def base_forces(self, Q, U, w):
        """Force the occupant exerts on each base (vehicle body), complex
        (nf, 6) [N per m of seat displacement], ordered as :attr:`base_names`."""
        F = self.base_force_matrices()
        jw = 1j * w[:, None]
        return Q @ F.q.T + jw * (Q @ F.v.T) + (F.u @ U)[None, :] + jw * (F.uv @ U)[None, :]

    def response(self, f, direction: str = "z") -> dict:
        """Biodynamic responses to seat-point excitation in ``direction``.

        Returns a dict of complex arrays over ``f`` [Hz]:

        * ``stht``: head z / seat z (standard definition; the study's Eq. (6)
          carries a factor sin(theta) which would make it zero for an upright
          backrest, so it is not used);
        * ``apparent_mass``: vertical seat-pan force on the body / seat
          vertical acceleration [kg] (Eq. (7));
        * ``apparent_mass_backrest``, ``apparent_mass_floor``,
          ``apparent_mass_total``: the same for the backrest, the floor and
          their sum [kg];
        * ``transmissibility``: {segment: {"z": z_i/z_seat, "x": x_i/z_seat}}
          (Eq. (12)).

        For ``direction="x"`` the ratios are per unit fore-aft seat motion and
        the apparent masses are fore-aft forces over fore-aft acceleration.

        At exactly 0 Hz the apparent masses are their limits (see
        :meth:`static_apparent_mass`): with ``platform`` excitation each
        base's static load share, adding up to the total mass; with ``seat``
        excitation the total (``sum m_i q_i(0)``), while a base apparent mass
        that does not exist (it grows like ``1/f^2``: a spring held against
        fixed bases) is ``nan``.
        """
        Q, U, w = self.base_response(f, direction)
        F = self.base_forces(Q, U, w)
        ax = 1 if direction == "z" else 0
        acc = -(w**2)  # seat acceleration per unit displacement
        zero = w == 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            # force the base applies to the body = -force on base
            am = {b: -F[:, 2 * i + ax] / acc for i, b in enumerate(BASES)}
            am_total = am["seat_pan"] + am["backrest"] + am["floor"]
        if np.any(zero):
            static = self.static_apparent_mass(direction)
            for b in BASES:
                am[b][zero] = static[b]
            am_total[zero] = static["total"]
        trans = {s: {"x": Q[:, self.dof(s, "x")], "z": Q[:, self.dof(s, "z")]} for s in self.segments}
        head = Q[:, self.dof("head", direction)]
        return {
            "frequency_hz": np.atleast_1d(np.asarray(f, dtype=float)),
            "stht": head,
            "apparent_mass": am["seat_pan"],
            "apparent_mass_backrest": am["backrest"],
            "apparent_mass_floor": am["floor"],
            "apparent_mass_total": am_total,
            "transmissibility": trans,
            "base_forces": F,
        }

    def static_apparent_mass(self, direction: str = "z") -> dict:
        """Apparent masses at exactly 0 Hz, the limits of :meth:`response`.

        With ``s = i omega`` and the body response per unit seat displacement
        ``q(s) = q0 + s q1 + s^2 q2 + ...``, ``(K + s C + s^2 M) q = -(K_qu +
        s C_qu) U`` gives ``q0 = -K^-1 K_qu U``, ``q1 = -K^-1 (C q0 + C_qu U)``
        and ``q2 = -K^-1 (C q1 + M q0)``. The force base ``b`` applies to the
        body is ``g0 + s g1 + s^2 g2`` with ``g0 = K_bq q0 + K_bb U_b``,
        ``g1 = K_bq q1 + C_bq q0 + C_bb U_b``, ``g2 = K_bq q2 + C_bq q1``, and
        its apparent mass is that over the seat acceleration ``s^2``: it has a
        limit at 0 Hz only where ``g0`` and ``g1`` vanish, and then it is ``g2``.

        * ``platform`` (every base moves with the seat point): ``q0 = r``, the
          rigid translation along ``direction``, ``q1 = 0``, so every base's
          limit exists: ``-K_bq K^-1 M r`` [kg], the share of the body's
          weight that base carries when gravity acts along ``direction``. The
          three shares add up to the total mass ``r^T M r``.
        * ``seat`` (backrest and floor fixed): ``q0`` is a static deflection,
          not a rigid translation; a base with a contact carries a static
          spring force ``g0 != 0``, its apparent mass diverges like
          ``1/omega^2`` and is ``nan`` here. The total still has a limit,
          ``sum_i m_i q0_i`` along ``direction`` (Newton's second law for the
          whole body); by reciprocity (``K``, ``C``, ``M`` symmetric) the
          total under ``seat`` excitation equals the seat-pan apparent mass
          under ``platform`` excitation at every frequency.

        Returns ``{"seat_pan", "backrest", "floor", "total"}`` -> float [kg].
        """
        col = {"x": 0, "z": 1}[direction]
        U = self.E[:, col]
        T = self._T_sym

        def solve(rhs):  # K^-1 rhs on the symmetric subspace (exact, see _assemble)
            return T @ np.linalg.solve(self._K_sym, T.T @ rhs)

        q0 = solve(-(self.K_qu @ U))
        q1 = solve(-(self.C @ q0 + self.C_qu @ U))
        q2 = solve(-(self.C @ q1 + self.M @ q0))
        g0 = self.K_qu.T @ q0 + self.K_uu @ U
        g1 = self.K_qu.T @ q1 + self.C_qu.T @ q0 + self.C_uu @ U
        g2 = self.K_qu.T @ q2 + self.C_qu.T @ q1
        # "vanishes": below rounding of the terms it is the difference of
        tol0 = 1e-9 * max(np.abs(self.K_uu).max(), 1.0)
        tol1 = 1e-9 * max(np.abs(self.C_uu).max(), 1.0)
        out = {}
        for i, b in enumerate(BASES):
            k = 2 * i + col
            out[b] = float(g2[k]) if abs(g0[k]) <= tol0 and abs(g1[k]) <= tol1 else np.nan
        axis = np.zeros(self.n)
        axis[col::2] = 1.0
        out["total"] = float(axis @ self.M @ q0)
        return out

    # --- modes ------------------------------------------------------------------

    def modes(self) -> dict:
        """Modes with the bases held fixed.

        Returns ``undamped_hz`` (sorted), ``undamped_shapes`` (n, n_modes,
        mass-normalised), ``damped_hz``, ``damping_ratio`` and
        ``damped_shapes`` (one per complex pair, displacement part), and
        ``dof_names``. Frequencies in Hz.
        """
        m = np.diag(self.M)
        Minv_half = 1.0 / np.sqrt(m)
        Ks = self.K * Minv_half[:, None] * Minv_half[None, :]
        lam, V = np.linalg.eigh(Ks)
        if lam.min() <= 0:
            raise ModelError("stiffness matrix is singular: the model is not restrained by seat, backrest or floor")
        shapes = V * Minv_half[:, None]
        ss = self.state_space_free()
        ev, EV = np.linalg.eig(ss.A)
        keep = ev.imag > 1e-9
        ev, EV = ev[keep], EV[:, keep]
        order = np.argsort(np.abs(ev))
        ev, EV = ev[order], EV[:, order]
        wn = np.abs(ev)
        return {
            "dof_names": self.dof_names,
            "undamped_hz": np.sqrt(lam) / (2 * np.pi),
            "undamped_shapes": shapes,
            "damped_hz": ev.imag / (2 * np.pi),
            "natural_hz": wn / (2 * np.pi),
            "damping_ratio": -ev.real / wn,
            "damped_shapes": EV[: self.n],
            "overdamped_count": int(np.sum(np.abs(np.linalg.eigvals(ss.A).imag) <= 1e-9)),
        }

    # --- time domain ----------------------------------------------------------

    def state_space_free(self) -> StateSpace:
        """``x = [q, q']`` with the bases fixed and no input: for modes."""
        n = self.n
        Minv = 1.0 / np.diag(self.M)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv[:, None] * self.K
        A[n:, n:] = -Minv[:, None] * self.C
        return StateSpace(
            A,
            np.zeros((2 * n, 0)),
            np.eye(2 * n),
            np.zeros((2 * n, 0)),
            (),
            tuple([f"{d}" for d in self.dof_names] + [f"der({d})" for d in self.dof_names]),
        )

    def state_space(self, reduced: bool = False) -> StateSpace:
        """State space driven by seat-point motion.

        State ``x = [q, q']`` (body displacement [m] and velocity [m/s]);
        with ``reduced=True`` the state is that of the left/right-symmetric
        subspace (one coordinate per mass group and axis, 40 states instead of
        64), which is exact because the seat point moves in the sagittal
        plane; the outputs are the same.
        Input ``w = [x_s, z_s, vx_s, vz_s]``: seat-point displacement [m] and
        velocity [m/s]; with ``supports="separate"`` ``w`` is the displacement
        of every base (:attr:`base_names`, [m]) then its velocity [m/s]
        (input names ``seat_pan.x`` ... ``floor.z``, ``v(seat_pan.x)`` ...).
        Outputs: every DOF's displacement [m], velocity [m/s]
        and acceleration [m/s2] (names ``pos(head.z)``, ``vel(...)``,
        ``acc(...)``), then the force the occupant exerts on each base
        ``force(seat_pan.z)`` [N] and the totals ``force(total.x)``,
        (with ``supports="separate"`` also ``still_force(<base>)`` [N], the
        force on each base were it held still: no direct feedthrough),
        ``force(total.z)``.
        """
        n = self.n
        Minv = 1.0 / np.diag(self.M)
        A = self.state_space_free().A
        E = self.input_map
        m = E.shape[1]  # input displacements: 2 (seat point) or 6 (separate supports)
        Kqs = self.K_qu @ E  # (n, m)
        Cqs = self.C_qu @ E
        B = np.zeros((2 * n, 2 * m))
        B[n:, :m] = -Minv[:, None] * Kqs
        B[n:, m:] = -Minv[:, None] * Cqs
        # outputs
        rows_C, rows_D, names = [], [], []
        I = np.eye(n)
        for i, d in enumerate(self.dof_names):
            rows_C.append(np.concatenate([I[i], np.zeros(n)]))
            rows_D.append(np.zeros(2 * m))
            names.append(f"pos({d})")
        for i, d in enumerate(self.dof_names):
            rows_C.append(np.concatenate([np.zeros(n), I[i]]))
            rows_D.append(np.zeros(2 * m))
            names.append(f"vel({d})")
        for i, d in enumerate(self.dof_names):
            rows_C.append(A[n + i])
            rows_D.append(B[n + i])
            names.append(f"acc({d})")
        # base forces (base_force_matrices), u = E w_pos
        F = self.base_force_matrices()
        Fq, Fv, Fu, Fuv = F.q, F.v, F.u @ E, F.uv @ E
        for i, bname in enumerate(self.base_names):
            rows_C.append(np.concatenate([Fq[i], Fv[i]]))
            rows_D.append(np.concatenate([Fu[i], Fuv[i]]))
            names.append(f"force({bname})")
        for ax, off in (("x", 0), ("z", 1)):
            sel = [off, 2 + off, 4 + off]
            rows_C.append(np.concatenate([Fq[sel].sum(0), Fv[sel].sum(0)]))
            rows_D.append(np.concatenate([Fu[sel].sum(0), Fuv[sel].sum(0)]))
            names.append(f"force(total.{ax})")
        if self.supports == "separate":
            # the force on a support held still (u = u' = 0): the part from the body's motion alone, no direct
            # feedthrough; a seat adds the rest, the contact impedance times its own surfaces' motion
            # (ridecomfort_core.seat.occupant_contact_impedance)
            for i, bname in enumerate(self.base_names):
                rows_C.append(np.concatenate([Fq[i], Fv[i]]))
                rows_D.append(np.zeros(2 * m))
                names.append(f"still_force({bname})")
        Cy, Dy = np.array(rows_C), np.array(rows_D)
        if self.supports == "seat_point":
            inputs = ("x", "z", "vx", "vz")
        else:
            inputs = self.base_names + tuple(f"v({b})" for b in self.base_names)
        if not reduced:
            return StateSpace(
                A,
                B,
                Cy,
                Dy,
                inputs,
                tuple(names),
                tuple(list(self.dof_names) + [f"der({d})" for d in self.dof_names]),
            )
        T = self._T_sym
        r = T.shape[1]
        Mr_inv = np.linalg.inv(self._M_sym)
        Ar = np.zeros((2 * r, 2 * r))
        Ar[:r, r:] = np.eye(r)
        Ar[r:, :r] = -Mr_inv @ self._K_sym
        Ar[r:, r:] = -Mr_inv @ self._C_sym
        Br = np.zeros((2 * r, 2 * m))
        Br[r:] = Mr_inv @ T.T @ (self.M @ B[n:])
        P = np.zeros((2 * n, 2 * r))
        P[:n, :r] = T
        P[n:, r:] = T
        groups = list(dict.fromkeys(SEGMENT_GROUP[sg] for sg in self.segments))
        rnames = [f"{g}.{ax}" for g in groups for ax in ("x", "z")]
        return StateSpace(Ar, Br, Cy @ P, Dy, inputs, tuple(names), tuple(rnames + [f"der({d})" for d in rnames]))


# --- parameter documents (mapping <-> parameters; the callers do the file I/O) ---

PARAMETER_UNITS = {"mass": "kg", "stiffness": "N/m", "damping": "N.s/m"}
_TOP_KEYS = {"name", "source", "description", "units", "total_mass_kg", "masses", "connections", "fit"}


def parameters_from_mapping(data, where: str = "parameter set"):
    """Build :class:`OccupantParameters` from a parsed document (e.g. TOML).

    Every problem is collected and reported at once in one
    :class:`ParameterError` naming the segment or connection. Values outside
    the Eq. (9) bounds are not errors: they are returned as warnings.

    Returns ``(params, warnings)``.
    """
    errors = []
    if not isinstance(data, dict):
        raise ParameterError(f"{where}: expected a table of keys, got {type(data).__name__}")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        errors.append(f"unknown top-level key(s) {unknown}; valid: {', '.join(sorted(_TOP_KEYS))}")
    units = data.get("units")
    if not isinstance(units, dict):
        errors.append(f"missing [units] table; expected {PARAMETER_UNITS}")
    else:
        for k, v in PARAMETER_UNITS.items():
            if units.get(k) != v:
                errors.append(f"units.{k} must be {v!r}, got {units.get(k)!r}")
        extra = sorted(set(units) - set(PARAMETER_UNITS))
        if extra:
            errors.append(f"unknown unit key(s) {extra}; valid: {', '.join(PARAMETER_UNITS)}")
    masses = data.get("masses")
    mass_values = {}
    if not isinstance(masses, dict):
        errors.append(f"missing [masses] table with {', '.join(MASS_GROUPS)} [kg]")
    else:
        extra = sorted(set(masses) - set(MASS_GROUPS))
        if extra:
            errors.append(f"unknown mass group(s) {extra}; valid: {', '.join(MASS_GROUPS)}")
        for g in MASS_GROUPS:
            if g not in masses:
                errors.append(f"masses.{g} is missing [kg]")
                continue
            v = masses[g]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                errors.append(f"masses.{g} must be a positive number of kg, got {v!r}")
            else:
                mass_values[g] = float(v)
    conns = data.get("connections")
    contacts = {}
    if not isinstance(conns, dict):
        errors.append(f"missing [connections] tables: {', '.join(CONNECTION_GROUPS)}")
    else:
        extra = sorted(set(conns) - set(CONNECTION_GROUPS))
        if extra:
            errors.append(f"unknown connection(s) {extra}; valid: {', '.join(CONNECTION_GROUPS)}")
        for g in CONNECTION_GROUPS:
            label = f"connections.{g} ({_group_label(g)})"
            if g not in conns or not isinstance(conns[g], dict):
                errors.append(f"{label} is missing; it needs {', '.join(CONTACT_FIELDS)}")
                continue
            t = conns[g]
            extra = sorted(set(t) - set(CONTACT_FIELDS))
            if extra:
                errors.append(f"{label}: unknown key(s) {extra}; valid: {', '.join(CONTACT_FIELDS)}")
            vals = {}
            for fld in CONTACT_FIELDS:
                if fld not in t:
                    errors.append(f"{label}: {fld} is missing [{CONTACT_UNITS[fld]}]")
                    continue
                v = t[fld]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                    errors.append(f"{label}: {fld} must be a finite number of {CONTACT_UNITS[fld]}, got {v!r}")
                else:
                    vals[fld] = float(v)
            if len(vals) == 6:
                cp = ContactParameters(**vals)
                probs = cp.problems(label)
                errors.extend(probs)
                if not probs:
                    contacts[g] = cp
    if not errors and "total_mass_kg" in data:
        tm = data["total_mass_kg"]
        total = sum(mass_values[SEGMENT_GROUP[s]] for s in SEGMENTS)
        if not isinstance(tm, (int, float)) or abs(total - tm) > 1e-6 * max(1.0, abs(tm)):
            errors.append(f"total_mass_kg = {tm!r} but the segment masses add up to {total:.6g} kg")
    if errors:
        raise ParameterError(f"{where} has {len(errors)} problem(s):\n  " + "\n  ".join(errors))
    params = OccupantParameters(
        mass_values,
        contacts,
        name=str(data.get("name", "unnamed")),
        source=str(data.get("source", "")),
        notes={"fit": data.get("fit", {})},
    )
    warns = list(params.bound_warnings())
    lo, hi = PLAUSIBLE_TOTAL_MASS_KG
    if not lo <= params.total_mass <= hi:  # a unit slip (g for kg), or a typo in one segment
        g = max(mass_values, key=mass_values.get)
        warns.append(
            f"total mass {params.total_mass:.6g} kg is outside the {lo:g}-{hi:g} kg plausible for a seated "
            f"person (PLAUSIBLE_TOTAL_MASS_KG); the heaviest group is masses.{g} = {mass_values[g]:.6g} kg"
        )
    return params, warns


def parameters_to_toml(params: OccupantParameters, description: str = "", fit: dict | None = None) -> str:
    """Serialise a parameter set to the TOML document that
    :func:`parameters_from_mapping` reads."""

    def q(s):
        return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'

    fit = fit if fit is not None else params.notes.get("fit") or {}
    lines = [
        "# ridecomfort 32-DOF seated-passenger parameter set",
        "# Left and right segments/connections share one value (Eq. (9) symmetry).",
        "# Backrest contacts (thorax_backrest, lumbar_backrest, pelvis_backrest) are in the",
        "# backrest frame: x = normal to the backrest, z = along it (rotated by the backrest angle).",
    ]
    if fit.get("command"):
        seed = f" (seed {fit['seed']})" if "seed" in fit and "--seed" not in str(fit["command"]) else ""
        lines.append(f"# Reproduce: {fit['command']}{seed}; [fit] records the target(s), posture(s) and GOF.")
    if fit.get("not_identified"):
        lines.append(f"# Not identified: {fit['not_identified']}: {fit.get('not_identified_reason', '')}.")
    lines += [
        f"name = {q(params.name)}",
        f"source = {q(params.source)}",
    ]
    if description:
        lines.append(f"description = {q(description)}")
    lines.append(f"total_mass_kg = {params.total_mass!r}")
    lines += ["", "[units]"] + [f"{k} = {q(v)}" for k, v in PARAMETER_UNITS.items()]
    lines += ["", "[masses]  # kg, one per segment (left and right share)"]
    lines += [f"{g} = {params.masses[g]!r}" for g in MASS_GROUPS]
    for g in CONNECTION_GROUPS:
        c = params.contacts[g]
        lines += ["", f"[connections.{g}]  # {_group_label(g)}"]
        lines += [f"{fld} = {float(getattr(c, fld))!r}  # {CONTACT_UNITS[fld]}" for fld in CONTACT_FIELDS]
    if fit:
        lines += ["", "[fit]"]
        for k, v in fit.items():
            lines.append(f"{k} = {q(v) if isinstance(v, str) else repr(float(v)) if isinstance(v, float) else repr(v)}")
    return "\n".join(lines) + "\n"
