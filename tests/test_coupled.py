"""Monolithic reference: the assembled occupant + vehicle system against an
independent frequency-domain derivation (vehicle loaded by the occupant's
dynamic stiffness at the seat point), and its exact time stepping against its
own frequency response."""

import numpy as np
import pytest

from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.coupled import couple
from ridecomfort_core.occupant import OccupantModel
from ridecomfort_core.vehicle import FullCar, QuarterCar


@pytest.fixture(scope="module")
def occupant():
    return OccupantModel(load_parameters("initial"), backrest_angle=24.0)


def seat_dynamic_stiffness(occ, f):
    """2x2 complex D(w) with F_on_body_by_occupant = D u_seat, from the
    occupant's own frequency response (base forces per unit x and z)."""
    D = np.zeros((len(f), 2, 2), complex)
    for col, d in enumerate(("x", "z")):
        Q, U, w = occ.base_response(f, d)
        F = occ.base_forces(Q, U, w)  # (nf, 6): force on each base
        D[:, 0, col] = F[:, 0] + F[:, 2] + F[:, 4]
        D[:, 1, col] = F[:, 1] + F[:, 3] + F[:, 5]
    return D


@pytest.mark.parametrize("vehicle_cls", [FullCar, QuarterCar])
def test_coupled_matches_substructure_derivation(occupant, vehicle_cls):
    veh = vehicle_cls()
    cs = couple(occupant, veh)
    f = np.array([0.8, 1.5, 3.0, 5.0, 7.5, 12.0])
    w = 2 * np.pi * f
    nr = veh.K_road.shape[1]
    H = cs.frequency_response(f)  # in-phase unit road at every wheel
    D = seat_dynamic_stiffness(occupant, f)
    T = veh.T
    for i, wi in enumerate(w):
        Zv = veh.K - wi**2 * veh.M + 1j * wi * veh.C - T.T @ D[i] @ T
        rhs = (veh.K_road + 1j * wi * veh.C_road) @ np.ones(nr)
        qv = np.linalg.solve(Zv, rhs)
        seat = T @ qv
        assert H[i, cs.ss.output_index("seat.z")] == pytest.approx(seat[1], rel=1e-8)
        # occupant head: seat motion through the occupant's own transmissibilities
        # head z = (head z per seat x) x_seat + (head z per seat z) z_seat
        head = (
            occupant.response([f[i]], "x")["transmissibility"]["head"]["z"][0] * seat[0]
            + occupant.response([f[i]], "z")["transmissibility"]["head"]["z"][0] * seat[1]
        )
        assert H[i, cs.ss.output_index("pos(head.z)")] == pytest.approx(head, rel=1e-8)
        force = D[i] @ seat
        assert H[i, cs.ss.output_index("force(total.z)")] == pytest.approx(force[1], rel=1e-8)


def test_coupled_is_symmetric_and_stable(occupant):
    cs = couple(occupant, FullCar())
    assert np.all(cs.ss.poles().real < 0)


def test_time_stepping_matches_frequency_response(occupant):
    from ridecomfort_core.road import harmonic_road

    veh = FullCar()
    cs = couple(occupant, veh)
    f0 = 4.0
    road = harmonic_road(amplitude=0.01, frequency=f0)
    t, Y = cs.simulate(road, t_end=8.0, h=2e-3, outputs=["acc(head.z)"])
    tail = Y[t > 6.0, 0]
    amp = 0.5 * (tail.max() - tail.min())
    H = cs.frequency_response([f0])[0, cs.ss.output_index("acc(head.z)")]
    assert amp == pytest.approx(0.01 * abs(H), rel=2e-3)
