"""The seat loop at the default step (issue 22, item 5): the seat FMU and
the occupant on separate supports read their inputs as end-of-step values
(``input_timing = "end"``) so that iterative coupling runs through a seat;
the shipped seat scenarios iterate and match the extended monolithic
reference; the seat runs' STHT check compares like with like.

Oracles: an independent integration (scipy ``solve_ivp``) of the seat's own
state space for polynomial inputs; bit-for-bit state round trips; the
monolithic reference (road, vehicle, seat and occupant in one linear system,
stepped exactly); a rigid seat's seat-pan STHT is the occupant's own."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from conftest import shipped_experiment
from scipy.integrate import solve_ivp

MOUNT = ["seat_x", "seat_z", "seat_vx", "seat_vz", "seat_ax", "seat_az"]
FORCES = [f"still_force_{b}_{ax}" for b in ("seat_pan", "backrest") for ax in "xz"] + ["force_floor_x", "force_floor_z"]


# --- inputs polynomial in time: mount x and z quintics, the six forces lines -------------

MX = np.polynomial.Polynomial([0.0, 2e-3, -0.05, 0.4, -1.0, 0.8])
MZ = np.polynomial.Polynomial([1e-3, -4e-3, 0.1, -0.6, 1.5, -1.1])
F0 = np.array([30.0, -200.0, 15.0, -40.0, 5.0, -120.0])  # N
F1 = np.array([-80.0, 350.0, 40.0, 60.0, -20.0, 90.0])  # N/s


def _raw(t):
    """The seat FMU's twelve Real inputs at t (its port order)."""
    d = [MX, MZ, MX.deriv(), MZ.deriv(), MX.deriv(2), MZ.deriv(2)]
    return [float(p(t)) for p in d] + list(F0 + F1 * t)


def _seat_ss(preset="cushion"):
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.seat import SeatModel, occupant_contact_impedance, seat_parameters

    occupant = OccupantModel(load_parameters(), backrest_angle=24.0, supports="separate")
    model = SeatModel(seat_parameters(preset), backrest_angle=24.0)
    return model.state_space(occupant_contact_impedance(occupant))


@pytest.mark.fmu
def test_end_timed_cushion_seat_is_exact_for_polynomial_inputs(built_fmus):
    """Inputs set for the END of each step: the quintic seat-point motion and
    the forces' lines between both ends are the inputs themselves, so the
    surfaces' motion after every step (sizes 2, 1 and 5 ms) matches an
    independent integration of the seat's state space to 1e-9 of its range,
    from the first step on (the start values are those set during
    initialisation)."""
    from orchestrator.engine.fmuhost import FmuInstance

    ss = _seat_ss()

    def w(t):
        r = _raw(t)
        return np.array(r[:4] + r[6:])

    sizes = [2e-3] * 5 + [1e-3] * 5 + [5e-3] * 5
    times = np.concatenate([[0.0], np.cumsum(sizes)])
    sol = solve_ivp(
        lambda t, x: ss.A @ x + ss.B @ w(t),
        (0.0, times[-1]),
        np.zeros(ss.n_states),
        method="DOP853",
        rtol=1e-12,
        atol=1e-15,
        t_eval=times[1:],
    )
    names = ["seat_pan_x", "seat_pan_z", "backrest_x", "backrest_z", "seat_pan_vz"]
    rows = [
        ss.output_index(n) for n in ("pos(pan.x)", "pos(pan.z)", "pos(backrest.x)", "pos(backrest.z)", "vel(pan.z)")
    ]
    want = np.array([[ss.Cy[r] @ x + ss.Dy[r] @ w(t) for r in rows] for t, x in zip(sol.t, sol.y.T)])
    with FmuInstance(built_fmus["seat"], "cushion") as inst:
        start = dict(zip(MOUNT + FORCES, _raw(0.0)))
        inst.initialize(preset="cushion", input_extension="hermite5", input_timing="end", **start)
        ins, outs = inst.refs(MOUNT + FORCES), inst.refs(names)
        got = []
        for t, h in zip(times[:-1], sizes):
            inst.slave.setReal(ins, _raw(t + h))
            inst.slave.doStep(t, h)
            got.append(inst.slave.getReal(outs))
        assert inst.errors() == []
    got = np.array(got)
    scale = np.ptp(want, axis=0)
    assert np.all(np.abs(got - want) <= 1e-9 * scale), np.abs(got - want).max(axis=0) / scale


