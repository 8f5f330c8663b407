"""The FMI glue's exact linear stepper (``fmus/ridecomfort_fmi.py``), in
process: against an independent ODE solution for polynomial inputs, across
step-size changes and time jumps, and the input-buffer hand-over between
the stepper and the slave adapter."""

from __future__ import annotations

import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "fmus"))


from ridecomfort_fmi import state_to_bytes

from ridecomfort_core.linear import StateSpace
from ridecomfort_core.stepping import ExactLinearStepper, InputExtension

# base-excited 1-DOF oscillator: q'' = -(k/m)(q - y) - (c/m)(q' - y'); w = [y, y']
WN2, C2 = (2 * np.pi * 3.0) ** 2, 2 * 0.2 * (2 * np.pi * 3.0)
SS = StateSpace(
    A=np.array([[0.0, 1.0], [-WN2, -C2]]),
    B=np.array([[0.0, 0.0], [WN2, C2]]),
    Cy=np.array([[1.0, 0.0], [-WN2, -C2]]),
    Dy=np.array([[0.0, 0.0], [WN2, C2]]),
    input_names=("y", "vy"),
    output_names=("q", "aq"),
)


def _stepper(hermite=True):
    # raw inputs y, y', y'' form one channel; the state space takes y and y'
    return ExactLinearStepper(SS, InputExtension(3, [(0, 1, 2)], [(0, 0), (0, 1)], hermite=hermite), rows=[0, 1, -1])


def _poly(coef):
    p = np.polynomial.Polynomial(coef)
    return p, p.deriv(1), p.deriv(2)


def _reference(x0, t0, t1, p, dp):
    """x(t1) from x(t0) by a tight-tolerance Runge-Kutta solution."""

    def f(t, x):
        return SS.A @ x + SS.B @ np.array([p(t), dp(t)])

    sol = solve_ivp(f, (t0, t1), x0, method="DOP853", rtol=1e-12, atol=1e-15)
    return sol.y[:, -1]


def _raw(p, dp, ddp, t):
    return np.array([p(t), dp(t), ddp(t)])


