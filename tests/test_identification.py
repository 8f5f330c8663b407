"""Firefly identification: constraints by construction, Eq. (10), the
normalised Eq. (8), determinism and a real round-trip fit."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.identification import (
    FireflySettings,
    Objective,
    Parametrisation,
    check_constraints,
    compare_with_differential_evolution,
    evaluate_configurations,
    evaluate_in_posture,
    fit,
    goodness_of_fit,
)
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import Target, load_target
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import (
    CONNECTIONS,
    DAMPING_BOUNDS,
    STIFFNESS_BOUNDS,
    OccupantModel,
    OccupantParameters,
)

START = load_parameters("initial")


def _assert_admissible(p: OccupantParameters, total=77.3):
    # total mass: exact up to one rounding of the scale factor
    assert abs(p.total_mass - total) <= 1e-12 * total
    for g, c in p.contacts.items():
        for Mx, (lo, hi) in ((c.K, STIFFNESS_BOUNDS), (c.C, DAMPING_BOUNDS)):
            assert Mx[0, 1] == Mx[1, 0]
            assert lo <= Mx[0, 0] <= hi and lo <= Mx[1, 1] <= hi, g
            assert Mx[0, 1] ** 2 <= Mx[0, 0] * Mx[1, 1], g  # PSD, no tolerance
            assert np.linalg.eigvalsh(Mx).min() >= -1e-9 * np.trace(Mx)
    # left/right equality, as assembled: every mirrored pair carries the same matrices
    m = OccupantModel(p)
    M = np.diag(m.M)
    for side in ("upper_arm", "forearm", "hand", "thigh", "leg", "foot"):
        assert M[m.dof(f"left_{side}")] == M[m.dof(f"right_{side}")]
    assert check_constraints(p, total) == []


def test_decoded_points_are_admissible_everywhere():
    par = Parametrisation(START)
    rng = np.random.default_rng(3)
    X = np.vstack(
        [
            rng.random((40, par.dimension)),
            np.zeros(par.dimension),
            np.ones(par.dimension),
            rng.integers(0, 2, (5, par.dimension)).astype(float),
            rng.normal(0.5, 2.0, (5, par.dimension)),
        ]
    )  # outside the box: clipped
    for v in par.decode(X):
        _assert_admissible(OccupantParameters.from_vector(v))


def test_cross_terms_reach_the_psd_limit_and_bounds_the_box():
    par = Parametrisation(START, free=["kxx4", "kxz4", "kzz4"])
    v = par.decode([[1.0, 1.0, 1.0]])[0]
    assert v[par.free[0]] == STIFFNESS_BOUNDS[1] and v[par.free[2]] == STIFFNESS_BOUNDS[1]
    assert_allclose(v[par.free[1]], STIFFNESS_BOUNDS[1], rtol=1e-11)  # rho = 1 - 1e-12
    v = par.decode([[0.0, 0.0, 0.0]])[0]
    assert v[par.free[0]] == STIFFNESS_BOUNDS[0]
    assert_allclose(v[par.free[1]], -STIFFNESS_BOUNDS[0], rtol=1e-11)


def test_other_total_mass():
    par = Parametrisation(START, total_mass=92.0)
    v = par.decode(np.random.default_rng(0).random((3, par.dimension)))
    for row in v:
        assert abs(OccupantParameters.from_vector(row).total_mass - 92.0) <= 1e-12 * 92


def test_encode_decode_round_trip():
    par = Parametrisation(START)
    assert_allclose(par.decode(par.x0)[0], START.to_vector(), rtol=1e-12, atol=1e-9)


def test_bad_free_label():
    with pytest.raises(ParameterError, match="unknown parameter label 'kyy4'"):
        Parametrisation(START, free=["kyy4"])


def test_gof_hand_example():
    # N = 4; errors (0, 0, 0, 2): sqrt(4 / 2) / 2.5 = 0.565685 -> GOF 0.434315
    f = np.array([1.0, 2.0, 3.0, 4.0])
    phase = np.array([-10.0, -20.0, -30.0, -40.0])
    t = Target(f, {"stht": np.array([1.0, 2.0, 3.0, 4.0])}, {"stht": phase})
    g = goodness_of_fit(t, np.array([1.0, 2.0, 3.0, 6.0]) * np.exp(1j * np.deg2rad(phase)), None)
    assert_allclose(g["stht_magnitude"], 1 - np.sqrt(2.0) / 2.5, rtol=1e-14)
    assert_allclose(g["stht_phase"], 1.0, rtol=0, atol=1e-14)  # same phases
    assert_allclose(g["overall"], (1 - np.sqrt(2.0) / 2.5 + 1) / 2, rtol=1e-14)
    assert_allclose(g["deviation_percent"], 100 - 100 * g["overall"], rtol=1e-14)


def test_phase_difference_is_wrapped():
    f = np.array([1.0, 2.0, 3.0])
    t = Target(f, {"stht": np.ones(3)}, {"stht": np.array([-179.0, -179.0, -179.0])})
    model = np.exp(1j * np.deg2rad(179.0)) * np.ones(3)  # 2 deg away across the cut
    g = goodness_of_fit(t, model, None)
    assert_allclose(g["stht_phase"], 1 - np.sqrt(3 * 4.0 / 1) / 179.0, rtol=1e-9)


def test_normalised_terms_are_gof_defects():
    t = load_target()
    obj = Objective(t)
    v = START.to_vector()[None]
    terms = obj.terms(v)
    stht, am = obj.responses(v)
    g = goodness_of_fit(t, stht[0], am[0])
    p = len(t.frequency_hz)
    for k in terms:
        assert_allclose(terms[k][0], (1 - g[k]) ** 2 * (p - 2) / p, rtol=1e-10)
    raw = Objective(t, normalisation="raw").terms(v)
    # raw AM magnitude term is a sum of kg^2: scale = p * mean|AM|^2
    assert_allclose(
        raw["apparent_mass_magnitude"][0],
        terms["apparent_mass_magnitude"][0] * p * np.mean(t.magnitude["apparent_mass"]) ** 2,
        rtol=1e-10,
    )
    with pytest.raises(ParameterError, match="normalisation"):
        Objective(t, normalisation="log")


# --- round trip: a target from a known 32-DOF set is fitted back ------------------

FREE = ["kzz4", "czz4", "kzz1", "czz19", "kzz11", "m4"]


def _known_set():
    v = START.to_vector()
    labels = Parametrisation(START).labels
    true = v.copy()
    for lab, factor in zip(FREE, (1.6, 0.6, 0.7, 1.5, 2.0, 1.25)):
        true[labels.index(lab)] *= factor
    true[:10] *= 77.3 / OccupantParameters.from_vector(true).total_mass
    return OccupantParameters.from_vector(true, name="known")


@pytest.fixture(scope="module")
def round_trip_target(tmp_path_factory):
    known = _known_set()
    f = np.arange(0.5, 15.01, 0.25)
    r = OccupantModel(known, 24.0).response(f)  # the single-model path, not the batch
    path = tmp_path_factory.mktemp("rt") / "known.csv"
    rows = [
        "# synthetic: responses of a known 32-DOF set (test)",
        "# Posture: backrest = 24 deg; feet = supported; hands = lap",
        "frequency_hz,stht_magnitude,stht_phase_deg,apparent_mass_kg,apparent_mass_phase_deg",
    ]
    for k in range(len(f)):
        vals = (
            f[k],
            abs(r["stht"][k]),
            np.angle(r["stht"][k], deg=True),
            abs(r["apparent_mass"][k]),
            np.angle(r["apparent_mass"][k], deg=True),
        )
        rows.append(",".join(repr(float(x)) for x in vals))
    path.write_text("\n".join(rows) + "\n")
    return load_target(path)


SMALL = FireflySettings(swarm=16, iterations=25, init_spread=0.15, random_fraction=0.0)


@pytest.fixture(scope="module")
def round_trip_fit(round_trip_target):
    return fit(round_trip_target, START, settings=SMALL, seed=1, free=FREE)


def test_round_trip_fit(round_trip_target, round_trip_fit):
    start_gof = evaluate_configurations(START, round_trip_target, angles=(24,), lower_limbs=(True,))[0]
    assert start_gof["overall"] < 0.95  # the start is genuinely off
    g = round_trip_fit.gof
    print("round trip GOF", start_gof["overall"], "->", g)
    for k in ("stht_magnitude", "stht_phase", "apparent_mass_magnitude", "apparent_mass_phase", "overall"):
        assert g[k] >= 0.99, (k, g[k])
    assert round_trip_fit.evaluations == SMALL.swarm * (round_trip_fit.iterations + 1)
    _assert_admissible(round_trip_fit.params)
    # the non-dominated archive: sorted by STHT error, AM error decreasing
    s = [p["stht_error"] for p in round_trip_fit.pareto]
    a = [p["apparent_mass_error"] for p in round_trip_fit.pareto]
    assert s == sorted(s) and a == sorted(a, reverse=True)
    best = round_trip_fit.objective
    assert min(p["objective"] for p in round_trip_fit.pareto) <= best * (1 + 1e-9)


def test_determinism(round_trip_target, round_trip_fit):
    again = fit(round_trip_target, START, settings=SMALL, seed=1, free=FREE)
    assert again.x.tolist() == round_trip_fit.x.tolist()
    assert again.history == round_trip_fit.history
    other = fit(round_trip_target, START, settings=SMALL, seed=2, free=FREE)
    assert other.x.tolist() != again.x.tolist()


def test_full_dimension_fit_is_admissible_and_improves():
    t = load_target()
    s = FireflySettings(swarm=12, iterations=4)
    res = fit(t, START, settings=s, seed=0)
    _assert_admissible(res.params)
    assert res.history == sorted(res.history, reverse=True)  # elitist: never worse
    assert res.history[-1] < res.history[0]
    assert res.evaluations == 12 * 5


def test_tolerance_stops(round_trip_target):
    res = fit(
        round_trip_target, _known_set(), settings=FireflySettings(swarm=4, iterations=10, tol=1e-6), seed=0, free=FREE
    )
    # the start is the known set itself: the first swarm already meets SSE < 1e-6
    assert res.stopped == "tolerance"
    assert res.iterations == 0 and res.evaluations == 4
    assert res.objective < 1e-6


def test_differential_evolution_same_budget(round_trip_target):
    s = FireflySettings(swarm=8, iterations=3)
    de = compare_with_differential_evolution(round_trip_target, START, settings=s, seed=0, free=FREE)
    assert de.evaluations == 8 * 4
    _assert_admissible(de.params)


def test_bad_settings():
    with pytest.raises(ParameterError, match="swarm"):
        FireflySettings(swarm=1).check()
    with pytest.raises(ParameterError, match="iterations"):
        FireflySettings(iterations=-1).check()


def test_shipped_identified_set_meets_the_goal():
    p = load_parameters("identified", strict_bounds=True)
    _assert_admissible(p)
    fitrec = p.notes["fit"]
    target = load_target()
    row = evaluate_in_posture(p, target)
    # identified in the target's own posture, and the recorded GOF is the GOF of the shipped numbers there
    assert fitrec["posture"] == target.posture.text() == "backrest = none; feet = supported; hands = lap"
    for k in ("overall", "stht_magnitude", "stht_phase", "apparent_mass_magnitude", "apparent_mass_phase"):
        assert_allclose(row[k], fitrec[f"gof_{k}"], rtol=1e-9)
    assert row["overall"] >= 0.951 and row["stht_magnitude"] >= 0.95 and row["apparent_mass_magnitude"] >= 0.95
    assert fitrec["target_synthetic"] == "yes"


@pytest.mark.parametrize("name", ["identified", "identified_iso5982"])
def test_shipped_sets_hold_what_no_target_sees_at_the_prior(name):
    """No shipped target has a backrest: the three backrest contacts are not
    identified, they are the 'initial' set's values exactly, and the set says so."""
    p, start = load_parameters(name), load_parameters("initial")
    for g in ("thorax_backrest", "lumbar_backrest", "pelvis_backrest"):
        assert p.contacts[g] == start.contacts[g]
    labels = p.notes["fit"]["not_identified"].split(", ")
    assert len(labels) == 18 and {"kxx11", "czz12", "kzz25"} <= set(labels)
    assert "prior" in p.notes["fit"]["not_identified_reason"]


