"""Batched frequency response of the 32-DOF passenger for many parameter sets.

:class:`~ridecomfort_core.occupant.OccupantModel` assembles and solves one
parameter set. Identification and sensitivity studies need the responses of a
whole swarm (or of every one-at-a-time perturbation) at once; this module
assembles ``M``, ``K`` and ``C`` for a stack of parameter vectors (the layout
of :meth:`OccupantParameters.to_vector`: 10 masses, then 17 connection groups
x ``(kxx, kxz, kzz, cxx, cxz, czz)``) and solves all the
``(n_sets, n_frequencies, n, n)`` complex systems together: by block Gaussian
elimination on the segment graph, vectorised over sets and frequencies
(default), or by ``numpy.linalg.solve`` on the dense systems (reference).

Assembly is linear in the parameters. For each connection and each of its
three matrix entries a constant "stamp" ``S = (R D)^T E (R D)`` is built once
(``D`` the 2 x N incidence of the connection's two ends, ``R`` the backrest
rotation for backrest contacts, ``E`` the unit matrix of the entry), so that
``K_full = sum_p k_p S_p`` is one matrix product over all sets. The result is
the same as :class:`OccupantModel` to rounding (see the tests).

No validation of physical admissibility is done here (the identification
enforces it by construction); only shapes and finiteness are checked.
"""

from __future__ import annotations

import numpy as np

from .errors import ModelError, ParameterError
from .occupant import (
    BASES,
    CONNECTION_GROUPS,
    MASS_GROUPS,
    SEGMENT_GROUP,
    Posture,
    model_topology,
    resolve_posture,
    rotation,
)

__all__ = ["N_PARAMETERS", "BatchOccupant"]

#: length of a parameter vector (10 masses + 17 x 6 connection entries)
N_PARAMETERS = len(MASS_GROUPS) + 6 * len(CONNECTION_GROUPS)

_ENTRY_UNITS = (
    np.array([[1.0, 0.0], [0.0, 0.0]]),  # xx
    np.array([[0.0, 1.0], [1.0, 0.0]]),  # xz = zx
    np.array([[0.0, 0.0], [0.0, 1.0]]),
)  # zz


