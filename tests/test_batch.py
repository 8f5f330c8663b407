"""The batched evaluator equals OccupantModel.response for every configuration."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.batch import N_PARAMETERS, BatchOccupant
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import OccupantModel, OccupantParameters

F = np.linspace(0.5, 20.0, 40)


def _perturbed_sets(n=3, seed=1):
    base = load_parameters("initial").to_vector()
    rng = np.random.default_rng(seed)
    out = [base]
    for _ in range(n - 1):
        v = base * np.exp(0.3 * rng.standard_normal(base.size))
        # keep the cross terms inside the PSD limit so OccupantParameters accepts them
        for o in range(10, N_PARAMETERS, 3):
            a, c = v[o], v[o + 2]
            v[o + 1] = rng.uniform(-0.9, 0.9) * np.sqrt(a * c)
        out.append(v)
    return np.array(out)


@pytest.mark.parametrize("angle", [0.0, 18.0, 24.0])
@pytest.mark.parametrize("lower_limbs", [True, False])
@pytest.mark.parametrize("excitation", ["platform", "seat"])
@pytest.mark.parametrize("solver", ["blocks", "dense"])
def test_batch_equals_single_model(angle, lower_limbs, excitation, solver):
    V = _perturbed_sets()
    r = BatchOccupant(angle, lower_limbs, excitation, max_chunk=50_000).response(
        V, F, segments=("pelvis", "head"), solver=solver
    )
    for k, v in enumerate(V):
        ref = OccupantModel(OccupantParameters.from_vector(v), angle, lower_limbs, excitation).response(F)
        # 1e-10 relative to the curve's scale: the same linear algebra up to rounding
        for key in ("stht", "apparent_mass"):
            scale = np.max(np.abs(ref[key]))
            assert_allclose(r[key][k], ref[key], rtol=0, atol=1e-10 * scale)
        for s in ("pelvis", "head"):
            for ax in ("x", "z"):
                scale = np.max(np.abs(ref["transmissibility"][s][ax])) + 1e-30
                assert_allclose(
                    r["transmissibility"][s][ax][k], ref["transmissibility"][s][ax], rtol=0, atol=1e-10 * scale
                )


def test_fore_aft_direction_matches():
    V = _perturbed_sets(2)
    r = BatchOccupant(21.0).response(V, F, direction="x")
    ref = OccupantModel(OccupantParameters.from_vector(V[1]), 21.0).response(F, direction="x")
    assert_allclose(r["stht"][1], ref["stht"], rtol=0, atol=1e-10 * np.max(np.abs(ref["stht"])))
    assert_allclose(
        r["apparent_mass"][1], ref["apparent_mass"], rtol=0, atol=1e-10 * np.max(np.abs(ref["apparent_mass"]))
    )


def test_static_apparent_mass_limit():
    """At low frequency with everything on the seat pan (seat excitation of a
    model whose only base is the seat pan would be m_total); here: platform
    excitation, total apparent mass over all bases tends to the body mass."""
    p = load_parameters("initial")
    m = OccupantModel(p, 24.0, True)
    r = m.response([0.01])
    # sum over the three bases -> rigid-body mass 77.3 kg (closed form)
    assert_allclose(abs(r["apparent_mass_total"][0]), p.total_mass, rtol=1e-3)
    # the batch's seat-pan share is the same as the single model's
    b = BatchOccupant(24.0).response(p.to_vector(), [0.01])
    # F / omega^2 at 0.01 Hz cancels ~8 digits, so only 1e-8 is meaningful here
    assert_allclose(b["apparent_mass"][0, 0], r["apparent_mass"][0], rtol=1e-8)


def test_block_elimination_near_psd_limit():
    # cross terms at |rho| = 0.999 (nearly singular connection matrices) and the
    # Eq. (9) corner values: the unpivoted block elimination still matches LAPACK
    v = load_parameters("initial").to_vector()
    rng = np.random.default_rng(7)
    V = []
    for _ in range(4):
        w = v.copy()
        w[10:] = np.where(rng.random(v.size - 10) < 0.5, 100.0, 300000.0)
        for o in range(10, N_PARAMETERS, 3):
            w[o + 1] = 0.999 * rng.choice([-1, 1]) * np.sqrt(w[o] * w[o + 2])
        V.append(w)
    b = BatchOccupant(24.0)
    r1 = b.response(V, F, solver="blocks")
    r2 = b.response(V, F, solver="dense")
    for key in ("stht", "apparent_mass"):
        assert_allclose(r1[key], r2[key], rtol=1e-8, atol=1e-10 * np.max(np.abs(r2[key])))


def test_bad_shapes():
    with pytest.raises(ParameterError, match="shape"):
        BatchOccupant().response(np.ones((2, 5)), F)
    with pytest.raises(ParameterError, match="non-finite"):
        BatchOccupant().response(np.full(N_PARAMETERS, np.nan), F)
