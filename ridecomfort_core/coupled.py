"""The monolithic reference: occupant and vehicle assembled into one linear
system through the seat interface, driven by the road.

Generalised coordinates ``q = [q_v, q_o]`` (vehicle, then occupant). The
occupant's bases (seat pan, backrest, floor) move with the seat point,
``u = E T q_v``, where ``T`` (2 x n_v) maps vehicle coordinates to the seat
point's ``(x, z)`` and ``E`` (6 x 2) spreads it over the bases. Writing the
occupant's potential energy with the bases as coordinates,
``V = 1/2 [q_o; u]^T [[K_qq, K_qu], [K_uq, K_uu]] [q_o; u]``, and substituting
``u = E T q_v`` gives the coupled stiffness

    K = [[K_v + T^T E^T K_uu E T,  T^T E^T K_uq],
         [K_qu E T,                K_qq        ]]

and likewise for damping; the mass matrix is block diagonal. This is the
same physics as the co-simulation (where the occupant's base force is fed to
the vehicle through ``T^T``), without any coupling error, so it is the oracle
for the co-simulation's accuracy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .linear import PolynomialInputStepper, StateSpace, frequency_response
from .occupant import OccupantModel
from .stepping import hermite_map

__all__ = ["CoupledSystem", "Place", "couple", "couple_places", "place_matrices", "seat_response"]


def _vehicle_matrices(vehicle):
    for name in ("M", "C", "K", "K_road", "C_road", "T"):
        if not hasattr(vehicle, name):
            raise ModelError(f"vehicle model {type(vehicle).__name__} lacks {name}")
    return tuple(np.asarray(getattr(vehicle, name), float) for name in ("M", "C", "K", "K_road", "C_road", "T"))


@dataclass
class CoupledSystem:
    """Occupant + vehicle as one :class:`StateSpace`.

    Inputs: road elevation at each wheel [m] then road rate [m/s] (the
    vehicle's ``K_road`` / ``C_road`` columns). Outputs: ``acc(<dof>)``,
    ``pos(<dof>)`` of every occupant DOF, ``seat.x``, ``seat.z`` [m],
    ``seat.ax``, ``seat.az`` [m/s2], ``force(total.x)``, ``force(total.z)``
    [N] (force of the occupant on the body) and ``vehicle.<dof>`` [m or rad].

    ``contacts``: the tyres as unilateral contacts
    (:class:`~ridecomfort_core.tyre.TyreContacts`, from ``static_loads`` of
    :func:`couple` or :func:`couple_places`), ``None``: the linear tyre.
    """

    ss: StateSpace
    n_vehicle: int
    n_occupant: int
    n_road: int
    contacts: object = None

    def frequency_response(self, f, wheel_phase=None):
        """Complex response of every output to a harmonic road of unit
        amplitude; ``wheel_phase`` [rad] per wheel (default in phase)."""
        f = np.atleast_1d(np.asarray(f, float))
        H = frequency_response(self.ss, f)  # (nf, p, 2 n_road)
        phase = np.zeros(self.n_road) if wheel_phase is None else np.asarray(wheel_phase, float)
        z = np.exp(1j * phase)
        w = 2 * np.pi * f
        U = np.concatenate([np.broadcast_to(z, (len(f), self.n_road)), 1j * w[:, None] * z[None, :]], axis=1)
        return np.einsum("fpm,fm->fp", H, U)

    def simulate(self, road, t_end, h=1e-3, t0=0.0, outputs=None, record_every=1):
        """Exact-to-rounding time response to a road input object.

        ``road.evaluate(t)`` must return ``(z, v)`` arrays of shape
        ``(len(t), n_road)`` (elevation [m], rate [m/s]). Within each step the
        road is the cubic Hermite polynomial through the elevation and rate at
        both ends (exact for inputs up to cubic in time; the error for smooth
        roads is O(h^4) per step), stepped with the exact discretisation of
        :class:`~ridecomfort_core.linear.PolynomialInputStepper`.

        Returns ``(t, Y)`` with ``Y`` (n_t, n_outputs) for ``outputs`` (names;
        default all).
        """
        n = int(round((t_end - t0) / h))
        t = t0 + h * np.arange(n + 1)
        z, v = road.evaluate(t)
        z = np.asarray(z, float).reshape(n + 1, -1)[:, : self.n_road]
        v = np.asarray(v, float).reshape(n + 1, -1)[:, : self.n_road]
        ss = self.ss
        st = PolynomialInputStepper(ss, h, degree=3)
        idx = list(range(len(ss.output_names))) if outputs is None else [ss.output_index(o) for o in outputs]
        Cy, Dy = ss.Cy[idx], ss.Dy[idx]
        # Hermite cubic per step (through elevation and rate at both ends) -> its derivatives at the start
        H = hermite_map(2, -h)  # rows d0..d3 over [z_k, v_k, z_k+1, v_k+1]
        a2 = H[2, 0] * z[:-1] + H[2, 1] * v[:-1] + H[2, 2] * z[1:] + H[2, 3] * v[1:]
        a3 = H[3, 0] * z[:-1] + H[3, 1] * v[:-1] + H[3, 2] * z[1:] + H[3, 3] * v[1:]
        rec = np.arange(0, n + 1, record_every)
        Y = np.empty((len(rec), len(idx)))
        x = np.zeros(ss.n_states)
        Phi = st.Phi
        G0, G1, G2, G3 = st.Gammas
        zeros = np.zeros(self.n_road)
        tyres = None if self.contacts is None else _Tyres(ss, self.contacts, h, idx)
        j = 0
        for k in range(n + 1):
            if k % record_every == 0:
                w = np.concatenate([z[k], v[k]])
                Y[j] = Cy @ x + Dy @ w if tyres is None or not tyres.air.any() else tyres.outputs(x, w)
                j += 1
            if k == n:
                break
            W0 = np.concatenate([z[k], v[k]])
            W1 = np.concatenate([v[k], a2[k]])
            W2 = np.concatenate([a2[k], a3[k]])
            W3 = np.concatenate([a3[k], zeros])
            if tyres is None or not tyres.needed(x, (W0, W1, W2, W3)):
                x = Phi @ x + G0 @ W0 + G1 @ W1 + G2 @ W2 + G3 @ W3
            else:
                x = tyres.advance(x, (W0, W1, W2, W3))
        if tyres is not None:
            self.airborne_time = tyres.airborne_time
            self.tyre_events = tyres.events
        return t[rec], Y


class _Tyres:
    """:meth:`CoupledSystem.simulate` with unilateral tyres: every wheel's
    load at the sample times of each step (one product), the piecewise
    step (:class:`~ridecomfort_core.tyre.TyreRegimes`) where one of them is
    negative or a wheel is in the air, and the outputs in the current
    regime."""

    def __init__(self, ss, contacts, h, idx):
        from .tyre import TyreRegimes

        self.regimes = TyreRegimes(ss, contacts, degree=3)
        self.h = h
        self.idx = idx
        nc = self.regimes.nc
        self.air = np.zeros(nc, dtype=bool)
        self.airborne_time = np.zeros(nc)
        self.events = 0
        c = contacts
        rows_x, rows_w = [], []
        for i in range(1, self.regimes.checks + 1):
            tau = h * i / self.regimes.checks
            st = PolynomialInputStepper(ss, tau, degree=3)
            rows_x.append(c.load_x @ st.Phi)
            rows_w.append([c.load_x @ G + c.load_w * (tau**j / math.factorial(j)) for j, G in enumerate(st.Gammas)])
        self.Px = np.vstack(rows_x)
        self.Pw = [np.vstack([r[j] for r in rows_w]) for j in range(4)]
        self.neg = -np.tile(self.regimes.W, self.regimes.checks)
        self._out = {}

    def needed(self, x, W) -> bool:
        if self.air.any():
            return True
        L = self.Px @ x + sum(P @ w for P, w in zip(self.Pw, W))
        return bool((L < self.neg).any())

    def advance(self, x, W):
        x, self.air, in_air, events = self.regimes.advance(x, self.air, W, self.h)
        self.airborne_time = self.airborne_time + in_air
        self.events += len(events)
        return x

    def outputs(self, x, w):
        key = self.air.tobytes()
        got = self._out.get(key)
        if got is None:
            r = self.regimes.regime(self.air)
            got = (r.Cy[self.idx], r.Dy[self.idx, :-1], r.Dy[self.idx, -1])
            self._out[key] = got
        return got[0] @ x + got[1] @ w + got[2]


def _first_order(M, K, C, Kr, Cr):
    """The state equations ``x' = A x + B [z_r; z_r']`` of ``M q'' + C q' + K q
    = Kr z_r + Cr z_r'`` (``x = [q; q']``; the road acts on the first
    ``Kr.shape[0]`` coordinates, the vehicle's): ``(A, B)``."""
    N, nv, nr = M.shape[0], Kr.shape[0], Kr.shape[1]
    Minv = np.linalg.inv(M)
    A = np.zeros((2 * N, 2 * N))
    A[:N, N:] = np.eye(N)
    A[N:, :N] = -Minv @ K
    A[N:, N:] = -Minv @ C
    B = np.zeros((2 * N, 2 * nr))
    B[N:, :nr] = Minv[:, :nv] @ Kr
    B[N:, nr:] = Minv[:, :nv] @ Cr
    return A, B


