"""Tyre lift-off: static wheel loads from closed forms, the vehicle FMUs'
total tyre load and lift-off flag on a case computed by hand, the first
lift-off instant of a record, and the ride study's lifted frequencies."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_core.vehicle import GRAVITY, SET_A, FullCar, QuarterCar, tyre_lift_off


def test_quarter_car_static_load_is_its_weight():
    qc = QuarterCar()
    p = qc.params
    assert_allclose(qc.static_wheel_loads(), (p.sprung_mass + p.unsprung_mass) * GRAVITY, rtol=1e-12, atol=0)
    assert_allclose(qc.static_wheel_loads(77.3), (p.sprung_mass + p.unsprung_mass + 77.3) * GRAVITY, rtol=1e-12)


def test_full_car_static_loads_balance_force_and_moments():
    """Sum = weight; moments about the CG balance the seat load's (the split
    between left and right is the springs', the car being indeterminate)."""
    car = FullCar()
    p = SET_A
    W0 = car.static_wheel_loads()
    # no payload: lever rule front/rear, left = right (symmetric car)
    a, b = p.cg_to_front_axle, p.cg_to_rear_axle
    front = p.sprung_mass * GRAVITY * b / (a + b) / 2 + p.unsprung_mass_front * GRAVITY
    rear = p.sprung_mass * GRAVITY * a / (a + b) / 2 + p.unsprung_mass_rear * GRAVITY
    assert_allclose(W0, [front, front, rear, rear], rtol=1e-10, atol=0)
    m = 77.3
    dW = car.static_wheel_loads(m) - W0  # the passenger's share only
    x = car.corner_positions[:, 0]
    y = car.corner_positions[:, 1]
    assert_allclose(dW.sum(), m * GRAVITY, rtol=1e-12, atol=0)
    # the seat load acts at (seat_x forward, seat_y left) of the CG: its moments about the CG
    assert_allclose(dW @ x, m * GRAVITY * p.seat_x, rtol=1e-10, atol=1e-9)
    assert_allclose(dW @ y, m * GRAVITY * p.seat_y, rtol=1e-10, atol=1e-9)


def test_first_lift_off_of_a_record():
    t = np.arange(5) * 0.1
    loads = np.array([[10.0, 5.0], [3.0, 1.0], [-1.0, 2.0], [-2.0, -0.5], [4.0, 1.0]])
    hit = tyre_lift_off(t, loads, ("fl", "rr"))
    assert hit["time_s"] == pytest.approx(0.2) and hit["wheel"] == "fl" and hit["load_n"] == -1.0
    assert hit["wheels"] == {"fl": pytest.approx(0.2), "rr": pytest.approx(0.3)}
    assert tyre_lift_off(t, np.abs(loads), ("fl", "rr")) is None


@pytest.mark.fmu
@pytest.mark.parametrize("fmu", ["quarter_car", "full_car"])
def test_vehicle_fmu_load_and_flag_by_hand(built_fmus, fmu):
    """The linear tyre (``tyre = "linear"``): at rest, a road drop X under
    wheel fl compresses the tyre by -X at once (direct feedthrough, nothing
    has moved yet): total load = W - k_t X. With X = 2 W / k_t the load is
    -W: flag 1 and one warning; X = W / (2 k_t) leaves +W/2: flag 0."""
    from orchestrator.engine import fmuhost as cp

    model = QuarterCar() if fmu == "quarter_car" else FullCar()
    W = model.static_wheel_loads(77.3)[0]
    kt = model.tyre_stiffness[0]
    with cp.FmuInstance(built_fmus[fmu], "lift") as inst:
        inst.initialize(seat_static_mass=77.3, tyre="linear")
        inst.set(zr_fl=-W / (2 * kt))
        load, flag = inst.get("tyre_load_fl", "lift_off_fl")
        assert_allclose(load, W / 2, rtol=1e-9, atol=0)
        assert flag == 0.0
        inst.set(zr_fl=-2 * W / kt)
        load, flag = inst.get("tyre_load_fl", "lift_off_fl")
        assert_allclose(load, -W, rtol=1e-9, atol=0)
        assert flag == 1.0
        inst.get("tyre_load_fl", "lift_off_fl")  # read again: logged once only
        lifted = [m for _, _, m in inst.log if "tyre lift-off: wheel fl" in m]
        assert len(lifted) == 1 and "t = 0 s" in lifted[0]
        if fmu == "full_car":
            assert inst.get("lift_off_rr")[0] == 0.0


def test_ride_study_lifted_frequencies_are_where_dynamic_exceeds_static():
    from ridecomfort_analysis.ride_study import RideStudySettings, lift_off_assessment

    st = RideStudySettings(vehicle="quarter-car", n_frequencies=120).check()
    r = lift_off_assessment(st)
    W = r["static_load_n"]["fl"]
    qc = QuarterCar()
    assert_allclose(W, (qc.params.sprung_mass + qc.params.unsprung_mass + 77.3) * GRAVITY, rtol=1e-9)
    dyn = r["dynamic_amplitude_n"]["fl"]
    assert np.array_equal(r["lifted"], dyn > W)
    # a 25 mm sine at 1 Hz barely loads the tyre (quasi-static: the wheel follows the road)
    assert dyn[0] < 0.2 * W and not r["lifted"][0]
    assert r["first_hz"] is not None and 5.0 < r["first_hz"] < 15.0  # around wheel hop


