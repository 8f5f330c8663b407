"""The suspension seat's end-stops (piecewise linear in the stroke):
EndStopStepper's event-located exact stepping against an independent
integration (scipy solve_ivp, DOP853 at tight tolerances, restarted at
every crossing of a stop) of the same equations of motion, written here
from the seat's mass, stiffness and damping matrices and the end-stop
force law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ridecomfort_core.seat import EndStopStepper, SeatModel, seat_parameters

F_HZ, AMP = 4.0, 0.06  # mount heave near the empty seat's resonance: the stroke runs into both stops [Hz, m]
W = 2 * math.pi * F_HZ


def _mount(t):
    """Mount z and its first five derivatives at t (x fixed)."""
    s, c = math.sin(W * t), math.cos(W * t)
    return [AMP * s, AMP * W * c, -AMP * W**2 * s, -AMP * W**3 * c, AMP * W**4 * s, AMP * W**5 * c]


def _inputs(model, t):
    """Derivative coefficients W_j (j = 0..5) of the state space's inputs at t:
    mount x, z, their rates, no occupant force, preload 1."""
    d = _mount(t)
    out = []
    for j in range(6):
        w = np.zeros(11)
        w[1], w[3] = d[j], (d[j + 1] if j < 5 else AMP * W**6 * -math.sin(W * t))
        if j == 0:
            w[10] = 1.0
        out.append(w)
    return out


def _reference(model, t_end, impedance=None):
    """solve_ivp of M q'' = -(Kf [q; m] + Cf [q'; m'])_q + e_frame f_stop(r)
    (+ Ku q_s + Cu q_s' on the surfaces q_s with ``impedance``)."""
    p, n = model.params, model.n
    Ku, Cu = impedance if impedance is not None else (np.zeros((4, 4)), np.zeros((4, 4)))
    Minv = 1.0 / np.diag(model.M)
    row = model.stroke_row

    def force_stop(r):
        d = p.free_travel
        return -p.end_stop_stiffness * (r - d) if r > d else -p.end_stop_stiffness * (r + d) if r < -d else 0.0

    def rhs(t, y):
        q, v = y[:n], y[n:]
        d = _mount(t)
        Q = np.concatenate([q, [0.0, d[0]]])
        V = np.concatenate([v, [0.0, d[1]]])
        f = -(model.Kf @ Q + model.Cf @ V)[:n] + row[:n] * force_stop(float(row @ Q))
        f[:4] += Ku @ q[:4] + Cu @ v[:4]
        return np.concatenate([v, Minv * f])

    def crossing(sign):
        def ev(t, y):
            return y[4] - _mount(t)[0] - sign * p.free_travel

        return ev

    events = [crossing(1), crossing(-1)]
    for e in events:
        e.terminal = True
    t0, y, ts, ys = 0.0, np.zeros(2 * n), [], []
    grid = np.arange(1, int(round(t_end / 1e-3)) + 1) * 1e-3
    while t0 < t_end - 1e-15:
        sol = solve_ivp(rhs, (t0, t_end), y, method="DOP853", rtol=1e-11, atol=1e-14, events=events, dense_output=True)
        t1 = sol.t[-1]
        keep = grid[(grid > t0) & (grid <= t1)]
        ts.append(keep)
        ys.append(sol.sol(keep).T)
        t0, y = t1, sol.y[:, -1]
        if sol.status == 1:  # an event: restart just past it so that the next call does not stop at once
            t0 += 1e-12
            y = sol.sol(t0)
    return np.concatenate(ts), np.vstack(ys)


def test_end_stop_stepping_matches_an_independent_integration():
    """1 ms steps, quintic input polynomial, 2 s of a 4 Hz mount heave of
    60 mm (the empty seat): the frame hits both stops every cycle; the frame and seat-pan
    displacement agree with solve_ivp to 1e-9 of their range, while stepping
    as if there were no stops differs by more than 10 %."""
    model = SeatModel(seat_parameters("suspension"), backrest_angle=24.0)
    h, n_steps = 1e-3, 2000
    st = EndStopStepper(model, degree=5)
    free = EndStopStepper(model, degree=5)
    free.regime = lambda r: 0  # the same exact stepping with the stops left out
    X, Xf = [], []
    for k in range(n_steps):
        X.append(st.step(h, _inputs(model, k * h)).copy())
        Xf.append(free.step(h, _inputs(model, k * h)).copy())
    X, Xf = np.array(X), np.array(Xf)
    t_ref, Y = _reference(model, n_steps * h)
    assert t_ref.size == n_steps
    assert st.events >= 6  # into and out of a stop several times
    for i in (4, 1):  # frame z, pan z
        scale = np.ptp(Y[:, i])
        assert np.max(np.abs(X[:, i] - Y[:, i])) < 1e-9 * scale  # measured 2e-11
        assert np.max(np.abs(Xf[:, i] - Y[:, i])) > 0.1 * scale
    stroke = Y[:, 4] - AMP * np.sin(W * t_ref)
    assert stroke.max() > model.params.free_travel and stroke.min() < -model.params.free_travel


@pytest.mark.fmu
@pytest.mark.parametrize("timing", ["start", "end"])
def test_seat_fmu_suspension_preset_runs_into_its_stops_as_integrated(built_fmus, timing):
    """The seat FMU (preset suspension, Hermite quintic over the sampled
    mount motion: extrapolated from the start values of this and the last
    step, or with ``input_timing = "end"`` interpolated between both ends)
    on the same heave with the occupant's body held still (its still forces
    0: the seat carries the occupant's contact impedance, so the surfaces
    are tied to a still body): its stroke output agrees with the independent
    integration to 1e-6 of its range, it counts the stops' events, and the
    stroke goes beyond the free travel both ways."""
    from orchestrator.engine.fmuhost import FmuInstance
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.seat import occupant_contact_impedance

    model = SeatModel(seat_parameters("suspension"), backrest_angle=24.0)
    occupant = OccupantModel(load_parameters(), backrest_angle=24.0, supports="separate")
    h, n_steps = 1e-3, 2000
    t_ref, Y = _reference(model, n_steps * h, occupant_contact_impedance(occupant))
    stroke_ref = Y[:, 4] - AMP * np.sin(W * t_ref)
    with FmuInstance(built_fmus["seat"], "suspension") as inst:
        d0 = _mount(0.0)
        start = {"seat_z": d0[0], "seat_vz": d0[1], "seat_az": d0[2]}  # the start values of end timing
        inst.initialize(preset="suspension", input_extension="hermite5", input_timing=timing, **start)
        mount = inst.refs(["seat_x", "seat_z", "seat_vx", "seat_vz", "seat_ax", "seat_az"])
        outs = inst.refs(["suspension_stroke_z", "end_stop_events"])
        got = []
        for k in range(n_steps):
            d = _mount((k + (timing == "end")) * h)
            inst.slave.setReal(mount, [0.0, d[0], 0.0, d[1], 0.0, d[2]])
            inst.slave.doStep(k * h, h)
            d1 = _mount((k + 1) * h)  # the stroke at t + h from the mount motion there
            inst.slave.setReal(mount, [0.0, d1[0], 0.0, d1[1], 0.0, d1[2]])
            got.append(inst.slave.getReal(outs))
        assert inst.errors() == []
    got = np.array(got)
    assert np.max(np.abs(got[:, 0] - stroke_ref)) < 1e-6 * np.ptp(stroke_ref)
    assert got[-1, 1] >= 6
    d = model.params.free_travel
    assert got[:, 0].max() > d and got[:, 0].min() < -d
