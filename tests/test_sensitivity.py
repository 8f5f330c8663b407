"""OAT sensitivity (Eq. (11)): peak search against a closed form, the OAT
entries against independent single-model evaluations, and the bookkeeping."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from orchestrator.cli.main import main
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.sensitivity import NO_EFFECT, STUDY_MOST_INFLUENTIAL, sensitivity, stht_peak
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import OccupantModel, OccupantParameters, vector_labels

P = load_parameters("identified")


@pytest.fixture(scope="module")
def result():
    return sensitivity(P)


def test_peak_of_one_dof_base_transmissibility():
    # |T| = |k + i c w| / |k - m w^2 + i c w| peaks at w = wn sqrt(sqrt(1 + 8 z^2) - 1) / (2 z)
    m, k, zeta = 50.0, 5e4, 0.25
    wn = np.sqrt(k / m)
    c = 2 * zeta * m * wn
    f = np.linspace(0.5, 20, 391)
    w = 2 * np.pi * f
    T = (k + 1j * c * w) / (k - m * w**2 + 1j * c * w)
    wp = wn * np.sqrt(np.sqrt(1 + 8 * zeta**2) - 1) / (2 * zeta)
    Tp = abs((k + 1j * c * wp) / (k - m * wp**2 + 1j * c * wp))
    value, hz = stht_peak(T[None], f)
    # a parabola through 0.05 Hz samples: value to 1e-4, frequency to 1 % of a sample
    assert_allclose(value[0], Tp, rtol=1e-4)
    assert_allclose(hz[0], wp / (2 * np.pi), atol=5e-3)


def _independent_peak(params):
    model = OccupantModel(params, 24.0)
    coarse = np.arange(0.5, 20.0, 0.1)
    fc = coarse[np.argmax(np.abs(model.response(coarse)["stht"]))]
    fine = np.linspace(fc - 0.2, fc + 0.2, 2001)  # 0.0002 Hz: no interpolation needed
    return np.max(np.abs(model.response(fine)["stht"]))


@pytest.mark.parametrize("label, sign", [("m4", +1), ("kzz4", -1), ("czz4", +1), ("kzz12", +1)])
def test_entries_match_independent_single_model(result, label, sign):
    labels = vector_labels()
    v = P.to_vector()
    v[labels.index(label)] *= 1 + sign * 0.2
    base = _independent_peak(P)
    expected = (_independent_peak(OccupantParameters.from_vector(v)) - base) / base
    row = next(r for r in result["parameters"] if r["label"] == label)
    got = row["plus" if sign > 0 else "minus"]
    # Eq. (11); the two peak searches agree to ~1e-5 of the peak
    assert_allclose(got, expected, rtol=0, atol=2e-5)


def test_ranking_and_groups(result):
    rows = {r["label"]: r for r in result["parameters"]}
    scores = [rows[lab]["score"] for lab in result["ranking"]]
    assert scores == sorted(scores, reverse=True)
    assert len(result["parameters"]) == 112
    assert [len(v) for v in result["groups"].values()] == [10, 17, 17, 17, 17, 17, 17]
    assert result["evaluations"] == 1 + 2 * 112
    comp = result["study_comparison"]
    assert comp["study_most_influential"] == list(STUDY_MOST_INFLUENTIAL)
    assert set(comp["our_ranks_of_study_parameters"]) == set(STUDY_MOST_INFLUENTIAL)


def test_limbs_have_no_effect_without_them():
    r = sensitivity(P, lower_limbs=False)
    rows = {x["label"]: x for x in r["parameters"]}
    for lab in ("m11", "m12", "m13", "kzz19", "czz21", "kxx14"):
        # zero up to the rounding of the batched solve (exactly 0.0 here; not on every machine)
        assert abs(rows[lab]["plus"]) <= NO_EFFECT and abs(rows[lab]["minus"]) <= NO_EFFECT
        assert lab not in r["ranking"]


def test_indefinite_perturbation_is_flagged():
    v = P.to_vector()
    labels = vector_labels()
    i = labels.index("kxz4")
    v[i] = 0.95 * np.sqrt(v[i - 1] * v[i + 1])  # +20 % would give 1.14 sqrt(kxx kzz)
    r = sensitivity(OccupantParameters.from_vector(v, name="near-limit"))
    row = next(x for x in r["parameters"] if x["label"] == "kxz4")
    assert row["plus"] is None and "indefinite" in row["note"]
    assert row["minus"] is not None
    # a -20 % kxx4 makes kxz4^2 = 0.9025/0.8 kxx kzz > kxx kzz too
    assert next(x for x in r["parameters"] if x["label"] == "kxx4")["minus"] is None


def test_bad_delta():
    with pytest.raises(ParameterError, match="delta"):
        sensitivity(P, delta=1.5)


def test_cli_json(capsys, tmp_path):
    assert main(["sensitivity", "--json", "--delta", "0.1", "--plot", str(tmp_path / "s.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["delta"] == 0.1 and out["params"] == "identified"
    assert (tmp_path / "s.png").stat().st_size > 10_000
    assert main(["sensitivity", "--delta", "0"]) == 2
