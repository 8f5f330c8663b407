"""The unilateral tyre (ridecomfort_core.tyre): against an independent
integration with event location (scipy ``solve_ivp`` of the vehicle's
suspension matrices with the tyre force ``max(0, W + k_t (zr - z))`` written
out here, restarted at every located lift-off and touch-down), bit for bit
the linear stepper where no wheel lifts, its state round trip; in the FMUs
and runs: the linear tyre's results where no wheel lifts (class C), time in
the air and no "not physical" warning where they do (classes D and E), the
occupants' weight in the static tyre loads."""

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import solve_ivp

from ridecomfort_core.stepping import ExactLinearStepper, InputExtension
from ridecomfort_core.tyre import UnilateralTyreStepper
from ridecomfort_core.vehicle import GRAVITY, SET_A, FullCar, QuarterCar

ROOT = Path(__file__).resolve().parents[1]


def _extension(nw):
    """The vehicle FMUs' hermite3 road extension, seat forces held."""
    channels = [(i, nw + i) for i in range(nw)]
    held = [("held", 2 * nw + j) for j in range(2)]
    return InputExtension(2 * nw + 2, channels, [(i, 0) for i in range(nw)] + [(i, 1) for i in range(nw)] + held, True)


def _road(amplitudes, f):
    """A sine of ``f`` [Hz] under each wheel, its own amplitude [m] each, from 0 at t = 0."""
    w = 2 * math.pi * f
    A = np.asarray(amplitudes, float)

    def at(t):
        return A * math.sin(w * t), A * w * math.cos(w * t)

    return at


def _stepped(model, road, h, T, W):
    """States after every step and the located events of the unilateral stepper."""
    ss = model.state_space()
    nw = model.nw
    st = UnilateralTyreStepper(ss, _extension(nw), [ss.output_index("heave")], model.tyre_contacts(W))
    xs, events = [], []
    u = np.zeros(2 * nw + 2)
    for k in range(int(round(T / h))):
        z, v = road(k * h)
        u[:nw], u[nw : 2 * nw] = z, v
        st.step(k * h, h, u)
        xs.append(st.x.copy())
        events += st.last_events
    return np.array(xs), events, st


def _independent(model, road, T, W, t_eval):
    """``M q'' = -Ks q - Cs q' + U^T (max(0, W + k_t (zr - z) + c_t (vr - v)) - W)`` with the suspension
    alone in ``Ks, Cs`` (the vehicle's matrices less the tyres), integrated by DOP853 from one located
    event (solve_ivp's own root finding on the load of each wheel) to the next."""
    M, K, C, U = model.M, model.K, model.C, model.U
    kt, ct = model.tyre_stiffness, model.tyre_damping
    Ks = K - U.T @ np.diag(kt) @ U
    Cs = C - U.T @ np.diag(ct) @ U
    Minv = np.linalg.inv(M)
    n, nw = model.n, model.nw

    def load(t, y):
        zr, vr = road(t)
        return W + kt * (zr - U @ y[:n]) + ct * (vr - U @ y[n:])

    def rhs(t, y, air):
        L = np.where(air, 0.0, load(t, y))
        return np.concatenate([y[n:], Minv @ (-Ks @ y[:n] - Cs @ y[n:] + U.T @ (L - W))])

    t, y = 0.0, np.zeros(2 * n)
    air = load(t, y) < 0  # no tension: a wheel pulled on at the start leaves the road there
    pieces, events = [], [(t, int(j), 1) for j in np.flatnonzero(air)]
    while t < T - 1e-12:
        evs = []
        for j in range(nw):

            def ev(tt, yy, a, j=j):
                return load(tt, yy)[j]

            ev.terminal = True
            ev.direction = 1 if air[j] else -1
            evs.append(ev)
        s = solve_ivp(
            rhs, (t, T), y, args=(air.copy(),), events=evs, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True
        )
        pieces.append((t, s.t[-1], s.sol))
        if s.status != 1:
            break
        j = next(j for j in range(nw) if len(s.t_events[j]))
        t, y = float(s.t_events[j][0]), s.y_events[j][0]
        events.append((t, j, 0 if air[j] else 1))
        air[j] = not air[j]
    X = np.array([next(sol for a, b, sol in pieces if a - 1e-12 <= tt <= b + 1e-12)(tt) for tt in t_eval])
    return X, events


