"""Exact stepping of a linear model over communication steps whose inputs
are known only at the step's start: the input extension (Taylor or Hermite
polynomials through the inputs and their derivatives at this and the
previous communication point) and the stepper that advances the state
exactly for it.

The numerics the linear FMUs run (the FMI glue ``fmus/ridecomfort_fmi.py``
only hands values in and out), here so they are testable without pythonfmu,
and the one home of the Hermite construction (the monolithic reference,
:mod:`ridecomfort_core.coupled`, uses :func:`hermite_map` too).
"""

from __future__ import annotations

import math

import numpy as np

from .linear import PolynomialInputStepper

__all__ = ["MATRIX_CACHE_SIZE", "ExactLinearStepper", "InputExtension", "coupled_step_matrix", "hermite_map"]

#: step matrices an :class:`ExactLinearStepper` keeps, by ``(h, h_prev)``, least recently used out first: an
#: adaptive master's ladder of step sizes and the changes between neighbouring rungs fit (each new pair costs a
#: matrix exponential)
MATRIX_CACHE_SIZE = 64


def hermite_map(order, h_prev):
    """``(2 order, 2 order)`` map from one channel's derivatives ``0..order-1``
    at ``t_k`` and at ``t_k - h_prev`` (in that order) to its derivatives
    ``d_0..d_{2 order - 1}`` at ``t_k``: the Hermite polynomial of degree
    ``2 order - 1`` through both sets. ``h_prev=None``: the Taylor polynomial
    of degree ``order - 1`` (higher derivatives zero). A negative ``h_prev``
    puts the second point *after* ``t_k`` (at ``t_k + |h_prev|``): the
    Hermite interpolation over a step whose end values are known, as the
    monolithic reference uses it."""
    r = order
    D = np.zeros((2 * r, 2 * r))
    D[:r, :r] = np.eye(r)
    if h_prev is None:
        return D
    s = -float(h_prev)
    # i-th derivative of sum_j d_j s^j / j! at s, split into known (j < r) and unknown (j >= r) parts
    M = np.zeros((r, r))
    R = np.zeros((r, 2 * r))
    for i in range(r):
        R[i, r + i] = 1.0
        for j in range(i, 2 * r):
            c = s ** (j - i) / math.factorial(j - i)
            if j < r:
                R[i, j] -= c
            else:
                M[i, j - r] = c
    D[r:] = np.linalg.solve(M, R)
    return D


class InputExtension:
    """How an engine's raw inputs are extended over a communication step.

    The raw inputs ``u`` (values at the start of the step) are grouped in
    *channels*: tuples of raw-input indices holding a signal and its first
    time derivatives (e.g. seat displacement, velocity, acceleration), and
    *held* inputs (zero-order hold). Each channel is extended as the Taylor
    polynomial of its known derivatives (``hermite=False``) or as the Hermite
    polynomial that also matches them at the start of the previous step
    (``hermite=True``; degree ``2 order - 1``; Taylor for the first step).

    :meth:`maps` returns, for a step ``h`` after a step ``h_prev``
    (``None``: no history), the matrices ``W[j]`` with ``W_j = W[j] @ [u_k,
    u_prev]`` the j-th time derivative at the start of the step of the
    stepper inputs (``stepper_inputs``: ``(channel, derivative)`` or
    ``("held", raw index)``) and ``E`` with ``u_end = E @ [u_k, u_prev]``
    the raw inputs at the end of the step.
    """

    def __init__(self, n_raw, channels, stepper_inputs, hermite):
        self.n_raw = n_raw
        self.channels = tuple(tuple(c) for c in channels)
        self.stepper_inputs = tuple(stepper_inputs)
        self.hermite = bool(hermite)
        orders = {len(c) for c in self.channels}
        self.order = max(orders) if orders else 1
        self.degree = (2 * self.order - 1) if self.hermite else (self.order - 1)

    def maps(self, h, h_prev):
        n2 = 2 * self.n_raw
        deg = self.degree
        # derivative table: per channel, rows d_0..d_deg over [u_k, u_prev]
        derivs = []
        for ch in self.channels:
            r = len(ch)
            H = hermite_map(r, h_prev if self.hermite else None)
            T = np.zeros((deg + 2, n2))
            for j in range(min(2 * r, deg + 1)):
                for q, idx in enumerate(ch):
                    T[j, idx] += H[j, q]
                    T[j, self.n_raw + idx] += H[j, r + q]
            derivs.append(T)
        m = len(self.stepper_inputs)
        W = [np.zeros((m, n2)) for _ in range(deg + 1)]
        for i, (ch, o) in enumerate(self.stepper_inputs):
            if ch == "held":
                W[0][i, o] = 1.0
                continue
            for j in range(deg + 1):
                if j + o <= deg:
                    W[j][i] = derivs[ch][j + o]
        E = np.zeros((self.n_raw, n2))
        held = {o for ch, o in self.stepper_inputs if ch == "held"}
        for idx in held:
            E[idx, idx] = 1.0
        for c, ch in enumerate(self.channels):
            for q, idx in enumerate(ch):  # q-th derivative at tau = h
                for j in range(q, deg + 1):
                    E[idx] += derivs[c][j] * h ** (j - q) / math.factorial(j - q)
        return W, E

    def current_map(self):
        """``(m, n_raw)`` selection of the stepper inputs from the raw inputs
        at one instant."""
        S = np.zeros((len(self.stepper_inputs), self.n_raw))
        for i, (ch, o) in enumerate(self.stepper_inputs):
            S[i, o if ch == "held" else self.channels[ch][o]] = 1.0
        return S


