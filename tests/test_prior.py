"""The prior option (``fit(prior_weight=W)``): on a model with a known
unidentifiable direction (a knee stiffness while the lower limbs are off has
no effect at all) the prior holds that parameter at its start value, where a
fit without the prior leaves it wherever the search went, while the goodness
of fit stays within a stated tolerance of the fit without the prior."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.identification import FireflySettings, Parametrisation, fit, parameter_moves
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import load_target
from ridecomfort_core.errors import ParameterError

FREE = ["kzz4", "czz4", "kzz14", "kzz1"]
SETTINGS = FireflySettings(swarm=16, iterations=12)


@pytest.fixture(scope="module")
def fits():
    target, start = load_target(None), load_parameters("initial")
    kw = dict(lower_limbs=False, free=FREE, settings=SETTINGS, seed=3)
    return start, fit(target, start, **kw), fit(target, start, prior_weight=1e-3, **kw)


def test_prior_keeps_an_unidentifiable_parameter_at_its_prior(fits):
    start, free_fit, prior_fit = fits
    par = Parametrisation(start, free=FREE, lower_limbs=False)
    i = par.labels.index("kzz14")
    assert prior_fit.identifiability["not_seen"] == ["kzz14"] == free_fit.identifiability["not_seen"]
    # without the prior the search moved it (the control: this test can fail)
    assert abs(free_fit.x[i] - par.x0[i]) > 1e-3
    # with it, the polish returns it to the prior: it has only the prior's gradient, a linear
    # residual, solved by one Gauss-Newton step (to least_squares' tolerances)
    assert_allclose(prior_fit.x[i], par.x0[i], rtol=0, atol=1e-6)
    row = {r["label"]: r for r in prior_fit.moves["parameters"]}["kzz14"]
    assert_allclose(row["ratio"], 1.0, rtol=1e-5, atol=0)
    assert_allclose(prior_fit.params.contacts["knee"].kzz, start.contacts["knee"].kzz, rtol=1e-5, atol=0)
    # the GOF (data only) stays within 0.005 of the fit without the prior (it improves here: the
    # polish also refines the identified directions)
    assert prior_fit.gof["overall"] >= free_fit.gof["overall"] - 0.005
    assert prior_fit.prior["weight"] == 1e-3 and prior_fit.prior["polish"]["kept"]
    assert free_fit.prior["weight"] == 0.0 and free_fit.prior["polish"] is None


def test_moves_are_measured_from_the_prior(fits):
    start, free_fit, _ = fits
    par = Parametrisation(start, free=FREE, lower_limbs=False)
    m = parameter_moves(par, free_fit.x, ["kzz14"])
    dx = free_fit.x - par.x0
    assert_allclose(m["rms_coordinate_move"], np.sqrt(np.mean(dx**2)), rtol=1e-12, atol=0)
    assert_allclose(m["rms_coordinate_move_not_seen"], abs(dx[par.labels.index("kzz14")]), rtol=1e-12, atol=0)
    # a log-scaled coordinate: value / prior = (hi / lo)^dx with hi / lo = 3000 (Eq. (9) bounds)
    ratio = {r["label"]: r["ratio"] for r in m["parameters"]}
    assert_allclose(ratio["kzz4"], 3000.0 ** dx[par.labels.index("kzz4")], rtol=1e-9, atol=0)
    assert m == free_fit.moves
    zero = parameter_moves(par, par.x0)
    assert zero["rms_coordinate_move"] == 0.0 and zero["changed_by_factor_over_1_25"] == 0


def test_without_prior_the_result_is_unchanged():
    target, start = load_target(None), load_parameters("initial")
    kw = dict(free=FREE, settings=SETTINGS, seed=1)
    a, b = fit(target, start, **kw), fit(target, start, prior_weight=0.0, polish=False, **kw)
    assert_allclose(a.x, b.x, rtol=0, atol=0)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "1e-3"])
def test_refuses_a_bad_weight(bad):
    with pytest.raises(ParameterError, match="prior_weight must be a finite number >= 0"):
        fit(load_target(None), load_parameters("initial"), free=FREE, settings=SETTINGS, prior_weight=bad)


def test_cli_reports_the_prior_and_the_moves(capsys):
    import json

    from orchestrator.cli.main import main

    args = ["fit", "--swarm", "6", "--iterations", "1", "--seed", "2", "--json"]
    assert main(args + ["--prior-weight", "0.01", "--polish-evaluations", "2"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["prior"]["weight"] == 0.01 and d["prior"]["polish"]["evaluations"] <= 2
    # every free parameter is measured: all but the 18 backrest entries, which no posture of the target has
    assert d["moves"]["ratio_parameters"] + sum(r["ratio"] is None for r in d["moves"]["parameters"]) == 112 - 18
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["prior"]["weight"] == 0.0 and d["prior"]["polish"] is None
    assert main(args + ["--prior-weight", "-1"]) == 2
    assert "prior_weight must be a finite number >= 0" in capsys.readouterr().err