@pytest.mark.parametrize(
    "model, amplitudes, T",
    [(QuarterCar(), [0.025], 1.0), (FullCar(), [0.025, 0.02, 0.03, 0.022], 0.5)],
    ids=["quarter_car", "full_car"],
)
def test_lift_off_against_an_independent_integration_with_events(model, amplitudes, T):
    """25 mm at 12 Hz (wheel hop; on the full car 20-30 mm, every wheel its
    own, so body pitch and roll join in): the wheels leave the road and land
    again every cycle. States to 1e-6 of their range, every lift-off and
    touch-down to 1e-6 s. The step (0.5 ms) keeps the hermite3 road
    extension's own error, which the linear tyre has as well, below that
    (it is 3e-6 of the range at 1 ms)."""
    h = 5e-4
    W = model.static_wheel_loads(77.3)
    road = _road(amplitudes, 12.0)
    X, ev, st = _stepped(model, road, h, T, W)
    ref, ref_ev = _independent(model, road, T, W, h * np.arange(1, len(X) + 1))
    assert len(ref_ev) >= 6 * model.nw  # several flights of every wheel
    assert [(j, k) for _, j, k in ev] == [(j, k) for _, j, k in ref_ev]
    assert_allclose([t for t, _, _ in ev], [t for t, _, _ in ref_ev], rtol=0, atol=1e-6)
    rng = ref.max(axis=0) - ref.min(axis=0)
    assert np.all(np.abs(X - ref).max(axis=0) <= 1e-6 * rng)
    # the time in the air: the sum of the flights between the located events
    air = np.zeros(model.nw)
    up = {}
    for t, j, kind in ref_ev:
        if kind == 1:
            up[j] = t
        else:
            air[j] += t - up.pop(j)
    for j, t in up.items():
        air[j] += T - t
    assert_allclose(st.airborne_time, air, rtol=0, atol=1e-6)


def _held_drop(depth):
    """A road held ``depth`` [m] (negative: a drop) under every wheel from t = 0: ``t -> (zr, vr)``."""
    return lambda t: (np.array([depth]), np.array([0.0]))


#: the held road drop [m] that pulls the quarter car's tyre at t = 0 (W - k_t 0.3 = 5.3 - 54 kN: -48.7 kN)
DROP = -0.3


def test_tension_at_the_start_of_a_step_leaves_the_road_there():
    """The quarter car at rest on a road held 0.3 m lower from t = 0, two
    steps of 0.5 s: the tyre is in tension at the step's start (the load
    sampling begins at h / 8 and used to miss it, ending the step on the
    road at +8.2 kN), so the wheel leaves the road at t = 0 and falls to
    land within the first step. Against the independent integration: the
    events (lift-off at 0, touch-down) to 1e-6 s, states to 1e-6 of their
    range, the time in the air."""
    qc = QuarterCar()
    W = qc.static_wheel_loads(77.3)
    assert W[0] + qc.tyre_stiffness[0] * DROP < -4e4  # in tension at t = 0 on the linear tyre
    road = _held_drop(DROP)
    h, T = 0.5, 1.0
    X, ev, st = _stepped(qc, road, h, T, W)
    ref, ref_ev = _independent(qc, road, T, W, h * np.arange(1, len(X) + 1))
    assert [(j, k) for _, j, k in ref_ev] == [(0, 1), (0, 0)] and ref_ev[0][0] == 0.0
    assert [(j, k) for _, j, k in ev] == [(j, k) for _, j, k in ref_ev]
    assert_allclose([t for t, _, _ in ev], [t for t, _, _ in ref_ev], rtol=0, atol=1e-6)
    x_all = np.vstack([np.zeros(ref.shape[1]), ref])
    assert np.all(np.abs(X - ref).max(axis=0) <= 1e-6 * np.ptp(x_all, axis=0))
    assert_allclose(st.airborne_time, [ref_ev[1][0]], rtol=0, atol=1e-6)
    assert not st.airborne.any()


