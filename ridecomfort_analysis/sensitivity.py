"""One-at-a-time sensitivity of the STHT peak (the source study's Eq. (11)).

Each of the 112 entries of the parameter vector (10 masses; 17 connection
groups x kxx, kxz, kzz, cxx, cxz, czz; left/right pairs move together, and
``kxz``/``kzx`` are one entry) is changed by ``+delta`` and ``-delta``
(relative) with all others held; the change of the STHT peak value
(magnitude maximum over 0.5-20 Hz, refined by a parabola) is

    Delta_i^{+/-} = (f(y_i^{+/-}) - f(y^0)) / f(y^0)                (11)

All ``1 + 2 x 112`` models are solved in one batched call.

As in the study's OAT, changing one mass changes the total mass (the 77.3 kg
constraint is not re-imposed), and a +20 % direct term may leave the Eq. (9)
box; both are local derivatives, not admissible designs. A perturbation that
makes a connection matrix indefinite (``kxz^2 > kxx kzz``) is not evaluated:
its entry is ``None`` with a note.

Parameters are ranked by ``max(|Delta+|, |Delta-|)`` and grouped as the
study's Fig. 5: (a) masses, (b) direct vertical stiffness ``kzz``, (c) direct
fore-aft ``kxx``, (d) cross-coupled ``kxz``, (e)-(g) the same for damping.
"""

from __future__ import annotations

import numpy as np

from ridecomfort_core.batch import N_PARAMETERS, BatchOccupant
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import MASS_GROUPS, OccupantParameters, vector_labels

__all__ = ["GROUP_TITLES", "NO_EFFECT", "STUDY_MOST_INFLUENTIAL", "sensitivity", "stht_peak"]

#: a relative change of the peak at or below this is no effect [-]: the rounding of the batched solve, which
#: on some machines moves an entry the model does not use (a limb's, without the limbs) by ~1e-12, not 0
NO_EFFECT = 1e-9

#: the study's most influential parameters on the STHT peak (its Fig. 5 text)
STUDY_MOST_INFLUENTIAL = ("m4", "m3", "kzz4", "kzz11", "kzz12", "czz4")

GROUP_TITLES = {
    "mass": "(a) masses",
    "kzz": "(b) direct vertical stiffness kzz",
    "kxx": "(c) direct fore-aft stiffness kxx",
    "kxz": "(d) cross-coupled stiffness kxz",
    "czz": "(e) direct vertical damping czz",
    "cxx": "(f) direct fore-aft damping cxx",
    "cxz": "(g) cross-coupled damping cxz",
}

_F = np.linspace(0.5, 20.0, 391)


def _group(label: str) -> str:
    return "mass" if label.startswith("m") else label[:3]


def stht_peak(stht, f):
    """Peak value and frequency [Hz] of |STHT| per row of ``stht`` (n, nf),
    refined by a parabola through the largest sample and its neighbours."""
    y = np.abs(np.atleast_2d(stht))
    f = np.asarray(f, dtype=float)
    i = np.clip(np.argmax(y, axis=1), 1, y.shape[1] - 2)
    rows = np.arange(y.shape[0])
    y0, y1, y2 = y[rows, i - 1], y[rows, i], y[rows, i + 1]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(den < 0, 0.5 * (y0 - y2) / den, 0.0)
    d = np.clip(d, -1, 1)
    h = 0.5 * (f[i + 1] - f[i - 1])
    return y1 - 0.25 * (y0 - y2) * d, f[i] + d * h


def _psd(v) -> bool:
    for o in range(len(MASS_GROUPS), N_PARAMETERS, 3):
        a, b, c = v[o], v[o + 1], v[o + 2]
        if a < 0 or c < 0 or b * b > a * c * (1 + 1e-12):
            return False
    return bool(np.all(v[: len(MASS_GROUPS)] > 0))


