"""A tyre that can leave the road: unilateral tyre contacts of a linear
vehicle (or of a monolithic system holding one), stepped exactly with event
location.

The linear tyre's total load on wheel ``c`` is ``L_c = W_c + F_c``, with
``W_c`` the static load [N] and ``F_c = k_t (zr - z) + c_t (vr - v)`` the
dynamic tyre force, compression positive. The unilateral tyre carries
``max(0, L_c)``: the linear tyre's force where it pushes, nothing where it
would pull. Written as the linear model plus an extra upward force on the
wheel, that force is ``-min(0, L_c)``, so the model is piecewise linear with
one regime per set of wheels in the air: in the air, wheel ``c`` gets
``-L_c``, which removes its tyre spring and damper and adds the constant
``-W_c`` (its share of the weight no longer carried by the road). The force
``max(0, L_c)`` is continuous in the state, so the motion is unique and only
the accelerations' rates jump at lift-off and touch-down; with no tyre
damping (the shipped parameter sets) it is the geometric contact (the tyre
deflection ``W_c / k_t + zr - z`` above or below zero).

:class:`TyreRegimes` advances such a system over an interval exactly for
polynomial inputs: in the regime at the start, decided first from the loads
there with the inputs of the interval (a wheel in tension leaves the road at
the start, a wheel in the air whose gap is closed lands there, each beyond
the load tolerance below), then sampled at ``checks`` equally spaced
times; where a wheel's load changes sign (it lifts off, or touches down)
the instant is located by regula falsi (Illinois) on the exact
solution to ``time_tol`` [s] or a load of ``1e-9`` of the largest static
load, and the step goes on from there in the new regime. A flight or a
touch of the road that begins and ends between two samples is found from
the loads' rates: where a wheel's margin (its load on the road, minus it
in the air) is below :data:`DIP_GUARD` of its static load at either
sample, falls at the first and rises at the second, the cubic through the
two values and rates is looked at, and where it comes within
:data:`DIP_SCREEN` of the static load of zero the margin's least value is
searched for (its rate's zero, by Illinois) and, where negative, the event
is located before it. Not seen: a dip between samples whose margin stays
above ``DIP_GUARD`` of the static load at both (it needs a load curvature
above ``2 W / (h / checks)^2``: at a 1 ms step 1.3e8 W s^-2, at 50 ms
5e4 W s^-2; a wheel hop's is about 5e3 W s^-2), or one whose rate changes
sign more than once between two samples.

:class:`UnilateralTyreStepper` is the vehicle FMUs' stepper: the linear
:class:`~ridecomfort_core.stepping.ExactLinearStepper` while every wheel is
on the road (its one product per step, untouched), one more product that
gives every wheel's load at the start (with this step's inputs) and at the
``checks`` sample times of the step, and the piecewise step where one of
them is negative, a wheel is in the air, or (from the loads' rates, taken
only where a sampled load is below ``DIP_GUARD`` of its static load) a load
may dip below zero between two samples. Where no wheel lifts, its results
are the linear stepper's, bit for bit (unless a load comes within
``DIP_SCREEN`` of zero between samples: then the piecewise step's, to
rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ModelError, ParameterError
from .linear import PolynomialInputStepper, StateSpace, expm
from .stepping import ExactLinearStepper

__all__ = ["MAX_EVENTS_PER_STEP", "TYRE_MODELS", "TyreContacts", "TyreRegimes", "UnilateralTyreStepper"]

#: lift-offs and touch-downs one step may hold before it is refused (a wheel chattering on the road)
MAX_EVENTS_PER_STEP = 64

#: a dip between two load samples is looked for where a wheel's margin is below this share of its static load at
#: either of them [-] (see the module docstring)
DIP_GUARD = 0.25
#: and its least value searched for where the cubic through the samples' values and rates comes within this
#: share of its static load of zero [-]
DIP_SCREEN = 0.01

#: the vehicle FMUs' ``tyre`` parameter: unilateral (default, can leave the road) or linear (pulls on it)
TYRE_MODELS = ("unilateral", "linear")

_count_nonzero = np.count_nonzero


def _shift(W, tau):
    """Derivative coefficients about ``t0 + tau`` of the polynomial with
    coefficients ``W`` about ``t0``."""
    return [sum(W[i] * (tau ** (i - j) / math.factorial(i - j)) for i in range(j, len(W))) for j in range(len(W))]


def _value_at(W, tau):
    return sum(W[i] * (tau**i / math.factorial(i)) for i in range(len(W)))


def _cubic_min(g0, d0, g1, d1) -> float:
    """The least value over ``s`` in [0, 1] of the cubic with values ``g0``,
    ``g1`` and derivatives ``d0``, ``d1`` (per unit ``s``) at its ends."""
    c = (g0, d0, 3 * (g1 - g0) - 2 * d0 - d1, 2 * (g0 - g1) + d0 + d1)  # g0 + c1 s + c2 s^2 + c3 s^3
    least = min(g0, g1)
    for r in np.roots([3 * c[3], 2 * c[2], c[1]]) if any(c[1:]) else ():
        if abs(r.imag) < 1e-12 and 0.0 < r.real < 1.0:
            s = r.real
            least = min(least, c[0] + s * (c[1] + s * (c[2] + s * c[3])))
    return float(least)


@dataclass(frozen=True)
class TyreContacts:
    """The tyres of a linear system ``x' = A x + B w``, ``y = Cy x + Dy w``
    as unilateral contacts.

    Attributes
    ----------
    wheels : tuple of str
        One name per contact.
    static_loads : ndarray (nc,)
        ``W_c`` [N], compression positive.
    load_x, load_w : ndarray (nc, n_states), (nc, n_inputs)
        The dynamic tyre force ``F_c = load_x x + load_w w`` [N] of the
        linear tyre (the total load is ``W_c + F_c``).
    force_x, force_y : ndarray (n_states, nc), (n_outputs, nc)
        State derivative and outputs per newton of an extra upward force on
        each wheel (``force_y`` counts it in the tyre-force outputs).
    """

    wheels: tuple
    static_loads: np.ndarray
    load_x: np.ndarray
    load_w: np.ndarray
    force_x: np.ndarray
    force_y: np.ndarray

    def __post_init__(self):
        W = np.asarray(self.static_loads, dtype=float)
        if W.shape != (len(self.wheels),) or not np.all(np.isfinite(W)) or np.any(W <= 0):
            raise ParameterError(
                f"static tyre loads must be one positive finite force [N] per wheel {self.wheels}, got {W!r}"
            )

    @classmethod
    def from_state_spaces(cls, ss, ss_forces, wheels, static_loads) -> TyreContacts:
        """From a vehicle's state space ``ss`` (with ``tyre_force_<w>``
        outputs) and the same with one extra input per wheel after the others
        (``ss_forces``: an upward force on the wheel, counted in its tyre
        force)."""
        m = ss.B.shape[1]
        if ss_forces.B.shape[1] != m + len(wheels) or not np.array_equal(ss_forces.B[:, :m], ss.B):
            raise ParameterError("the state space with wheel forces must extend the vehicle's by one input per wheel")
        rows = [ss.output_index(f"tyre_force_{w}") for w in wheels]
        return cls(
            tuple(wheels),
            np.asarray(static_loads, dtype=float).copy(),
            ss.Cy[rows].copy(),
            ss.Dy[rows].copy(),
            ss_forces.B[:, m:].copy(),
            ss_forces.Dy[:, m:].copy(),
        )


class TyreRegimes:
    """A linear system with unilateral tyre contacts (:class:`TyreContacts`),
    advanced exactly over an interval for polynomial inputs, with the wheels
    in the air as its discrete state (see the module docstring).

    ``ss``: the system with every wheel on the road; ``degree``: of the input
    polynomials; ``checks``, ``time_tol`` [s]: the sampling and the event
    location."""

    def __init__(self, ss: StateSpace, contacts: TyreContacts, degree: int, checks: int = 8, time_tol: float = 1e-10):
        n, m = ss.B.shape
        c = contacts
        if c.load_x.shape != (len(c.wheels), n) or c.load_w.shape != (len(c.wheels), m):
            raise ParameterError("the tyre contacts do not match the state space's states and inputs")
        self.ss = ss
        self.contacts = c
        self.nc = len(c.wheels)
        self.degree = int(degree)
        self.checks = int(checks)
        self.time_tol = float(time_tol)
        self.W = np.asarray(c.static_loads, dtype=float)
        self.load_tol = 1e-9 * float(self.W.max())
        self.dip_guard = DIP_GUARD * self.W
        self.dip_screen = DIP_SCREEN * self.W
        self._regimes = {}
        self._steppers = {}

    def regime(self, airborne) -> StateSpace:
        """The state space of the regime with ``airborne`` (bool per wheel) in
        the air: inputs those of ``ss`` and ``preload`` (always 1)."""
        a = np.asarray(airborne, dtype=bool)
        key = a.tobytes()
        got = self._regimes.get(key)
        if got is None:
            ss, c = self.ss, self.contacts
            bx, by = c.force_x[:, a], c.force_y[:, a]
            lx, lw, W = c.load_x[a], c.load_w[a], self.W[a]
            got = StateSpace(
                ss.A - bx @ lx,
                np.hstack([ss.B - bx @ lw, -(bx @ W)[:, None]]),
                ss.Cy - by @ lx,
                np.hstack([ss.Dy - by @ lw, -(by @ W)[:, None]]),
                ss.input_names + ("preload",),
                ss.output_names,
                ss.state_names,
            )
            self._regimes[key] = got
        return got

    def _propagate(self, airborne, tau, x, W, cached=True):
        """The exact state at ``tau`` [s] from ``x`` in the regime
        ``airborne`` for the input polynomial ``W``. ``cached``: through the
        regime's step matrices for ``tau`` (kept: the sample times of a whole
        step recur); else through one small exponential of the state and
        this polynomial's forcing (``n + degree + 1`` square: the times of
        event location and after an event, which do not recur)."""
        if not cached:
            return self._propagate_once(airborne, tau, x, W)
        return self._matrices(airborne, tau)[0] @ self._stacked(x, W)

    def _stacked(self, x, W):
        """``[x, W_0, 1, W_1, 0, ...]``: what :meth:`_matrices` multiply."""
        parts = [x]
        for j in range(self.degree + 1):
            parts.append(W[j] if j < len(W) else np.zeros_like(W[0]))
            parts.append(np.ones(1) if j == 0 else np.zeros(1))
        return np.concatenate(parts)

    def _matrices(self, airborne, tau):
        """``(X, L)``: the state at ``tau`` and the linear tyres' dynamic
        loads there, each one matrix over :meth:`_stacked` (kept per regime
        and ``tau``)."""
        key = (airborne.tobytes(), tau)
        got = self._steppers.get(key)
        if got is None:
            st = PolynomialInputStepper(self.regime(airborne), tau, degree=self.degree)
            X = np.hstack([st.Phi, *st.Gammas])
            c = self.contacts
            Lw = [
                np.hstack([c.load_w * (tau**j / math.factorial(j)), np.zeros((self.nc, 1))])
                for j in range(len(st.Gammas))
            ]
            L = c.load_x @ X
            L[:, X.shape[0] :] += np.hstack(Lw)
            got = (X, L)
            if len(self._steppers) >= 1024:
                self._steppers.clear()
            self._steppers[key] = got
        return got

    def _propagate_once(self, airborne, tau, x, W):
        """``z' = [[A, b], [0, N]] z`` with ``z = [x, p_0..p_d]``, ``p_j =
        tau^j / j!`` (``N`` the shift ``p_j' = p_(j-1)``) and ``b_j`` the
        regime's input matrix times the j-th input coefficient (preload in
        the first): ``x(tau)`` from one exponential."""
        r = self.regime(airborne)
        n, d = r.A.shape[0], self.degree + 1
        Z = np.zeros((n + d, n + d))
        Z[:n, :n] = r.A
        B, bp = r.B[:, :-1], r.B[:, -1]
        for j in range(d):
            Z[:n, n + j] = B @ W[j] if j < len(W) else 0.0
            if j:
                Z[n + j, n + j - 1] = 1.0
        Z[:n, n] += bp
        if not (np.isfinite(Z).all() and np.isfinite(x).all()):
            raise ModelError(
                "the tyre step cannot be integrated: the inputs set for it (or the state they drove) are too large "
                "(their terms overflow to infinity); give finite road inputs of a physical size"
            )
        z0 = np.zeros(n + d)
        z0[:n] = x
        z0[n] = 1.0
        return (expm(Z * tau) @ z0)[:n]

    def loads(self, x, w) -> np.ndarray:
        """The linear tyre's total loads ``W + F`` [N] at state ``x`` and
        inputs ``w``."""
        c = self.contacts
        return self.W + c.load_x @ x + c.load_w @ w

    def _margin(self, x, W, tau, airborne):
        """Per wheel, its load (on the road) or minus it (in the air): negative where it changes regime."""
        L = self.loads(x, _value_at(W, tau))
        return np.where(airborne, -L, L)

    def _rate(self, x, W, tau, airborne):
        """The time derivative of :meth:`_margin` [N/s] at state ``x`` (at
        ``tau`` of the input polynomial ``W``) in the regime ``airborne``."""
        r, c = self.regime(airborne), self.contacts
        w = _value_at(W, tau)
        xdot = r.A @ x + r.B[:, :-1] @ w + r.B[:, -1]
        L = c.load_x @ xdot + (c.load_w @ _value_at(W[1:], tau) if len(W) > 1 else 0.0)
        return np.where(airborne, -L, L)

    def _hidden_dip(self, air, x, W, a, ga, da, b, gb, db):
        """A change of regime between the samples ``a`` and ``b`` [s] (margins
        ``ga``, ``gb`` both non-negative, rates ``da``, ``db``) that neither
        sees: ``(tau, x(tau), margins)`` at a time where some margin is
        negative (the earliest such of the wheels whose margin dips), or
        ``None`` (see the module docstring)."""
        dt = b - a
        best = None
        low = (np.minimum(ga, gb) < self.dip_guard) & (da < 0) & (db > 0)
        for k in np.flatnonzero(low):
            if _cubic_min(ga[k], da[k] * dt, gb[k], db[k] * dt) >= self.dip_screen[k]:
                continue
            lo, hi, flo, fhi, side = a, b, float(da[k]), float(db[k]), 0
            for _ in range(200):  # the margin's least value: its rate's zero (Illinois regula falsi)
                c = (lo * fhi - hi * flo) / (fhi - flo)
                if not lo < c < hi:
                    c = 0.5 * (lo + hi)
                xc = self._propagate(air, c, x, W, cached=False)
                gc = self._margin(xc, W, c, air)
                if (gc < 0).any():  # inside the flight (or the touch): the event is before c
                    if best is None or c < best[0]:
                        best = (c, xc, gc)
                    break
                fc = float(self._rate(xc, W, c, air)[k])
                if fc < 0:
                    lo, flo = c, fc
                    if side == 1:
                        fhi *= 0.5
                    side = 1
                else:
                    hi, fhi = c, fc
                    if side == -1:
                        flo *= 0.5
                    side = -1
                if hi - lo <= self.time_tol:
                    break
        return best

    def advance(self, x, airborne, W, h):
        """Advance the state ``x`` over ``h`` [s] from the regime ``airborne``
        for inputs with derivative coefficients ``W`` (a list of input
        vectors) at the start: ``(x_end, airborne_end, time_in_air,
        events)``, ``time_in_air`` per wheel [s] within the interval,
        ``events`` a list of ``(time from the start [s], wheel index, 1
        lift-off | 0 touch-down)``."""
        W = [np.asarray(w, dtype=float) for w in W]
        air = np.array(airborne, dtype=bool)
        x = np.asarray(x, dtype=float)
        t0 = 0.0
        in_air = np.zeros(self.nc)
        # the contact at the start, from the load there with this step's inputs: a wheel in tension leaves the
        # road at once, a wheel in the air whose gap is closed lands at once (beyond the event location's
        # tolerance: a wheel just landed or lifted by it stays so)
        start = self._margin(x, W, 0.0, air) < -self.load_tol
        events = [(0.0, int(j), 0 if air[j] else 1) for j in np.flatnonzero(start)]
        air = air ^ start
        while True:
            rest = h - t0
            whole = t0 == 0.0  # the step's own sample times: cached matrices; after an event: one-off times
            checks = self.checks if whole else max(1, math.ceil(self.checks * rest / h - 1e-9))
            prev, hit = 0.0, None
            zs = self._stacked(x, W) if whole else None
            g_prev, x_prev, d_prev = self._margin(x, W, 0.0, air), x, None
            for i in range(1, checks + 1):
                tau = rest if i == checks else rest * i / checks
                if whole:  # the loads first, from one small product; the state only where needed
                    Xm, Lm = self._matrices(air, tau)
                    L = self.W + Lm @ zs
                    g = np.where(air, -L, L)
                    xi = None
                else:
                    xi = self._propagate(air, tau, x, W, cached=False)
                    g = self._margin(xi, W, tau, air)
                if (g < 0).any():
                    hit = (prev, tau, Xm @ zs if xi is None else xi, g)
                    break
                d = None
                if (np.minimum(g, g_prev) < self.dip_guard).any():  # a dip between the samples?
                    if xi is None:
                        xi = Xm @ zs
                    if x_prev is None:
                        x_prev = self._propagate(air, prev, x, W, cached=whole)
                    if d_prev is None:
                        d_prev = self._rate(x_prev, W, prev, air)
                    d = self._rate(xi, W, tau, air)
                    dip = self._hidden_dip(air, x, W, prev, g_prev, d_prev, tau, g, d)
                    if dip is not None:
                        hit = (prev, *dip)
                        break
                prev, g_prev, x_prev, d_prev = tau, g, xi, d
            if hit is None:
                in_air += rest * air
                return (Xm @ zs if xi is None else xi), air, in_air, events
            b, xb, gb = self._locate(air, x, W, *hit, cached=whole)
            flip = gb < 0
            in_air += b * air
            for j in np.flatnonzero(flip):
                events.append((t0 + b, int(j), 0 if air[j] else 1))
            air = air ^ flip
            x = xb
            W = _shift(W, b)
            t0 += b
            if len(events) > MAX_EVENTS_PER_STEP:
                raise ModelError(
                    f"the tyres changed contact more than {MAX_EVENTS_PER_STEP} times within one step of {h:g} s "
                    "(a wheel grazing the road?): take a shorter step"
                )
            if h - t0 <= self.time_tol:
                in_air += (h - t0) * air
                return x, air, in_air, events

    def _locate(self, air, x, W, a, b, xb, gb, cached=True):
        """The first change of regime in ``(a, b]``: ``(tau, x(tau), margins)``
        just past it (some margin negative), by Illinois regula falsi on the
        least margin."""
        fa = float(self._margin(self._propagate(air, a, x, W, cached), W, a, air).min()) if a > 0 else None
        if fa is None:
            fa = float(self._margin(x, W, 0.0, air).min())
        fb = float(gb.min())
        side = 0
        for _ in range(200):
            if b - a <= self.time_tol or float(gb.min()) >= -self.load_tol:  # the true margin, not a halved one
                break
            c = (a * fb - b * fa) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not a < c < b:
                c = 0.5 * (a + b)
            xc = self._propagate(air, c, x, W, cached=False)
            gc = self._margin(xc, W, c, air)
            fc = float(gc.min())
            if fc < 0:
                b, xb, gb, fb = c, xc, gc, fc
                if side == -1:
                    fa *= 0.5
                side = -1
            else:
                a, fa = c, fc
                if side == 1:
                    fb *= 0.5
                side = 1
        return b, xb, gb


class UnilateralTyreStepper(ExactLinearStepper):
    """:class:`~ridecomfort_core.stepping.ExactLinearStepper` of a vehicle
    whose tyres can leave the road (:class:`TyreContacts`; see the module
    docstring). ``airborne`` (bool per wheel) is the discrete state,
    ``airborne_time`` [s] each wheel's time in the air so far, ``events``
    the lift-offs and touch-downs so far."""

    def __init__(self, ss, extension, rows, contacts: TyreContacts, end_timing=False, checks=8, time_tol=1e-10):
        super().__init__(ss, extension, rows, end_timing=end_timing)
        self.regimes = TyreRegimes(ss, contacts, extension.degree, checks, time_tol)
        nc = self.regimes.nc
        self.airborne = np.zeros(nc, dtype=bool)
        self._flying = False  # any wheel in the air (a plain bool: read on every step)
        self.airborne_time = np.zeros(nc)
        self.events = 0
        #: the last step's lift-offs and touch-downs: ``(time [s], wheel index, 1 lift-off | 0 touch-down)``
        self.last_events = []
        self._samples = {}
        self._maps = {}
        # the loads' thresholds: at the step's start beyond the event location's tolerance (as advance decides)
        W = self.regimes.W
        self._neg_static = np.concatenate([-W - self.regimes.load_tol, -np.tile(W, checks)])
        # below these a dip between the samples is looked for (TyreRegimes._hidden_dip)
        self._guard_static = np.tile(self.regimes.dip_guard - W, checks + 1)
        self._rates = {}
        self._out = {}
        rows = list(rows)
        self._rows = rows
        self._S = extension.current_map()

    # --- the step -------------------------------------------------------------------------------

    def _key(self, t, h):
        """``(h, h_prev)`` of the step just taken from ``t``."""
        if self._setup_end == t + h and self._setup_key is not None:
            return self._setup_key
        return (h, -h if self.end_timing else h if self.ext.hermite else None)

    def _slots(self):
        n, k = self.n, self.k
        first, second = slice(n + k, None), slice(n, n + k)
        return (second, first) if self.end_timing else (first, second)

    def _polynomial(self, key, z):
        """The stepper inputs' derivative coefficients at the start of the
        step from its start buffer ``z``."""
        W = self._maps.get(key)
        if W is None:
            W = self.ext.maps(*key)[0]
            if len(self._maps) >= 64:
                del self._maps[next(iter(self._maps))]
            self._maps[key] = W
        first, second = self._slots()
        u = np.concatenate([z[first], z[second]])
        return [Wj @ u for Wj in W]

    def _sample_matrix(self, key):
        """Every wheel's dynamic tyre force at the step's start (with this
        step's inputs there) and at the ``checks`` sample times of the step as
        one matrix over its start buffer ``[x, u_prev, u_k]``; its rates [N/s]
        (every wheel on the road) are kept beside it (:meth:`_rate_matrix`)."""
        P = self._samples.get(key)
        if P is None:
            h = key[0]
            n, k = self.n, self.k
            W, _ = self.ext.maps(*key)
            first, second = self._slots()
            c = self.regimes.contacts
            A, B = self.ss.A, self.ss.B
            blocks, rates = [], []
            for i in range(self.regimes.checks + 1):
                tau = h * i / self.regimes.checks
                if i:
                    st = PolynomialInputStepper(self.ss, tau, degree=self.ext.degree)
                    Phi, G = st.Phi, sum(Gj @ Wj for Gj, Wj in zip(st.Gammas, W))
                else:  # the start: the state itself
                    Phi, G = np.eye(n), np.zeros((n, 2 * k))
                w = sum(Wj * (tau**j / math.factorial(j)) for j, Wj in enumerate(W))  # inputs at tau
                wd = sum(Wj * (tau ** (j - 1) / math.factorial(j - 1)) for j, Wj in enumerate(W) if j)  # their rates
                m = w.shape[0]  # the stepper's inputs
                X, Uz, Ud = np.zeros((n, n + 2 * k)), np.zeros((m, n + 2 * k)), np.zeros((m, n + 2 * k))
                X[:, :n] = Phi
                Lw = np.zeros((len(c.wheels), n + 2 * k))
                for blk, cols in ((slice(0, k), first), (slice(k, 2 * k), second)):
                    X[:, cols] = G[:, blk]
                    Lw[:, cols] = c.load_w @ w[:, blk]
                    Uz[:, cols] = w[:, blk]
                    if not np.isscalar(wd):
                        Ud[:, cols] = wd[:, blk]
                blocks.append(c.load_x @ X + Lw)
                rates.append(c.load_x @ (A @ X + B @ Uz) + c.load_w @ Ud)
            P = np.vstack(blocks)
            if len(self._samples) >= 64:
                dropped = next(iter(self._samples))
                del self._samples[dropped]
                self._rates.pop(dropped, None)
            self._samples[key] = P
            self._rates[key] = np.vstack(rates)
        return P

    def _rate_matrix(self, key):
        """The rates [N/s] of :meth:`_sample_matrix`'s loads (every wheel on
        the road), one matrix over the same start buffer."""
        if key not in self._rates:
            self._samples.pop(key, None)
            self._sample_matrix(key)
        return self._rates[key]

    def _dip_suspected(self, key, z, v) -> bool:
        """Whether a wheel's load may dip below zero between two of the
        sampled loads ``W + v`` (each positive) without showing at either
        (:meth:`TyreRegimes._hidden_dip`'s screen, here on the road)."""
        reg = self.regimes
        nc, checks = reg.nc, reg.checks
        L = (v.reshape(checks + 1, nc) + reg.W).T
        R = self._rate_matrix(key).dot(z).reshape(checks + 1, nc).T
        dt = key[0] / checks
        for j, i in zip(
            *np.nonzero((np.minimum(L[:, :-1], L[:, 1:]) < reg.dip_guard[:, None]) & (R[:, :-1] < 0) & (R[:, 1:] > 0))
        ):
            if _cubic_min(L[j, i], R[j, i] * dt, L[j, i + 1], R[j, i + 1] * dt) < reg.dip_screen[j]:
                return True
        return False

    def step(self, t, h, u):
        nxt = super().step(t, h, u)  # the linear step (every wheel on the road)
        z = self._alt[0]  # the step's start buffer
        key = self._key(t, h)
        if self.last_events:
            self.last_events = []
        if not self._flying:
            v = self._sample_matrix(key).dot(z)
            # one comparison while every load is well clear of zero (the guard lies above the tension threshold);
            # counts, not ndarray.any(), which costs a Python-level call on this hot path
            if not _count_nonzero(v < self._guard_static) or (
                not _count_nonzero(v < self._neg_static) and not self._dip_suspected(key, z, v)
            ):
                return nxt
        x, air, in_air, events = self.regimes.advance(z[: self.n], self.airborne, self._polynomial(key, z), h)
        self._cur[4][...] = x
        self.airborne = air
        self._flying = bool(air.any())
        self.airborne_time = self.airborne_time + in_air
        self.events += len(events)
        self.last_events = [(t + tau, j, kind) for tau, j, kind in events]
        return nxt

    # --- outputs and state ----------------------------------------------------------------------

    def outputs(self, u):
        if not self._flying:
            return super().outputs(u)
        key = self.airborne.tobytes()
        got = self._out.get(key)
        if got is None:
            c = self.contacts
            a = self.airborne
            C = self.C.copy()
            y0 = np.zeros(len(self._rows))
            for r, j in enumerate(self._rows):
                if j >= 0:
                    by = c.force_y[j, a]
                    C[r, : self.n] -= by @ c.load_x[a]
                    C[r, self.n :] -= (by @ c.load_w[a]) @ self._S
                    y0[r] = -(by @ self.regimes.W[a])
            got = (C, y0)
            self._out[key] = got
        self._xu_x[...] = self._cur[4]
        self._xu_u[...] = u
        return (got[0].dot(self._xu) + got[1]).tolist()

    @property
    def contacts(self) -> TyreContacts:
        return self.regimes.contacts

    def get_state(self):
        state = super().get_state()
        state["airborne"] = [bool(a) for a in self.airborne]
        state["airborne_time"] = self.airborne_time.copy()
        state["tyre_events"] = int(self.events)
        return state

    def set_state(self, state):
        air = state.get("airborne")
        if air is None or len(air) != self.regimes.nc or len(state.get("airborne_time", ())) != self.regimes.nc:
            raise ValueError(f"the FMU state lacks the {self.regimes.nc} wheels' contact states (a linear tyre's?)")
        out = super().set_state(state)
        self.airborne = np.array(air, dtype=bool)
        self._flying = bool(self.airborne.any())
        self.airborne_time = np.array(state["airborne_time"], dtype=float)
        self.events = int(state.get("tyre_events", 0))
        return out