def grazing_rise(model, W, below=5e-4):
    """The height [m] of a road held higher from t = 0 under the quarter car
    ``model`` (static load ``W``) whose rebound takes the linear tyre's load
    to ``-below W`` at its least: the load is ``W`` plus the rise times the
    unit rise's dynamic load, whose least value the exact zero-order-hold
    response on a 10 us grid gives. For :class:`QuarterCar` with 77.3 kg on
    the seat point: 68.9 mm, a flight of 0.79 ms from 42.71 ms."""
    from scipy.signal import lsim

    ss = model.state_space()
    c = model.tyre_contacts(W)
    t = np.arange(0.0, 0.1, 1e-5)
    u = np.zeros((t.size, ss.B.shape[1]))
    u[:, ss.input_names.index("zr_fl")] = 1.0
    y = lsim((ss.A, ss.B, c.load_x, c.load_w), u, t, interp=False)[1]
    return -float(W[0]) * (1 + below) / float(np.min(y))


@pytest.mark.parametrize("h", [0.01, 0.02, 0.05])
def test_a_flight_between_two_load_samples_is_found(h):
    """The quarter car on a road held 68.9 mm higher from t = 0: the wheel
    rebounds and leaves the road for 0.79 ms, between two of the step's
    load samples (h / 8 = 1.25 to 6.25 ms apart), which both see the tyre
    loaded: found from the loads' rates (the dip's screen), located, and
    against the independent integration the events to 1e-6 s, the states to
    1e-6 of their range and the time in the air. The step used to miss it
    (no event: the wheel stayed on the road)."""
    qc = QuarterCar()
    W = qc.static_wheel_loads(77.3)
    road = _held_drop(grazing_rise(qc, W))
    T = 0.1
    X, ev, st = _stepped(qc, road, h, T, W)
    ref, ref_ev = _independent(qc, road, T, W, h * np.arange(1, len(X) + 1))
    assert [(j, k) for _, j, k in ref_ev] == [(0, 1), (0, 0)]
    (up, _, _), (down, _, _) = ref_ev
    assert down - up < h / 8 and math.floor(up / (h / 8)) == math.floor(down / (h / 8))  # between two samples
    assert [(j, k) for _, j, k in ev] == [(0, 1), (0, 0)]
    assert_allclose([t for t, _, _ in ev], [up, down], rtol=0, atol=1e-6)
    assert np.all(np.abs(X - ref).max(axis=0) <= 1e-6 * np.ptp(ref, axis=0))
    assert_allclose(st.airborne_time, [down - up], rtol=0, atol=1e-6)


def test_cubic_min_is_the_least_value_of_the_hermite_cubic():
    """The dip screen's cubic through two values and slopes, against a
    dense evaluation of the same Hermite cubic."""
    from ridecomfort_core.tyre import _cubic_min

    s = np.linspace(0.0, 1.0, 100001)
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    for g0, d0, g1, d1 in [(1.0, -5.0, 1.0, 5.0), (2.0, 1.0, 3.0, 1.0), (0.5, -3.0, 0.2, -1.0), (1.0, 0.0, 1.0, 0.0)]:
        dense = g0 * h00 + d0 * h10 + g1 * h01 + d1 * h11
        assert _cubic_min(g0, d0, g1, d1) == pytest.approx(dense.min(), abs=1e-9)


