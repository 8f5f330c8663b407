"""FMU-versus-core parity: a sine through the built FMU reaches the
steady-state amplitude (and phase) the core's frequency response predicts,
at communication steps of 1 ms and 5 ms; the road FMU reproduces the core's
road; results do not depend on the communication step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.engine.fmuhost import FmuInstance

pytestmark = pytest.mark.fmu

FREQUENCIES = (0.5, 2.0, 5.0, 10.0, 20.0)  # [Hz] the 0.5-20 Hz range
STEPS = (1e-3, 5e-3)  # [s]
AMPLITUDE = 1e-3  # [m] seat or road displacement amplitude (linear models: any value)


def _phasor(t, y, f):
    """Least-squares ``c1 sin + c2 cos + c0`` over the samples; returns
    ``c1 + j c2``, the phasor relative to ``sin(2 pi f t)``."""
    w = 2 * np.pi * f
    X = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(X, y, rcond=None)
    return complex(c[0], c[1])


def _settle_time(poles, decades=7.0):
    """Time for the slowest mode to decay by ``10^-decades`` [s]."""
    sigma = -float(np.max(np.real(poles)))
    return decades * math.log(10) / sigma


def _sine_run(path, h, f, drive, outputs, t_settle, parameters=None, name="parity"):
    """Drive an FMU with ``drive(t) -> {input: value}``; returns ``(t, Y)``
    over the fit window (whole periods, at least 1 s, after ``t_settle``)."""
    window = max(1.0, math.ceil(2.0 * f) / f)  # at least 2 periods
    n = round((t_settle + window) / h)
    n_fit = round(window / h)
    with FmuInstance(path, name) as inst:
        inst.initialize(**(parameters or {}))
        names = list(drive(0.0))
        in_refs = inst.refs(names)
        out_refs = inst.refs(outputs)
        Y = np.empty((n, len(outputs)))
        for k in range(n):
            t = k * h  # t0 + k h, never accumulated
            d = drive(t)
            inst.slave.setReal(in_refs, [d[m] for m in names])
            inst.slave.doStep(t, h)
            Y[k] = inst.slave.getReal(out_refs)
        assert inst.errors() == []
    t_end = (np.arange(n) + 1) * h
    return t_end[-n_fit:], Y[-n_fit:]


# --- occupant ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def occupant_model():
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel

    return OccupantModel(load_parameters(), backrest_angle=24.0)  # the FMU's defaults


def _seat_sine(f):
    w = 2 * math.pi * f

    def drive(t):
        s, c = math.sin(w * t), math.cos(w * t)
        return {"seat_z": AMPLITUDE * s, "seat_vz": AMPLITUDE * w * c, "seat_az": -AMPLITUDE * w * w * s}

    return drive


@pytest.mark.parametrize("h", STEPS)
def test_occupant_head_acceleration_matches_frequency_response(built_fmus, occupant_model, h):
    """Steady-state head acceleration and seat-pan force under a vertical
    seat sine: within 0.5 % in amplitude of the core's STHT and apparent mass
    (issue 4 requirement), and within 0.5 deg in phase."""
    t_settle = _settle_time(occupant_model.state_space().poles())
    resp = occupant_model.response(list(FREQUENCIES))
    for i, f in enumerate(FREQUENCIES):
        w = 2 * math.pi * f
        seat_acc = -w * w * AMPLITUDE  # phasor of the seat acceleration
        want_head = resp["stht"][i] * seat_acc  # head z / seat z, times the seat acceleration
        want_force = resp["apparent_mass"][i] * -seat_acc  # force on the body = -(apparent mass x seat acc)
        t, Y = _sine_run(built_fmus["occupant"], h, f, _seat_sine(f), ["head_az", "force_seat_pan_z"], t_settle)
        got_head, got_force = _phasor(t, Y[:, 0], f), _phasor(t, Y[:, 1], f)
        for label, got, want in (("head_az", got_head, want_head), ("force_seat_pan_z", got_force, want_force)):
            err = abs(got) / abs(want) - 1
            assert abs(err) < 5e-3, f"{label} at {f} Hz, h = {h} s: amplitude error {100 * err:.3f} %"
            dphi = math.degrees(np.angle(got / want))
            assert abs(dphi) < 0.5, f"{label} at {f} Hz, h = {h} s: phase error {dphi:.3f} deg"


def test_taylor2_extension_is_exact_only_for_small_steps(built_fmus, occupant_model):
    """The quadratic Taylor extension of the start values alone: within
    0.5 % at 1 ms, but not at 5 ms and 20 Hz ((omega h)^3 error) -- the reason
    for the Hermite default. Shows the parity check can fail."""
    t_settle = _settle_time(occupant_model.state_space().poles())
    f = 20.0
    want = abs(occupant_model.response([f])["stht"][0] * (2 * math.pi * f) ** 2 * AMPLITUDE)
    errs = {}
    for h in STEPS:
        t, Y = _sine_run(
            built_fmus["occupant"],
            h,
            f,
            _seat_sine(f),
            ["head_az"],
            t_settle,
            parameters={"input_extension": "taylor2"},
        )
        errs[h] = abs(_phasor(t, Y[:, 0], f)) / want - 1
    assert abs(errs[1e-3]) < 5e-3
    assert abs(errs[5e-3]) > 2e-2  # about 7 %


def test_occupant_fore_aft_seat_sine_matches_frequency_response(built_fmus, occupant_model):
    t_settle = _settle_time(occupant_model.state_space().poles())
    f, h = 5.0, 5e-3
    w = 2 * math.pi * f

    def drive(t):
        s, c = math.sin(w * t), math.cos(w * t)
        return {"seat_x": AMPLITUDE * s, "seat_vx": AMPLITUDE * w * c, "seat_ax": -AMPLITUDE * w * w * s}

    resp = occupant_model.response([f], direction="x")
    want = resp["transmissibility"]["head"]["x"][0] * -w * w * AMPLITUDE
    t, Y = _sine_run(built_fmus["occupant"], h, f, drive, ["head_ax"], t_settle)
    got = _phasor(t, Y[:, 0], f)
    assert abs(abs(got) / abs(want) - 1) < 5e-3
    assert abs(math.degrees(np.angle(got / want))) < 0.5


def test_occupant_results_do_not_depend_on_the_communication_step(built_fmus):
    """A seat motion quadratic in time is extended exactly by both input
    extensions: the state at 0.12 s must be the same for constant steps of 1,
    5 and 10 ms and for a mixed sequence of steps."""
    c = 0.5  # seat_z = c t^2 [m]
    schedules = {
        "1 ms": [1e-3] * 120,
        "5 ms": [5e-3] * 24,
        "10 ms": [1e-2] * 12,
        "mixed": [1e-3, 4e-3, 2e-3, 3e-3, 5e-3, 5e-3, 1e-2] * 4,  # 4 x 30 ms
    }
    for ext in ("hermite5", "taylor2"):
        finals = {}
        for label, steps in schedules.items():
            with FmuInstance(built_fmus["occupant"], f"steps_{label}") as inst:
                inst.initialize(input_extension=ext)
                t = 0.0
                for k, h in enumerate(steps):
                    t = sum(steps[:k])  # exact sums of the schedule, no drift
                    inst.set(seat_z=c * t * t, seat_vz=2 * c * t, seat_az=2 * c)
                    inst.slave.doStep(t, h)
                t_end = sum(steps)
                inst.set(seat_z=c * t_end**2, seat_vz=2 * c * t_end, seat_az=2 * c)
                finals[label] = np.array(inst.get("head_z", "pelvis_z", "head_az", "force_total_z"))
        ref = finals["1 ms"]
        assert np.all(np.abs(ref) > 0)
        for label, v in finals.items():
            np.testing.assert_allclose(v, ref, rtol=1e-8, err_msg=f"{ext}, steps {label}")


# --- vehicles ------------------------------------------------------------------------------------------


def _road_sine(f, wheels):
    w = 2 * math.pi * f

    def drive(t):
        s, c = math.sin(w * t), math.cos(w * t)
        d = {}
        for wh in wheels:
            d[f"zr_{wh}"] = AMPLITUDE * s
            d[f"vr_{wh}"] = AMPLITUDE * w * c
        return d

    return drive


@pytest.mark.parametrize("kind", ["full_car", "full_car_4seats", "half_car", "quarter_car"])
@pytest.mark.parametrize("h", STEPS)
def test_vehicle_sine_matches_frequency_response(built_fmus, kind, h):
    """Road sine in phase under every wheel: seat acceleration and tyre
    force match the core's road frequency response within 0.5 % (the
    four-seat car: at a rear seat point)."""
    from ridecomfort_core.vehicle import FullCar, FullCarSeats, HalfCar, QuarterCar

    classes = {"full_car": FullCar, "full_car_4seats": FullCarSeats, "half_car": HalfCar, "quarter_car": QuarterCar}
    model = classes[kind]()
    wheels = model.wheels
    t_settle = _settle_time(model.state_space().poles(), decades=5)  # transient 1e-5 of the start: << 0.5 %
    outputs = ["seat_az_3" if kind == "full_car_4seats" else "seat_az", "heave", "tyre_force_fl"]
    for f in (1.0, 5.0, 12.0):
        want = model.road_frequency_response([f], np.ones(len(wheels)), outputs=outputs)[0] * AMPLITUDE
        t, Y = _sine_run(built_fmus[kind], h, f, _road_sine(f, wheels), outputs, t_settle)
        for j, name in enumerate(outputs):
            got = _phasor(t, Y[:, j], f)
            err = abs(got) / abs(want[j]) - 1
            assert abs(err) < 5e-3, f"{kind} {name} at {f} Hz, h = {h}: amplitude error {100 * err:.3f} %"
            assert abs(math.degrees(np.angle(got / want[j]))) < 0.5, f"{kind} {name} at {f} Hz, h = {h}: phase"


def test_full_car_static_seat_force(built_fmus):
    """A constant seat force settles to the core's static deflection
    (K q = T^T F): seat_z and heave."""
    from ridecomfort_core.vehicle import FullCar

    model = FullCar()
    q = model.static_deflection(seat_force_z=-500.0)
    want_seat_z = float(model.T[1] @ q)
    with FmuInstance(built_fmus["full_car"], "static") as inst:
        inst.initialize()
        h = 5e-3
        for k in range(int(_settle_time(model.state_space().poles(), 9) / h)):
            inst.set(seat_force_z=-500.0)
            inst.slave.doStep(k * h, h)
        seat_z, heave = inst.get("seat_z", "heave")
    np.testing.assert_allclose([seat_z, heave], [want_seat_z, q[0]], rtol=1e-6)


# --- road -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        {"mode": "harmonic", "frequency": 3.0, "rear_delayed": True, "speed": 10.0},
        {"mode": "sweep", "sweep_f0": 0.5, "sweep_f1": 20.0, "sweep_duration": 1.0, "sweep_law": "linear"},
        {"mode": "iso8608", "road_class": "D", "seed": 7, "speed": 15.0},
        {"mode": "bump", "bump_height": 0.05, "bump_length": 0.4, "bump_position": 2.0, "speed": 5.0},
    ],
)
def test_road_fmu_reproduces_the_core_road(built_fmus, params):
    from ridecomfort_core import road as rd

    core = {
        "harmonic": lambda: rd.harmonic_road(0.025, 3.0, True, 10.0, 2.885),
        "sweep": lambda: rd.sweep_road(0.025, 0.5, 20.0, 1.0, "linear"),
        "iso8608": lambda: rd.iso8608_road("D", speed=15.0, wheelbase=2.885, seed=7),
        "bump": lambda: rd.bump_road(0.05, 0.4, 2.0, speed=5.0, wheelbase=2.885),
    }[params["mode"]]()
    h, n = 2e-3, 750
    names = [f"zr_{w}" for w in rd.WHEELS] + [f"vr_{w}" for w in rd.WHEELS]
    with FmuInstance(built_fmus["road"], "road") as inst:
        inst.initialize(**params)
        rows = []
        for k in range(n):
            inst.slave.doStep(k * h, h)
            rows.append(inst.get(*names))
    got = np.array(rows)
    t = np.arange(n) * h + h  # the FMU's time after doStep(k h, h), same rounding
    Z, V = core.evaluate(t)
    assert np.max(np.abs(Z)) > 1e-3  # the road is not flat over the window
    np.testing.assert_allclose(got[:, :4], Z, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 4:], V, rtol=0, atol=1e-10)


def test_road_csv_profile(built_fmus, tmp_path):
    """A measured profile: linear interpolation between the points, driven at
    speed, rear delayed by wheelbase / speed."""
    x = np.linspace(0.0, 40.0, 81)
    left = 0.01 * np.sin(2 * np.pi * x / 8.0)
    right = 0.02 * np.cos(2 * np.pi * x / 5.0)
    path = tmp_path / "profile.csv"
    path.write_text(
        "# synthetic test profile\ndistance_m,left_m,right_m\n"
        + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(x, left, right))
    )
    speed, wb = 10.0, 2.885
    with FmuInstance(built_fmus["road"], "csv") as inst:
        inst.initialize(mode="csv", profile_file=str(path), speed=speed, wheelbase=wb)
        h = 0.01
        for k in range(50):
            inst.slave.doStep(k * h, h)
        zfl, zfr, zrl, zrr, vfl = inst.get("zr_fl", "zr_fr", "zr_rl", "zr_rr", "vr_fl")
    xf = wb + speed * 0.5  # default start: first distance + wheelbase
    np.testing.assert_allclose(
        [zfl, zfr, zrl, zrr],
        [np.interp(xf, x, left), np.interp(xf, x, right), np.interp(xf - wb, x, left), np.interp(xf - wb, x, right)],
        atol=1e-12,
    )
    j = np.searchsorted(x, xf) - 1
    np.testing.assert_allclose(vfl, speed * (left[j + 1] - left[j]) / (x[j + 1] - x[j]), rtol=1e-9)