class _Outputs:
    """The output rows of a coupled system, collected one by one: ``add(name,
    c, d)`` a row ``y = c x + d w`` (``d`` default zero), then
    :meth:`state_space` with the road inputs ``zr<i>``, ``vr<i>``.

    ``nw`` > 0: the road matrices were given one more column per wheel, an
    upward force on it (:func:`_road_matrices`), so that ``B`` and every
    ``d`` carry them; :meth:`system` splits them off as the tyre contacts."""

    def __init__(self, nr, nw=0):
        self.nr = nr
        self.nw = nw
        self.C, self.D, self.names = [], [], []

    def add(self, name, c, d=None):
        self.C.append(c)
        self.D.append(np.zeros(2 * (self.nr + self.nw)) if d is None else d)
        self.names.append(name)

    def state_space(self, A, B) -> StateSpace:
        nr = self.nr
        inputs = tuple([f"zr{i}" for i in range(nr)] + [f"vr{i}" for i in range(nr)])
        return StateSpace(A, B, np.array(self.C), np.array(self.D), inputs, tuple(self.names))

    def system(self, A, B, vehicle, nv, no, static_loads) -> CoupledSystem:
        """The coupled system, with the tyres as unilateral contacts when the
        road matrices carried the wheel forces (``static_loads`` [N] per
        wheel)."""
        if not self.nw:
            return CoupledSystem(self.state_space(A, B), nv, no, self.nr)
        from .tyre import TyreContacts

        nr, nw = self.nr, self.nw
        base = list(range(nr)) + list(range(nr + nw, 2 * nr + nw))
        forces = list(range(nr, nr + nw))
        D = np.array(self.D)
        ss = StateSpace(
            A,
            B[:, base],
            np.array(self.C),
            D[:, base],
            tuple([f"zr{i}" for i in range(nr)] + [f"vr{i}" for i in range(nr)]),
            tuple(self.names),
        )
        N = A.shape[0] // 2
        kt, ct = (np.asarray(getattr(vehicle, a), float) for a in ("tyre_stiffness", "tyre_damping"))
        wheel = np.argmax(np.asarray(vehicle.U, float), axis=1)  # each wheel's DOF
        load_x = np.zeros((nw, 2 * N))
        load_w = np.zeros((nw, 2 * nr))
        for c in range(nw):
            load_x[c, wheel[c]], load_x[c, N + wheel[c]] = -kt[c], -ct[c]
            load_w[c, c], load_w[c, nr + c] = kt[c], ct[c]
        contacts = TyreContacts(
            tuple(getattr(vehicle, "wheels", range(nw))), static_loads, load_x, load_w, B[:, forces], D[:, forces]
        )
        return CoupledSystem(ss, nv, no, nr, contacts)