def test_a_wheel_in_the_air_whose_gap_is_closed_at_the_start_lands_there():
    """A step begun with the wheel in the air at the static position (gap
    closed: the linear tyre's load is the static one): it lands at once and
    the step is the all-contact system's exact step (the linear stepper's
    state to rounding), one touch-down at 0, no time in the air."""
    qc = QuarterCar()
    W = qc.static_wheel_loads(77.3)
    regimes = UnilateralTyreStepper(qc.state_space(), _extension(1), [0], qc.tyre_contacts(W)).regimes
    x0 = np.zeros(qc.state_space().A.shape[0])
    w = [np.array([0.01, 0.0, 0.0, 0.0])]  # the road 10 mm up, held: the tyre more compressed
    x, air, in_air, events = regimes.advance(x0, [True], w, 0.05)
    assert events == [(0.0, 0, 0)] and not air.any() and in_air[0] == 0.0
    want = regimes._propagate_once(np.zeros(1, bool), 0.05, x0, w)
    assert_allclose(x, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_no_lift_off_is_the_linear_stepper_bit_for_bit():
    """A road that never unloads a wheel (2 mm, several frequencies, seat
    forces): every state and output of the unilateral stepper is the linear
    stepper's, bit for bit, at a constant step and across a change of step."""
    car = FullCar()
    ss = car.state_space()
    rows = [ss.output_index(n) for n in ("seat_az", "tyre_force_fl", "heave")]
    W = car.static_wheel_loads(77.3)
    uni = UnilateralTyreStepper(ss, _extension(4), rows, car.tyre_contacts(W))
    lin = ExactLinearStepper(ss, _extension(4), rows)
    rng = np.random.default_rng(3)
    f = rng.uniform(1.0, 15.0, (3, 4))
    t = 0.0
    for k in range(1500):
        h = 1e-3 if k < 1000 else 7e-4
        w = 2 * np.pi * f
        z = 2e-3 * np.sin(w * t).sum(axis=0) / 3
        v = 2e-3 * (w * np.cos(w * t)).sum(axis=0) / 3
        u = np.concatenate([z, v, [30.0 * math.sin(5 * t), -200.0 * math.sin(3 * t)]])
        uni.step(t, h, u)
        lin.step(t, h, u)
        assert_array_equal(uni.x, lin.x)
        assert uni.outputs(u) == lin.outputs(u)
        t += h
    assert uni.events == 0 and not uni.airborne.any()


def test_class_c_is_the_linear_stepper_bit_for_bit():
    """The full car with its passenger's weight on a class C road at 72 km/h
    (1 s at 1 ms, past the fade-in): no wheel lifts, and every state and
    output of the unilateral stepper (its loads checked at each step's start
    and samples) is the linear stepper's, bit for bit."""
    from ridecomfort_core.road import iso8608_road

    car = FullCar()
    ss = car.state_space()
    rows = [ss.output_index(n) for n in ("seat_az", "tyre_force_fl", "tyre_force_rr")]
    uni = UnilateralTyreStepper(ss, _extension(4), rows, car.tyre_contacts(car.static_wheel_loads(77.3)))
    lin = ExactLinearStepper(ss, _extension(4), rows)
    road = iso8608_road("C", speed=20.0, wheelbase=car.params.wheelbase, seed=1, fade_in=0.5)
    h = 1e-3
    Z, V = road.evaluate(h * np.arange(1000))
    u = np.zeros(10)
    for k in range(len(Z)):
        u[:4], u[4:8] = Z[k], V[k]
        uni.step(k * h, h, u)
        lin.step(k * h, h, u)
        assert_array_equal(uni.x, lin.x)
        assert uni.outputs(u) == lin.outputs(u)
    assert uni.events == 0 and np.ptp(Z) > 0.01  # a real road: centimetres under the wheels


def test_state_round_trip_in_the_air():
    """Saved while a wheel is off the road and restored, the next steps
    repeat exactly (contact state and time in the air included); a linear
    stepper's state is refused with the reason."""
    qc = QuarterCar()
    W = qc.static_wheel_loads(77.3)
    road = _road([0.025], 12.0)
    _, _, st = _stepped(qc, road, 1e-3, 0.05, W)
    assert st.airborne.any()
    saved = st.get_state()

    def run(s):
        out = []
        for k in range(50, 120):
            z, v = road(k * 1e-3)
            s.step(k * 1e-3, 1e-3, np.array([z[0], v[0], 0.0, 0.0]))
            out.append(np.concatenate([s.x, s.airborne_time, [s.events]]))
        return np.array(out)

    first = run(st)
    st.set_state(saved)
    assert_array_equal(run(st), first)
    lin = ExactLinearStepper(qc.state_space(), _extension(1), [0])
    with pytest.raises(ValueError, match="contact states"):
        st.set_state(lin.get_state())


def test_static_loads_must_be_positive():
    from ridecomfort_core.errors import ParameterError

    with pytest.raises(ParameterError, match="static tyre loads"):
        QuarterCar().tyre_contacts([-1.0])


# --- FMUs and runs -------------------------------------------------------------------------------------


def _scenario(tmp_path, name, road_class, speed_kmh, stop, tyre=None):
    """The shipped class C ride with another road class, speed and stop time (and tyre)."""
    text = (ROOT / "scenarios" / "class_c_72kmh.toml").read_text()
    text = text.replace('road_class = "C"', f'road_class = "{road_class}"')
    text = text.replace("speed_kmh = 72.0", f"speed_kmh = {speed_kmh}").replace("stop = 60.0", f"stop = {stop}")
    text = text.replace("discard_initial = 2.0", "discard_initial = 0.0")
    if tyre:
        text += f'\n[fmus.vehicle.parameters]\ntyre = "{tyre}"\n'
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _run(path, out, capsys, *options):
    """``(results.csv columns, summary.json, stderr)`` of ``run`` with ``options`` (e.g. ``--standalone``)."""
    from orchestrator.cli import main as cli

    assert cli.main(["run", str(path), "--out", str(out), "--quiet", *options]) == 0
    err = capsys.readouterr().err
    data = np.genfromtxt(out / "results.csv", delimiter=",", names=True)
    return data, json.loads((out / "summary.json").read_text()), err


@pytest.mark.fmu
@pytest.mark.slow
def test_class_c_is_the_linear_tyre_where_no_wheel_lifts(built_fmus, tmp_path, capsys):
    """Class C at 72 km/h (3 s): no wheel leaves the road, and every recorded
    column of the default (unilateral) run is the tyre = "linear" run's to
    1e-12 of its range."""
    uni, s_uni, _ = _run(_scenario(tmp_path, "uni", "C", 72.0, 3.0), tmp_path / "uni", capsys)
    lin, s_lin, _ = _run(_scenario(tmp_path, "lin", "C", 72.0, 3.0, tyre="linear"), tmp_path / "lin", capsys)
    assert s_uni["tyre_contact"]["tyre"] == "unilateral" and s_lin["tyre_contact"]["tyre"] == "linear"
    assert set(s_uni["tyre_contact"]["airborne_time_s"].values()) == {0.0}
    assert s_uni["tyre_contact"]["message"] is None and s_lin["tyre_lift_off"] is None
    assert uni.dtype.names == lin.dtype.names
    for name in uni.dtype.names:
        scale = max(float(np.ptp(lin[name])), 1e-300)
        assert np.abs(uni[name] - lin[name]).max() <= 1e-12 * scale, name


@pytest.mark.fmu
@pytest.mark.slow
@pytest.mark.parametrize("road_class, speed, stop", [("D", 72.0, 2.0), ("E", 100.0, 1.0)])
def test_rough_roads_report_time_in_the_air_and_no_warning(built_fmus, tmp_path, capsys, road_class, speed, stop):
    """Class D at 72 km/h and E at 100 km/h: the linear tyre would pull on
    the road (tyre_lift_off, "not physical"); the default tyre leaves it
    instead: summary.json gives each wheel's time in the air, the recorded
    loads are never negative and there is no warning."""
    data, summary, err = _run(_scenario(tmp_path, "uni", road_class, speed, stop), tmp_path / "uni", capsys)
    contact = summary["tyre_contact"]
    assert summary["tyre_lift_off"] is None and "not physical" not in err and "tyre lift-off" not in err
    air = contact["airborne_time_s"]
    assert set(air) == {"fl", "fr", "rl", "rr"} and max(air.values()) > 0 and contact["message"]
    loads = np.column_stack([data[f"vehicletyre_load_{w}"] for w in air])
    assert loads.min() >= -1e-6 * loads.max()
    _, s_lin, err_lin = _run(_scenario(tmp_path, "lin", road_class, speed, stop, "linear"), tmp_path / "lin", capsys)
    assert s_lin["tyre_lift_off"] is not None and "not physical" in err_lin
    # a wheel the linear tyre puts in tension is one that leaves the road
    assert air[s_lin["tyre_lift_off"]["wheel"]] > 0


@pytest.mark.fmu
def test_occupants_weight_on_the_wheels(built_fmus, tmp_path):
    """driver_and_rear_passenger: both occupants' 77.3 kg on their seat
    points (set by the scenario, so in every vehicle FMU and SSP export):
    at t = 0 of results.csv each front tyre carries 5640.7 N and each rear
    4242.8 N. The axle loads are the lever rule's (independent of the
    springs), left = right."""
    from orchestrator.apps.scenario import load
    from orchestrator.cli import main as cli

    text = (ROOT / "scenarios" / "driver_and_rear_passenger.toml").read_text()
    text = text.replace("stop = 60.0", "stop = 0.005").replace("discard_initial = 2.0", "discard_initial = 0.0")
    path = tmp_path / "two.toml"
    path.write_text(text)
    sc = load(path)
    m = 77.3
    assert sc.fmus["vehicle"].parameters["seat_static_mass_1"] == pytest.approx(m, abs=1e-12)
    assert sc.fmus["vehicle"].parameters["seat_static_mass_4"] == pytest.approx(m, abs=1e-12)
    assert "seat_static_mass_2" not in sc.fmus["vehicle"].parameters
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    data = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)
    W = {w: data[f"vehicletyre_load_{w}"][0] for w in ("fl", "fr", "rl", "rr")}
    assert_allclose([W["fl"], W["fr"], W["rl"], W["rr"]], [5640.7, 5640.7, 4242.8, 4242.8], rtol=0, atol=0.1)
    p = SET_A
    a, b = p.cg_to_front_axle, p.cg_to_rear_axle
    x_occ = (-0.10, -0.95)  # seat points 1 and 4 (docs/vehicle.md)
    front = (p.sprung_mass * b + sum(m * (b + x) for x in x_occ)) * GRAVITY / (
        a + b
    ) + 2 * p.unsprung_mass_front * GRAVITY
    total = (p.total_mass + 2 * m) * GRAVITY
    assert_allclose(W["fl"] + W["fr"], front, rtol=0, atol=0.01)
    assert_allclose(W["rl"] + W["rr"], total - front, rtol=0, atol=0.01)
    # the SSP export carries the masses as the vehicle's parameter values
    assert cli.main(["export-ssp", str(path), str(tmp_path / "two.ssp")]) == 0
    with zipfile.ZipFile(tmp_path / "two.ssp") as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    for k in (1, 4):
        assert f'name="seat_static_mass_{k}"><ssv:Real value="77.3" unit="kg"/>' in ssd