def wheel_hop_scenario(discard_initial=0.5) -> dict:
    """The quarter car with its passenger on a 25 mm road sine at 12 Hz, 1 s
    at 1 ms, as a scenario document: the wheel leaves the road every cycle
    or so (the ride study finds lift-off from 9.2 Hz)."""
    return {
        "title": "lift-off",
        "experiment": {"start": 0.0, "stop": 1.0, "step": 0.001},
        "fmus": {"road": {"fmu": "road"}, "vehicle": {"fmu": "quarter_car"}, "occupant": {"fmu": "occupant"}},
        "road": {"mode": "harmonic", "amplitude": 0.025, "frequency": 12.0},
        "iso2631": {"discard_initial": discard_initial},
    }


_LIFT = (
    'title = "lift-off"\n[experiment]\nstart = 0.0\nstop = 1.0\nstep = 0.001\n'
    '[fmus.road]\nfmu = "road"\n[fmus.vehicle]\nfmu = "quarter_car"\n{vehicle}[fmus.occupant]\nfmu = "occupant"\n'
    '[road]\nmode = "harmonic"\namplitude = 0.025\nfrequency = 12.0\n[iso2631]\ndiscard_initial = 0.5\n'
)


@pytest.mark.fmu
@pytest.mark.slow
def test_run_warns_with_first_time_and_wheel_with_the_linear_tyre(built_fmus, tmp_path, capsys):
    """25 mm at 12 Hz on the quarter car lifts the wheel (the ride study
    finds lift-off from 9.2 Hz); with ``tyre = "linear"`` (set from the
    scenario file) the tyre pulls on the road, and run records and prints
    the first instant as not physical."""
    from orchestrator.apps.scenario import parse
    from orchestrator.cli import main as cli

    sc = parse(wheel_hop_scenario())
    assert "vehicle.tyre_load_fl" in sc.record  # recorded by default for the built-in vehicles
    assert "vehicle.airborne_time_fl" in sc.record
    path = tmp_path / "lift.toml"
    path.write_text(_LIFT.format(vehicle='[fmus.vehicle.parameters]\ntyre = "linear"\n'))
    out = tmp_path / "out"
    code = cli.main(["run", str(path), "--out", str(out), "--quiet"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    hit = summary["tyre_lift_off"]
    assert hit["wheel"] == "fl" and 0.0 < hit["time_s"] < 1.0 and hit["load_n"] < 0
    assert summary["tyre_contact"]["tyre"] == "linear" and summary["tyre_contact"]["airborne_time_s"] == {"fl": 0.0}
    err = capsys.readouterr().err
    assert "warning: tyre lift-off: wheel fl at t = " in err and "not physical" in err
    # the recorded total load is negative first at that instant and never before
    data = np.genfromtxt(out / "results.csv", delimiter=",", names=True)
    load = data["vehicletyre_load_fl"]
    k = int(np.argmax(load < 0))
    assert data["time"][k] == pytest.approx(hit["time_s"]) and np.all(load[:k] >= 0)


@pytest.mark.fmu
@pytest.mark.slow
def test_run_reports_time_in_the_air_with_the_unilateral_tyre(built_fmus, tmp_path, capsys):
    """The same ride with the default tyre: the wheel leaves the road, its
    load is never negative, no "not physical" warning, and summary.json
    gives its time in the air (the FMU's own, event located): the time its
    recorded load is 0 to within a record interval per flight, the first
    lift-off just before the first record at 0."""
    from orchestrator.cli import main as cli

    path = tmp_path / "lift.toml"
    path.write_text(_LIFT.format(vehicle=""))
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    err = capsys.readouterr().err
    assert summary["tyre_lift_off"] is None and "not physical" not in err and "tyre lift-off" not in err
    contact = summary["tyre_contact"]
    assert contact["tyre"] == "unilateral" and "fl" in contact["message"]
    air = contact["airborne_time_s"]["fl"]
    data = np.genfromtxt(out / "results.csv", delimiter=",", names=True)
    load, t = data["vehicletyre_load_fl"], data["time"]
    assert load.min() >= -1e-6 * load.max()  # never pulls (rounding at the located instants)
    off = load <= 1e-6 * load.max()
    flights = int(np.count_nonzero(np.diff(off.astype(int)) == 1))
    assert flights >= 5  # a wheel hop per road cycle or so
    # the load is 0 exactly while off the road: the recorded off samples times the interval match the
    # located time in the air to one interval per flight
    assert abs(np.count_nonzero(off) * 1e-3 - air) <= flights * 1e-3
    first = contact["first_lift_off_s"]["fl"]
    k = int(np.argmax(off))
    assert t[k - 1] <= first <= t[k] + 1e-12