def _road_matrices(vehicle, Kr, Cr, static_loads):
    """The road input matrices, with one more column per wheel (an upward
    force on it, no rate) when the tyres are unilateral (``static_loads``
    given): ``(Kr, Cr, nw)``."""
    if static_loads is None:
        return Kr, Cr, 0
    U = np.asarray(vehicle.U, float)
    if U.shape[0] != Kr.shape[1]:
        raise ModelError(f"unilateral tyres need one road input per wheel, got {Kr.shape[1]} for {U.shape[0]} wheels")
    return np.hstack([Kr, U.T]), np.hstack([Cr, np.zeros_like(U.T)]), U.shape[0]


def couple(occupant: OccupantModel, vehicle, static_loads=None) -> CoupledSystem:
    """Assemble the coupled occupant + vehicle system (see module docs).
    ``static_loads`` [N] per wheel: the tyres are unilateral (they leave the
    road where the load would go negative, :mod:`ridecomfort_core.tyre`);
    ``None``: linear."""
    if occupant.excitation != "platform":
        raise ModelError(
            f"occupant excitation = {occupant.excitation!r}: on a vehicle body seat pan, backrest and floor "
            "move together, so the coupled system needs excitation = 'platform' (a fixed backrest and floor "
            "would tie the body to the ground through the passenger)"
        )
    Mv, Cv, Kv, Kr, Cr, T = _vehicle_matrices(vehicle)
    nv, no = Mv.shape[0], occupant.n
    if T.shape != (2, nv):
        raise ModelError(f"seat map T must be 2 x {nv}, got {T.shape}")
    E = occupant.E
    ET = E @ T  # (6, nv)
    N = nv + no
    M = np.zeros((N, N))
    K = np.zeros((N, N))
    C = np.zeros((N, N))
    M[:nv, :nv] = Mv
    M[nv:, nv:] = occupant.M
    for A, Av, Aqq, Aqu, Auu in (
        (K, Kv, occupant.K, occupant.K_qu, occupant.K_uu),
        (C, Cv, occupant.C, occupant.C_qu, occupant.C_uu),
    ):
        A[:nv, :nv] = Av + ET.T @ Auu @ ET
        A[:nv, nv:] = ET.T @ Aqu.T
        A[nv:, :nv] = Aqu @ ET
        A[nv:, nv:] = Aqq
    nr = Kr.shape[1]
    Kr, Cr, nw = _road_matrices(vehicle, Kr, Cr, static_loads)
    A_, B = _first_order(M, K, C, Kr, Cr)
    out = _Outputs(nr, nw)
    add = out.add
    I = np.eye(2 * N)
    for i, dn in enumerate(occupant.dof_names):
        add(f"pos({dn})", I[nv + i])
    for i, dn in enumerate(occupant.dof_names):
        add(f"acc({dn})", A_[N + nv + i], B[N + nv + i])
    vnames = getattr(vehicle, "dof_names", None) or [f"q{i}" for i in range(nv)]
    for i, dn in enumerate(vnames):
        add(f"vehicle.{dn}", I[i])
    for r, ax in enumerate(("x", "z")):
        add(f"seat.{ax}", np.concatenate([T[r], np.zeros(no), np.zeros(N)]))
        add(f"seat.v{ax}", np.concatenate([np.zeros(N), T[r], np.zeros(no)]))
        add(f"seat.a{ax}", T[r] @ A_[N : N + nv], T[r] @ B[N : N + nv])
    # force of the occupant on the vehicle body at the seat point: the base force
    # (OccupantModel.base_force_matrices) with u = E T q_v, summed over the bases per axis
    F = occupant.base_force_matrices()
    for r, ax in enumerate(("x", "z")):
        S = E[:, r]  # sum over the three bases of axis ax
        kq = S @ F.q  # (no,)
        cq = S @ F.v
        ku = S @ F.u @ ET  # (nv,)
        cu = S @ F.uv @ ET
        add(f"force(total.{ax})", np.concatenate([ku, kq, cu, cq]))
    return out.system(A_, B, vehicle, nv, no, static_loads)


