"""SEAT (ISO 10326-1): the weighted seat-to-floor ratio, against a closed
form for multi-sine records through a known transmissibility."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ridecomfort_analysis.iso2631 import RecordError, seat_value
from ridecomfort_core.iso2631 import magnitude

FS = 1000.0
T = np.arange(int(40 * FS)) / FS
F = np.array([1.0, 2.5, 4.0, 6.3, 10.0, 16.0])
A = np.array([0.3, 0.5, 0.4, 0.3, 0.2, 0.1])  # floor amplitudes [m/s2]
H = np.array([1.1, 1.6, 2.2, 1.2, 0.6, 0.3])  # |seat / floor| at each F (a cushion-like resonance)
PHASE = np.array([0.1, 0.5, 1.2, 2.0, 2.6, 3.0])


def _records():
    floor = sum(a * np.sin(2 * math.pi * f * T) for f, a in zip(F, A))
    seat = sum(h * a * np.sin(2 * math.pi * f * T - p) for f, a, h, p in zip(F, A, H, PHASE))
    return seat, floor


def test_seat_rms_is_the_weighted_power_ratio_of_the_sines():
    """Closed form: for sines the weighted mean squares are sums of
    (|W(f)| a)^2 / 2 with W the analog weighting (ISO 2631-1 Annex A), so
    SEAT = 100 sqrt(sum |W|^2 |H|^2 A^2 / sum |W|^2 A^2); the digital filter
    and the 40 s record (2 s of filter start discarded) agree to 0.1 %."""
    seat, floor = _records()
    W = magnitude("Wk", F)
    want = 100 * math.sqrt(np.sum((W * H * A) ** 2) / np.sum((W * A) ** 2))
    got = seat_value(seat, floor, FS, discard_s=2.0)
    assert got == pytest.approx(want, rel=1e-3)
    # a rigid seat (the seat surface is the floor) is 100 % by either measure
    assert seat_value(floor, floor, FS, discard_s=2.0) == pytest.approx(100.0, abs=1e-12)
    assert seat_value(floor, floor, FS, measure="vdv", discard_s=2.0) == pytest.approx(100.0, abs=1e-12)


def test_seat_vdv_scales_with_the_seat_signal():
    """VDV is homogeneous of degree 1: a seat record twice the floor's has
    SEAT(VDV) 200 %, and one through H differs from the r.m.s. SEAT."""
    seat, floor = _records()
    assert seat_value(2 * floor, floor, FS, measure="vdv") == pytest.approx(200.0, rel=1e-12)
    assert seat_value(seat, floor, FS, measure="vdv") != pytest.approx(seat_value(seat, floor, FS), rel=1e-3)


def test_seat_value_refuses_bad_records():
    seat, floor = _records()
    with pytest.raises(RecordError, match="same length"):
        seat_value(seat[:-1], floor, FS)
    with pytest.raises(RecordError, match="no weighted vibration"):
        seat_value(seat, np.zeros_like(floor), FS)