def test_seat_and_scenario_masses(tmp_path):
    """A seat FMU's moving mass joins its occupant's; a value the scenario
    gives itself is kept."""
    from orchestrator.apps.scenario import load
    from ridecomfort_core.seat import seat_parameters

    sc = load(ROOT / "scenarios" / "suspension_seat.toml")
    seat = seat_parameters("suspension")
    assert sc.fmus["vehicle"].parameters["seat_static_mass"] == pytest.approx(
        77.3 + seat.pan_mass + seat.backrest_mass + seat.frame_mass, abs=1e-12
    )
    text = (ROOT / "scenarios" / "class_c_72kmh.toml").read_text()
    text += "\n[fmus.vehicle.parameters]\nseat_static_mass = 50.0\n"
    path = tmp_path / "given.toml"
    path.write_text(text)
    assert load(path).fmus["vehicle"].parameters["seat_static_mass"] == 50.0


def test_coupled_reference_without_lift_off_is_the_linear_one():
    """The monolithic reference with unilateral tyres (couple with static
    loads) is the linear one, bit for bit, on a road that unloads no wheel."""
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.coupled import couple
    from ridecomfort_core.occupant import OccupantModel

    occ = OccupantModel(load_parameters(None))
    car = FullCar()

    class Road:
        def evaluate(self, t):
            w = 2 * np.pi * np.array([1.3, 4.1, 7.7, 11.0])
            return 2e-3 * np.sin(np.outer(t, w)), 2e-3 * w * np.cos(np.outer(t, w))

    lin = couple(occ, car)
    uni = couple(occ, car, car.static_wheel_loads(occ.params.total_mass))
    assert uni.contacts is not None and lin.contacts is None
    assert_array_equal(uni.ss.A, lin.ss.A)
    assert_allclose(uni.ss.B, lin.ss.B, rtol=1e-15, atol=0)
    out = ["acc(head.z)", "seat.az", "force(total.z)"]
    _, Y1 = lin.simulate(Road(), 1.0, outputs=out)
    _, Y2 = uni.simulate(Road(), 1.0, outputs=out)
    assert_allclose(Y2, Y1, rtol=0, atol=1e-12 * np.abs(Y1).max())
    assert uni.tyre_events == 0


