"""The occupant with separate supports (seat pan, backrest and floor each
driven by its own motion): the same physics as the single seat point when
all three move alike, and the forces of each base reach their own output."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.linear import frequency_response
from ridecomfort_core.occupant import OccupantModel


@pytest.fixture(scope="module")
def params():
    return load_parameters()


def test_separate_supports_moved_alike_are_the_seat_point(params):
    """Oracle: u = E w, so the separate model's input matrix times [E; E]
    must equal the seat-point model's (same matrices, different inputs)."""
    point = OccupantModel(params, backrest_angle=24.0).state_space()
    sep = OccupantModel(params, backrest_angle=24.0, supports="separate").state_space()
    E = OccupantModel(params).E
    S = np.zeros((12, 4))
    S[:6, :2] = E
    S[6:, 2:] = E
    np.testing.assert_allclose(sep.A, point.A, rtol=0, atol=0)
    np.testing.assert_allclose(sep.B @ S, point.B, rtol=1e-12, atol=1e-9)
    n = point.Dy.shape[0]  # the separate model adds the still forces after the outputs they share
    np.testing.assert_allclose(sep.Dy[:n] @ S, point.Dy, rtol=1e-12, atol=1e-9)
    assert sep.output_names[:n] == point.output_names
    assert sep.input_names[:2] == ("seat_pan.x", "seat_pan.z") and sep.input_names[6] == "v(seat_pan.x)"


def test_floor_motion_alone_moves_the_feet_more_than_the_head(params):
    """Only the floor moves (seat pan and backrest still): at 1 Hz the feet
    follow it mostly and the head little (the feet touch only the floor; the
    head is held by the seat pan and backrest through the spine). Measured
    with the passenger identified in its target's posture (issue 22): feet
    0.84, head 0.16 (the earlier set: above 0.9 and below 0.1)."""
    ss = OccupantModel(params, supports="separate").state_space()
    j = ss.input_names.index("floor.z")
    H = frequency_response(ss, np.array([1.0]))[0]
    iw = 2j * math.pi
    gain = H[:, j] + iw * H[:, ss.input_names.index("v(floor.z)")]  # displacement and its rate
    foot = abs(gain[ss.output_names.index("pos(left_foot.z)")])
    head = abs(gain[ss.output_names.index("pos(head.z)")])
    assert foot > 0.75 and head < 0.25 and foot > 4 * head


def test_separate_supports_refuse_seat_excitation(params):
    with pytest.raises(ParameterError, match="supports = 'separate'"):
        OccupantModel(params, excitation="seat", supports="separate")
    with pytest.raises(ParameterError, match="supports must be one of"):
        OccupantModel(params, supports="three")


@pytest.mark.fmu
def test_occupant_supports_fmu_driven_alike_equals_the_seat_point(built_fmus):
    """occupant_supports.fmu, every base given the seat sine, gives the
    seat-point occupant.fmu's outputs to rounding; each base's force output
    is its own (the floor's is not the seat pan's)."""
    from orchestrator.engine.fmuhost import FmuInstance

    f, A, h = 4.0, 1e-3, 1e-3
    w = 2 * math.pi * f
    outs = ["head_az", "pelvis_ax", "force_total_z", "force_seat_pan_z", "force_floor_z", "force_backrest_x"]
    runs = {}
    for supports, fmu in (("seat_point", "occupant"), ("separate", "occupant_supports")):
        prefixes = ["seat"] if supports == "seat_point" else ["seat_pan", "backrest", "floor"]
        with FmuInstance(built_fmus[fmu], supports) as inst:
            inst.initialize()
            names = [f"{p}_{q}" for p in prefixes for q in ("z", "vz", "az")]
            refs, orefs = inst.refs(names), inst.refs(outs)
            Y = []
            for k in range(1000):
                t = k * h
                s, c = math.sin(w * t), math.cos(w * t)
                inst.slave.setReal(refs, [A * s, A * w * c, -A * w * w * s] * len(prefixes))
                inst.slave.doStep(t, h)
                Y.append(inst.slave.getReal(orefs))
            assert inst.errors() == []
            runs[supports] = np.array(Y)
    scale = np.abs(runs["seat_point"]).max(axis=0)
    np.testing.assert_allclose(runs["separate"], runs["seat_point"], rtol=0, atol=1e-9 * scale.max())
    assert np.abs(runs["separate"][:, 4] - runs["separate"][:, 3]).max() > 0.1 * scale[3]