def test_lower_limb_connections_exist():
    # the no-lower-limb configuration drops connections; the fit's inactive set must match
    par = Parametrisation(START, lower_limbs=False)
    limb_groups = {c.group for c in CONNECTIONS if "thigh" in c.a + c.b or "leg" in c.a + c.b or "foot" in c.a + c.b}
    assert par.dimension < Parametrisation(START).dimension
    labels = par.labels
    assert "m11" not in labels and "kzz4" in labels
    assert len(limb_groups) == 6


def test_cli_fit_json_out_and_plots(tmp_path, capsys):
    import json

    from orchestrator.cli.main import main

    out = tmp_path / "p.toml"
    png = tmp_path / "fig.png"
    rc = main(
        ["fit", "--swarm", "6", "--iterations", "2", "--seed", "3", "--json", "--out", str(out), "--plot", str(png)]
    )
    assert rc == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert d["evaluations"] == 6 * 3 and d["target_synthetic"] is True
    assert d["target"].endswith("target_stht_am_br1998.csv")
    assert set(d["gof"]) == {
        "overall",
        "stht_magnitude",
        "stht_phase",
        "apparent_mass_magnitude",
        "apparent_mass_phase",
    }
    assert all(0 < v < 1 for v in d["gof"].values())  # fractions, not percent
    # the target's own posture (no backrest) and the study's four angles, with and without lower limbs
    assert len(d["configurations"]) == 10 and d["pareto"]
    assert [r["in_target_posture"] for r in d["configurations"][:5]] == [True, False, False, False, False]
    ident = d["identifiability"]  # every fit reports what it can and cannot determine
    # the target has no backrest: its 3 contacts x 6 entries are not fitted, not free, and reported as such
    assert ident["free_parameters"] == 112 - 18 and len(ident["singular_values"]) == 112 - 18
    assert 0 < ident["identifiable_directions"] < 94 and ident["not_seen"]
    assert len(d["not_identified"]["labels"]) == 18 and "kzz11" in d["not_identified"]["labels"]
    assert d["per_target"][0]["posture"] == "backrest = none; feet = supported; hands = lap"
    assert {"at_bounds", "near_bounds", "parameters"} <= set(ident)
    assert "firefly" in cap.err  # the progress bar is on stderr
    p = load_parameters(str(out))
    _assert_admissible(p)
    assert_allclose(p.notes["fit"]["gof_overall"], d["gof"]["overall"], rtol=1e-12)
    assert png.stat().st_size > 10_000 and (tmp_path / "fig_segmental.png").stat().st_size > 10_000
    assert main(["fit", "--swarm", "1"]) == 2
    assert "swarm must be an integer >= 2" in capsys.readouterr().err