def test_hermite_steps_are_exact_for_a_quintic_input_across_step_size_changes():
    p, dp, ddp = _poly([0.0, 1e-3, -2e-2, 0.5, -1.5, 2.0])
    st = _stepper()
    times = [0.0, 0.01]  # first step: Taylor (no history); then Hermite, with two changes of step size
    for h in [0.01] * 5 + [0.004] * 6 + [0.02] * 4:
        times.append(times[-1] + h)
    u = st.inputs
    u[...] = _raw(p, dp, ddp, 0.0)
    u = st.step(0.0, times[1], u)
    x = st.x.copy()  # the Taylor first step is not exact for a quintic: follow the reference from here
    for t0, t1 in itertools.pairwise(times[1:]):  # the first step (Taylor) is taken above
        u[...] = _raw(p, dp, ddp, t0)
        u = st.step(t0, t1 - t0, u)
        x = _reference(x, t0, t1, p, dp)
        np.testing.assert_allclose(st.x, x, rtol=1e-8, atol=1e-12 * np.abs(x).max())
        # the end-of-step inputs are the quintic's derivatives there (exact: degree 5 Hermite)
        np.testing.assert_allclose(st.u_end, _raw(p, dp, ddp, t1), rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("hermite", [True, False])
def test_time_jump_restarts_without_history_and_stays_exact_for_a_quadratic(hermite):
    p, dp, ddp = _poly([2e-3, -1e-2, 0.3])
    st = _stepper(hermite)
    x = np.zeros(2)
    segments = [(0.0, 0.002, 5), (0.5, 0.002, 4), (0.5 + 8 * 0.002, 0.005, 3)]  # a jump forward, then one more
    u = st.inputs
    for start, h, n in segments:
        x = st.x.copy()  # the state carries over a jump in time; the input history does not
        for i in range(n):
            t0 = start + i * h
            u[...] = _raw(p, dp, ddp, t0)
            u = st.step(t0, h, u)
            x = _reference(x, t0, t0 + h, p, dp)
            np.testing.assert_allclose(st.x, x, rtol=1e-9, atol=1e-13)
            np.testing.assert_allclose(st.u_end, _raw(p, dp, ddp, t0 + h), rtol=1e-7, atol=1e-12)


def test_returned_buffer_holds_the_inputs_and_a_foreign_array_is_copied():
    a, b = _stepper(), _stepper()
    values = np.array([1e-3, 2e-2, -0.4])
    ua = a.inputs
    ua[...] = values
    ub = values.copy()
    for k in range(6):
        ua = a.step(k * 1e-3, 1e-3, ua)  # not written again: the input keeps its value
        np.testing.assert_array_equal(ua, values)
        b.step(k * 1e-3, 1e-3, ub)  # an array of the caller's: copied in every step
    np.testing.assert_array_equal(a.x, b.x)
    assert a.outputs(ua) == b.outputs(ub)


def test_adapter_keeps_unset_inputs_through_the_buffer_swaps():
    pytest.importorskip("pythonfmu")
    sys.path.insert(0, str(ROOT / "fmus" / "occupant"))
    import occupant_fmu

    resources = str(ROOT / "ridecomfort_analysis" / "data")  # holds params/, as an FMU's resources folder does
    one, every = (occupant_fmu.RidecomfortOccupant(instance_name=n, resources=resources) for n in ("a", "b"))
    for s in (one, every):
        s.adapter.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
    names = [p.name for p in one.adapter.ports]
    vr_in = [names.index(n) for n in ("seat_x", "seat_z", "seat_vx", "seat_vz", "seat_ax", "seat_az")]
    vr_out = [names.index(n) for n in ("head_az", "pelvis_z", "force_total_z")]
    held = [1e-3, 2e-3, 0.01, 0.02, 0.1, 0.2]
    one.set_real(vr_in, held)
    for k in range(20):
        z = 2e-3 + 1e-4 * k
        one.set_real([vr_in[1]], [z])  # only seat_z each step: the other five keep their values
        every.set_real(vr_in, held[:1] + [z] + held[2:])
        assert one.do_step(k * 1e-3, 1e-3) and every.do_step(k * 1e-3, 1e-3)
        assert one.get_real(vr_in) == held[:1] + [z] + held[2:]
        assert one.get_real(vr_out) == every.get_real(vr_out)
    assert one.adapter.failed is None and every.adapter.failed is None


def test_get_real_answers_every_kind_of_request_alike():
    """The per-request pickers (outputs only) and the general loop (inputs,
    parameters, mixed) give the same values; a bad reference is logged."""
    pytest.importorskip("pythonfmu")
    sys.path.insert(0, str(ROOT / "fmus" / "occupant"))
    import occupant_fmu

    s = occupant_fmu.RidecomfortOccupant(instance_name="g", resources=str(ROOT / "ridecomfort_analysis" / "data"))
    logged = []
    s.adapter.log_error = logged.append
    s.adapter.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    names = [p.name for p in s.adapter.ports]
    vr = {n: i for i, n in enumerate(names)}
    s.set_real([vr["seat_z"], vr["seat_vz"]], [1e-3, 0.05])
    assert s.do_step(0.0, 1e-3)
    outs = [vr[n] for n in ("head_az", "pelvis_z", "force_total_z", "thorax_ax")]
    every = s.get_real(outs)
    assert len(set(every)) == 4 and all(v != 0.0 for v in every[:3])
    for _ in range(2):  # the second request of the same references takes the cached picker
        assert s.get_real(outs) == every
        assert s.get_real(outs[::-1]) == every[::-1]
        assert s.get_real([outs[2]]) == [every[2]]
        assert s.get_real([]) == []
    mixed = s.get_real([outs[0], vr["seat_z"], vr["backrest_angle"], outs[1]])
    assert mixed == [every[0], 1e-3, s.get_real([vr["backrest_angle"]])[0], every[1]]
    assert not logged
    got = s.get_real([outs[0], len(names) + 5])  # a bad reference: refused, and the instance stops
    assert got[0] == every[0] and math.isnan(got[1])
    assert len(logged) == 1 and f"{len(names) + 5} is not a Real variable" in logged[0]
    assert all(math.isnan(v) for v in s.get_real(outs))  # in the error state every output reads NaN
    assert s.get_real([vr["seat_z"]]) == [1e-3]  # inputs (and parameters) keep their values


def test_set_real_stores_every_kind_of_request_as_value_by_value_does():
    """The per-request putters (distinct Real inputs, all finite: contiguous
    or scattered, in any order) and the value-by-value path (anything else)
    store the same inputs, step to the same outputs, and refuse alike: a
    value set twice in one call keeps the last, a non-finite value or a
    parameter in the batch goes the checked way and is logged naming it."""
    pytest.importorskip("pythonfmu")
    sys.path.insert(0, str(ROOT / "fmus" / "occupant"))
    import occupant_fmu

    def slave(name):
        s = occupant_fmu.RidecomfortOccupant(instance_name=name, resources=str(ROOT / "ridecomfort_analysis" / "data"))
        s.adapter.setup_experiment(0.0)
        s.enter_initialization_mode()
        s.exit_initialization_mode()
        return s

    fast, slow = slave("fast"), slave("slow")
    logged = []
    fast.adapter.log_error = logged.append
    names = [p.name for p in fast.adapter.ports]
    vr = {n: i for i, n in enumerate(names)}
    seat = [vr[n] for n in ("seat_x", "seat_z", "seat_vx", "seat_vz", "seat_ax", "seat_az")]
    outs = [vr[n] for n in ("head_az", "pelvis_z", "force_total_z")]
    requests = [seat, seat[::-1], [seat[4], seat[1]], seat[2:4], [seat[3], seat[3]]]
    for k in range(2 * len(requests)):  # twice each: built, then taken from the cache
        req = requests[k % len(requests)]
        values = [1e-3 * (k + 1) * (i + 1) for i in range(len(req))]
        fast.set_real(req, values)
        slow.adapter.set_values(req, values, "Real")
        assert fast.adapter.u.tolist() == slow.adapter.u.tolist()
        assert fast.do_step(k * 1e-3, 1e-3) and slow.do_step(k * 1e-3, 1e-3)
        assert fast.get_real(outs) == slow.get_real(outs)
    assert fast.get_real([seat[3]]) == [values[-1]]  # the duplicate request: the last value counts
    assert not logged and fast.adapter.failed is None
    before = fast.adapter.u.tolist()
    fast.set_real([vr["backrest_angle"], seat[0]], [30.0, 5e-3])  # a fixed parameter: refused, the input set
    assert len(logged) == 1 and "backrest_angle" in logged[0] and fast.get_real([seat[0]]) == [5e-3]
    fast.set_real(seat[:2], [1e308, 1e308])  # finite, though their sum is not: accepted value by value
    assert fast.get_real(seat[:2]) == [1e308, 1e308] and len(logged) == 1
    fast.set_real(seat[:2], [2e-3, math.nan])
    assert len(logged) == 1  # the instance stopped at the first refusal: later ones are not logged again
    slow.adapter.log_error = logged.append
    slow.set_real(seat[:2], [2e-3, math.inf])
    assert len(logged) == 2 and "seat_z = inf is not a finite number" in logged[1], logged
    assert before != fast.adapter.u.tolist()


def test_state_round_trip_through_step_size_changes():
    """A stepper restored from get_state at any point (just after a change of
    step size, with the steady product not yet armed, or in steady stepping)
    continues exactly like the one it was taken from, through JSON."""
    import json

    p, dp, ddp = _poly([1e-3, 2e-2, -0.3, 1.0])
    steps = [2e-3] * 4 + [1e-3] + [1e-3] * 3 + [5e-4, 2e-3, 2e-3]
    for cut in range(1, len(steps)):
        a, b = _stepper(), _stepper()
        ua, t = a.inputs, 0.0
        for i, h in enumerate(steps):
            if i == cut:
                ub = b.set_state(json.loads(state_to_bytes(a.get_state())))
            ua[...] = _raw(p, dp, ddp, t)
            ua = a.step(t, h, ua)
            if i >= cut:
                ub[...] = _raw(p, dp, ddp, t)
                ub = b.step(t, h, ub)
                np.testing.assert_array_equal(b.x, a.x)
                np.testing.assert_array_equal(b.u_end, a.u_end)
            t += h


def test_step_matrices_of_an_adaptive_ladder_are_computed_once_each(monkeypatch):
    """An adaptive master moving over a ladder of step sizes uses more than
    eight (h, h_prev) pairs; each is discretised once (the cache keeps
    MATRIX_CACHE_SIZE, least recently used out first), with the same state
    as a stepper that computes every step's matrices afresh."""
    from ridecomfort_core import stepping

    ladder = [1e-4 * 2**i for i in range(6)]
    sizes = [ladder[i] for i in [0, 1, 2, 3, 4, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5] * 3]
    built = []
    st = _stepper()
    real = st._stepper_class

    def counting(ss, h, degree):
        built.append(h)
        return real(ss, h, degree=degree)

    st._stepper_class = counting
    fresh = _stepper()
    monkeypatch.setattr(fresh, "_cache", {})
    p, dp, ddp = _poly([1e-3, 0.2, -3.0, 4.0])
    t, u, v = 0.0, st.inputs, fresh.inputs
    for h in sizes:
        u[...] = v[...] = _raw(p, dp, ddp, t)
        u = st.step(t, h, u)
        fresh._cache.clear()
        v = fresh.step(t, h, v)
        t += h
    np.testing.assert_array_equal(st.x, fresh.x)
    # one matrix per pair used (the first step's, then one per change of size), none built twice
    assert len(built) == len(st._cache) == 1 + len(set(itertools.pairwise(sizes)))
    assert 8 < len(built) <= stepping.MATRIX_CACHE_SIZE


def _end_timed():
    return ExactLinearStepper(
        SS, InputExtension(3, [(0, 1, 2)], [(0, 0), (0, 1)], hermite=True), rows=[0, 1, -1], end_timing=True
    )


def test_end_timing_interpolates_a_quintic_exactly_from_the_first_step():
    """Inputs given for the end of each step: the quintic Hermite between the
    step's two ends is exact for a quintic input, from the first step on (the
    start values come from seed, no Taylor step) and across step changes."""
    p, dp, ddp = _poly([0.0, 1e-3, -2e-2, 0.5, -1.5, 2.0])
    st = _end_timed()
    st.seed(_raw(p, dp, ddp, 0.0))
    x, t0 = st.x.copy(), 0.0
    for h in [0.01] * 3 + [0.004] * 4 + [0.02] * 3:
        u = st.inputs
        u[...] = _raw(p, dp, ddp, t0 + h)
        st.step(t0, h, u)
        x = _reference(x, t0, t0 + h, p, dp)
        t0 += h
        np.testing.assert_allclose(st.x, x, rtol=1e-8, atol=1e-12 * np.abs(x).max())
        np.testing.assert_allclose(st.u_end, _raw(p, dp, ddp, t0), rtol=1e-12, atol=1e-15)


def test_end_timing_is_closer_than_extrapolation_on_a_sine():
    """Interpolating between known ends beats extrapolating from the last two
    starts (same polynomial degree): on a 20 Hz sine at 5 ms the end-timed
    state error is well below the start-timed one."""
    w = 2 * np.pi * 20.0

    def raw(t):
        return np.array([np.sin(w * t), w * np.cos(w * t), -(w**2) * np.sin(w * t)])

    def p(t):
        return np.sin(w * t)

    def dp(t):
        return w * np.cos(w * t)

    h, n = 5e-3, 40
    end, start = _end_timed(), _stepper()
    end.seed(raw(0.0))
    x = np.zeros(2)
    err_end = err_start = 0.0
    for i in range(n):
        t0 = i * h
        u = end.inputs
        u[...] = raw(t0 + h)
        end.step(t0, h, u)
        u = start.inputs
        u[...] = raw(t0)
        start.step(t0, h, u)
        x = _reference(x, t0, t0 + h, p, dp)
        if i >= 2:  # after the start-timed stepper's Taylor step has been left behind... its error stays in
            err_end = max(err_end, np.abs(end.x - x).max() / np.abs(x).max())
            err_start = max(err_start, np.abs(start.x - x).max() / np.abs(x).max())
    assert err_end < 1e-5 and err_end < err_start / 5, (err_end, err_start)


def test_end_timing_round_trips_through_the_state():
    p, dp, ddp = _poly([1e-3, 2e-2, -0.3, 1.0])
    a, b = _end_timed(), _end_timed()
    a.seed(_raw(p, dp, ddp, 0.0))
    t = 0.0
    for i, h in enumerate([2e-3] * 3 + [1e-3] * 3):
        if i == 3:
            b.set_state(json.loads(state_to_bytes(a.get_state())))
        for st in (a, b) if i >= 3 else (a,):
            u = st.inputs
            u[...] = _raw(p, dp, ddp, t + h)
            st.step(t, h, u)
        if i >= 3:
            np.testing.assert_array_equal(b.x, a.x)
        t += h
    with pytest.raises(ValueError, match="Hermite"):
        ExactLinearStepper(
            SS, InputExtension(3, [(0, 1, 2)], [(0, 0), (0, 1)], hermite=False), rows=[0, 1, -1], end_timing=True
        )