# --- seats and several occupants --------------------------------------------------------------


@dataclass(frozen=True)
class Place:
    """One seated occupant: the vehicle's seat map ``T`` (2 x n_v: seat point
    ``(x, z)`` from the vehicle coordinates; ``None`` where there is no
    vehicle), the seat under seat pan and backrest
    (:class:`~ridecomfort_core.seat.SeatModel`; rigid: the seat point
    itself) and the occupant (its floor is the body at the seat point).
    ``name`` prefixes the place's outputs."""

    T: object
    seat: object
    occupant: OccupantModel
    name: str = "occupant"


def place_matrices(place: Place):
    """Seat and occupant of one place over the local coordinates ``L = [q_s,
    q_o, m]`` (seat, occupant, then the seat point ``m = (x, z)`` [m]):
    ``(M, K, C)``, ``M`` over ``[q_s, q_o]`` only, ``K`` and ``C`` over all
    of ``L``. Each component is added as ``P^T Kf P`` (the seat over ``[q_s,
    m]``, the occupant over ``[q_o, u]`` with its bases ``u`` = seat-pan and
    backrest surfaces (:meth:`~ridecomfort_core.seat.SeatModel.surface_map`)
    and the floor ``m``). The force the place exerts on the body at the seat
    point is ``-(K[-2:] L) - (C[-2:] L')``."""
    seat, occ = place.seat, place.occupant
    if occ.excitation != "platform":
        raise ModelError(f"{place.name}: occupant excitation must be 'platform' on a seat, got {occ.excitation!r}")
    ns, no = seat.n, occ.n
    nl = ns + no + 2
    Ps = np.zeros((ns + 2, nl))
    Ps[:ns, :ns] = np.eye(ns)
    Ps[ns:, ns + no :] = np.eye(2)
    Po = np.zeros((no + 6, nl))
    Po[:no, ns : ns + no] = np.eye(no)
    Po[no : no + 4] = seat.surface_map() @ Ps
    Po[no + 4 :, ns + no :] = np.eye(2)
    M = np.zeros((ns + no, ns + no))
    M[:ns, :ns] = seat.M
    M[ns:, ns:] = occ.M
    K = Ps.T @ seat.Kf @ Ps + Po.T @ np.block([[occ.K, occ.K_qu], [occ.K_qu.T, occ.K_uu]]) @ Po
    C = Ps.T @ seat.Cf @ Ps + Po.T @ np.block([[occ.C, occ.C_qu], [occ.C_qu.T, occ.C_uu]]) @ Po
    return M, K, C, Po


