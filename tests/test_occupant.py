"""The 32-DOF occupant: assembly written out by hand, limits, symmetry,
rotation, reduced model, time/frequency consistency."""

import numpy as np
import pytest

from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.linear import PolynomialInputStepper, frequency_response
from ridecomfort_core.occupant import (
    CONNECTIONS,
    SEGMENTS,
    ContactParameters,
    OccupantModel,
    OccupantParameters,
    rotation,
)


@pytest.fixture(scope="module")
def params():
    return load_parameters("initial")


@pytest.fixture(scope="module")
def model(params):
    return OccupantModel(params, backrest_angle=24.0)


def test_sizes(model):
    assert len(SEGMENTS) == 16 and len(CONNECTIONS) == 26
    assert model.M.shape == (32, 32)
    assert model.total_mass == pytest.approx(77.3, abs=1e-9)


def test_matrices_symmetric_and_mass_positive_definite(model):
    assert model.system.is_symmetric()
    assert np.all(np.linalg.eigvalsh(model.M) > 0)
    assert np.all(np.linalg.eigvalsh(model.K) > 0)  # restrained by seat, backrest and floor
    assert np.all(np.linalg.eigvalsh(model.C) >= -1e-9)


def test_hand_derived_entries(params, model):
    """Entries of K and C written out from the topology, literally."""
    c = params.contacts
    hz, tz, pz, px = (
        model.dof("head", "z"),
        model.dof("thorax", "z"),
        model.dof("pelvis", "z"),
        model.dof("pelvis", "x"),
    )
    hx = model.dof("head", "x")
    # head: only the neck
    assert model.K[hz, hz] == pytest.approx(c["neck"].kzz)
    assert model.K[hz, tz] == pytest.approx(-c["neck"].kzz)
    assert model.K[hx, hz] == pytest.approx(c["neck"].kxz)
    assert model.C[hz, hz] == pytest.approx(c["neck"].czz)
    # pelvis z: abdomen-pelvis, seat pan, two hips, thorax-pelvis, backrest (rotated by 24 deg)
    t = np.deg2rad(24.0)
    kb = c["pelvis_backrest"]
    # R K R^T, (z, z) entry: sin^2 kxx + 2 sin cos kxz + cos^2 kzz
    kzz_back = np.sin(t) ** 2 * kb.kxx + 2 * np.sin(t) * np.cos(t) * kb.kxz + np.cos(t) ** 2 * kb.kzz
    expected = c["abdomen_pelvis"].kzz + c["pelvis_seat"].kzz + 2 * c["hip"].kzz + c["thorax_pelvis"].kzz + kzz_back
    assert model.K[pz, pz] == pytest.approx(expected, rel=1e-12)
    kxz_back = np.sin(t) * np.cos(t) * (kb.kxx - kb.kzz) + (np.cos(t) ** 2 - np.sin(t) ** 2) * kb.kxz
    expected_xz = c["abdomen_pelvis"].kxz + c["pelvis_seat"].kxz + 2 * c["hip"].kxz + c["thorax_pelvis"].kxz + kxz_back
    assert model.K[px, pz] == pytest.approx(expected_xz, rel=1e-12)
    # seat-pan coupling of the pelvis: -kzz of connection 4
    assert model.K_qu[pz, model.base_names.index("seat_pan.z")] == pytest.approx(-c["pelvis_seat"].kzz)
    # left thigh z to the seat pan: connection 19
    lt = model.dof("left_thigh", "z")
    assert model.K_qu[lt, model.base_names.index("seat_pan.z")] == pytest.approx(-c["thigh_seat"].kzz)


def test_low_frequency_limits(model):
    r = model.response(np.array([1e-3]))
    assert abs(r["stht"][0]) == pytest.approx(1.0, abs=1e-6)
    assert abs(r["apparent_mass_total"][0]) == pytest.approx(model.total_mass, rel=1e-6)
    for s in SEGMENTS:
        assert abs(r["transmissibility"][s]["z"][0]) == pytest.approx(1.0, abs=1e-6)
        assert abs(r["transmissibility"][s]["x"][0]) == pytest.approx(0.0, abs=1e-6)


def test_left_right_symmetric(model):
    f = np.linspace(0.5, 20, 50)
    r = model.response(f)
    for part in ("upper_arm", "forearm", "hand", "thigh", "leg", "foot"):
        for ax in ("x", "z"):
            np.testing.assert_allclose(
                r["transmissibility"][f"left_{part}"][ax],
                r["transmissibility"][f"right_{part}"][ax],
                rtol=1e-10,
                atol=1e-12,
            )


@pytest.mark.parametrize("theta", [0.0, 18.0, 21.0, 24.0, 37.0])
def test_rotation_preserves_eigenvalues(theta):
    c = ContactParameters(kxx=12000, kxz=3000, kzz=5000, cxx=300, cxz=40, czz=200)
    R = rotation(theta)
    np.testing.assert_allclose(R @ R.T, np.eye(2), atol=1e-15)
    np.testing.assert_allclose(np.linalg.eigvalsh(R @ c.K @ R.T), np.linalg.eigvalsh(c.K), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvalsh(R @ c.C @ R.T), np.linalg.eigvalsh(c.C), rtol=1e-12)


