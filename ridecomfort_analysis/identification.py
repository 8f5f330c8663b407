"""Identification of the passenger's parameters with a multi-objective firefly
algorithm (the source study's Eqs. (8)-(10)).

Decision space and constraints (Eq. (9))
-----------------------------------------
The optimiser works on a unit hypercube ``u in [0, 1]^d``; :class:`Parametrisation`
maps every ``u`` to an admissible parameter set, so the constraints hold by
construction, not by penalty:

* left/right equality and ``kxz = kzx``, ``cxz = czx``: the parameter vector
  (:meth:`OccupantParameters.to_vector`) already stores one value per pair,
  so the 224 nominal variables are 10 masses + 17 groups x 6 entries = 112;
* direct terms ``kxx, kzz, cxx, czz``: log-uniform between the Eq. (9)
  bounds 100 and 300000 (N/m or N.s/m), ``value = lo^(1-u) hi^u`` with ``u``
  clipped to [0, 1] and the result clipped to [lo, hi] against rounding;
* cross terms: ``kxz = rho sqrt(kxx kzz)`` with ``rho = (2u - 1)(1 - 1e-12)``,
  so ``kxz^2 < kxx kzz`` and every 2x2 connection matrix is positive
  semidefinite (``|rho| <= 1`` is exactly the PSD condition);
* masses: each mass group varies within ``mass_range`` (default +/-50 %)
  around the de Leva (1996) masses (``data/segment_masses_77p3kg.csv``), and
  all masses are then scaled by one factor so that the segment masses add up
  to ``total_mass`` (77.3 kg by default) exactly (to rounding).

Objective (Eq. (8))
-------------------
``O = sum_j alpha_j lambda_j`` over STHT magnitude, STHT phase, apparent-mass
magnitude and apparent-mass phase, equal weights by default. Phase errors are
the wrapped angular differences in degrees. The raw ``lambda_j`` (sums of
squared errors over the ``p`` target frequencies) mix units (-, deg^2, kg^2,
deg^2); the default ``normalisation="gof"`` divides each by ``p s_j^2`` with
``s_j = mean |target_j|``, the denominator of the goodness of fit Eq. (10).
Then ``lambda_j_normalised = (1 - GOF_j)^2 (p - 2) / p``: every term is a
dimensionless relative error and a term's share in the objective says how much
GOF it costs. ``normalisation="raw"`` gives the study's unnormalised form.

Firefly algorithm
-----------------
Yang's firefly algorithm, vectorised over the swarm. In one iteration every
firefly moves towards each brighter one in turn (dimmest first) with
attractiveness ``beta = beta_min + (beta0 - beta_min) exp(-gamma r^2)``
(``r`` the distance divided by ``sqrt(d)``); with the distances taken at the
start of the sweep the sequence of moves composes to one convex combination,
computed for all fireflies at once. A random step ``alpha_t (U - 1/2)``
(``alpha_t = alpha0 alpha_decay^t``) follows, then the whole swarm is
evaluated in one batched solve (:class:`ridecomfort_core.batch.BatchOccupant`).
Elitism: the best set found so far replaces the worst firefly. The run stops
after ``iterations`` or when the objective falls below ``tol`` (the study's
SSE < 1e-6). Multi-objective: the non-dominated set of
(STHT error, apparent-mass error) over every evaluated firefly is kept; the
weighted sum picks the returned solution.

Prior (``prior_weight``)
------------------------
Most of the 112 entries are not determined by an STHT and an apparent mass
(:func:`identifiability`); without a prior they end wherever the search left
them. ``prior_weight = W > 0`` adds ``W mean_i (x_i - x0_i)^2`` to the
objective, ``x`` the normalised decision coordinates and ``x0`` those of the
start set (the prior): a Tikhonov (Gaussian-prior, MAP) term, weak for
``W`` of the order of the data terms. The firefly then searches the penalised
objective and a bounded Gauss-Newton polish
(``scipy.optimize.least_squares``, trust-region reflective, Jacobian by
batched central differences) finishes it on the augmented residuals
``[r(x); sqrt(W / d) (x - x0)]``. A direction the data do not see has only
the prior's gradient, so the polish returns it to ``x0`` (exactly, for a
parameter without any effect); identified directions move as the data ask.
:func:`parameter_moves` measures how far each parameter went from the prior.
"""

from __future__ import annotations

import csv
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ridecomfort_core.batch import N_PARAMETERS, BatchOccupant
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import (
    CONNECTION_GROUPS,
    CONNECTIONS,
    DAMPING_BOUNDS,
    DEFAULT_TOTAL_MASS,
    LOWER_LIMB_SEGMENTS,
    MASS_GROUPS,
    SEGMENT_GROUP,
    SEGMENTS,
    STIFFNESS_BOUNDS,
    OccupantParameters,
    Posture,
    vector_labels,
)

from .targets import Target

__all__ = [
    "STUDY_ANGLES",
    "TERMS",
    "FireflySettings",
    "FitResult",
    "JointObjective",
    "Objective",
    "Parametrisation",
    "check_constraints",
    "compare_with_differential_evolution",
    "evaluate_configurations",
    "evaluate_in_posture",
    "fit",
    "goodness_of_fit",
    "identifiability",
    "linearised_ensemble",
    "not_identified",
    "parameter_moves",
    "segment_counts",
    "target_posture",
]

#: the four Eq. (8) terms in order alpha1..alpha4
TERMS = ("stht_magnitude", "stht_phase", "apparent_mass_magnitude", "apparent_mass_phase")
#: backrest angles of the study's Fig. 4 [deg]
STUDY_ANGLES = (0.0, 18.0, 21.0, 24.0)

_MASS_CSV = Path(__file__).parent / "data" / "segment_masses_77p3kg.csv"
LABELS = tuple(vector_labels())
_NM = len(MASS_GROUPS)


def _kind(i: int) -> str:
    """'mass', 'direct' or 'cross' for a vector index."""
    if i < _NM:
        return "mass"
    field_ = (i - _NM) % 6
    return "cross" if field_ in (1, 4) else "direct"


def _bounds(i: int):
    field_ = (i - _NM) % 6
    return STIFFNESS_BOUNDS if field_ < 3 else DAMPING_BOUNDS


def de_leva_masses() -> dict:
    """Mass group -> kg from ``data/segment_masses_77p3kg.csv``."""
    out = {}
    with open(_MASS_CSV, newline="") as fh:
        rows = [ln for ln in fh if not ln.startswith("#")]
    for row in csv.DictReader(rows):
        out[row["segment"]] = float(row["mass_kg_at_77.3kg"])
    return out


def segment_counts() -> np.ndarray:
    """How many segments share each mass group (1 or 2)."""
    return np.array([sum(1 for s in SEGMENTS if SEGMENT_GROUP[s] == g) for g in MASS_GROUPS], dtype=float)


def _inactive(lower_limbs: bool) -> set:
    """Vector indices with no effect on the model without lower limbs."""
    if lower_limbs:
        return set()
    out = {MASS_GROUPS.index(g) for g in ("thigh", "leg", "foot")}
    for c in CONNECTIONS:
        touches = c.a in LOWER_LIMB_SEGMENTS or c.b in LOWER_LIMB_SEGMENTS
        # a group is inactive only if every connection of it touches a limb
        if touches and all(
            cc.a in LOWER_LIMB_SEGMENTS or cc.b in LOWER_LIMB_SEGMENTS for cc in CONNECTIONS if cc.group == c.group
        ):
            g = CONNECTION_GROUPS.index(c.group)
            out.update(_NM + 6 * g + k for k in range(6))
    return out