class BatchOccupant:
    """Occupant model of fixed configuration, solved for many parameter sets.

    Parameters
    ----------
    backrest_angle : float
        Backrest recline from vertical [deg] (default 24, or the posture's).
    lower_limbs : bool
        Include thighs, legs and feet (32 DOF) or not (20 DOF).
    excitation : {"platform", "seat"}
        As :class:`~ridecomfort_core.occupant.OccupantModel`.
    max_chunk : int
        Largest number of complex matrix entries solved in one call; the
        swarm is split into chunks of sets to bound memory [-].
    posture : Posture, optional
        Which contacts exist, as :class:`~ridecomfort_core.occupant.OccupantModel`.
    """

    def __init__(
        self,
        backrest_angle: float | None = None,
        lower_limbs: bool = True,
        excitation: str = "platform",
        max_chunk: int = 250_000,
        posture: Posture | None = None,
    ):
        posture = resolve_posture(posture, backrest_angle)
        if excitation not in ("platform", "seat"):
            raise ParameterError(f"excitation must be 'platform' or 'seat', got {excitation!r}")
        self.posture = posture
        self.backrest_angle = posture.rotation_angle
        self.lower_limbs = bool(lower_limbs)
        self.excitation = excitation
        self.max_chunk = int(max_chunk)
        self.segments, self.connections = model_topology(lower_limbs, posture)
        self.dof_names = tuple(f"{s}.{ax}" for s in self.segments for ax in ("x", "z"))
        n = 2 * len(self.segments)
        nb = 2 * len(BASES)
        N = n + nb
        self.n = n
        idx = {s: 2 * i for i, s in enumerate(self.segments)}
        idx.update({b: n + 2 * i for i, b in enumerate(BASES)})
        R = rotation(self.backrest_angle)
        stamps_k = np.zeros((len(CONNECTION_GROUPS), 3, N, N))
        gindex = {g: i for i, g in enumerate(CONNECTION_GROUPS)}
        for c in self.connections:
            D = np.zeros((2, N))
            D[:, idx[c.a] : idx[c.a] + 2] = np.eye(2)
            D[:, idx[c.b] : idx[c.b] + 2] -= np.eye(2)
            RD = R.T @ D if c.on_backrest else D
            # local force = A (R^T d) with d the vehicle-frame relative motion;
            # vehicle-frame stiffness R A R^T, so the stamp is (R^T D)^T E (R^T D)
            for e, E in enumerate(_ENTRY_UNITS):
                stamps_k[gindex[c.group], e] += RD.T @ E @ RD
        self._stamps = stamps_k.reshape(3 * len(CONNECTION_GROUPS), N * N)
        cols = np.arange(len(MASS_GROUPS))
        self._k_columns = np.concatenate(
            [len(MASS_GROUPS) + 6 * g + np.arange(3) for g in range(len(CONNECTION_GROUPS))]
        )
        self._c_columns = self._k_columns + 3
        G = np.zeros((len(MASS_GROUPS), n))
        for i, s in enumerate(self.segments):
            G[MASS_GROUPS.index(SEGMENT_GROUP[s]), 2 * i : 2 * i + 2] = 1.0
        self._mass_map = G
        self._mass_columns = cols
        if excitation == "platform":
            E = np.vstack([np.eye(2)] * len(BASES))
        else:
            E = np.vstack([np.eye(2), np.zeros((2 * (len(BASES) - 1), 2))])
        self.E = E
        self._N = N
        self._build_elimination(idx)

    def _build_elimination(self, idx):
        """Block (segment) graph of the body matrices and a greedy minimum-degree
        elimination order with its fill-in, for :meth:`_solve_blocks`."""
        nodes = range(len(self.segments))
        adj = {i: set() for i in nodes}
        for c in self.connections:
            if not c.to_base:
                i, j = idx[c.a] // 2, idx[c.b] // 2
                adj[i].add(j)
                adj[j].add(i)
        work = {i: set(a) for i, a in adj.items()}
        order, steps = [], []
        left = set(nodes)
        while left:
            k = min(left, key=lambda i: (len(work[i] & left), i))
            nb = sorted(work[k] & left)
            for i in nb:  # fill-in: the neighbours become a clique
                work[i].update(j for j in nb if j != i)
            order.append(k)
            steps.append((k, tuple(nb)))
            left.remove(k)
        self._steps = steps
        self._pairs = sorted({(i, i) for i in nodes} | {(i, j) for i in nodes for j in work[i]})

    def _solve_blocks(self, Kqq, Cqq, m, w, rhs):
        """Solve ``(K - w^2 M + i w C) q = rhs`` for every set and frequency by
        block Gaussian elimination on the segment graph (2x2 blocks, no
        pivoting, minimum-degree order).

        No pivoting is safe here: ``C`` is positive definite (every direct
        damping entry >= 100 N.s/m, every segment damped to a base through
        some path) so ``Im(x^H Z x) = w x^H C x > 0`` for ``x != 0``; every
        diagonal block and Schur complement inherits this and is nonsingular.
        Shapes: Kqq, Cqq (b, n, n); m (b, n); w (nf,); rhs (b, nf, n).
        Returns q (b, nf, n).
        """
        b, nf = rhs.shape[:2]
        S = b * nf
        # blocks stored as (2, 2, S) and vectors as (2, S): the set-frequency
        # index last, so each 2x2 product is a few whole-array operations
        jw = (1j * w)[None, None, None, :]
        w2 = (w**2)[None, :]

        def mm(A, B):
            return A[:, 0, None] * B[None, 0] + A[:, 1, None] * B[None, 1]

        def mv(A, x):
            return A[:, 0] * x[0] + A[:, 1] * x[1]

        Z = {}
        for i, j in self._pairs:
            kb = np.moveaxis(Kqq[:, 2 * i : 2 * i + 2, 2 * j : 2 * j + 2], 0, -1)[..., None]  # (2, 2, b, 1)
            cb = np.moveaxis(Cqq[:, 2 * i : 2 * i + 2, 2 * j : 2 * j + 2], 0, -1)[..., None]
            blk = kb + jw * cb  # (2, 2, b, nf)
            if i == j:
                for d in (0, 1):
                    blk[d, d] -= m[:, 2 * i + d, None] * w2
            Z[i, j] = blk.reshape(2, 2, S)
        r = {i: np.moveaxis(rhs[:, :, 2 * i : 2 * i + 2], -1, 0).reshape(2, S) for i in range(len(self.segments))}
        inv = {}
        for k, nb in self._steps:
            D = Z[k, k]
            det = D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0]
            Di = np.empty_like(D)
            Di[0, 0], Di[0, 1], Di[1, 0], Di[1, 1] = D[1, 1] / det, -D[0, 1] / det, -D[1, 0] / det, D[0, 0] / det
            inv[k] = Di
            for i in nb:
                L = mm(Z[i, k], Di)
                for j in nb:
                    Z[i, j] = Z[i, j] - mm(L, Z[k, j])
                r[i] = r[i] - mv(L, r[k])
        x = {}
        for k, nb in reversed(self._steps):
            acc = r[k]
            for j in nb:
                acc = acc - mv(Z[k, j], x[j])
            x[k] = mv(inv[k], acc)
        q = np.concatenate([x[i] for i in range(len(self.segments))], axis=0)  # (n, S)
        return q.T.reshape(b, nf, -1)

    def dof(self, segment: str, axis: str = "z") -> int:
        try:
            return self.dof_names.index(f"{segment}.{axis}")
        except ValueError:
            raise ModelError(f"no DOF {segment}.{axis} in this model; segments: {', '.join(self.segments)}") from None

    # --- assembly ------------------------------------------------------------

    def _check(self, vectors) -> np.ndarray:
        V = np.asarray(vectors, dtype=float)
        if V.ndim == 1:
            V = V[None]
        if V.ndim != 2 or V.shape[1] != N_PARAMETERS:
            raise ParameterError(f"parameter vectors must have shape (n_sets, {N_PARAMETERS}), got {np.shape(vectors)}")
        if not np.all(np.isfinite(V)):
            raise ParameterError("parameter vectors contain non-finite values")
        return V

    def matrices(self, vectors) -> dict:
        """Full stiffness and damping matrices over body and base DOFs.

        Returns ``mass`` (n_sets, n) diagonal of ``M`` [kg], ``K_full`` and
        ``C_full`` (n_sets, N, N) [N/m], [N.s/m] with body DOFs first and the
        six base DOFs (seat pan, backrest, floor; x, z) last.
        """
        V = self._check(vectors)
        N = self._N
        K = (V[:, self._k_columns] @ self._stamps).reshape(-1, N, N)
        C = (V[:, self._c_columns] @ self._stamps).reshape(-1, N, N)
        m = V[:, self._mass_columns] @ self._mass_map
        return {"mass": m, "K_full": K, "C_full": C}

    # --- frequency response ------------------------------------------------------

    def response(self, vectors, f, direction: str = "z", segments=(), solver: str = "blocks") -> dict:
        """Responses of every parameter set to seat-point excitation.

        Parameters
        ----------
        vectors : array (n_sets, 112) or (112,)
            Parameter vectors (layout of :meth:`OccupantParameters.to_vector`).
        f : array (nf,)
            Frequencies [Hz], > 0.
        direction : {"z", "x"}
            Seat-point motion direction.
        segments : iterable of str
            Segments whose transmissibility (z and x per unit seat motion) to
            return as well.
        solver : {"blocks", "dense"}
            ``blocks`` (default): block elimination on the segment graph,
            :meth:`_solve_blocks`; ``dense``: ``numpy.linalg.solve`` on the
            full (n, n) systems (the reference; a few times slower).

        Returns
        -------
        dict with complex (n_sets, nf) arrays ``stht`` (head/seat motion in
        ``direction``), ``apparent_mass`` (seat-pan force on the body / seat
        acceleration [kg], Eq. (7)), and ``transmissibility``
        {segment: {"z": ..., "x": ...}} for the requested segments.
        """
        V = self._check(vectors)
        f = np.atleast_1d(np.asarray(f, dtype=float))
        if f.ndim != 1 or np.any(~np.isfinite(f)) or np.any(f <= 0):
            raise ModelError("frequencies must be a 1-D array of finite values > 0 Hz")
        if direction not in ("x", "z"):
            raise ModelError(f"direction must be 'x' or 'z', got {direction!r}")
        segments = tuple(segments)
        for s in segments:
            self.dof(s)
        col = {"x": 0, "z": 1}[direction]
        n = self.n
        U = self.E[:, col]
        w = 2 * np.pi * f
        nf = len(f)
        mats = self.matrices(V)
        m, Kf, Cf = mats["mass"], mats["K_full"], mats["C_full"]
        Kqq, Cqq = Kf[:, :n, :n], Cf[:, :n, :n]
        Kqu, Cqu = Kf[:, :n, n:], Cf[:, :n, n:]
        Kuu, Cuu = Kf[:, n:, n:], Cf[:, n:, n:]
        ku = Kqu @ U  # (B, n)
        cu = Cqu @ U
        base_col = 2 * BASES.index("seat_pan") + col
        kq_sp = Kqu[:, :, base_col]  # (B, n): coupling of body DOFs to the seat-pan DOF
        cq_sp = Cqu[:, :, base_col]
        kuu_sp = Kuu[:, base_col] @ U  # (B,)
        cuu_sp = Cuu[:, base_col] @ U
        B = V.shape[0]
        stht = np.empty((B, nf), complex)
        am = np.empty((B, nf), complex)
        trans = {s: {"z": np.empty((B, nf), complex), "x": np.empty((B, nf), complex)} for s in segments}
        head = self.dof("head", direction)
        if solver not in ("blocks", "dense"):
            raise ModelError(f"solver must be 'blocks' or 'dense', got {solver!r}")
        per_set = nf * n * n if solver == "dense" else nf * 4 * len(self._pairs)
        chunk = max(1, self.max_chunk // max(1, per_set))
        diag = np.arange(n)
        for a in range(0, B, chunk):
            b = min(B, a + chunk)
            rhs = -(ku[a:b, None, :] + (1j * w)[None, :, None] * cu[a:b, None, :])
            if solver == "blocks":
                Q = self._solve_blocks(Kqq[a:b], Cqq[a:b], m[a:b], w, rhs)
            else:
                # Z = K - w^2 M + i w C, written in place (no complex temporaries)
                Z = np.empty((b - a, nf, n, n), complex)
                Z.real[...] = Kqq[a:b, None]
                np.multiply(w[None, :, None, None], Cqq[a:b, None], out=Z.imag)
                Z.real[:, :, diag, diag] -= (w**2)[None, :, None] * m[a:b, None, :]
                Q = np.linalg.solve(Z, rhs[..., None])[..., 0]  # (b-a, nf, n)
            stht[a:b] = Q[:, :, head]
            # force on the seat pan = -(Zqu^T q + Zuu u); force on the body is its negative
            F_base = -(
                np.einsum("bn,bfn->bf", kq_sp[a:b], Q)
                + 1j * w[None] * np.einsum("bn,bfn->bf", cq_sp[a:b], Q)
                + kuu_sp[a:b, None]
                + 1j * w[None] * cuu_sp[a:b, None]
            )
            am[a:b] = F_base / (w**2)[None]
            for s in segments:
                trans[s]["z"][a:b] = Q[:, :, self.dof(s, "z")]
                trans[s]["x"][a:b] = Q[:, :, self.dof(s, "x")]
        return {"frequency_hz": f, "stht": stht, "apparent_mass": am, "transmissibility": trans}
