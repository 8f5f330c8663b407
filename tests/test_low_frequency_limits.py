"""Low-frequency limits of every excitation option (docs/model.md, "Low-
frequency limits"): closed forms and independent derivations, at f -> 0 and
exactly at 0 Hz.

* platform: rigid translation, STHT -> 1, each base's apparent mass -> its
  static share of the weight (a gravity load case solved on the full,
  unreduced matrices), the shares add up to the total mass;
* seat: static deflection against a fixed backrest and floor, STHT(0) the
  deflection of the head, the seat-pan apparent mass ~ -k_seat / omega^2
  with k_seat the Schur complement, the total apparent mass equal at every
  frequency to the platform seat-pan apparent mass (reciprocity);
* a passenger touching nothing but the seat pan: both excitations coincide
  and the seat pan carries the whole mass.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import NAMED_TARGETS, load_target
from ridecomfort_core.errors import ModelError
from ridecomfort_core.occupant import BASES, ContactParameters, OccupantModel

G_AXES = {"x": 0, "z": 1}


@pytest.fixture(scope="module")
def params():
    return load_parameters("identified")


def full_matrices(model):
    """Body-body, body-base and base-base stiffness as the unreduced blocks."""
    return model.K, model.K_qu, model.K_uu


def gravity_shares(model, axis):
    """Independent oracle: gravity (1 m/s2 along -axis) on the body with every
    base held fixed; the reaction each base gives the body, in kg."""
    K, Kqu, _ = full_matrices(model)
    col = G_AXES[axis]
    r = np.zeros(model.n)
    r[col::2] = 1.0
    weight = -model.M @ r  # body force [N per m/s2]
    q = np.linalg.solve(K, weight)  # static sag with bases fixed
    force_on_base = -(Kqu.T @ q)  # (6,): -(K_uq q + K_uu * 0)
    # reaction on the body (upward positive) per unit g = -force on base
    return {b: -force_on_base[2 * i + col] for i, b in enumerate(BASES)}


@pytest.mark.parametrize("axis", ["z", "x"])
@pytest.mark.parametrize("angle", [0.0, 24.0])
def test_platform_limits_closed_form(params, axis, angle):
    m = OccupantModel(params, backrest_angle=angle, excitation="platform")
    r = m.response([0.0], axis)
    other = "x" if axis == "z" else "z"
    # rigid translation: every segment moves with the seat point, nothing across
    assert_allclose(r["stht"][0], 1.0, rtol=0, atol=1e-12)
    for s in m.segments:
        assert_allclose(r["transmissibility"][s][axis][0], 1.0, rtol=0, atol=1e-12)
        assert_allclose(r["transmissibility"][s][other][0], 0.0, rtol=0, atol=1e-12)
    # total apparent mass = total mass exactly at 0 Hz (no inf, no nan)
    assert_allclose(r["apparent_mass_total"][0], m.total_mass, rtol=1e-12, atol=0)
    shares = gravity_shares(m, axis)
    for b, key in zip(BASES, ("apparent_mass", "apparent_mass_backrest", "apparent_mass_floor")):
        assert np.isfinite(r[key][0])
        assert_allclose(r[key][0], shares[b], rtol=1e-9, atol=1e-9)  # same load case, two derivations
    assert_allclose(sum(shares.values()), m.total_mass, rtol=1e-10, atol=0)


@pytest.mark.parametrize("excitation", ["platform", "seat"])
def test_zero_hz_value_is_the_limit(params, excitation):
    """The value returned at exactly 0 Hz is the limit of the response at
    small frequencies. Damping adds an imaginary part of O(f) (at 1e-3 Hz up
    to 8e-5 of the value, the backrest's), the real part departs by O(f^2)
    (about 3e-6 kg at 1e-3 Hz). Much lower, apparent mass computed as
    force / acceleration loses digits to cancellation (2e-6 at 1e-4 Hz),
    which is why 0 Hz is computed from the closed form instead."""
    m = OccupantModel(params, backrest_angle=24.0, excitation=excitation)
    r0 = m.response([0.0])
    r1 = m.response([1e-3])
    keys = ["stht", "apparent_mass_total"]
    if excitation == "platform":
        keys += ["apparent_mass", "apparent_mass_backrest", "apparent_mass_floor"]
    for key in keys:
        assert r0[key].imag[0] == 0.0
        assert_allclose(r0[key].real, r1[key].real, rtol=1e-6, atol=0)
        assert abs(r1[key].imag[0]) < 2e-4 * abs(r0[key][0])  # O(f), small at 1e-3 Hz


@pytest.mark.parametrize("name", ["identified", "identified_iso5982"])
def test_shipped_sets_carry_nothing_on_the_backrest_in_their_targets_posture(name):
    """Each shipped set was identified in its target's posture (no backrest):
    built in that posture the model has no backrest contact, so the backrest
    carries 0 kg; seat pan and floor share the weight, as the gravity load
    case on the unreduced matrices gives."""
    p = load_parameters(name)
    by_file = {path.name: n for n, path in NAMED_TARGETS.items()}
    posture = load_target(by_file[p.notes["fit"]["target"]]).posture
    assert not posture.backrest
    m = OccupantModel(p, posture=posture)
    s = m.static_apparent_mass("z")
    oracle = gravity_shares(m, "z")
    assert s["backrest"] == 0.0 and oracle["backrest"] == 0.0
    assert_allclose(s["seat_pan"], oracle["seat_pan"], rtol=1e-9, atol=0)
    assert_allclose(s["seat_pan"] + s["floor"], 77.30, rtol=0, atol=1e-9)
    assert_allclose(s["total"], 77.30, rtol=0, atol=1e-9)


def test_seat_excitation_static_deflection(params):
    m = OccupantModel(params, backrest_angle=24.0, excitation="seat")
    K, Kqu, Kuu = full_matrices(m)
    u = np.zeros(6)
    u[1] = 1.0  # seat pan z only
    q0 = np.linalg.solve(K, -Kqu @ u)  # unreduced static solve
    r = m.response([0.0])
    assert_allclose(r["stht"][0], q0[m.dof("head", "z")], rtol=1e-10, atol=0)
    # held by a fixed backrest and floor, the head does not follow the seat pan all the way (the point:
    # 0.74 for the set fitted with a backrest, 0.62 for today's): not 1
    assert abs(r["stht"][0] - 1.0) > 0.05
    # the total has a limit (Newton for the whole body) ...
    assert_allclose(r["apparent_mass_total"][0], (m.M @ q0)[1::2].sum(), rtol=1e-10, atol=0)
    # ... the single bases do not: nan at 0 Hz, and ~ -k_seat / omega^2 just above it
    for key in ("apparent_mass", "apparent_mass_backrest", "apparent_mass_floor"):
        assert np.isnan(r[key][0])
    k_seat = Kuu[1, 1] - Kqu[:, 1] @ np.linalg.solve(K, Kqu[:, 1])  # Schur complement [N/m]
    f = 1e-3
    w = 2 * np.pi * f
    am = m.response([f])["apparent_mass"][0]
    assert_allclose(am.real * w**2, -k_seat, rtol=1e-5, atol=0)  # O(omega^2) correction ~ 1e-7
    assert abs(np.degrees(np.angle(m.response([0.5])["apparent_mass"][0]))) > 170.0  # about -175 deg, not a mass


@pytest.mark.parametrize("axis", ["z", "x"])
def test_seat_total_equals_platform_seat_pan_at_every_frequency(params, axis):
    """Reciprocity (K, C, M symmetric): the whole body's inertia force per unit
    seat-pan motion equals the seat pan's force per unit platform motion."""
    f = np.array([0.0, 0.3, 2.0, 4.69, 11.0, 20.0])
    seat = OccupantModel(params, 24.0, excitation="seat").response(f, axis)
    plat = OccupantModel(params, 24.0, excitation="platform").response(f, axis)
    assert_allclose(seat["apparent_mass_total"], plat["apparent_mass"], rtol=1e-9, atol=1e-9)


def test_seat_pan_only_passenger_both_excitations_agree(params):
    """No backrest or floor contact: the seat pan holds everything, so the two
    excitations are the same and the seat pan carries the whole mass."""
    zero = ContactParameters(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    contacts = dict(params.contacts)
    for g in ("thorax_backrest", "lumbar_backrest", "pelvis_backrest", "foot_floor"):
        contacts[g] = zero
    p = params.with_updates(contacts=contacts)
    f = np.array([0.0, 1.0, 5.0])
    a = OccupantModel(p, 24.0, excitation="platform").response(f)
    b = OccupantModel(p, 24.0, excitation="seat").response(f)
    assert_allclose(a["stht"], b["stht"], rtol=1e-10, atol=1e-12)
    assert_allclose(b["apparent_mass"], a["apparent_mass"], rtol=1e-10, atol=1e-9)
    assert_allclose(a["apparent_mass"][0], 77.3, rtol=1e-10, atol=0)
    assert_allclose(b["apparent_mass"][0], 77.3, rtol=1e-10, atol=0)
    assert_allclose(b["stht"][0], 1.0, rtol=0, atol=1e-12)


def test_coupling_to_a_vehicle_refuses_seat_excitation(params):
    from ridecomfort_core.coupled import couple
    from ridecomfort_core.vehicle import QuarterCar

    occ = OccupantModel(params, 24.0, excitation="seat")
    with pytest.raises(ModelError, match="excitation = 'seat'.*platform"):
        couple(occ, QuarterCar())


def _vehicle_doc(excitation):
    return {
        "experiment": {"start": 0.0, "stop": 1.0, "step": 0.001},
        "fmus": {
            "road": {"fmu": "road", "role": "road"},
            "vehicle": {"fmu": "quarter_car", "role": "vehicle"},
            "occupant": {"fmu": "occupant", "role": "occupant", "parameters": {"excitation": excitation}},
        },
    }


def test_scenario_refuses_seat_excitation_on_a_vehicle():
    from orchestrator.apps.scenario import ScenarioError, parse

    with pytest.raises(ScenarioError, match=r"fmus\.occupant\.parameters\.excitation = 'seat'.*'platform'"):
        parse(_vehicle_doc("seat"))
    sc = parse(_vehicle_doc("platform"))
    assert sc.fmus["occupant"].parameters["mounting"] == "vehicle"  # the FMU is told, and refuses the same
    rig = parse(
        {
            "experiment": {"start": 0.0, "stop": 1.0, "step": 0.001},
            "fmus": {"occupant": {"fmu": "occupant", "parameters": {"excitation": "seat"}}},
            "connections": [],
        }
    )
    assert "mounting" not in rig.fmus["occupant"].parameters  # a rig without a vehicle may drive the seat pan only


@pytest.mark.fmu
@pytest.mark.parametrize(("mounting", "refused"), [("vehicle", True), ("rig", False)])
def test_occupant_fmu_refuses_seat_excitation_on_a_vehicle(built_fmus, mounting, refused):
    from fmpy.fmi1 import FMICallException

    from orchestrator.fmubuild import compliance as cp

    with cp.FmuInstance(built_fmus["occupant"], "mounted") as inst:
        if refused:
            with pytest.raises(FMICallException):  # at exitInitializationMode, or at the first doStep
                inst.initialize(excitation="seat", mounting=mounting)
                inst.slave.doStep(0.0, 1e-3)
            assert any("mounting = 'vehicle'" in m and "platform" in m for m in inst.errors()), inst.log
        else:
            inst.initialize(excitation="seat", mounting=mounting)
            inst.slave.doStep(0.0, 1e-3)
            assert inst.errors() == []