def seat_response(place: Place, f) -> dict:
    """Seat and occupant on a seat point moved harmonically (no vehicle),
    per metre of seat-point motion in z: ``transmissibility`` (seat-pan
    surface z over seat point z: floor to seat surface, ISO 10326-1's
    transmissibility), ``transmissibility_x`` (surface x over seat point z),
    ``stht`` (head z over seat point z, the seat point's x held still), and
    ``stht_pan``: head z over seat-pan surface z with the surface's x held
    still (the seat point moving in x and z so that it is; the feet on the
    floor and the back on the backrest as the seat moves them: what a
    two-input estimate from a seat run's seat-pan surface gives, and not the
    occupant's own seat-to-head transmissibility, whose backrest and floor
    move with the seat pan); ``head_per_seat_point`` (``(len(f), 2)``: head z
    per seat-point x and per seat-point z, the other held still); complex
    over ``f`` [Hz]."""
    M, K, C, Po = place_matrices(place)
    n = M.shape[0]
    f = np.atleast_1d(np.asarray(f, float))
    w = 2 * np.pi * f
    keys = ("transmissibility", "transmissibility_x", "stht", "stht_pan", "head_per_seat_point")
    out = {k: [] for k in keys}
    occ = place.occupant
    head = place.seat.n + occ.dof("head", "z")
    Kq, Cq, Km, Cm, Pp = K[:n, :n], C[:n, :n], K[:n, n:], C[:n, n:], Po[occ.n : occ.n + 2]
    eye = np.eye(2)
    # w^2 as a numpy scalar squares it (pow), which an array's ** 2 (a product) differs from in the last bit
    w2 = np.array([wk**2 for wk in w])
    for i in range(0, w.size, _BLOCK):  # a block of frequencies per solve: the same operations, batched
        wk, wk2 = w[i : i + _BLOCK, None, None], w2[i : i + _BLOCK, None, None]
        Z = Kq - wk2 * M + 1j * wk * Cq
        Q = np.linalg.solve(Z, -(Km + 1j * wk * Cm))  # per seat-point x and z
        L = np.concatenate([Q, np.broadcast_to(eye, (Q.shape[0], 2, 2))], axis=1)
        pan = Pp @ L  # surface (x, z) per seat point (x, z)
        out["transmissibility"].append(pan[:, 1, 1])
        out["transmissibility_x"].append(pan[:, 0, 1])
        out["stht"].append(Q[:, head, 1])
        out["stht_pan"].append((Q[:, head, None, :] @ np.linalg.inv(pan))[:, 0, 1])
        out["head_per_seat_point"].append(Q[:, head])
    return {"frequency_hz": f, **{k: np.concatenate(out[k]) if out[k] else np.asarray([]) for k in keys}}