def _round_trip(path, name, params, inputs, outputs, raw, n=12, h=1e-3):
    """Steps 0..n-1 of one instance against a second one that takes the
    first's serialised FMU state after n // 2 steps: the outputs of the
    steps after it must agree bit for bit."""
    from orchestrator.engine.fmuhost import FmuInstance

    with FmuInstance(path, name + "_a") as a, FmuInstance(path, name + "_b") as b:
        for inst in (a, b):
            inst.initialize(**params, **dict(zip(inputs, raw(0.0))))
        ins_a, outs_a = a.refs(inputs), a.refs(outputs)
        ins_b, outs_b = b.refs(inputs), b.refs(outputs)
        for k in range(n):
            if k == n // 2:
                b.slave.setFMUstate(b.slave.deSerializeFMUstate(a.slave.serializeFMUstate(a.slave.getFMUstate())))
            a.slave.setReal(ins_a, raw((k + 1) * h))
            a.slave.doStep(k * h, h)
            ya = a.slave.getReal(outs_a)
            if k >= n // 2:
                b.slave.setReal(ins_b, raw((k + 1) * h))
                b.slave.doStep(k * h, h)
                assert b.slave.getReal(outs_b) == ya, k
        assert a.errors() == [] and b.errors() == []
        return ya


@pytest.mark.fmu
@pytest.mark.parametrize("preset", ["cushion", "suspension", "rigid"])
def test_end_timed_seat_state_round_trips(built_fmus, preset):
    params = {"preset": preset, "input_extension": "hermite5", "input_timing": "end"}
    outs = ["seat_pan_z", "seat_pan_az", "backrest_x", "seat_force_z", "suspension_stroke_z"]
    y = _round_trip(built_fmus["seat"], f"seat_{preset}", params, MOUNT + FORCES, outs, _raw)
    assert np.isfinite(y).all() and y[0] != 0.0


def _supports_raw(t):
    """The occupant_supports FMU's eighteen inputs: every support on the same
    polynomial motion (seat pan, backrest, floor)."""
    d = _raw(t)[:6]
    return d * 3


@pytest.mark.fmu
def test_end_timed_occupant_supports_round_trips_and_is_the_seat_point_occupant(built_fmus):
    """With every support on one motion the occupant on separate supports is
    the seat-point occupant: end-timed, their outputs agree step by step (to
    rounding); its FMU state round-trips bit for bit."""
    from orchestrator.engine.fmuhost import FmuInstance

    supports = [f"{b}_{q}" for b in ("seat_pan", "backrest", "floor") for q in ("x", "z", "vx", "vz", "ax", "az")]
    outs = ["head_az", "pelvis_az", "force_total_z", "thorax_ax"]
    params = {"input_timing": "end", "backrest_angle": 24.0}
    _round_trip(
        built_fmus["occupant_supports"], "supports", params, supports, outs + ["still_force_seat_pan_z"], _supports_raw
    )
    h = 1e-3
    with FmuInstance(built_fmus["occupant_supports"], "sep") as a, FmuInstance(built_fmus["occupant"], "one") as b:
        a.initialize(**params, **dict(zip(supports, _supports_raw(0.0))))
        b.initialize(**params, mounting="vehicle", **dict(zip(MOUNT, _raw(0.0)[:6])))
        for k in range(40):
            a.slave.setReal(a.refs(supports), _supports_raw((k + 1) * h))
            b.slave.setReal(b.refs(MOUNT), _raw((k + 1) * h)[:6])
            a.slave.doStep(k * h, h)
            b.slave.doStep(k * h, h)
            ya, yb = np.array(a.slave.getReal(a.refs(outs))), np.array(b.slave.getReal(b.refs(outs)))
            np.testing.assert_allclose(ya, yb, rtol=1e-9, atol=1e-9 * np.abs(yb).max())
        assert np.abs(yb).max() > 0


