"""Vehicle models: parameter sets, matrices, signs, statics, modes and
frequency responses against closed forms and independent derivations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_core.errors import ParameterError
from ridecomfort_core.vehicle import (
    FULL_CAR_PARAMETER_SETS,
    SEAT_OUTPUTS,
    SET_A,
    FullCar,
    QuarterCar,
    QuarterCarParameters,
    full_car_parameters,
)

# --- parameter sets ----------------------------------------------------------------


def test_named_sets_match_reference_csv():
    from ridecomfort_analysis.vehicles import read_parameter_sets

    csv_sets = read_parameter_sets()
    assert list(csv_sets) == ["SET_A_Minaker_EoM", "SET_B_Jazar_example", "SET_C_Ikenaga_type"]
    for short, col in zip(FULL_CAR_PARAMETER_SETS, csv_sets):
        core, ref = FULL_CAR_PARAMETER_SETS[short], csv_sets[col]
        for field in (
            "pitch_inertia",
            "roll_inertia",
            "unsprung_mass_front",
            "unsprung_mass_rear",
            "suspension_stiffness_front",
            "suspension_stiffness_rear",
            "suspension_damping_front",
            "suspension_damping_rear",
            "tyre_stiffness_front",
            "tyre_stiffness_rear",
            "tyre_damping_front",
            "tyre_damping_rear",
            "cg_to_front_axle",
            "cg_to_rear_axle",
            "front_track",
            "rear_track",
            "antiroll_stiffness_front",
        ):
            assert getattr(core, field) == getattr(ref, field), (short, field)
        # the CSV rounds SET_A's 16975 N / 9.81 to 10 g
        assert_allclose(core.sprung_mass, ref.sprung_mass, atol=0.005)
    assert_allclose(SET_A.sprung_mass * 9.81, 16975.0, rtol=1e-12)


def test_default_seat_is_front_passenger():
    p = SET_A
    # right of the centreline (left-hand-drive car), between the axles, above the CG
    assert p.seat_y < 0 and -p.cg_to_rear_axle < p.seat_x < p.cg_to_front_axle and p.seat_h > 0
    assert abs(p.seat_y) < p.front_track / 2


def test_parameter_validation_lists_every_problem():
    with pytest.raises(ParameterError) as info:
        SET_A.with_updates(sprung_mass=-1.0, tyre_damping_rear=-5.0, front_track=float("nan"))
    msg = str(info.value)
    assert "sprung_mass must be > 0 [kg], got -1.0" in msg
    assert "tyre_damping_rear must be >= 0 [N.s/m], got -5.0" in msg
    assert "front_track must be a finite number" in msg
    with pytest.raises(ParameterError, match="unknown full-car parameter.*colour"):
        SET_A.with_updates(colour="red")
    with pytest.raises(ParameterError, match="SET_Z.*SET_A, SET_B, SET_C"):
        full_car_parameters("SET_Z")
    with pytest.raises(ParameterError, match="unsprung_mass must be > 0"):
        QuarterCarParameters(400.0, 0.0, 1e4, 1e3, 1e5)


# --- matrices -------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(FULL_CAR_PARAMETER_SETS))
def test_matrices_symmetric_positive_and_stable(name):
    car = FullCar(FULL_CAR_PARAMETER_SETS[name])
    for model in (car, QuarterCar(FULL_CAR_PARAMETER_SETS[name])):
        assert model.system.is_symmetric()
        assert np.all(np.linalg.eigvalsh(model.M) > 0)
        assert np.all(np.linalg.eigvalsh(model.K) > 0)  # tyres anchor every DOF
        assert np.all(np.linalg.eigvalsh(model.C) >= -1e-9 * np.abs(model.C).max())
        assert np.all(model.state_space().poles().real < 0)


def _rot(theta, phi):
    """Exact rotation: pitch about +y by theta, then roll about +x by phi."""
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    return Ry @ Rx


def _body_point(q, r):
    """Displacement of the body point r = (x, y, h) from the CG for q (exact
    rigid-body kinematics)."""
    return np.array([0.0, 0.0, q[0]]) + _rot(q[1], q[2]) @ r - r


def _hessian(fun, n, h=1e-4):
    H = np.zeros((n, n))
    E = np.eye(n) * h
    for i in range(n):
        for j in range(n):
            H[i, j] = (fun(E[i] + E[j]) - fun(E[i] - E[j]) - fun(-E[i] + E[j]) + fun(-E[i] - E[j])) / (4 * h * h)
    return H


@pytest.mark.parametrize("name", ["SET_A", "SET_B"])
def test_stiffness_and_damping_are_hessians_of_energy(name):
    """K = d2V/dq2 and C = d2R/dq'2 with V, R written from the rigid-body
    kinematics of the corners (independent of the assembly)."""
    p = FULL_CAR_PARAMETER_SETS[name]
    a, b, tf, tr = p.cg_to_front_axle, p.cg_to_rear_axle, p.front_track, p.rear_track
    corners = [np.array(c) for c in ([a, tf / 2, 0], [a, -tf / 2, 0], [-b, tr / 2, 0], [-b, -tr / 2, 0])]
    ks = [p.suspension_stiffness_front] * 2 + [p.suspension_stiffness_rear] * 2
    cs = [p.suspension_damping_front] * 2 + [p.suspension_damping_rear] * 2
    kt = [p.tyre_stiffness_front] * 2 + [p.tyre_stiffness_rear] * 2
    ct = [p.tyre_damping_front] * 2 + [p.tyre_damping_rear] * 2

    def deflections(q):
        return [_body_point(q, c)[2] - q[3 + i] for i, c in enumerate(corners)]

    def V(q):
        d = deflections(q)
        e = sum(0.5 * ks[i] * d[i] ** 2 + 0.5 * kt[i] * q[3 + i] ** 2 for i in range(4))
        e += 0.5 * p.antiroll_stiffness_front * ((d[0] - d[1]) / tf) ** 2
        e += 0.5 * p.antiroll_stiffness_rear * ((d[2] - d[3]) / tr) ** 2
        return e

    def R(qd):  # Rayleigh dissipation, velocities map like displacements (linear kinematics)
        d = deflections(qd)
        return sum(0.5 * cs[i] * d[i] ** 2 + 0.5 * ct[i] * qd[3 + i] ** 2 for i in range(4))

    car = FullCar(p)
    assert_allclose(_hessian(V, 7), car.K, rtol=1e-6, atol=1e-6 * np.abs(car.K).max())
    assert_allclose(_hessian(R, 7), car.C, rtol=1e-6, atol=1e-6 * np.abs(car.C).max())
    assert_allclose(
        car.M,
        np.diag(
            [
                p.sprung_mass,
                p.pitch_inertia,
                p.roll_inertia,
                p.unsprung_mass_front,
                p.unsprung_mass_front,
                p.unsprung_mass_rear,
                p.unsprung_mass_rear,
            ]
        ),
    )
    # road input: tyre spring/damper under each wheel only
    assert_allclose(car.K_road, np.vstack([np.zeros((3, 4)), np.diag(kt)]))
    assert_allclose(car.C_road, np.vstack([np.zeros((3, 4)), np.diag(ct)]))


def test_seat_map_is_linearised_rigid_body_motion_and_virtual_work():
    p = SET_A.with_updates(seat_x=0.4, seat_y=0.35, seat_h=0.25)
    car = FullCar(p)
    r = np.array([p.seat_x, p.seat_y, p.seat_h])
    h = 1e-6
    J = np.zeros((3, 7))
    for k in range(3):
        e = np.zeros(7)
        e[k] = h
        J[:, k] = (_body_point(e, r) - _body_point(-e, r)) / (2 * h)
    assert_allclose(car.T, J[[0, 2]], atol=1e-8)  # rows: fore-aft x, vertical z
    # virtual work: F . (T dq) equals the generalised force T^T F dotted with dq
    rng = np.random.default_rng(1)
    for _ in range(5):
        F, dq = rng.normal(size=2), rng.normal(size=7)
        assert_allclose(F @ (J[[0, 2]] @ dq), (car.T.T @ F) @ dq, rtol=1e-8)  # J by finite differences
    # the input matrix carries T^T in its seat-force columns
    ss = car.state_space()
    Bf = ss.B[7:, [ss.input_index("seat_force_x"), ss.input_index("seat_force_z")]]
    assert_allclose(car.M @ Bf, car.T.T, atol=1e-12)


# --- statics and signs -----------------------------------------------------------------------


def test_quarter_car_static_deflection_m_g_over_k():
    qc = QuarterCar()
    p = qc.params
    F = -77.3 * 9.81  # occupant weight pressing down on the seat [N]
    q = qc.static_deflection(seat_force_z=F)
    # body sits on suspension and tyre in series; the wheel on the tyre alone
    assert_allclose(q[0], F * (1 / p.suspension_stiffness + 1 / p.tyre_stiffness), rtol=1e-12)
    assert_allclose(q[1], F / p.tyre_stiffness, rtol=1e-12)
    assert qc.static_deflection(seat_force_x=1000.0)[0] == 0.0  # no fore-aft path


def test_quarter_car_sprung_mass_is_a_quarter_of_set_a():
    p = QuarterCar().params
    assert_allclose(p.sprung_mass, SET_A.sprung_mass / 4, rtol=1e-15)
    assert (p.unsprung_mass, p.suspension_stiffness, p.suspension_damping, p.tyre_stiffness) == (
        35.0,
        17000.0,
        1000.0,
        180000.0,
    )


@pytest.mark.parametrize("Fx, Fz", [(0.0, -758.3), (300.0, 0.0), (-200.0, 500.0)])
def test_full_car_static_deflection_against_rigid_body_on_series_springs(Fx, Fz):
    """Body on four series (suspension + tyre) springs: 3x3 statics written by
    hand: vertical force balance and pitch and roll moment balance about the CG."""
    p = SET_A.with_updates(seat_x=0.5, seat_y=-0.37, seat_h=0.3)
    car = FullCar(p)
    a, b, yf, yr = p.cg_to_front_axle, p.cg_to_rear_axle, p.front_track / 2, p.rear_track / 2
    xy = [(a, yf), (a, -yf), (-b, yr), (-b, -yr)]
    ks = [p.suspension_stiffness_front] * 2 + [p.suspension_stiffness_rear] * 2
    kt = p.tyre_stiffness_front
    ke = [k * kt / (k + kt) for k in ks]
    # corner deflection w_i = zb - x_i th + y_i ph; spring force on body -ke w_i
    A = np.zeros((3, 3))
    for (x, y), k in zip(xy, ke):
        g = np.array([1.0, -x, y])
        A += k * np.outer(g, g)
    # generalised seat load: Fz at (x_s, y_s) and Fx at height h
    rhs = np.array([Fz, -p.seat_x * Fz + p.seat_h * Fx, p.seat_y * Fz])
    body = np.linalg.solve(A, rhs)
    q = car.static_deflection(Fx, Fz)
    assert_allclose(q[:3], body, rtol=1e-10, atol=1e-15)
    # wheels: tyre carries the series-spring force
    for i, ((x, y), k) in enumerate(zip(xy, ke)):
        w = body[0] - x * body[1] + y * body[2]
        assert_allclose(q[3 + i], k * w / kt, rtol=1e-10, atol=1e-15)
    # whole-car equilibrium through the tyre-force output: sum of tyre forces
    # balances the vertical seat force
    ss = car.state_space()
    x = np.concatenate([q, np.zeros(7)])
    w_in = np.zeros(10)
    w_in[8:] = Fx, Fz
    y = ss.Cy @ x + ss.Dy @ w_in
    tyre = y[[ss.output_index(f"tyre_force_{w}") for w in ("fl", "fr", "rl", "rr")]]
    assert_allclose(tyre.sum(), -Fz, atol=1e-9 * max(1.0, abs(Fz), abs(Fx)))
    assert_allclose(sum(f * y_ for f, (x_, y_) in zip(tyre, xy)), -p.seat_y * Fz, atol=1e-8)


def test_pitch_and_roll_signs():
    # downward occupant force at a seat ahead of the CG: nose goes down (theta > 0)
    car = FullCar(SET_A.with_updates(seat_x=0.8, seat_y=0.0, seat_h=0.0))
    q = car.static_deflection(seat_force_z=-1000.0)
    assert q[1] > 0
    S = car.S
    travel = S @ q
    assert travel[0] < travel[2] < 0  # front suspension compresses more than rear
    # behind the CG: nose goes up
    assert FullCar(SET_A.with_updates(seat_x=-1.0, seat_y=0.0)).static_deflection(seat_force_z=-1000.0)[1] < 0
    # downward force on the left (y > 0): left side goes down, phi < 0
    q = FullCar(SET_A.with_updates(seat_x=0.0, seat_y=0.4)).static_deflection(seat_force_z=-1000.0)
    assert q[2] < 0
    # forward force above the CG pitches the nose down; seat point moves forward
    car = FullCar(SET_A.with_updates(seat_x=0.0, seat_y=0.0, seat_h=0.3))
    q = car.static_deflection(seat_force_x=500.0)
    assert q[1] > 0 and (car.T @ q)[0] > 0
    # a road lifting only the front wheels pitches the nose up
    q = FullCar().static_deflection(road=[0.01, 0.01, 0.0, 0.0])
    assert q[1] < 0


# --- dynamics -----------------------------------------------------------------------------------


def test_quarter_car_natural_frequencies_closed_form():
    p = QuarterCar().params.with_updates(suspension_damping=0.0, tyre_damping=0.0)
    ms, mu, ks, kt = p.sprung_mass, p.unsprung_mass, p.suspension_stiffness, p.tyre_stiffness
    # ms mu w^4 - (ms (ks + kt) + mu ks) w^2 + ks kt = 0
    bq = ms * (ks + kt) + mu * ks
    disc = math.sqrt(bq * bq - 4 * ms * mu * ks * kt)
    w2 = np.array([(bq - disc) / (2 * ms * mu), (bq + disc) / (2 * ms * mu)])
    f_closed = np.sqrt(w2) / (2 * np.pi)
    assert_allclose(QuarterCar(p).modes()["frequency"], f_closed, rtol=1e-9)
    assert 0.8 < f_closed[0] < 1.2 and 10 < f_closed[1] < 14  # textbook body and wheel-hop ranges


def test_quarter_car_damped_poles_are_roots_of_characteristic_polynomial():
    p = QuarterCar().params.with_updates(tyre_damping=150.0)
    ms, mu, ks, cs, kt, ct = (
        p.sprung_mass,
        p.unsprung_mass,
        p.suspension_stiffness,
        p.suspension_damping,
        p.tyre_stiffness,
        p.tyre_damping,
    )
    # (ms s^2 + cs s + ks)(mu s^2 + (cs + ct) s + ks + kt) - (cs s + ks)^2
    poly = np.polysub(np.polymul([ms, cs, ks], [mu, cs + ct, ks + kt]), np.polymul([cs, ks], [cs, ks]))
    expected = np.sort_complex(np.roots(poly))
    got = np.sort_complex(QuarterCar(p).state_space().poles())
    assert_allclose(got, expected, rtol=1e-9)


def test_quarter_car_transmissibility_closed_form():
    qc = QuarterCar()
    p = qc.params
    ms, mu, ks, cs, kt = p.sprung_mass, p.unsprung_mass, p.suspension_stiffness, p.suspension_damping, p.tyre_stiffness
    f = np.array([0.1, 0.96, 3.0, 11.9, 25.0])
    s = 2j * np.pi * f
    den = (ms * s**2 + cs * s + ks) * (mu * s**2 + cs * s + ks + kt) - (cs * s + ks) ** 2
    zb = kt * (cs * s + ks) / den  # body / road elevation (no tyre damping)
    H = qc.road_frequency_response(f, [1.0], ["seat_z", "seat_az", "heave", "seat_x"])
    assert_allclose(H[:, 0], zb, rtol=1e-9)
    assert_allclose(H[:, 1], s**2 * zb, rtol=1e-9)
    assert_allclose(H[:, 3], 0.0, atol=1e-15)


@pytest.mark.parametrize("model", [FullCar(), QuarterCar(), FullCar(FULL_CAR_PARAMETER_SETS["SET_B"])])
def test_heave_follows_in_phase_road_at_low_frequency(model):
    g = np.ones(model.nw)
    names = ["heave", "seat_z", "seat_x"] + (["pitch", "roll"] if model.nw == 4 else [])
    H = model.road_frequency_response([1e-3], g, names)[0]
    assert_allclose(H[0], 1.0, rtol=1e-4)
    assert_allclose(H[1], 1.0, rtol=1e-4)
    assert_allclose(H[2:], 0.0, atol=1e-4)


def test_output_rows_are_consistent_derivatives():
    car = FullCar()
    f = np.array([0.5, 2.0, 8.0])
    s = 2j * np.pi * f
    H = car.frequency_response(f)
    ss = car.state_space()
    o = ss.output_index
    for base, vel, acc in (
        ("seat_x", "seat_vx", "seat_ax"),
        ("seat_z", "seat_vz", "seat_az"),
        ("heave", "heave_rate", "heave_acc"),
        ("pitch", "pitch_rate", "pitch_acc"),
        ("roll", "roll_rate", "roll_acc"),
    ):
        # every input column, including the seat forces whose feedthrough reaches the accelerations
        assert_allclose(H[:, o(vel), :], s[:, None] * H[:, o(base), :], rtol=1e-9, atol=1e-14)
        assert_allclose(H[:, o(acc), :], s[:, None] ** 2 * H[:, o(base), :], rtol=1e-9, atol=1e-12)


def test_tyre_force_output_matches_definition():
    car = FullCar()
    ss = car.state_space()
    rng = np.random.default_rng(3)
    x = rng.normal(size=14)
    w = rng.normal(size=10)
    y = ss.Cy @ x + ss.Dy @ w
    q, qd = x[:7], x[7:]
    for i, wh in enumerate(car.wheels):
        expected = SET_A.tyre_stiffness_front * (w[i] - q[3 + i]) + 0.0 * (w[4 + i] - qd[3 + i])
        assert_allclose(y[ss.output_index(f"tyre_force_{wh}")], expected, rtol=1e-12)
        corner = car.corner_positions[i]
        travel = q[0] - corner[0] * q[1] + corner[1] * q[2] - q[3 + i]
        assert_allclose(y[ss.output_index(f"suspension_travel_{wh}")], travel, rtol=1e-12)


def test_interfaces():
    car, qc = FullCar(), QuarterCar()
    assert car.input_names == (
        "zr_fl",
        "zr_fr",
        "zr_rl",
        "zr_rr",
        "vr_fl",
        "vr_fr",
        "vr_rl",
        "vr_rr",
        "seat_force_x",
        "seat_force_z",
    )
    assert qc.input_names == ("zr_fl", "vr_fl", "seat_force_x", "seat_force_z")
    for m in (car, qc):
        assert m.output_names[:6] == SEAT_OUTPUTS
        assert m.K_road.shape == (m.n, m.nw) and m.C_road.shape == (m.n, m.nw) and m.T.shape == (2, m.n)
    ss = qc.state_space()
    assert not np.any(ss.Cy[ss.output_index("seat_x")]) and not np.any(ss.Dy[ss.output_index("seat_x")])
    with pytest.raises(ParameterError, match="FullCarParameters"):
        FullCar("SET_A")


def test_vehicle_contract_matches_core_models_and_names_missing_variables():
    from ridecomfort_core.vehicle import check_vehicle_variables, vehicle_contract

    units_out = {"seat_x": "m", "seat_z": "m", "seat_vx": "m/s", "seat_vz": "m/s", "seat_ax": "m/s2", "seat_az": "m/s2"}
    for model, wheels in ((FullCar(), 4), (QuarterCar(), 1)):
        contract = vehicle_contract(wheels)
        inputs = [k for k, v in contract.items() if v[0] == "input"]
        assert set(inputs) == set(model.input_names)
        outputs = [k for k, v in contract.items() if v[0] == "output"]
        assert set(outputs) <= set(model.output_names)
        variables = {k: (v[0], v[1]) for k, v in contract.items()}
        assert check_vehicle_variables(variables) == []
        for k in outputs:
            assert contract[k][1] == units_out[k]
    v = {k: (c[0], c[1]) for k, c in vehicle_contract(4).items()}
    del v["seat_az"]
    v["zr_rl"] = ("output", "m")
    v["seat_force_x"] = ("input", "kN")
    probs = check_vehicle_variables(v)
    assert any("missing required output 'seat_az' [m/s2]" in p for p in probs)
    assert any("'zr_rl' has causality 'output'" in p for p in probs)
    assert any("'seat_force_x' has unit 'kN'" in p for p in probs)
    assert len(probs) == 3


def test_time_response_to_harmonic_road_reaches_frequency_response():
    """Road object -> exact polynomial-input stepping of the vehicle state
    space -> steady seat acceleration amplitude equals |H| (an end-to-end
    check of road rates, input order and the state space)."""
    from ridecomfort_core.linear import PolynomialInputStepper
    from ridecomfort_core.road import harmonic_road

    f, A = 2.0, 0.025
    road = harmonic_road(A, f, rear_delayed=True, speed=10.0, wheelbase=SET_A.wheelbase)
    for model in (QuarterCar(), FullCar()):
        ss = model.state_space()
        nw = model.nw
        h = 1e-3
        stepper = PolynomialInputStepper(ss, h, degree=2)
        w_ = 2 * np.pi * f
        t = np.arange(0, 12.0, h)
        Z, V = road.evaluate(t)
        Z, V = Z[:, :nw], V[:, :nw]
        # harmonic: d/dt v = -w^2 z, d/dt (-w^2 z) = -w^2 v
        acc, jerk = -(w_**2) * Z, -(w_**2) * V
        out = np.empty(t.size)
        k_az = ss.output_index("seat_az")
        zeros2 = np.zeros(2)
        for k in range(t.size):
            w0 = np.concatenate([Z[k], V[k], zeros2])
            out[k] = ss.Cy[k_az] @ stepper.x + ss.Dy[k_az] @ w0
            stepper.step(w0, np.concatenate([V[k], acc[k], zeros2]), np.concatenate([acc[k], jerk[k], zeros2]))
        gain = np.array([1.0, 1.0, np.exp(-1j * w_ * road.rear_delay), np.exp(-1j * w_ * road.rear_delay)])[:nw]
        H = model.road_frequency_response([f], gain, ["seat_az"])[0, 0]
        tail = t > 8.0  # transients (slowest ~1 s time constant) have died out
        assert_allclose(np.abs(out[tail]).max(), A * abs(H), rtol=2e-3)


# --- the half car (pitch plane) ------------------------------------------------------------------


def test_half_car_is_the_full_car_on_a_symmetric_road():
    """Same road under the left and right wheels, seat on the centre line: the
    full car's heave, pitch and seat motion are exactly the half car's, and a
    half-car axle's tyre force is the sum of the full car's two corners."""
    from dataclasses import replace

    from ridecomfort_core.vehicle import HalfCar, HalfCarParameters

    p = replace(SET_A, seat_y=0.0)
    full, half = FullCar(p), HalfCar(HalfCarParameters.from_full_car(p))
    f = np.geomspace(0.3, 30.0, 60)
    front, rear = 1.0, np.exp(-0.7j)  # any front/rear phase (a wheelbase delay)
    outs = ["seat_z", "seat_x", "heave", "pitch", "seat_az", "suspension_travel_fl"]
    Hf = full.road_frequency_response(
        f, np.array([front, front, rear, rear]), outs + ["tyre_force_fl", "tyre_force_rl"]
    )
    Hh = half.road_frequency_response(f, np.array([front, rear]), outs + ["tyre_force_fl", "tyre_force_rl"])
    scale = np.abs(Hh).max(axis=0)
    np.testing.assert_allclose(
        Hh[:, : len(outs)] / scale[: len(outs)], Hf[:, : len(outs)] / scale[: len(outs)], atol=1e-12
    )
    np.testing.assert_allclose(Hh[:, len(outs) :], 2.0 * Hf[:, len(outs) :], rtol=1e-10)
    # and the natural frequencies are the full car's heave, pitch and axle hop modes (roll and the
    # antisymmetric wheel modes are the full car's own)
    fh = half.modes()["frequency"]
    ff = full.modes()["frequency"]
    for x in fh:
        assert np.min(np.abs(ff - x)) < 1e-9 * x


def test_half_car_static_deflection_under_the_seat_force():
    # closed form: a vertical force F at x forward of the CG on springs k_f (at a) and k_r (at -b) in
    # series with the tyres; the body's heave and pitch from the two axle rates k_i = k_s k_t / (k_s + k_t)
    from ridecomfort_core.vehicle import HalfCar, HalfCarParameters

    p = HalfCarParameters.from_full_car(SET_A)
    kf = p.suspension_stiffness_front * p.tyre_stiffness_front / (p.suspension_stiffness_front + p.tyre_stiffness_front)
    kr = p.suspension_stiffness_rear * p.tyre_stiffness_rear / (p.suspension_stiffness_rear + p.tyre_stiffness_rear)
    a, b, x, F = p.cg_to_front_axle, p.cg_to_rear_axle, p.seat_x, -1000.0
    # equilibrium: kf (z - a th) + kr (z + b th) = F ; -a kf (z - a th) + b kr (z + b th) = -x F (moment, nose-down th > 0)
    A = np.array([[kf + kr, -a * kf + b * kr], [-a * kf + b * kr, a * a * kf + b * b * kr]])
    z, th = np.linalg.solve(A, [F, -x * F])
    q = HalfCar(p).static_deflection(seat_force_z=F)
    np.testing.assert_allclose(q[:2], [z, th], rtol=1e-12)


def test_half_car_parameters_are_checked_and_the_contract_has_two_wheels():
    from ridecomfort_core.vehicle import CONTRACT_WHEELS, HalfCarParameters, contract_wheels, vehicle_contract

    good = HalfCarParameters.from_full_car(SET_A)
    with pytest.raises(ParameterError, match="pitch_inertia must be > 0"):
        HalfCarParameters(**{**good.__dict__, "pitch_inertia": 0.0})
    assert CONTRACT_WHEELS[2] == ("fl", "rl")
    names = set(vehicle_contract(2))
    assert {"zr_fl", "zr_rl", "vr_fl", "vr_rl", "seat_az"} <= names and "zr_fr" not in names
    assert contract_wheels({"zr_fl": 0, "zr_rl": 0}) == 2
    assert contract_wheels({"zr_fl": 0}) == 1
    assert contract_wheels({"zr_fl": 0, "zr_fr": 0, "zr_rl": 0, "zr_rr": 0}) == 4
    with pytest.raises(ParameterError, match="1 \\(quarter car\\), 2 \\(half car\\) or 4"):
        vehicle_contract(3)


def test_every_built_in_vehicle_maps_its_fmu_parameters():
    from ridecomfort_core.vehicle import (
        BUILTIN_VEHICLES,
        FMU_PARAMETER_NAMES,
        HalfCar,
        HalfCarParameters,
        vehicle_from_parameters,
    )

    assert BUILTIN_VEHICLES == ("full_car", "full_car_4seats", "half_car", "quarter_car")
    p = HalfCarParameters.from_full_car(SET_A)
    half = vehicle_from_parameters("half_car", {n: getattr(p, f) for f, n in FMU_PARAMETER_NAMES["half_car"].items()})
    assert half.wheels == ("fl", "rl") and half.params.name == "FMU"
    np.testing.assert_array_equal(half.K, HalfCar(p).K)
    with pytest.raises(ParameterError, match="missing: .*seat_position_h"):
        vehicle_from_parameters("half_car", {"sprung_mass": 1.0})
    with pytest.raises(ParameterError, match="built-in: full_car, full_car_4seats, half_car, quarter_car"):
        vehicle_from_parameters("bus", {})