#: frequencies per batched solve in :func:`seat_response` (bounds the memory of the stacked matrices)
_BLOCK = 256


def couple_places(vehicle, places, static_loads=None) -> CoupledSystem:
    """The vehicle with one or more seated occupants (:class:`Place`), each
    on its own seat point and seat, as one linear system driven by the road:
    the monolithic reference of a co-simulation with seat FMUs and several
    occupants. With one place on a rigid seat it is :func:`couple` (the same
    matrices, assembled the other way: ``tests/test_seat.py``).

    Outputs per place, prefixed ``<name>/``: ``pos(<dof>)`` and ``acc(<dof>)``
    of every occupant DOF, ``seat.ax``, ``seat.az`` (the seat point, i.e.
    the floor) and ``pan.ax``, ``pan.az`` (the seat-pan surface) [m/s2],
    ``force(body.x)``, ``force(body.z)`` [N] (seat and occupant on the body
    at the seat point); and ``vehicle.<dof>``. ``static_loads``: as for
    :func:`couple` (unilateral tyres)."""
    Mv, Cv, Kv, Kr, Cr, _T = _vehicle_matrices(vehicle)
    nv = Mv.shape[0]
    mats = [place_matrices(pl) for pl in places]
    N = nv + sum(m[0].shape[0] for m in mats)
    M, K, C = np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N))
    M[:nv, :nv], K[:nv, :nv], C[:nv, :nv] = Mv, Kv, Cv
    maps = []
    o = nv
    for pl, (Ml, Kl, Cl, _Po) in zip(places, mats):
        T = np.asarray(pl.T, float)
        if T.shape != (2, nv):
            raise ModelError(f"{pl.name}: seat map T must be 2 x {nv}, got {T.shape}")
        nl = Ml.shape[0]
        P = np.zeros((nl + 2, N))  # local coordinates from the global ones
        P[:nl, o : o + nl] = np.eye(nl)
        P[nl:, :nv] = T
        M[o : o + nl, o : o + nl] = Ml
        K += P.T @ Kl @ P
        C += P.T @ Cl @ P
        maps.append((o, P))
        o += nl
    nr = Kr.shape[1]
    Kr, Cr, nw = _road_matrices(vehicle, Kr, Cr, static_loads)
    A_, B = _first_order(M, K, C, Kr, Cr)
    I = np.eye(2 * N)
    out = _Outputs(nr, nw)
    add = out.add

    for pl, (Ml, Kl, Cl, Po), (o, P) in zip(places, mats, maps):
        occ, p, ns = pl.occupant, pl.name, pl.seat.n
        for i, dn in enumerate(occ.dof_names):
            add(f"{p}/pos({dn})", I[o + ns + i])
        for i, dn in enumerate(occ.dof_names):
            add(f"{p}/acc({dn})", A_[N + o + ns + i], B[N + o + ns + i])
        for label, G in (("seat", P[-2:]), ("pan", Po[occ.n : occ.n + 2] @ P)):
            for r, ax in enumerate("xz"):
                add(f"{p}/{label}.a{ax}", G[r] @ A_[N:], G[r] @ B[N:])
        for r, ax in enumerate("xz"):
            add(f"{p}/force(body.{ax})", np.concatenate([-(Kl[-2 + r] @ P), -(Cl[-2 + r] @ P)]))
    for i, dn in enumerate(getattr(vehicle, "dof_names", None) or [f"q{i}" for i in range(nv)]):
        add(f"vehicle.{dn}", I[i])
    return out.system(A_, B, vehicle, nv, N - nv, static_loads)