class ExactLinearStepper:
    """State of ``x' = A x + B w`` advanced exactly for inputs extended by an
    :class:`InputExtension` (:class:`~ridecomfort_core.linear.PolynomialInputStepper`
    of the extension's degree); step matrices are cached per step size. The
    FMUs' linear engines step with it (through the FMI glue).

    ``outputs(u)`` evaluates ``C_sel x + D_sel w`` for the raw inputs ``u``
    with ``rows`` selecting outputs of the state space (``-1``: always 0).

    Hot path: two buffers ``z = [x, u_prev, u_k]`` (state, inputs at the
    start of the last step and of this one). One matrix-vector product
    written into the other buffer advances the state and shifts the inputs
    (``u_prev <- u_k``, ``u_k <- u_k``), and the buffers swap roles. The
    caller writes the next inputs straight into the ``u_k`` slot of the new
    current buffer: :meth:`step` returns it. The buffer left behind still
    holds the last step's inputs, from which the end-of-step inputs (for
    outputs read before the next ``setReal``) are computed when asked for.
    """

    def __init__(self, ss, extension: InputExtension, rows, end_timing: bool = False):
        self._stepper_class = PolynomialInputStepper
        #: inputs given for the END of each step (iterative coupling): the step's inputs are the Hermite
        #: interpolation between the values at its start (the last step's, or :meth:`seed`'s) and those
        #: given; held inputs hold their start value. Start timing (default): values at the start, the
        #: Hermite polynomial through this and the previous step extrapolated over the step
        self.end_timing = bool(end_timing)
        if self.end_timing and not extension.hermite:
            raise ValueError("inputs for the end of the step are interpolated: a Hermite input extension is needed")
        self.ss = ss
        self.ext = extension
        n = ss.n_states
        k = extension.n_raw
        self.n = n
        self.k = k
        S = extension.current_map()
        C = np.zeros((len(rows), n + k))
        for r, j in enumerate(rows):
            if j >= 0:
                C[r, :n] = ss.Cy[j]
                C[r, n:] = ss.Dy[j] @ S
        self.C = C
        self._xu = np.zeros(n + k)
        self._cache = {}
        self._has_prev = False
        self._t_next = math.nan  # comparisons with NaN are false: the first step takes the setup path
        self._h = None  # the last step's size
        self._fast_h = None  # the step size the steady product below is armed for (None: not armed)
        self._M = None  # the steady step's matrix, for the current step size
        self._M_dot = None
        self._E = None  # its end-of-step input map
        self._setup_E = None  # E of the last setup (non-steady) step (None before one)
        self._setup_key = None  # its (h, h_prev)
        self._setup_end = math.nan  # ... which applies only to the step ending here
        za, zb = np.zeros(n + 2 * k), np.zeros(n + 2 * k)
        # (current buffer, other buffer, current u_k slot, other u_k slot, current x); swapped after every step
        self._cur = (za, zb, za[n + k :], zb[n + k :], za[:n])
        self._alt = (zb, za, zb[n + k :], za[n + k :], zb[:n])
        self._xu_x, self._xu_u = self._xu[:n], self._xu[n:]
        self._C_dot = C.dot

    @property
    def x(self):
        return self._cur[4]

    @property
    def inputs(self):
        """The array the next step's raw inputs are read from."""
        return self._cur[2]

    def _matrices(self, h, h_prev):
        """``(M, E)``: ``[x, u_prev, u_k] <- M [x, u_prev, u_k]`` for one step
        and ``u_end = E [x, u_prev, u_k]`` (the raw inputs at its end)."""
        key = (h, h_prev)
        got = self._cache.get(key)
        if got is None:
            st = self._stepper_class(self.ss, h, degree=self.ext.degree)
            W, E = self.ext.maps(h, h_prev)  # both over [u_k, u_prev]
            G = sum(Gj @ Wj for Gj, Wj in zip(st.Gammas, W))
            n, k = self.n, self.k
            # the maps' first block is the expansion point (the start of the step), the second the other
            # point: start timing, [u_k slot, u_prev slot]; end timing (h_prev = -h), [u_prev slot, u_k slot]
            first, second = (slice(n + k, None), slice(n, n + k))
            if self.end_timing:
                first, second = second, first
            M = np.zeros((n + 2 * k, n + 2 * k))
            M[:n, :n] = st.Phi
            M[:n, first] = G[:, :k]
            M[:n, second] = G[:, k:]
            M[n : n + k, n + k :] = np.eye(k)  # u_prev <- u_k
            M[n + k :, n + k :] = np.eye(k)  # u_k kept (an FMI input keeps its value until set)
            Ez = np.zeros((k, n + 2 * k))
            Ez[:, first] = E[:, :k]
            Ez[:, second] = E[:, k:]
            got = (M, Ez)
            if len(self._cache) >= MATRIX_CACHE_SIZE:  # the least recently used pair goes
                del self._cache[next(iter(self._cache))]
            self._cache[key] = got
        else:
            self._cache[key] = self._cache.pop(key)  # most recently used last
        return got

    def step(self, t, h, u):
        """Advance from ``t`` to ``t + h`` with the raw inputs ``u`` at ``t``;
        returns the array to write the next step's inputs into."""
        cur = self._cur
        nxt = self._alt
        if u is not cur[2]:
            cur[2][...] = u
        if h == self._fast_h and -1e-9 <= t - self._t_next <= 1e-9:
            self._M_dot(cur[0], nxt[0])  # steady stepping: one product into the other buffer
        else:
            self._step_setup(t, h).dot(cur[0], nxt[0])
        self._cur = nxt
        self._alt = cur
        self._t_next = t + h
        return nxt[2]

    def _step_setup(self, t, h):
        """First step, a new step size or a jump in time: choose the matrices
        (Hermite history only if this step continues the last one). End
        timing: the interpolation over ``h`` (``h_prev = -h``) whatever came
        before, from the last step's end values (or :meth:`seed`'s; neither:
        the given values, held)."""
        h_prev = None
        if self.end_timing:
            if not self._has_prev:
                self._cur[0][self.n : self.n + self.k] = self._cur[2]
            h_prev = -h
        elif self.ext.hermite and self._has_prev and abs(t - self._t_next) <= 1e-9 * max(1.0, abs(t)):
            h_prev = self._h  # the last step's size (the steady path keeps h == self._h)
            if not h_prev > 0:
                h_prev = None
            elif abs(h_prev - h) <= 1e-9 * h:
                h_prev = h  # t = k h: the same step up to rounding, one cached matrix
            else:
                h_prev = float(f"{h_prev:.12g}")  # a cache key that rounding noise does not change
        M, E = self._matrices(h, h_prev)
        if h_prev is None:
            self._cur[0][self.n : self.n + self.k] = 0.0  # no history
        if not self.ext.hermite or h_prev == h or self.end_timing:
            # this step's matrices are the steady ones: arm the one-product path for the next steps
            self._M, self._E, self._fast_h = M, E, h
            self._M_dot = M.dot  # bound once: cheaper per call than np.dot
        else:
            # a change of step size: the steady (h, h) matrices are made only if the next step keeps h
            # (then it comes here with h_prev == h); a master that varies h every step never pays for them
            self._fast_h = None
        self._h = h
        self._has_prev = True
        self._setup_E = E
        self._setup_key = (h, h_prev)
        self._setup_end = t + h
        return M

    def seed(self, u):
        """End timing: ``u`` are the inputs at the start time (those set during
        initialisation), the start values of the first step. Start timing:
        nothing to do (the first step has no history)."""
        if self.end_timing:
            self._cur[0][self.n : self.n + self.k] = u
            self._cur[2][...] = u
            self._has_prev = True

    @property
    def u_end(self):
        """Raw inputs at the end of the last step (``None`` before one): from
        the buffer the step was taken from, which still holds its inputs."""
        if self._setup_E is None:
            return None
        # after a steady step the steady E applies (looked up here, not on every doStep)
        E = self._setup_E if self._t_next == self._setup_end else self._E
        return E.dot(self._alt[0])

    def get_state(self):
        """Buffers (numpy copies), step size and history: JSON-compatible
        once the arrays are lists (the FMI glue serialises them so)."""
        key = self._setup_key
        return {
            "n": self.n,
            "k": self.k,
            "current": self._cur[0].copy(),
            "other": self._alt[0].copy(),
            "h": self._h,
            "fast_h": self._fast_h,
            "t_next": self._t_next,
            "has_prev": self._has_prev,
            "setup_key": None if key is None else list(key),
            "setup_end": self._setup_end,
        }

    def set_state(self, state):
        """Restore :meth:`get_state`; returns the array the next inputs go into."""
        size = self.n + 2 * self.k
        if (state.get("n"), state.get("k")) != (self.n, self.k):
            raise ValueError(
                f"the FMU state's model has {state.get('n')} states and {state.get('k')} inputs, this instance "
                f"{self.n} and {self.k} (other parameters, e.g. lower limbs)"
            )
        cur = np.asarray(state["current"], dtype=float)
        alt = np.asarray(state["other"], dtype=float)
        if cur.shape != (size,) or alt.shape != (size,):
            raise ValueError(f"the FMU state's buffers must hold {size} values each")
        h = None if state["h"] is None else float(state["h"])
        fast_h = None if state.get("fast_h") is None else float(state["fast_h"])
        key = state["setup_key"]
        if fast_h is not None:
            hp = -fast_h if self.end_timing else fast_h if self.ext.hermite else None
            self._M, self._E = self._matrices(fast_h, hp)
            self._M_dot = self._M.dot
        else:
            self._M = self._E = self._M_dot = None
        self._h = h
        self._fast_h = fast_h
        if key is not None:
            self._setup_key = (float(key[0]), None if key[1] is None else float(key[1]))
            self._setup_E = self._matrices(*self._setup_key)[1]
        else:
            self._setup_key = self._setup_E = None
        self._setup_end = float(state["setup_end"])
        self._t_next = float(state["t_next"])
        self._has_prev = bool(state["has_prev"])
        self._cur[0][...] = cur
        self._alt[0][...] = alt
        return self._cur[2]

    def outputs(self, u):
        self._xu_x[...] = self._cur[4]
        self._xu_u[...] = u
        return self._C_dot(self._xu).tolist()

    def steady_matrices(self, h):
        """``(M, E, C)`` of steady stepping at ``h`` (every step ``h`` after
        one of ``h``): ``[x, u_prev, u_k] <- M [x, u_prev, u_k]``, the raw
        inputs at the end of the step ``u_end = E [x, u_prev, u_k]`` (before
        it) and the outputs ``y = C [x, u]``; what :func:`coupled_step_matrix`
        composes."""
        hp = -h if self.end_timing else h if self.ext.hermite else None
        M, E = self._matrices(h, hp)
        return M, E, self.C