@pytest.mark.fmu
def test_the_seat_fmus_refuse_end_timing_without_interpolation(built_fmus):
    from orchestrator.engine.fmuhost import FmuInstance

    for fmu, extra in (("seat", {"preset": "cushion"}), ("occupant_supports", {})):
        with FmuInstance(built_fmus[fmu], fmu) as inst:
            # refused when the engine is built (end of initialisation or first step); FMPy raises on the error
            # status, the reason is in the log
            with contextlib.suppress(Exception):
                inst.initialize(input_extension="taylor2", input_timing="end", **extra)
                inst.slave.doStep(0.0, 1e-3)
            log = " ".join(inst.errors())
            assert "input_timing = 'end' interpolates" in log and "'hermite5', got 'taylor2'" in log, log


# --- scenarios ------------------------------------------------------------------------------


def test_iterated_seat_scenarios_read_the_seat_loop_at_the_end_of_the_step():
    """The shipped seat scenarios iterate: vehicle (linear force), seat and
    occupant on separate supports read end-of-step inputs with the Hermite
    quintic, and every link of the seat loop is an end-of-step link; in one
    pass the seat and occupant keep the quadratic Taylor extension."""
    from orchestrator.apps.scenario import links_for

    for name in ("cushion_seat", "suspension_seat"):
        sc = shipped_experiment(name, 3.0)
        assert sc.coupling_iterations > 1
        assert sc.fmus["vehicle"].parameters["input_timing"] == "end"
        assert sc.fmus["vehicle"].parameters["seat_force_extension"] == "linear"
        for n in ("seat", "occupant"):
            assert sc.fmus[n].parameters["input_timing"] == "end"
            assert sc.fmus[n].parameters["input_extension"] == "hermite5"
        one = shipped_experiment(name, 3.0, coupling_iterations=1)
        for n in ("seat", "occupant"):
            assert one.fmus[n].parameters["input_extension"] == "taylor2"
            assert "input_timing" not in one.fmus[n].parameters
    names = {
        "vehicle": {f"seat_{q}" for q in ("x", "z", "vx", "vz", "ax", "az")} | {"seat_force_x", "seat_force_z"},
        "seat": {f"{b}_{q}" for b in ("seat_pan", "backrest") for q in ("x", "z", "vx", "vz", "ax", "az")}
        | set(MOUNT)
        | set(FORCES)
        | {"seat_force_x", "seat_force_z"},
        "occupant": set(FORCES)
        | {f"{b}_{q}" for b in ("seat_pan", "backrest", "floor") for q in ("x", "z", "vx", "vz", "ax", "az")},
        "road": set(),
    }
    links = links_for(shipped_experiment("cushion_seat", 3.0), names)
    assert len(links) == 6 + 12 + 6 + 6 + 2  # mount, surfaces, floor, forces, seat force
    assert all(ln.end_of_step and not ln.start_of_step for ln in links)


@pytest.mark.fmu
def test_a_seat_read_at_the_start_of_the_step_is_not_iterated_and_one_pass_adaptive_warns(built_fmus):
    """Iterations with a seat (or its occupant) told to read its inputs at the
    start of the step are refused, naming it and what works; adaptive steps in
    one pass run with a warning that says to iterate."""
    from orchestrator.apps.run import resolve_fmus
    from orchestrator.apps.scenario import validate

    it = shipped_experiment("cushion_seat", 3.0)
    it.fmus["seat"].parameters["input_timing"] = "start"
    problems = validate(it, resolve_fmus(it))
    assert any(
        "fmus.seat reads its inputs at the start of the step" in p and "input_timing = 'end'" in p for p in problems
    )
    assert validate(shipped_experiment("cushion_seat", 3.0), resolve_fmus(it)) == []
    ad = shipped_experiment("cushion_seat", 3.0, step_control="adaptive", coupling_iterations=1)
    warnings = []
    assert validate(ad, resolve_fmus(ad), warnings=warnings) == []
    assert any(
        "misses most of the seat loop's coupling error" in w and "coupling_iterations > 1" in w for w in warnings
    )
    warnings = []
    validate(shipped_experiment("cushion_seat", 3.0, step_control="adaptive"), resolve_fmus(ad), warnings=warnings)
    assert not any("seat loop" in w for w in warnings)