def test_apparent_mass_only_target(tmp_path, capsys):
    import json

    from orchestrator.cli.main import main

    t = load_target()
    rows = [
        "# AM only (test)",
        "# Posture: backrest = none; feet = supported; hands = lap",
        "frequency_hz,apparent_mass_kg,apparent_mass_phase_deg",
    ]
    rows += [
        f"{f!r},{m!r},{p!r}"
        for f, m, p in zip(
            t.frequency_hz.tolist(), t.magnitude["apparent_mass"].tolist(), t.phase_deg["apparent_mass"].tolist()
        )
    ]
    path = tmp_path / "am.csv"
    path.write_text("\n".join(rows) + "\n")
    assert (
        main(
            [
                "fit",
                "--target",
                str(path),
                "--swarm",
                "4",
                "--iterations",
                "1",
                "--json",
                "--out",
                str(tmp_path / "am.toml"),
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["gof"]["stht_magnitude"] is None and d["gof"]["apparent_mass_magnitude"] is not None
    assert_allclose(
        d["gof"]["overall"], (d["gof"]["apparent_mass_magnitude"] + d["gof"]["apparent_mass_phase"]) / 2, rtol=1e-12
    )
    assert "gof_stht_magnitude" not in load_parameters(str(tmp_path / "am.toml")).notes["fit"]


def test_pareto_vectors_are_admissible(round_trip_fit):
    V = round_trip_fit.pareto_vectors
    assert V.shape == (len(round_trip_fit.pareto), 112)
    for v in V:
        _assert_admissible(OccupantParameters.from_vector(v))