def coupled_step_matrix(parts, links, h, order=None):
    """The matrix that advances a co-simulation of linear parts by one
    communication step ``h``, every input linked to another part's output
    at the START of the step and every unlinked input zero: its spectral
    radius above 1 means the coupled run grows without bound whatever the
    models' own stability (an explicit-coupling limit).

    Parameters
    ----------
    parts : dict
        name -> ``(stepper, input_names, output_names)``: an
        :class:`ExactLinearStepper` with start timing, the names of its raw
        inputs (in order) and of its output rows (in order).
    links : iterable
        ``(destination, input_name, source, output_name)`` or the same with a
        fifth item ``at_start`` (bool): the destination input takes the
        source output's value; with ``at_start`` its value at the start of
        the step even under Gauss-Seidel.
    h : float
        Communication step [s].
    order : sequence of str, optional
        ``None``: Jacobi (every part reads the outputs of the start of the
        step, then all step). A list of part names: Gauss-Seidel in that
        order, each part reading its sources' outputs as they are when it
        steps (after their step if they stepped before it).

    Returns
    -------
    numpy.ndarray
        ``G`` with ``s_{k+1} = G s_k`` for the global state ``s_k`` = per part
        (in ``parts`` order) ``[x(t_k), u(t_{k-1}), u(t_{k-2})]``: the part's
        state and the inputs of its last two steps. A part's outputs at
        ``t_k`` are ``C [x(t_k), u_end]`` with ``u_end`` its inputs
        extrapolated to ``t_k`` from its last step (FMI outputs read after
        a step and before the next inputs are set), as the FMUs give them.
    """
    names = list(parts)
    blocks, size = {}, 0
    mats = {}
    for nm in names:
        stepper, inputs, outputs = parts[nm]
        if getattr(stepper, "end_timing", False):
            raise ValueError(f"{nm}: coupled_step_matrix is for start timing (inputs at the start of the step)")
        n, k = stepper.n, stepper.k
        if len(inputs) != k or len(outputs) != stepper.C.shape[0]:
            raise ValueError(
                f"{nm}: {len(inputs)} input and {len(outputs)} output names for {k} inputs and "
                f"{stepper.C.shape[0]} outputs"
            )
        blocks[nm] = (size, n, k)
        mats[nm] = stepper.steady_matrices(h)
        size += n + 2 * k
    # output maps over the global state: y = C_x x + C_u (E_c a + E_p b)
    Y = {}
    for nm in names:
        o, n, k = blocks[nm]
        _M, E, C = mats[nm]
        Yn = np.zeros((C.shape[0], size))
        Yn[:, o : o + n] = C[:, :n]
        Cu = C[:, n:]
        Yn[:, o + n : o + n + k] = Cu @ E[:, n + k :]  # a = u(t_{k-1}), in the u_k slot before the last step
        Yn[:, o + n + k : o + n + 2 * k] = Cu @ E[:, n : n + k]  # b = u(t_{k-2}), in the u_prev slot
        Y[nm] = Yn
    into = {nm: [] for nm in names}
    for link in links:
        dst, inp, src, out = link[:4]
        at_start = order is None or (len(link) > 4 and bool(link[4]))
        into[dst].append((parts[dst][1].index(inp), src, parts[src][2].index(out), at_start))

    identity = np.eye(size)

    def step_of(nm, G):
        """The map of ``nm``'s step applied after ``G`` (live outputs read
        from ``G s``, start-of-step ones from ``s``)."""
        o, n, k = blocks[nm]
        M = mats[nm][0]
        U = np.zeros((k, size))
        for i, src, j, at_start in into[nm]:
            U[i] += Y[src][j] if at_start else Y[src][j] @ G
        a = G[o + n : o + n + k]
        out = G.copy()
        out[o : o + n] = M[:n, :n] @ G[o : o + n] + M[:n, n : n + k] @ a + M[:n, n + k :] @ U
        out[o + n + k : o + n + 2 * k] = a
        out[o + n : o + n + k] = U
        return out

    if order is None:
        G = np.zeros((size, size))
        for nm in names:
            o, n, k = blocks[nm]
            G[o : o + n + 2 * k] = step_of(nm, identity)[o : o + n + 2 * k]
        return G
    G = identity
    for nm in order:
        G = step_of(nm, G)
    return G