def sensitivity(
    params: OccupantParameters, delta: float = 0.2, backrest_angle: float = 24.0, lower_limbs: bool = True, f=None
) -> dict:
    """OAT sensitivity of the STHT peak to every parameter.

    Parameters
    ----------
    params : OccupantParameters
    delta : float
        Relative change, 0 < delta < 1 (the study's 0.2 = 20 %) [-].
    backrest_angle : float [deg]; lower_limbs : bool
    f : array, optional
        Frequency grid for the peak search [Hz], default 0.5-20 Hz, 0.05 Hz.

    Returns
    -------
    dict: ``baseline_peak`` [-], ``baseline_peak_hz`` [Hz], ``parameters``
    (one dict per vector entry: label, group, value, plus, minus (fractions,
    Eq. (11)), their peak frequencies, score, rank, note), ``ranking`` (labels,
    most influential first, only entries that change the peak by more than
    :data:`NO_EFFECT`), ``groups``
    (Fig. 5 panel title -> labels) and ``study_comparison``.
    """
    if not isinstance(params, OccupantParameters):
        raise ParameterError(f"params must be OccupantParameters, got {type(params).__name__}")
    if not (np.isfinite(delta) and 0 < delta < 1):
        raise ParameterError(f"delta must be a fraction within (0, 1) (0.2 = 20 %), got {delta!r}")
    f = _F if f is None else np.asarray(f, dtype=float)
    labels = vector_labels()
    v0 = params.to_vector()
    V = [v0]
    feasible = []
    for i in range(N_PARAMETERS):
        for s in (+1, -1):
            v = v0.copy()
            v[i] *= 1 + s * delta
            ok = _psd(v)
            feasible.append(ok)
            V.append(v if ok else v0)
    V = np.array(V)
    model = BatchOccupant(backrest_angle, lower_limbs)
    r = model.response(V, f)
    peak, peak_hz = stht_peak(r["stht"], f)
    base, base_hz = float(peak[0]), float(peak_hz[0])
    # entries without effect on this model configuration (e.g. limbs when excluded)
    rows = []
    for i, lab in enumerate(labels):
        out = {"label": lab, "group": _group(lab), "value": float(v0[i]), "note": ""}
        for k, s in ((0, "plus"), (1, "minus")):
            j = 1 + 2 * i + k
            if feasible[2 * i + k]:
                out[s] = float((peak[j] - base) / base)
                out[f"{s}_peak_hz"] = float(peak_hz[j])
            else:
                out[s] = None
                out[f"{s}_peak_hz"] = None
                out["note"] = (
                    f"{'+' if k == 0 else '-'}{100 * delta:g} % makes a connection matrix indefinite "
                    "(kxz^2 > kxx kzz); not evaluated"
                )
        vals = [abs(x) for x in (out["plus"], out["minus"]) if x is not None]
        out["score"] = max(vals) if vals else 0.0
        if v0[i] == 0:
            out["note"] = "value is 0: a relative change has no effect"
        rows.append(out)
    order = sorted(range(len(rows)), key=lambda k: -rows[k]["score"])
    for rank, k in enumerate(order, 1):
        rows[k]["rank"] = rank
    ranking = [rows[k]["label"] for k in order if rows[k]["score"] > NO_EFFECT]
    groups = {}
    for key, title in GROUP_TITLES.items():
        groups[title] = [r_["label"] for r_ in rows if r_["group"] == key]
    by = {r_["label"]: r_ for r_ in rows}
    top = ranking[: len(STUDY_MOST_INFLUENTIAL)]
    comparison = {
        "study_most_influential": list(STUDY_MOST_INFLUENTIAL),
        "our_ranks_of_study_parameters": {lab: by[lab]["rank"] for lab in STUDY_MOST_INFLUENTIAL},
        "our_top": top,
        "in_both_top": [lab for lab in top if lab in STUDY_MOST_INFLUENTIAL],
    }
    return {
        "params": params.name,
        "delta": float(delta),
        "backrest_angle_deg": float(backrest_angle),
        "lower_limbs": bool(lower_limbs),
        "baseline_peak": base,
        "baseline_peak_hz": base_hz,
        "parameters": rows,
        "ranking": ranking,
        "groups": groups,
        "study_comparison": comparison,
        "evaluations": int(V.shape[0]),
    }