def _aw_errors(sc, res, paths, h):
    """Relative error of head and pelvis Wk a_w (vertical) against the extended
    monolithic reference at step ``h``."""
    from orchestrator.apps.reference import compare, simulate_reference

    t, ref, _ = simulate_reference(sc, paths, h=h)
    return {s: e["relative_error"] for s, e in compare(sc, res, t, ref, segments=("head", "pelvis")).items()}


@pytest.mark.fmu
@pytest.mark.parametrize("preset", ["cushion", "suspension"])
def test_iterated_seat_loop_converges_and_matches_the_reference(built_fmus, preset):
    """The shipped seat scenario (iterated, end-of-step inputs) on 6 s of the
    class C road: every step converges in a few passes, head and pelvis a_w
    are within 0.3 % of the extended monolithic reference at 1 ms and 1 %
    at 5 ms (the targets; measured on 20 s by benchmarks/seat_accuracy.py:
    0.003 % and 0.2 %), the error shrinks with the step, and one pass at 1 ms
    (held forces, Taylor extension) is several times further off."""
    from orchestrator.apps.run import resolve_fmus, simulate

    errs = {}
    for label, kw, h in (
        ("1 ms", {}, 1e-3),
        ("5 ms", {"step": 5e-3, "record_interval": 5e-3}, 5e-3),
        ("one pass", {"coupling_iterations": 1}, 1e-3),
    ):
        sc = shipped_experiment(f"{preset}_seat", 6.0, **kw)
        paths = resolve_fmus(sc)
        res = simulate(sc, paths, echo=False)
        assert res.complete, res.error
        if label != "one pass":
            # most steps are accepted in the first pass (the predicted end values reproduced to the tolerance),
            # some need more
            assert res.events == [] and 1.0 < res.iterations_mean <= 6.0, (res.events[:2], res.iterations_mean)
        errs[label] = max(abs(e) for e in _aw_errors(sc, res, paths, h).values())
    assert errs["1 ms"] < 0.003 and errs["5 ms"] < 0.01, errs
    assert errs["1 ms"] < errs["5 ms"] / 4, errs  # converges with the step (about as h^2: 5 ms is 25x)
    assert errs["one pass"] > 3 * errs["1 ms"], errs


# --- the STHT check -------------------------------------------------------------------------


def test_a_rigid_seat_s_seat_pan_stht_is_the_occupant_s_own():
    """On a rigid seat the seat-pan surface is the seat point, so the seat's
    head-over-pan response and head-over-floor response are the occupant's
    own STHT; on the cushion they differ from it (feet and backrest do not
    move with the pan), which is why the seat runs are not checked against it."""
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.coupled import Place, seat_response
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.seat import SeatModel, seat_parameters

    f = np.linspace(0.5, 20.0, 40)
    occ = OccupantModel(load_parameters(), backrest_angle=24.0)
    own = occ.response(f)["transmissibility"]["head"]["z"]
    rigid = seat_response(Place(None, SeatModel(seat_parameters("rigid")), occ), f)
    np.testing.assert_allclose(rigid["stht_pan"], own, rtol=1e-9, atol=0)
    np.testing.assert_allclose(rigid["stht"], own, rtol=1e-9, atol=0)
    np.testing.assert_allclose(rigid["head_per_seat_point"][:, 1], own, rtol=1e-9, atol=0)
    cushion = seat_response(Place(None, SeatModel(seat_parameters("cushion"), backrest_angle=24.0), occ), f)
    assert np.max(np.abs(np.abs(cushion["stht_pan"]) / np.abs(own) - 1)) > 0.1