def effective_indices(models) -> list:
    """Vector indices that have an effect in at least one of ``models``
    (objects with ``segments`` and ``connections``, e.g.
    :class:`~ridecomfort_core.batch.BatchOccupant`): the masses of their
    segments and the entries of their connection groups."""
    groups = {c.group for m in models for c in m.connections}
    masses = {SEGMENT_GROUP[seg] for m in models for seg in m.segments}
    idx = [i for i, g in enumerate(MASS_GROUPS) if g in masses]
    for gi, g in enumerate(CONNECTION_GROUPS):
        if g in groups:
            idx.extend(range(_NM + 6 * gi, _NM + 6 * gi + 6))
    return idx


class Parametrisation:
    """Map between the unit hypercube and admissible parameter vectors.

    Parameters
    ----------
    start : OccupantParameters
        Values of the fixed parameters, and the start of the search.
    free : iterable of str or int, optional
        Labels (``"m4"``, ``"kzz4"``, ...) or vector indices left free; all by
        default. Masses are always rescaled to ``total_mass`` together.
    total_mass : float
        Sum of the 16 segment masses [kg].
    mass_range : float
        Each mass group ranges over ``(1 +/- mass_range)`` times its de Leva
        mass before the common rescaling [-].
    lower_limbs : bool
        Without lower limbs their entries are not free (when ``free`` and
        ``models`` are not given).
    models : sequence of models, optional
        The fitted models (:class:`~ridecomfort_core.batch.BatchOccupant`):
        by default only the entries with an effect in at least one of them
        are free (:func:`effective_indices`); the rest keep ``start``'s values.
    """

    def __init__(
        self,
        start: OccupantParameters,
        free=None,
        total_mass: float = DEFAULT_TOTAL_MASS,
        mass_range: float = 0.5,
        lower_limbs: bool = True,
        models=None,
    ):
        if not isinstance(start, OccupantParameters):
            raise ParameterError(f"start must be OccupantParameters, got {type(start).__name__}")
        if not (np.isfinite(total_mass) and total_mass > 0):
            raise ParameterError(f"total mass must be a positive number of kg, got {total_mass!r}")
        if not (0 < mass_range < 1):
            raise ParameterError(f"mass_range must be within (0, 1), got {mass_range!r}")
        self.start = start
        self.total_mass = float(total_mass)
        self.counts = segment_counts()
        ref = de_leva_masses()
        base = np.array([ref[g] for g in MASS_GROUPS])
        self.mass_lo = base * (1 - mass_range)
        self.mass_hi = base * (1 + mass_range)
        if free is None and models is not None:
            idx = effective_indices(models)
        elif free is None:
            idx = [i for i in range(N_PARAMETERS) if i not in _inactive(lower_limbs)]
        else:
            idx = []
            for item in free:
                if isinstance(item, (int, np.integer)):
                    if not 0 <= item < N_PARAMETERS:
                        raise ParameterError(f"free index {item} out of range 0..{N_PARAMETERS - 1}")
                    idx.append(int(item))
                elif item in LABELS:
                    idx.append(LABELS.index(item))
                else:
                    raise ParameterError(
                        f"unknown parameter label {item!r}; valid labels look like "
                        f"m4, kzz4, cxz11: {', '.join(LABELS[:14])}, ..."
                    )
            idx = sorted(set(idx))
        if not idx:
            raise ParameterError("no free parameters")
        self.free = np.array(idx, dtype=int)
        self._free_mask = np.zeros(N_PARAMETERS, bool)
        self._free_mask[self.free] = True
        v0 = start.to_vector()
        self.v0 = v0
        # decision coordinates of every vector entry (fixed ones keep their start value)
        self.u_all0 = self._encode_all(v0)
        self.x0 = self.u_all0[self.free]
        # cross terms are encoded after their direct terms
        self._cross = [i for i in range(N_PARAMETERS) if _kind(i) == "cross"]

    @property
    def dimension(self) -> int:
        return len(self.free)

    @property
    def labels(self) -> list:
        return [LABELS[i] for i in self.free]

    def _encode_all(self, v) -> np.ndarray:
        u = np.empty(N_PARAMETERS)
        for i in range(N_PARAMETERS):
            k = _kind(i)
            if k == "mass":
                u[i] = (v[i] - self.mass_lo[i]) / (self.mass_hi[i] - self.mass_lo[i])
            elif k == "direct":
                lo, hi = _bounds(i)
                u[i] = np.log(np.clip(v[i], lo, hi) / lo) / np.log(hi / lo)
            else:
                a, c = v[i - 1], v[i + 1]
                rho = v[i] / np.sqrt(a * c) if a * c > 0 else 0.0
                u[i] = (np.clip(rho, -1, 1) + 1) / 2
        return np.clip(u, 0.0, 1.0)

    def encode(self, params: OccupantParameters) -> np.ndarray:
        """Decision coordinates (free entries) of a parameter set (clipped into
        the admissible box)."""
        return self._encode_all(params.to_vector())[self.free]

    def decode(self, X) -> np.ndarray:
        """Parameter vectors (n, 112) for decision points ``X`` (n, d) or (d,)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.dimension:
            raise ParameterError(f"decision points must have {self.dimension} columns, got {X.shape}")
        U = np.tile(self.u_all0, (X.shape[0], 1))
        U[:, self.free] = np.clip(X, 0.0, 1.0)
        V = np.empty_like(U)
        # masses: box, then one scale so that sum(count * m) = total_mass
        m = self.mass_lo + U[:, :_NM] * (self.mass_hi - self.mass_lo)
        m *= (self.total_mass / (m @ self.counts))[:, None]
        V[:, :_NM] = m
        for g in range(len(CONNECTION_GROUPS)):
            o = _NM + 6 * g
            for (a, x, c), (lo, hi) in (((o, o + 1, o + 2), STIFFNESS_BOUNDS), ((o + 3, o + 4, o + 5), DAMPING_BOUNDS)):
                for j in (a, c):
                    V[:, j] = np.clip(lo ** (1.0 - U[:, j]) * hi ** U[:, j], lo, hi)  # exact at u = 0 and 1
                rho = (2 * U[:, x] - 1) * (1 - 1e-12)
                V[:, x] = rho * np.sqrt(V[:, a] * V[:, c])
                if not self._free_mask[[a, x, c]].any():  # a triple held whole keeps its start values exactly
                    V[:, [a, x, c]] = self.v0[[a, x, c]]
        return V

    def parameters(self, x, name="identified", source="", notes=None) -> OccupantParameters:
        return OccupantParameters.from_vector(self.decode(x)[0], name=name, source=source, notes=notes)


def check_constraints(params: OccupantParameters, total_mass: float = DEFAULT_TOTAL_MASS) -> list:
    """Eq. (9) violations of a parameter set, as messages (empty: admissible)."""
    out = []
    if abs(params.total_mass - total_mass) > 1e-9 * total_mass:
        out.append(f"total mass {params.total_mass!r} kg != {total_mass} kg")
    out.extend(params.bound_warnings())
    for g, c in params.contacts.items():
        for name, Mx in (("stiffness", c.K), ("damping", c.C)):
            if not np.allclose(Mx, Mx.T, rtol=0, atol=0):
                out.append(f"{g}: {name} matrix not symmetric")
            if Mx[0, 1] ** 2 > Mx[0, 0] * Mx[1, 1]:
                out.append(f"{g}: {name} matrix not positive semidefinite")
    return out


# --- goodness of fit and objective ------------------------------------------------


def _wrap_deg(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def _curves(target: Target, stht, am) -> dict:
    """(model, target) pairs per Eq. (8) term; phase pairs as (difference, target)."""
    out = {}
    if "stht" in target.magnitude:
        out["stht_magnitude"] = (np.abs(stht), target.magnitude["stht"])
        out["stht_phase"] = (_wrap_deg(np.angle(stht, deg=True) - target.phase_deg["stht"]), target.phase_deg["stht"])
    if "apparent_mass" in target.magnitude:
        out["apparent_mass_magnitude"] = (np.abs(am), target.magnitude["apparent_mass"])
        out["apparent_mass_phase"] = (
            _wrap_deg(np.angle(am, deg=True) - target.phase_deg["apparent_mass"]),
            target.phase_deg["apparent_mass"],
        )
    return out


def _errors(term: str, model, tgt):
    """Model minus target (phase: the wrapped difference is already given)."""
    return model if term.endswith("phase") else model - tgt


def goodness_of_fit(target: Target, stht, apparent_mass) -> dict:
    """Eq. (10) per response term and overall, as fractions (0.951 = 95.1 %).

    ``eps = 1 - sqrt(sum (tau_e - tau_a)^2 / (N - 2)) / (sum |tau_e| / N)``;
    the mean of ``|tau_e|`` is used so that a phase curve (negative, a lag)
    gives a positive scale. Phase differences are wrapped to +/-180 deg.
    ``overall`` is the mean of the terms present; ``deviation_percent`` is
    ``100 - 100 overall`` (the study's delta). Works on (nf,) or (n, nf).
    """
    out = {}
    for term, (model, tgt) in _curves(target, np.asarray(stht), np.asarray(apparent_mass)).items():
        e = _errors(term, model, tgt)
        N = tgt.shape[-1]
        out[term] = 1.0 - np.sqrt(np.sum(e**2, axis=-1) / (N - 2)) / np.mean(np.abs(tgt))
    vals = list(out.values())
    out["overall"] = sum(vals) / len(vals)
    out["deviation_percent"] = 100.0 - 100.0 * out["overall"]
    if np.ndim(out["overall"]) == 0:
        out = {k: float(v) for k, v in out.items()}
    return out


_POSTURE_HINT = (
    "add a header line '# Posture: backrest = none | <angle> deg; feet = supported | free; hands = lap | free' "
    "saying how it was measured (the model is built in exactly that posture)"
)


def target_posture(target: Target, backrest_angle=None) -> Posture:
    """The posture a fit against ``target`` builds the model in: the one the
    target states. Refused (:class:`ParameterError`, one line) when the target
    states none, or when ``backrest_angle`` [deg] is given and is not the
    target's (a backrest the target was not measured with, or another angle)."""
    posture = getattr(target, "posture", None)
    if posture is None:
        raise ParameterError(f"target {target.name} states no posture; {_POSTURE_HINT}")
    if backrest_angle is not None and (
        posture.backrest_angle is None or float(backrest_angle) != posture.backrest_angle
    ):
        raise ParameterError(
            f"target {target.name} was measured with {posture.label}; a fit at backrest {float(backrest_angle):g} deg "
            "would not be in its posture (leave the angle out: the target's posture is used)"
        )
    return posture


@dataclass
class Objective:
    """Eq. (8) for a target, in the target's posture, evaluated for a batch.

    Parameters
    ----------
    target : Target
        With a posture (:attr:`Target.posture`); the model is built in it.
    backrest_angle : float, optional [deg]
        Only checked: it must be the target's (:func:`target_posture`).
    lower_limbs : bool
    weights : 4 floats
        alpha1..alpha4 for STHT magnitude, STHT phase, AM magnitude, AM phase.
    normalisation : {"gof", "raw"}
        See the module docstring.
    workers : int
        Threads sharing a batch solve (default 1; on a loaded 2-core machine
        2 threads gave no gain).
    """

    target: Target
    backrest_angle: float | None = None
    lower_limbs: bool = True
    weights: tuple = (1.0, 1.0, 1.0, 1.0)
    normalisation: str = "gof"
    workers: int = 1
    evaluations: int = field(default=0, init=False)

    def __post_init__(self):
        self.posture = target_posture(self.target, self.backrest_angle)
        self.backrest_angle = self.posture.backrest_angle
        if self.normalisation not in ("gof", "raw"):
            raise ParameterError(f"normalisation must be 'gof' or 'raw', got {self.normalisation!r}")
        w = np.asarray(self.weights, dtype=float)
        if w.shape != (4,) or np.any(~np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
            raise ParameterError(f"weights must be four finite numbers >= 0, not all zero; got {self.weights!r}")
        self.weights = tuple(float(x) for x in w)
        self.model = BatchOccupant(lower_limbs=self.lower_limbs, posture=self.posture)
        p = len(self.target.frequency_hz)
        self._scale = {}
        for term, (_, tgt) in _curves(self.target, np.zeros(p, complex) + 1, np.zeros(p, complex) + 1).items():
            self._scale[term] = p * np.mean(np.abs(tgt)) ** 2 if self.normalisation == "gof" else 1.0

    def responses(self, V):
        """STHT and apparent mass (n, p) for parameter vectors ``V`` (n, 112).

        With ``workers > 1`` the batch is split into that many parts solved in
        threads (numpy's solver releases the GIL); the results do not depend
        on the split."""
        V = np.atleast_2d(V)
        f = self.target.frequency_hz
        k = max(1, min(int(self.workers), V.shape[0] // 8))
        if k == 1:
            r = self.model.response(V, f)
            return r["stht"], r["apparent_mass"]
        with ThreadPoolExecutor(k) as ex:
            parts = list(ex.map(lambda P: self.model.response(P, f), np.array_split(V, k)))
        return (np.concatenate([r["stht"] for r in parts]), np.concatenate([r["apparent_mass"] for r in parts]))

    def terms(self, V) -> dict:
        """term -> (n,) weighted lambda_j (normalised or raw)."""
        V = np.atleast_2d(V)
        self.evaluations += V.shape[0]
        stht, am = self.responses(V)
        out = {t: np.zeros(V.shape[0]) for t in TERMS}
        for term, (model, tgt) in _curves(self.target, stht, am).items():
            e = _errors(term, model, tgt)
            out[term] = self.weights[TERMS.index(term)] * np.sum(e**2, axis=-1) / self._scale[term]
        return out

    def residuals(self, V) -> np.ndarray:
        """Weighted, normalised residuals (n, m) whose sum of squares is the
        objective: each term's errors times ``sqrt(weight / scale)``."""
        V = np.atleast_2d(V)
        self.evaluations += V.shape[0]
        stht, am = self.responses(V)
        parts = []
        for term, (model, tgt) in _curves(self.target, stht, am).items():
            w = self.weights[TERMS.index(term)]
            if w > 0:
                parts.append(np.sqrt(w / self._scale[term]) * _errors(term, model, tgt))
        return np.concatenate(parts, axis=1)

    def __call__(self, V):
        """Returns (objective, stht_error, apparent_mass_error), each (n,)."""
        t = self.terms(V)
        s = t["stht_magnitude"] + t["stht_phase"]
        a = t["apparent_mass_magnitude"] + t["apparent_mass_phase"]
        return s + a, s, a


class JointObjective:
    """Several targets, each in its own posture, one parameter vector: the sum
    of their Eq. (8) objectives (each normalised by its own target, so each
    term is what it costs in that target's GOF). Same interface as
    :class:`Objective`: ``terms``, ``residuals``, ``__call__``,
    ``evaluations``; ``parts`` holds the per-target objectives."""

    def __init__(self, objectives):
        self.parts = list(objectives)
        if len(self.parts) < 2:
            raise ParameterError("a joint objective needs at least two targets")

    @property
    def evaluations(self) -> int:
        """Parameter sets evaluated (each in every target's posture: one evaluation)."""
        return self.parts[0].evaluations

    @property
    def models(self) -> list:
        return [o.model for o in self.parts]

    def terms(self, V) -> dict:
        out = None
        for o in self.parts:
            t = o.terms(V)
            out = t if out is None else {k: out[k] + t[k] for k in TERMS}
        return out

    def residuals(self, V) -> np.ndarray:
        return np.concatenate([o.residuals(V) for o in self.parts], axis=1)

    def __call__(self, V):
        t = self.terms(V)
        s = t["stht_magnitude"] + t["stht_phase"]
        a = t["apparent_mass_magnitude"] + t["apparent_mass_phase"]
        return s + a, s, a


def _objectives(obj) -> list:
    """The per-target objectives of an :class:`Objective` or :class:`JointObjective`."""
    return list(obj.parts) if isinstance(obj, JointObjective) else [obj]


# --- firefly ---------------------------------------------------------------------


@dataclass(frozen=True)
class FireflySettings:
    """Firefly algorithm settings (defaults: the study's swarm and iterations).

    swarm [-], iterations [-], tol: stop when the objective < tol (the
    study's SSE 1e-6); beta0, beta_min, gamma: attractiveness at distance 0,
    its floor and its decay with squared (dimension-normalised) distance;
    alpha0, alpha_decay: random step size in the unit box and its decay per
    iteration; init_spread: standard deviation of the initial swarm around the
    start in the unit box; random_fraction: share of the initial swarm drawn
    uniformly over the whole box.
    """

    swarm: int = 100
    iterations: int = 50
    tol: float = 1e-6
    beta0: float = 1.0
    beta_min: float = 0.05
    gamma: float = 20.0
    alpha0: float = 0.04
    alpha_decay: float = 0.97
    init_spread: float = 0.05
    random_fraction: float = 0.1

    def check(self):
        if int(self.swarm) != self.swarm or self.swarm < 2:
            raise ParameterError(f"swarm must be an integer >= 2, got {self.swarm!r}")
        if int(self.iterations) != self.iterations or self.iterations < 0:
            raise ParameterError(f"iterations must be an integer >= 0, got {self.iterations!r}")
        for name in ("beta0", "gamma", "alpha0", "alpha_decay", "init_spread"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} must be a finite number >= 0, got {v!r}")
        if not (0 <= self.beta_min <= self.beta0 <= 1):
            raise ParameterError(f"need 0 <= beta_min <= beta0 <= 1, got {self.beta_min!r}, {self.beta0!r}")
        if not (0 <= self.random_fraction <= 1):
            raise ParameterError(f"random_fraction must be within [0, 1], got {self.random_fraction!r}")


@dataclass
class FitResult:
    params: OccupantParameters
    x: np.ndarray
    objective: float
    terms: dict
    gof: dict
    evaluations: int
    iterations: int
    seconds: float
    history: list
    pareto: list
    stopped: str
    seed: int
    settings: FireflySettings
    target: Target
    #: the first target's backrest angle [deg]; None: it has no backrest
    backrest_angle: float | None = None
    lower_limbs: bool = True
    #: parameter vectors (n, 112) of the non-dominated archive, in the order of ``pareto``
    pareto_vectors: np.ndarray = None
    #: :func:`identifiability` at the optimum
    identifiability: dict = None
    #: the prior term: ``weight`` (0: none), ``penalty`` at the optimum, ``polish`` (None: not polished)
    prior: dict = None
    #: :func:`parameter_moves` from the start set (the prior) to the optimum
    moves: dict = None
    #: every target fitted (one, or several for a joint fit), each in its own posture
    targets: list = field(default_factory=list)
    #: per target: ``target`` (name), ``label``, ``posture`` (its header form), ``posture_label``, ``gof``
    per_target: list = field(default_factory=list)
    #: :func:`not_identified`: parameters no target sees, held at the start set's values
    not_identified: dict = None


def initial_swarm(par: Parametrisation, settings: FireflySettings, rng, x_start=None) -> np.ndarray:
    d = par.dimension
    x0 = par.x0 if x_start is None else np.asarray(x_start, dtype=float)
    S = settings.swarm
    X = np.clip(x0 + settings.init_spread * rng.standard_normal((S, d)), 0, 1)
    n_rand = int(round(settings.random_fraction * (S - 1)))
    if n_rand:
        X[S - n_rand :] = rng.random((n_rand, d))
    X[0] = x0
    return X


def _move(X, f, settings: FireflySettings, alpha, rng):
    """One firefly sweep for the whole swarm (see the module docstring)."""
    S, d = X.shape
    order = np.argsort(-f, kind="stable")  # dimmest (largest objective) first
    Xs, fs = X[order], f[order]
    r2 = np.sum((Xs[:, None, :] - Xs[None, :, :]) ** 2, axis=-1) / d
    beta = settings.beta_min + (settings.beta0 - settings.beta_min) * np.exp(-settings.gamma * r2)
    # firefly i (sorted) is attracted by j > i that are strictly brighter
    brighter = fs[None, :] < fs[:, None]
    beta = np.where(brighter, beta, 0.0)
    # sequential moves x <- x + b_j (x_j - x) for j in increasing brightness:
    # x_final = prod(1 - b) x + sum_j b_j prod_{k>j} (1 - b_k) x_j
    one_minus = 1.0 - beta
    # suffix products prod_{k>j}(1-b_k)
    suffix = np.cumprod(one_minus[:, ::-1], axis=1)[:, ::-1]
    after = np.concatenate([suffix[:, 1:], np.ones((S, 1))], axis=1)
    W = beta * after
    keep = suffix[:, 0]
    Xn = keep[:, None] * Xs + W @ Xs
    Xn += alpha * (rng.random((S, d)) - 0.5)
    Xn = np.clip(Xn, 0.0, 1.0)
    out = np.empty_like(X)
    out[order] = Xn
    return out


def _update_pareto(archive_f, archive_x, fs, fa, X):
    """Merge points into the non-dominated archive of (stht, am) errors."""
    F = np.concatenate([archive_f, np.stack([fs, fa], axis=1)]) if len(archive_f) else np.stack([fs, fa], axis=1)
    Xa = np.concatenate([archive_x, X]) if len(archive_x) else X.copy()
    ok = np.all(np.isfinite(F), axis=1)
    F, Xa = F[ok], Xa[ok]
    # dominated if another point is <= in both and < in one
    le = np.all(F[None, :, :] <= F[:, None, :], axis=2)
    lt = np.any(F[None, :, :] < F[:, None, :], axis=2)
    dominated = np.any(le & lt, axis=1)
    F, Xa = F[~dominated], Xa[~dominated]
    _, uniq = np.unique(F, axis=0, return_index=True)
    uniq = np.sort(uniq)
    return F[uniq], Xa[uniq]


def fit(
    target,
    start: OccupantParameters,
    backrest_angle: float | None = None,
    lower_limbs: bool = True,
    settings: FireflySettings = FireflySettings(),
    seed: int = 0,
    free=None,
    total_mass: float = DEFAULT_TOTAL_MASS,
    weights=(1.0, 1.0, 1.0, 1.0),
    normalisation: str = "gof",
    callback=None,
    x_start=None,
    name: str = "identified",
    prior_weight: float = 0.0,
    polish: bool | None = None,
    polish_evaluations: int = 30,
) -> FitResult:
    """Identify the parameters by the firefly algorithm.

    Parameters
    ----------
    target : Target or sequence of Target
        Each with a posture (:attr:`Target.posture`), in which its model is
        built; several targets are fitted jointly (:class:`JointObjective`:
        one parameter set, each target in its own posture). A target without
        a posture is refused.
    start : OccupantParameters
        Start of the search, the prior, and the values of parameters not in
        ``free``; parameters without an effect in any target's posture are
        not free by default and keep its values (:func:`not_identified`).
    backrest_angle : float, optional [deg]
        Only checked against every target's posture (a mismatch is refused).
    lower_limbs : bool
        Model configuration fitted.
    settings : FireflySettings
    seed : int
        The run is a deterministic function of the seed.
    free : labels or indices, optional
        Parameters to identify (all active ones by default).
    total_mass : float [kg]
    weights : alpha1..alpha4; normalisation : {"gof", "raw"}
    callback : callable(iteration, best_objective, evaluations), optional
        Called after every iteration (the CLI hangs its progress bar on it).
    prior_weight : float
        ``W >= 0``: weight of the prior term ``W mean (x - x0)^2`` toward the
        start set in normalised coordinates (module docstring); 0 (default):
        no prior, the study's objective.
    polish : bool, optional
        Finish with the Gauss-Newton polish (module docstring); default: only
        with a prior. ``polish=True, prior_weight=0`` separates the polish's
        own effect on the GOF from the prior's.
    polish_evaluations : int
        Most Jacobian-and-step evaluations of the polish (each one batched
        solve of ``2 d + 1`` sets) [-].

    Returns
    -------
    FitResult with the best weighted-sum solution, its Eq. (10) GOF, the
    non-dominated (STHT error, AM error) archive, and the history of the best
    objective per iteration.
    """
    settings.check()
    if not (isinstance(prior_weight, (int, float)) and np.isfinite(prior_weight) and prior_weight >= 0):
        raise ParameterError(
            f"prior_weight must be a finite number >= 0 (0: no prior; about 1e-3 is weak), got {prior_weight!r}"
        )
    if int(polish_evaluations) != polish_evaluations or polish_evaluations < 1:
        raise ParameterError(f"polish_evaluations must be an integer >= 1, got {polish_evaluations!r}")
    t0 = time.perf_counter()
    obj = make_objective(target, backrest_angle, lower_limbs, weights, normalisation)
    par = Parametrisation(start, free=free, total_mass=total_mass, models=[o.model for o in _objectives(obj)])

    def penalty(X):
        return prior_weight * np.mean((np.clip(X, 0.0, 1.0) - par.x0) ** 2, axis=-1)

    rng = np.random.default_rng(seed)
    X = initial_swarm(par, settings, rng, x_start)
    f, fs, fa = obj(par.decode(X))
    f = np.where(np.isfinite(f), f + penalty(X), np.inf)
    ib = int(np.argmin(f))
    best_x, best_f = X[ib].copy(), float(f[ib])
    pf, px = _update_pareto(np.zeros((0, 2)), np.zeros((0, par.dimension)), fs, fa, X)
    history = [best_f]
    stopped = "iterations"
    it = 0
    if callback:
        callback(0, best_f, obj.evaluations)
    for it in range(1, settings.iterations + 1):
        if best_f < settings.tol:
            stopped = "tolerance"
            it -= 1
            break
        alpha = settings.alpha0 * settings.alpha_decay ** (it - 1)
        X = _move(X, f, settings, alpha, rng)
        f, fs, fa = obj(par.decode(X))
        f = np.where(np.isfinite(f), f + penalty(X), np.inf)
        pf, px = _update_pareto(pf, px, fs, fa, X)
        ib = int(np.argmin(f))
        if f[ib] < best_f:
            best_x, best_f = X[ib].copy(), float(f[ib])
        else:  # elitism: the best so far replaces the worst firefly
            iw = int(np.argmax(f))
            X[iw], f[iw] = best_x, best_f
        history.append(best_f)
        if callback:
            callback(it, best_f, obj.evaluations)
    else:
        if best_f < settings.tol:
            stopped = "tolerance"
    record = None
    if polish is None:
        polish = prior_weight > 0
    if polish:
        best_x, record = _polish(obj, par, best_x, prior_weight, polish_evaluations)
    prior = {
        "weight": float(prior_weight),
        "point": f"the start set {start.name!r} (normalised decision coordinates)",
        "penalty": float(penalty(best_x)),
        "polish": record,
    }
    seconds = time.perf_counter() - t0
    return _result(
        par,
        obj,
        best_x,
        target,
        backrest_angle,
        lower_limbs,
        obj.evaluations,
        it,
        seconds,
        history,
        pf,
        px,
        stopped,
        seed,
        settings,
        name,
        prior,
    )


def make_objective(target, backrest_angle=None, lower_limbs=True, weights=(1.0, 1.0, 1.0, 1.0), normalisation="gof"):
    """An :class:`Objective` for one target, a :class:`JointObjective` for
    several (a list or tuple of :class:`Target`), each in its own posture."""
    targets = list(target) if isinstance(target, (list, tuple)) else [target]
    if not targets:
        raise ParameterError("no target given")
    for t in targets:
        if not isinstance(t, Target):
            raise ParameterError(
                f"a target must be a Target (ridecomfort_analysis.targets.load_target), got {type(t).__name__}"
            )
    names = [t.path or t.name for t in targets]
    if len(set(names)) != len(names):
        raise ParameterError(f"the same target given twice: {', '.join(t.name for t in targets)}")
    objs = [Objective(t, backrest_angle, lower_limbs, tuple(weights), normalisation) for t in targets]
    return objs[0] if len(objs) == 1 else JointObjective(objs)


def not_identified(par: Parametrisation, models) -> dict:
    """Parameters no fitted model sees: entries of connection groups absent
    from every target's posture (the backrest contacts for no-backrest
    targets, say) and masses of segments in none of the models. They are not
    fitted (not free unless asked) and keep the start set's values, the
    documented prior; returned as ``labels``, ``groups`` (connection groups
    and mass groups) and ``reason``."""
    seen = set(effective_indices(models))
    labels = [LABELS[i] for i in range(N_PARAMETERS) if i not in seen]
    present = {c.group for m in models for c in m.connections}
    groups = [g for g in CONNECTION_GROUPS if g not in present]
    segs = {SEGMENT_GROUP[x] for m in models for x in m.segments}
    mass_groups = [g for g in MASS_GROUPS if g not in segs]
    postures = sorted({m.posture.label for m in models})
    free = set(par.labels)
    return {
        "labels": labels,
        "groups": groups + mass_groups,
        "freed_anyway": [lab for lab in labels if lab in free],
        "reason": (
            f"no effect in any fitted posture ({'; '.join(postures)}): not identified, held at the values of the "
            f"start set {par.start.name!r} (the prior)"
        )
        if labels
        else "",
    }


def _polish(obj: Objective, par: Parametrisation, x, weight: float, max_evaluations: int):
    """Bounded Gauss-Newton (``least_squares``, ``trf``) on the data residuals
    augmented by the prior's ``sqrt(weight / d) (x - x0)``, from ``x``.
    Returns the polished point and a JSON-ready record of the polish."""
    from scipy.optimize import least_squares

    d = par.dimension
    scale = np.sqrt(weight / d)

    def fun(z):
        r = obj.residuals(par.decode(z[None, :]))[0]
        return np.concatenate([r, scale * (z - par.x0)])

    def jac(z):
        _, J, _ = _jacobian(obj, par, z)
        return np.vstack([J, scale * np.eye(d)])

    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    res = least_squares(fun, x, jac=jac, bounds=(0.0, 1.0), method="trf", max_nfev=int(max_evaluations))
    # never return a worse point than the firefly's (the polish minimises the same sum of squares)
    f0, f1 = float(fun(x) @ fun(x)), float(res.fun @ res.fun)
    keep = f1 <= f0
    return (np.clip(res.x, 0.0, 1.0) if keep else x), {
        "method": "scipy.optimize.least_squares (trf, bounds [0, 1]), Jacobian by batched central differences",
        "evaluations": int(res.nfev),
        "status": str(res.message),
        "objective_with_penalty_before": f0,
        "objective_with_penalty_after": f1 if keep else f0,
        "kept": bool(keep),
    }


def _jacobian(objective: Objective, par: Parametrisation, x, step: float = 1e-4):
    """Central-difference Jacobian (m, d) of :meth:`Objective.residuals` with
    respect to the normalised decision coordinates at ``x`` (one-sided at a
    bound), in one batched solve of ``2 d + 1`` sets. Returns ``(r0, J, V)``,
    ``V`` the decoded batch (``x``, then every ``x + step e_i``, then every
    ``x - step e_i``, clipped into [0, 1])."""
    d = par.dimension
    up = np.minimum(x + step, 1.0)
    dn = np.maximum(x - step, 0.0)
    P = np.vstack([x[None, :], np.tile(x, (d, 1)), np.tile(x, (d, 1))])
    idx = np.arange(d)
    P[1 + idx, idx] = up
    P[1 + d + idx, idx] = dn
    V = par.decode(P)
    R = objective.residuals(V)
    J = ((R[1 : 1 + d] - R[1 + d :]) / (up - dn)[:, None]).T
    return R[0], J, V


def parameter_moves(par: Parametrisation, x, not_seen=()) -> dict:
    """How far a fitted point ``x`` moved from the start set (the prior, ``par.x0``).

    Per free parameter: ``coordinate_move`` (in the normalised decision
    coordinates: 1 is the whole Eq. (9) log range of a stiffness or damping,
    the whole box of a mass, or rho from -1 to +1 for a cross term) and, for
    masses and direct stiffness and damping, ``ratio`` = value / prior value.
    Summary: root-mean-square coordinate move over all parameters, over those
    in ``not_seen`` (the :func:`identifiability` list) and over the rest;
    the largest move; how many masses and direct terms changed by more than a
    factor 1.25 (either way) and by more than a factor 2.
    """
    x = np.clip(np.asarray(x, dtype=float).ravel(), 0.0, 1.0)
    v = par.decode(x)[0][par.free]
    v0 = par.decode(par.x0)[0][par.free]
    dx = x - par.x0
    rows, ratios = [], []
    for i, lab in enumerate(par.labels):
        ratio = float(v[i] / v0[i]) if _kind(int(par.free[i])) != "cross" and v0[i] != 0 else None
        if ratio is not None:
            ratios.append(ratio)
        rows.append({"label": lab, "coordinate_move": float(dx[i]), "ratio": ratio, "prior": float(v0[i])})
    unseen = np.array([lab in set(not_seen) for lab in par.labels])

    def rms(mask):
        return float(np.sqrt(np.mean(dx[mask] ** 2))) if np.any(mask) else None

    lr = np.abs(np.log(np.array(ratios))) if ratios else np.zeros(0)
    top = int(np.argmax(np.abs(dx)))
    return {
        "rms_coordinate_move": rms(np.ones(len(dx), bool)),
        "rms_coordinate_move_not_seen": rms(unseen),
        "rms_coordinate_move_identifiable": rms(~unseen),
        "largest_move": {"label": par.labels[top], "coordinate_move": float(dx[top])},
        "changed_by_factor_over_1_25": int(np.sum(lr > np.log(1.25))),
        "changed_by_factor_over_2": int(np.sum(lr > np.log(2.0))),
        "ratio_parameters": len(ratios),
        "parameters": rows,
    }


def _result(
    par,
    obj,
    best_x,
    target,
    backrest_angle,
    lower_limbs,
    evaluations,
    iterations,
    seconds,
    history,
    pf,
    px,
    stopped,
    seed,
    settings,
    name,
    prior=None,
):
    v = par.decode(best_x)
    terms = {k: float(x[0]) for k, x in obj.terms(v).items()}
    parts = _objectives(obj)
    per_target = []
    for o in parts:
        stht, am = o.responses(v)
        per_target.append(
            {
                "target": o.target.name,
                "label": o.target.label,
                "posture": o.posture.text(),
                "posture_label": o.posture.label,
                "gof": goodness_of_fit(o.target, stht[0], am[0]),
            }
        )
    if len(parts) == 1:
        gof = per_target[0]["gof"]
    else:  # a joint fit: the mean of the targets' overall GOF
        overall = float(np.mean([r["gof"]["overall"] for r in per_target]))
        gof = {"overall": overall, "deviation_percent": 100.0 - 100.0 * overall}
    against = "; ".join(f"{r['label']} in its posture ({r['posture_label']})" for r in per_target)
    models = [o.model for o in parts]
    held = not_identified(par, models)
    params = OccupantParameters.from_vector(
        v[0],
        name=name,
        source=(
            f"identified by the firefly algorithm (ridecomfort_analysis.identification) against {against}, lower limbs "
            f"{'on' if lower_limbs else 'off'}"
            + (f"; {', '.join(held['groups'])}: {held['reason']}" if held["labels"] else "")
        ),
    )
    order = np.argsort(pf[:, 0]) if len(pf) else []
    pareto = [
        {"stht_error": float(pf[i, 0]), "apparent_mass_error": float(pf[i, 1]), "objective": float(pf[i].sum())}
        for i in order
    ]
    pareto_vectors = par.decode(px[order]) if len(pf) else np.zeros((0, N_PARAMETERS))
    ident = identifiability(obj, par, best_x)
    return FitResult(
        params=params,
        x=best_x,
        objective=float(sum(terms.values())),
        terms=terms,
        gof=gof,
        evaluations=evaluations,
        iterations=iterations,
        seconds=seconds,
        history=history,
        pareto=pareto,
        stopped=stopped,
        seed=seed,
        settings=settings,
        target=parts[0].target,
        backrest_angle=parts[0].posture.backrest_angle,
        lower_limbs=bool(lower_limbs),
        pareto_vectors=pareto_vectors,
        identifiability=ident,
        prior=prior,
        moves=parameter_moves(par, best_x, ident["not_seen"]),
        targets=[o.target for o in parts],
        per_target=per_target,
        not_identified=held,
    )


# --- identifiability ----------------------------------------------------------------

#: a direction whose singular value is below this fraction of the largest is "not seen"
IDENTIFIABLE_REL_TOL = 0.01


def identifiability(
    objective: Objective, par: Parametrisation, x, rel_tol: float = IDENTIFIABLE_REL_TOL, step: float = 1e-4
) -> dict:
    """What the fit can and cannot determine, at the decision point ``x``.

    The Jacobian ``J`` of :meth:`Objective.residuals` with respect to the
    normalised decision coordinates (each free parameter mapped to [0, 1]:
    log-scaled stiffness and damping within the Eq. (9) bounds, masses in
    their box, cross terms as a correlation) is taken by central differences
    (``step`` in those coordinates; one-sided at a bound). From its singular
    values ``s`` (largest first):

    * ``identifiable_directions``: how many ``s`` exceed ``rel_tol * s[0]``;
    * ``not_seen``: parameters lying mostly (more than half of their unit
      vector) in the span of the remaining directions: the fit cannot see
      them, they stay wherever the search left them;
    * ``at_bounds``: parameters within 1e-3 of a bound of their coordinate;
      ``near_bounds``: stiffness or damping entries within 10 % of an
      Eq. (9) bound;
    * approximate 95 % intervals from the linearised covariance
      ``sigma^2 (J^T J)^+`` on the identifiable directions, ``sigma^2 =
      |r|^2 / (m - k)`` (the misfit, not measurement noise): ``x +/- 1.96 sd``
      in the normalised coordinates, clipped to [0, 1] and decoded, so they
      never leave the bounds; ``None`` (unbounded) for a parameter not seen.

    Returns a JSON-ready dict; ``parameters`` lists, per free parameter,
    ``label, value, unit, coordinate, sensitivity`` (its column norm over the
    largest), ``null_fraction``, ``at_bound``, ``near_bound``, ``ci95``
    ([low, high] or None).
    """
    x = np.clip(np.asarray(x, dtype=float).ravel(), 0.0, 1.0)
    d = par.dimension
    if x.shape != (d,):
        raise ParameterError(f"x must have the {d} free coordinates of the parametrisation, got shape {x.shape}")
    if not (0 < rel_tol < 1) or not (0 < step < 0.5):
        raise ParameterError(f"rel_tol must be in (0, 1) and step in (0, 0.5), got {rel_tol!r} and {step!r}")
    r0, J, V = _jacobian(objective, par, x, step)  # J: (m, d)
    idx = np.arange(d)
    _, sv, Wt = np.linalg.svd(J, full_matrices=False)
    smax = float(sv[0]) if sv.size else 0.0
    k = int(np.sum(sv > rel_tol * smax)) if smax > 0 else 0
    null = Wt[k:].T  # (d, d - k) unseen directions
    null_fraction = np.sum(null**2, axis=1) if null.size else np.zeros(d)
    m = r0.size
    sigma2 = float(r0 @ r0) / max(m - k, 1)
    cov_x = (Wt[:k].T / sv[:k] ** 2) @ Wt[:k] * sigma2 if k else np.zeros((d, d))
    v0 = V[0][par.free]
    colnorm = np.linalg.norm(J, axis=0)
    sens = colnorm / colnorm.max() if colnorm.max() > 0 else colnorm
    # 95 % intervals in the normalised coordinates, clipped to [0, 1] and decoded: never outside the bounds
    sd_x = np.sqrt(np.clip(np.diag(cov_x), 0.0, None))
    ends = np.tile(x, (2 * d, 1))
    ends[idx, idx] = np.clip(x - 1.96 * sd_x, 0.0, 1.0)
    ends[d + idx, idx] = np.clip(x + 1.96 * sd_x, 0.0, 1.0)
    Vends = par.decode(ends)
    ci_lo, ci_hi = Vends[idx, par.free[idx]], Vends[d + idx, par.free[idx]]
    rows = []
    for i in range(d):
        lab = par.labels[i]
        kind = _kind(int(par.free[i]))
        unit = "kg" if kind == "mass" else ("N/m" if lab.startswith("k") else "N.s/m")
        seen = null_fraction[i] <= 0.5
        lo_i, hi_i = sorted((float(ci_lo[i]), float(ci_hi[i])))
        rows.append(
            {
                "label": lab,
                "value": float(v0[i]),
                "unit": unit,
                "coordinate": float(x[i]),
                "sensitivity": float(sens[i]),
                "null_fraction": float(null_fraction[i]),
                "at_bound": bool(x[i] <= 1e-3 or x[i] >= 1 - 1e-3),
                "near_bound": bool(
                    kind == "direct"
                    and (v0[i] <= 1.1 * _bounds(int(par.free[i]))[0] or v0[i] >= _bounds(int(par.free[i]))[1] / 1.1)
                ),
                "ci95": [lo_i, hi_i] if seen else None,
            }
        )
    return {
        "method": (
            "SVD of the central-difference Jacobian of the weighted residuals with respect to the normalised "
            f"decision coordinates (step {step:g}); directions below {rel_tol:g} x the largest singular value "
            "are not identifiable; 95 % intervals from the linearised covariance on the identifiable directions, "
            "misfit-scaled (sigma^2 = |r|^2 / (m - k)), computed in the normalised coordinates and decoded"
        ),
        "free_parameters": d,
        "residuals": m,
        "singular_values": [float(v) for v in sv],
        "relative_tolerance": rel_tol,
        "identifiable_directions": k,
        "not_seen": [r["label"] for r in rows if r["null_fraction"] > 0.5],
        "at_bounds": [r["label"] for r in rows if r["at_bound"]],
        "near_bounds": [r["label"] for r in rows if r["near_bound"]],
        "sigma2": sigma2,
        "parameters": rows,
    }


# --- uncertainty: a linearised-posterior ensemble ------------------------------------------

#: prior standard deviation, in normalised decision coordinates, of every parameter about the start set:
#: 0.1 of a stiffness's or damping's whole Eq. (9) log range is a factor 3000**0.1 = 2.2 per standard
#: deviation, a mass's tenth of its box: "a hand-chosen value, known to about a factor of two"
ENSEMBLE_PRIOR_SD = 0.1
#: the central band every ensemble reports [%]
ENSEMBLE_BAND = (5.0, 95.0)


def linearised_ensemble(
    objective,
    par: Parametrisation,
    x,
    members: int,
    seed: int = 0,
    prior_sd: float = ENSEMBLE_PRIOR_SD,
    fixed=(),
    step: float = 1e-4,
    jacobian=None,
) -> dict:
    """Parameter sets the data leave open: samples of the linearised
    posterior in the normalised decision coordinates.

    Around the fitted point ``x`` (free coordinates of ``par``) the residuals
    are linearised, ``r(x + dx) = r + J dx`` (:func:`identifiability`'s
    Jacobian); the noise variance is the misfit, ``sigma^2 = |r|^2 / (m - k)``
    (``k`` identifiable directions: the target is a smooth curve, so this is
    a model-error scale, not measurement noise); a Gaussian prior of
    standard deviation ``prior_sd`` in every coordinate holds the directions
    the data do not see. Posterior precision ``P = J^T J / sigma^2 +
    I / prior_sd^2``, covariance ``P^-1``, centred on ``x`` (a Laplace
    approximation at the fit, not a re-fit). Coordinates in ``fixed``
    (labels) are held at ``x`` (the conditional posterior: their rows and
    columns leave ``P``). Parameters that are not free (no target sees
    them) are drawn from the prior alone, about the start set. Samples are
    clipped into [0, 1] and decoded, so every member is admissible and
    inside the Eq. (9) bounds. ``jacobian``: ``(r, J)`` at ``x`` if already
    computed (:func:`_jacobian`), to draw several ensembles from one.

    Returns ``vectors`` (members, 112), ``intervals`` (per parameter: the
    linearised 90 % interval ``x +/- 1.645 sd`` clipped to [0, 1] and
    decoded, and the members' own 5/95 % values), ``sigma2``, ``prior_sd``,
    ``fixed``, ``seed`` and ``method``.
    """
    if int(members) != members or members < 1:
        raise ParameterError(f"members must be an integer >= 1, got {members!r}")
    if not (np.isfinite(prior_sd) and prior_sd > 0):
        raise ParameterError(f"prior_sd must be a positive number (normalised coordinates), got {prior_sd!r}")
    x = np.clip(np.asarray(x, dtype=float).ravel(), 0.0, 1.0)
    d = par.dimension
    unknown = [lab for lab in fixed if lab not in par.labels]
    if unknown:
        raise ParameterError(f"fixed parameter(s) {unknown} are not free in this fit; free: {', '.join(par.labels)}")
    r0, J = jacobian if jacobian is not None else _jacobian(objective, par, x, step)[:2]
    sv = np.linalg.svd(J, compute_uv=False)
    k = int(np.sum(sv > IDENTIFIABLE_REL_TOL * sv[0])) if sv.size and sv[0] > 0 else 0
    sigma2 = float(r0 @ r0) / max(r0.size - k, 1)
    P = J.T @ J / max(sigma2, 1e-300) + np.eye(d) / prior_sd**2
    keep = np.array([lab not in set(fixed) for lab in par.labels])
    cov = np.zeros((d, d))
    Pk = P[np.ix_(keep, keep)]
    cov[np.ix_(keep, keep)] = np.linalg.inv(Pk)
    cov = 0.5 * (cov + cov.T)
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(cov[np.ix_(keep, keep)] + 1e-15 * np.eye(int(keep.sum())))
    X = np.tile(x, (int(members), 1))
    X[:, keep] += rng.standard_normal((int(members), int(keep.sum()))) @ L.T
    X = np.clip(X, 0.0, 1.0)
    # every coordinate of the 112: the free ones from the posterior, the others from the prior about the start set
    full = Parametrisation(par.start, free=range(N_PARAMETERS), total_mass=par.total_mass)
    U = np.tile(par.u_all0, (int(members), 1))
    held = [i for i in range(N_PARAMETERS) if i not in set(par.free.tolist())]
    U[:, held] = np.clip(U[:, held] + prior_sd * rng.standard_normal((int(members), len(held))), 0.0, 1.0)
    U[:, par.free] = X
    V = full.decode(U)
    # linearised 90 % intervals, in normalised coordinates, then decoded
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    u_fit = par.u_all0.copy()
    u_fit[par.free] = x
    z90 = 1.6448536269514722
    rows = []
    v_fit = full.decode(u_fit[None])[0]
    for i in range(N_PARAMETERS):
        if i in set(par.free.tolist()):
            j = int(np.flatnonzero(par.free == i)[0])
            s_i, status = sd[j], ("fixed" if not keep[j] else "identified from the data and the prior")
        else:
            s_i, status = prior_sd, "not identified: the prior alone"
        lo_u, hi_u = np.clip(u_fit[i] - z90 * s_i, 0, 1), np.clip(u_fit[i] + z90 * s_i, 0, 1)
        ends = []
        for u in (lo_u, hi_u):
            w = u_fit.copy()
            w[i] = u
            ends.append(float(full.decode(w[None])[0][i]))
        lab = LABELS[i]
        q5, q95 = np.percentile(V[:, i], ENSEMBLE_BAND)
        rows.append(
            {
                "label": lab,
                "value": float(v_fit[i]),
                "unit": "kg" if _kind(i) == "mass" else ("N/m" if lab.startswith("k") else "N.s/m"),
                "status": status,
                "sd_normalised": float(s_i),
                "interval90_linearised": [min(ends), max(ends)],
                "members_p5_p95": [float(q5), float(q95)],
            }
        )
    return {
        "method": (
            "linearised posterior in the normalised decision coordinates (Laplace approximation at the fit): "
            f"precision J^T J / sigma^2 + I / {prior_sd:g}^2, sigma^2 = |r|^2 / (m - k) the misfit to the target "
            "(not measurement noise); samples clipped into [0, 1] and decoded; parameters no target sees from "
            "the prior alone; intervals linearised, misfit-scaled, computed in normalised coordinates and decoded"
        ),
        "vectors": V,
        "intervals": rows,
        "sigma2": sigma2,
        "identifiable_directions": k,
        "prior_sd": float(prior_sd),
        "fixed": list(fixed),
        "seed": int(seed),
        "members": int(members),
    }


# --- evaluation at the study's configurations ----------------------------------------


def evaluate_in_posture(params: OccupantParameters, target: Target, lower_limbs: bool = True) -> dict:
    """Eq. (10) GOF of one parameter set against ``target`` in the target's
    own posture (refused for a target without one, :func:`target_posture`)."""
    posture = target_posture(target)
    r = BatchOccupant(lower_limbs=lower_limbs, posture=posture).response(params.to_vector(), target.frequency_hz)
    return {
        "posture": posture.text(),
        "posture_label": posture.label,
        "lower_limbs": bool(lower_limbs),
        **goodness_of_fit(target, r["stht"][0], r["apparent_mass"][0]),
    }


def evaluate_configurations(
    params: OccupantParameters, target: Target, angles=STUDY_ANGLES, lower_limbs=(True, False)
) -> list:
    """Eq. (10) GOF of one parameter set at each backrest angle (``None``: no
    backrest contact), with and without lower limbs; feet and hands as the
    target's posture states (default: supported, in the lap). Returns a list
    of dicts (``backrest_angle_deg`` (None: no backrest), ``lower_limbs``,
    ``posture``, ``in_target_posture``: whether this is the posture the
    target was measured in, then the GOF). A row not in the target's posture
    compares the model in one posture with data of another."""
    v = params.to_vector()
    tp = getattr(target, "posture", None)
    rows = []
    for ll in lower_limbs:
        for a in angles:
            posture = Posture(a, tp.feet, tp.hands) if tp is not None else Posture(a)
            r = BatchOccupant(lower_limbs=ll, posture=posture).response(v, target.frequency_hz)
            g = goodness_of_fit(target, r["stht"][0], r["apparent_mass"][0])
            rows.append(
                {
                    "backrest_angle_deg": None if a is None else float(a),
                    "lower_limbs": bool(ll),
                    "posture": posture.text(),
                    "in_target_posture": posture == tp,
                    **g,
                }
            )
    return rows


# --- differential evolution at the same budget ------------------------------------------


def compare_with_differential_evolution(
    target,
    start: OccupantParameters,
    backrest_angle: float | None = None,
    lower_limbs: bool = True,
    settings: FireflySettings = FireflySettings(),
    seed: int = 0,
    free=None,
    total_mass: float = DEFAULT_TOTAL_MASS,
    weights=(1.0, 1.0, 1.0, 1.0),
    normalisation: str = "gof",
) -> FitResult:
    """``scipy.optimize.differential_evolution`` on the same objective and
    decision box, started from the same initial swarm, with ``maxiter`` equal
    to the firefly's iterations, so that both spend ``swarm x (iterations+1)``
    model evaluations (DE's population is the swarm; ``polish=False``,
    vectorised, deferred updating). Returns a :class:`FitResult`."""
    from scipy.optimize import differential_evolution

    settings.check()
    t0 = time.perf_counter()
    obj = make_objective(target, backrest_angle, lower_limbs, weights, normalisation)
    par = Parametrisation(start, free=free, total_mass=total_mass, models=[o.model for o in _objectives(obj)])
    rng = np.random.default_rng(seed)
    X0 = initial_swarm(par, settings, rng)
    history = []
    pareto = {"f": np.zeros((0, 2)), "x": np.zeros((0, par.dimension))}

    def func(xT):
        X = np.atleast_2d(xT.T)
        f, fs, fa = obj(par.decode(X))
        pareto["f"], pareto["x"] = _update_pareto(pareto["f"], pareto["x"], fs, fa, X)
        f = np.where(np.isfinite(f), f, 1e300)
        history.append(float(min(f.min(), history[-1] if history else np.inf)))
        return f

    res = differential_evolution(
        func,
        [(0.0, 1.0)] * par.dimension,
        maxiter=settings.iterations,
        init=X0,
        polish=False,
        tol=0.0,
        atol=0.0,
        seed=seed,
        vectorized=True,
        updating="deferred",
    )
    seconds = time.perf_counter() - t0
    evaluations = obj.evaluations
    return _result(
        par,
        obj,
        res.x,
        target,
        backrest_angle,
        lower_limbs,
        evaluations,
        int(res.nit),
        seconds,
        history,
        pareto["f"],
        pareto["x"],
        "differential_evolution: " + str(res.message),
        seed,
        settings,
        "differential_evolution",
    )