@pytest.mark.fmu
@pytest.mark.slow
def test_monolithic_reference_leaves_the_road_as_the_cosimulation_does(built_fmus, tmp_path):
    """25 mm at 12 Hz on the quarter car with its passenger: the extended
    reference (one linear system, unilateral tyre) and the co-simulation
    agree on the wheel's time in the air (to 2 ms in 1 s) and on the
    occupant's weighted r.m.s. (to 1 %, the co-simulation's coupling error),
    where the linear tyre's reference would be far off."""
    from test_tyre_lift_off import wheel_hop_scenario

    from orchestrator.apps.reference import compare, reference_models, reference_static_loads
    from orchestrator.apps.run import run
    from orchestrator.apps.scenario import parse
    from ridecomfort_core.coupled import couple

    sc = parse(wheel_hop_scenario(0.2))
    res, summary = run(sc, tmp_path / "out", progress=False)
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    road, vehicle, occ = reference_models(sc, paths)
    static = reference_static_loads(sc, paths, vehicle)
    assert_allclose(static, vehicle.static_wheel_loads(77.3), rtol=1e-12)

    class Road:
        def evaluate(self, t):
            Z, V = road.evaluate(t)
            return np.asarray(Z)[:, :1], np.asarray(V)[:, :1]

    names = ["acc(head.z)", "acc(thorax.z)", "acc(abdomen.z)", "acc(pelvis.z)"]
    keys = ["head_az", "thorax_az", "abdomen_az", "pelvis_az"]
    out = {}
    for label, loads in (("unilateral", static), ("linear", None)):
        cs = couple(occ, vehicle, loads)
        t, Y = cs.simulate(Road(), sc.stop, h=sc.step, outputs=names)
        out[label] = compare(sc, res, t, {k: Y[:, i] for i, k in enumerate(keys)})
        if loads is not None:
            air = summary["tyre_contact"]["airborne_time_s"]["fl"]
            assert air > 0.2 and abs(cs.airborne_time[0] - air) <= 2e-3
    for s in ("head", "thorax", "abdomen", "pelvis"):
        assert abs(out["unilateral"][s]["relative_error"]) < 0.01
        assert abs(out["linear"][s]["relative_error"]) > 5 * abs(out["unilateral"][s]["relative_error"])