def test_linear_response_is_the_convolution_from_rest():
    """A first-order low-pass through its frequency response against its
    exact discrete recursion (the bilinear pair is the same filter)."""
    from scipy.signal import lfilter

    from ridecomfort_analysis.spectral import linear_response

    fs, fc = 1000.0, 3.0
    rng = np.random.default_rng(3)
    u = rng.standard_normal(4000)
    k = np.tan(np.pi * fc / fs)
    b, a = np.array([k, k]) / (1 + k), np.array([1.0, (k - 1) / (1 + k)])

    def H(f):
        z = np.exp(2j * np.pi * f / fs)
        return ((b[0] + b[1] / z) / (a[0] + a[1] / z))[:, None]

    y = linear_response([u], fs, H)
    np.testing.assert_allclose(y, lfilter(b, a, u), rtol=0, atol=1e-3 * np.abs(y).max())


@pytest.mark.fmu
@pytest.mark.parametrize("preset", ["cushion", "suspension"])
def test_seat_runs_stht_check_is_within_5_percent_of_its_model(built_fmus, preset):
    """summary.json's ``transmissibility`` of a seat run (18 s, 5 ms steps):
    head over the seat-pan surface, and under ``floor`` head over the floor,
    each against the core's seat with this occupant. Over 1-10 Hz the run's
    estimate (the local polynomial method) is within 5 % of the model's
    frequency response (measured: 0.47 % and 0.63 % cushion, 0.48 % and
    1.55 % suspension, pan and floor; the Welch H1 estimate the check used
    before was 4.1-28 % off on this record, its leakage amplified by the
    coherent fore-aft and vertical floor motion: docs/orchestrator.md), and
    within 1 % of the same estimate of the model's response to the run's own
    floor motion (``same_inputs``; measured 0.14-0.24 %: the coupling error
    at 5 ms)."""
    from orchestrator.apps.run import resolve_fmus, run_transmissibility, simulate

    sc = shipped_experiment(f"{preset}_seat", 18.0, step=5e-3, record_interval=5e-3)
    res = simulate(sc, resolve_fmus(sc), echo=False)
    assert res.complete, res.error
    st = run_transmissibility(sc, res)
    assert st["summary"]["inputs"] == ["seat_pan_az", "seat_pan_ax"]
    assert st["summary"]["floor"]["inputs"] == ["seat_az", "seat_ax"]
    assert "seat_response" in st["summary"]["model"] and "seat-pan surface" in st["summary"]["measured_at"]
    assert "local polynomial" in st["summary"]["method"]
    for check in (st, st["floor"]):
        f, H, coh = check["estimate"]["f"], check["estimate"]["H"]["z"], check["estimate"]["coherence"]
        band = (f >= 1.0) & (f <= 10.0)
        assert band.sum() > 100 and coh[band].min() >= 0.9
        assert np.max(np.abs(np.abs(H[band]) / np.abs(check["model_at_estimate"][band]) - 1)) < 0.05
        Hm = check["model_estimate"]["H"]["z"]
        assert np.max(np.abs(np.abs(H[band]) / np.abs(Hm[band]) - 1)) < 0.01
        assert check["summary"]["same_inputs"]["max_magnitude_difference"] is not None


@pytest.mark.fmu
def test_an_exported_seat_scenario_is_one_pass_elsewhere_and_iterated_back_here(built_fmus, tmp_path):
    """An SSP archive of the iterated seat scenario gives another host (one
    pass, inputs at the start of the step) the seat loop's one-pass values:
    no input_timing, the Taylor extension on seat and occupant; run back here
    the settings annotation sets the iterated ones again, and it validates."""
    import zipfile

    from orchestrator.apps.run import resolve_fmus
    from orchestrator.apps.scenario import validate
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import read_ssp

    sc = shipped_experiment("cushion_seat", 3.0)
    ssp = export_ssp(sc, resolve_fmus(sc), tmp_path / "seat.ssp")
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
    system = ssd[: ssd.index("<ssd:Annotations>")]
    assert "input_timing" not in system and "hermite5" not in system and system.count('"taylor2"') == 2
    back = read_ssp(ssp, tmp_path / "unpacked")
    assert back.coupling_iterations == sc.coupling_iterations
    for n in ("vehicle", "seat", "occupant"):
        assert back.fmus[n].parameters["input_timing"] == "end", n
    for n in ("seat", "occupant"):
        assert back.fmus[n].parameters["input_extension"] == "hermite5"
    assert validate(back, {n: e.fmu for n, e in back.fmus.items()}) == []
