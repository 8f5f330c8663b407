"""The identifiability report: a parameter the model cannot see (a lower-limb
connection while the lower limbs are off) is found as a zero singular value
and listed, one it can see gets a finite interval that brackets it, and the
covariance matches a hand-computed linear least-squares case."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.identification import Objective, Parametrisation, identifiability
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import load_target


@pytest.fixture(scope="module")
def setup():
    return load_target(None), load_parameters("identified")


def test_a_parameter_without_effect_is_not_seen(setup):
    target, params = setup
    # kzz14 (knee) has no effect when the lower limbs are off: a known null direction
    par = Parametrisation(params, free=["kzz4", "czz4", "kzz14", "kzz1"], lower_limbs=False)
    obj = Objective(target, lower_limbs=False)
    r = identifiability(obj, par, par.encode(params))
    sv = np.array(r["singular_values"])
    assert r["free_parameters"] == 4 and r["identifiable_directions"] == 3
    assert sv[-1] <= 1e-9 * sv[0]  # exactly zero up to rounding of the differences
    assert r["not_seen"] == ["kzz14"]
    row = {q["label"]: q for q in r["parameters"]}
    assert row["kzz14"]["ci95"] is None
    # its column norm over the largest: zero up to the rounding of the differences (0.0 on one machine, 6.7e-12
    # on another), as the smallest singular value above
    assert_allclose(row["kzz14"]["sensitivity"], 0.0, rtol=0, atol=1e-9)
    assert_allclose(row["kzz14"]["null_fraction"], 1.0, rtol=0, atol=1e-9)
    lo, hi = row["kzz4"]["ci95"]
    assert lo < row["kzz4"]["value"] < hi and np.isfinite(hi)


def test_interval_matches_linear_least_squares_by_hand(setup):
    """One free parameter: the Jacobian is a column j, var(x) = sigma^2 / j.j
    with sigma^2 = |r|^2 / (m - 1); the interval is x +/- 1.96 sd in the
    log coordinate, decoded: v (hi/lo)^(+/-1.96 sd)."""
    target, params = setup
    par = Parametrisation(params, free=["kzz4"])
    obj = Objective(target)
    x = par.encode(params)
    r = identifiability(obj, par, x, step=1e-5)
    h = 1e-5
    R = obj.residuals(par.decode(np.array([x, x + h, x - h])))
    j = (R[1] - R[2]) / (2 * h)
    sigma2 = R[0] @ R[0] / (R.shape[1] - 1)
    v = params.contacts["pelvis_seat"].kzz
    sd = np.sqrt(sigma2 / (j @ j))
    factor = (300000.0 / 100.0) ** (1.96 * sd)  # log-scaled coordinate: v = lo (hi/lo)^x
    (row,) = r["parameters"]
    assert_allclose(row["ci95"], [v / factor, v * factor], rtol=1e-6, atol=0)
    assert_allclose(r["sigma2"], sigma2, rtol=1e-12, atol=0)


def test_refuses_a_wrong_point(setup):
    target, params = setup
    par = Parametrisation(params, free=["kzz4"])
    from ridecomfort_core.errors import ParameterError

    with pytest.raises(ParameterError, match="1 free coordinates"):
        identifiability(Objective(target), par, np.zeros(3))


def test_intervals_never_leave_the_bounds(setup):
    """Every interval of the full report lies inside the Eq. (9) bounds
    (computed in the normalised coordinates and decoded), where intervals
    linear in parameter units about log-scaled values had left them."""
    target, params = setup
    obj = Objective(target)
    par = Parametrisation(params, models=[obj.model])
    r = identifiability(obj, par, par.encode(params))
    shown = 0
    for q in r["parameters"]:
        if q["ci95"] is None:
            continue
        lo, hi = q["ci95"]
        assert lo <= q["value"] * (1 + 1e-9) and q["value"] <= hi * (1 + 1e-9), q
        if q["label"][:3] in ("kxx", "kzz", "cxx", "czz"):
            assert 100.0 <= lo <= hi <= 300000.0, q
            shown += 1
    assert shown > 0 and "decoded" in r["method"]