@pytest.mark.fmu
@pytest.mark.parametrize("kind", ["quarter_car", "half_car", "full_car", "full_car_4seats"])
def test_every_vehicle_fmu_leaves_the_road_as_the_core_does(built_fmus, kind):
    """Each built-in vehicle FMU on a 25 mm road sine at 12 Hz (a phase per
    wheel; 0.3 s, no occupant, 77.3 kg on seat point 1): its wheels leave
    the road as the core's stepper does on the same inputs (time in the air
    to 1e-9 s and seat motion to 1e-9 of its range: the core here is built
    from the start values as the model description writes them, whose last
    digit may differ from the FMU's own, e.g. the quarter car's sprung mass
    432.5942915392457 against 432.59429153924566 kg; 7e-11 s apart in the
    air); the total load is never negative."""
    from orchestrator.apps.scenario import fmu_settings
    from orchestrator.engine.fmuhost import FmuInstance, read_variables
    from ridecomfort_core.vehicle import vehicle_from_parameters, vehicle_static_loads

    wheels = {"quarter_car": ("fl",), "half_car": ("fl", "rl")}.get(kind, ("fl", "fr", "rl", "rr"))
    nw = len(wheels)
    mass = "seat_static_mass_1" if kind == "full_car_4seats" else "seat_static_mass"
    seat = "seat_z_1" if kind == "full_car_4seats" else "seat_z"
    w = 2 * math.pi * 12.0
    phase = np.array([0.0, 0.9, 1.7, 2.6])[:nw]

    def road(t):
        return 0.025 * np.sin(w * t + phase), 0.025 * w * np.cos(w * t + phase)

    with FmuInstance(built_fmus[kind], kind) as inst:
        inst.initialize(**{mass: 77.3})
        ins = inst.refs([f"zr_{x}" for x in wheels] + [f"vr_{x}" for x in wheels])
        outs = inst.refs([f"airborne_time_{x}" for x in wheels] + [f"tyre_load_{x}" for x in wheels] + [seat])
        rows = []
        for k in range(300):
            z, v = road(k * 1e-3)
            inst.slave.setReal(ins, list(z) + list(v))
            inst.slave.doStep(k * 1e-3, 1e-3)
            rows.append(inst.slave.getReal(outs))
    got = np.array(rows)
    # the core's stepper for the FMU's own parameter values
    values = fmu_settings(read_variables(built_fmus[kind])[1], {mass: 77.3})
    model = vehicle_from_parameters(kind, values)
    ss = model.state_space()
    k_in = 2 * nw + 2 * model.n_seats
    stepper_inputs = [(i, 0) for i in range(nw)] + [(i, 1) for i in range(nw)]
    stepper_inputs += [("held", j) for j in range(2 * nw, k_in)]
    ext = InputExtension(k_in, [(i, nw + i) for i in range(nw)], stepper_inputs, True)
    contacts = model.tyre_contacts(vehicle_static_loads(model, values))
    st = UnilateralTyreStepper(ss, ext, [ss.output_index(seat)], contacts)
    core = []
    u = np.zeros(k_in)
    for k in range(300):
        u[:nw], u[nw : 2 * nw] = road(k * 1e-3)
        st.step(k * 1e-3, 1e-3, u)
        core.append(np.concatenate([st.airborne_time, st.outputs(u)]))
    core = np.array(core)
    assert got[-1, :nw].min() > 0  # every wheel left the road
    assert_allclose(got[:, :nw], core[:, :nw], rtol=0, atol=1e-9)
    assert_allclose(got[:, -1], core[:, -1], rtol=0, atol=1e-9 * np.ptp(core[:, -1]))
    loads = got[:, nw : 2 * nw]
    assert loads.min() >= -1e-6 * loads.max()