def test_upright_backrest_is_vehicle_frame(params):
    m0 = OccupantModel(params, backrest_angle=0.0)
    c = params.contacts["thorax_backrest"]
    tx = m0.dof("thorax", "x")
    bx = m0.base_names.index("backrest.x")
    assert m0.K_qu[tx, bx] == pytest.approx(-c.kxx)


def test_lower_limbs_excluded(params):
    m = OccupantModel(params, lower_limbs=False)
    assert len(m.dof_names) == 20
    assert all(c.number not in range(13, 25) for c in m.connections)
    lower = 2 * (params.masses["thigh"] + params.masses["leg"] + params.masses["foot"])
    assert m.total_mass == pytest.approx(77.3 - lower)
    r = m.response(np.array([1e-3]))
    assert abs(r["apparent_mass_total"][0]) == pytest.approx(m.total_mass, rel=1e-6)


def test_seat_only_excitation_changes_response(params):
    a = OccupantModel(params, excitation="platform").response([5.0])["stht"][0]
    b = OccupantModel(params, excitation="seat").response([5.0])["stht"][0]
    assert abs(a - b) > 1e-3


def test_state_space_matches_frequency_response(model):
    """The time-domain state space and the direct frequency solve agree."""
    ss = model.state_space()
    f = np.array([0.7, 4.0, 11.0])
    w = 2 * np.pi * f
    H = frequency_response(ss, f)
    iz, ivz = ss.input_index("z"), ss.input_index("vz")
    r = model.response(f)
    head_pos = H[:, ss.output_index("pos(head.z)"), iz] + 1j * w * H[:, ss.output_index("pos(head.z)"), ivz]
    np.testing.assert_allclose(head_pos, r["stht"], rtol=1e-9)
    head_acc = H[:, ss.output_index("acc(head.z)"), iz] + 1j * w * H[:, ss.output_index("acc(head.z)"), ivz]
    np.testing.assert_allclose(head_acc, -(w**2) * r["stht"], rtol=1e-9)
    fz = H[:, ss.output_index("force(seat_pan.z)"), iz] + 1j * w * H[:, ss.output_index("force(seat_pan.z)"), ivz]
    # apparent mass = force on the body / acceleration = -(force on the seat) / (-w^2)
    np.testing.assert_allclose(fz / (w**2), r["apparent_mass"], rtol=1e-9)


def test_time_domain_sine_matches_frequency_response(model):
    """Exact stepping under a seat sine reaches the frequency-domain steady state."""
    ss = model.state_space()
    f0, h = 5.0, 1e-3
    st = PolynomialInputStepper(ss, h, degree=2)
    w = 2 * np.pi * f0
    n = int(6.0 / h)
    out = ss.output_index("acc(head.z)")
    acc = np.empty(n)
    for k in range(n):
        t = k * h
        z, v, a = np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t)
        st.step(np.array([0, z, 0, v]), np.array([0, v, 0, a]), np.array([0, a, 0, 0]))
        t1 = t + h
        st_out = st.output(np.array([0, np.sin(w * t1), 0, w * np.cos(w * t1)]))
        acc[k] = st_out[out]
    tail = acc[-int(1 / f0 / h) * 4 :]
    amp = 0.5 * (tail.max() - tail.min())
    expected = w**2 * abs(model.response([f0])["stht"][0])
    assert amp == pytest.approx(expected, rel=2e-3)


def test_modes(model):
    md = model.modes()
    assert np.all(np.diff(md["undamped_hz"]) >= 0)
    assert np.all(md["undamped_hz"] > 0)
    assert np.all((md["damping_ratio"] > 0) & (md["damping_ratio"] < 1))
    # mass-normalised shapes: Phi^T M Phi = I
    P = md["undamped_shapes"]
    np.testing.assert_allclose(P.T @ model.M @ P, np.eye(32), atol=1e-9)


def test_reject_non_psd():
    with pytest.raises(ValueError, match="positive semidefinite"):
        p = load_parameters("initial")
        contacts = dict(p.contacts)
        contacts["neck"] = ContactParameters(kxx=100, kxz=1000, kzz=100, cxx=100, cxz=0, czz=100)
        OccupantParameters(dict(p.masses), contacts)


@pytest.mark.parametrize("lower_limbs", [True, False])
def test_reduced_state_space_is_exact(params, lower_limbs):
    """The left/right-symmetric reduced state space gives the same outputs."""
    m = OccupantModel(params, backrest_angle=21.0, lower_limbs=lower_limbs)
    full, red = m.state_space(), m.state_space(reduced=True)
    assert red.n_states == (40 if lower_limbs else 28) and full.n_states == 2 * len(m.dof_names)
    assert red.output_names == full.output_names
    f = np.array([0.3, 2.0, 5.0, 9.0, 17.0])
    np.testing.assert_allclose(frequency_response(red, f), frequency_response(full, f), rtol=1e-9, atol=1e-9)
