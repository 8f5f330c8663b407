"""ISO 2631-1 outputs say where each signal was measured: seat surface,
backrest, floor, or a body segment evaluated by the study's method; health
and Directive 2002/44/EC verdicts only where the standard defines them (the
seat surface); the old FDP curves come with their reduced-comfort and
exposure-limit boundaries."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis import iso2631 as iso
from ridecomfort_analysis.ride_study import fdp_assessment, iso1997_assessment

FS = 500.0


def _sine(f=5.0, amp=1.0, seconds=20.0):
    t = np.arange(int(seconds * FS)) / FS
    return t, amp * np.sin(2 * np.pi * f * t)


def test_body_segment_gets_the_study_method_and_no_health_verdict():
    _, a = _sine()
    seat = iso.evaluate(a, FS, axis="z", location="seat")
    seg = iso.evaluate(a, FS, axis="z", location="segment")
    assert seat["location"] == "seat surface" and seat["health"] is not None and seat["health_note"] is None
    assert seat["health"]["directive_2002_44_ec"]["A8"] > 0
    assert seg["location"] == "body segment"
    assert "study's method" in seg["measured_at"] and "not an ISO 2631-1 measuring point" in seg["measured_at"]
    assert seg["health"] is None and seg["k_health"] is None
    assert "not a measuring point" in seg["health_note"]
    # the study's method: the seat surface's weighting and comfort factor, so the same a_w and comfort
    assert seg["weighting"] == seat["weighting"] == "Wk"
    assert seg["k_comfort"] == seat["k_comfort"] == 1.0
    assert_allclose(seg["aw"], seat["aw"], rtol=1e-15, atol=0)
    assert seg["comfort"] == seat["comfort"]
    assert iso.weighting_for("x", "segment") == "Wd" and iso.k_factor("health", "x", "segment") is None
    assert iso.k_factor("comfort", "x", "segment") == iso.k_factor("comfort", "x", "seat") == 1.0


@pytest.mark.parametrize(("where", "label"), [("seat-back", "seat-back"), ("feet", "feet")])
def test_backrest_and_feet_comfort_only(where, label):
    _, a = _sine()
    r = iso.evaluate(a, FS, axis="x", location=where)
    assert r["location"] == label and r["health"] is None
    assert "seat surface only" in r["health_note"]
    assert r["k_comfort"] == {"seat-back": 0.8, "feet": 0.25}[where]  # Table of 8.2 (axis factors CSV)


def test_record_locations_follow_the_signal_names():
    t, a = _sine(seconds=10.0)
    rec = iso.evaluate_record(
        t,
        {"head.z": 1.8 * a, "head.x": 0.3 * a, "seat.z": a, "backrest.x": 0.2 * a, "floor.z": 0.5 * a, "acc_z": a},
        {"discard_s": 1.0},
    )
    loc = {n: r["location"] for n, r in rec["signals"].items()}
    assert loc == {
        "head.z": "body segment",
        "head.x": "body segment",
        "seat.z": "seat surface",
        "backrest.x": "seat-back",
        "floor.z": "feet",
        "acc_z": "unknown place",  # no known place: the settings' location (default unknown)
    }
    with_health = sorted(n for n, r in rec["signals"].items() if r["health"] is not None)
    assert with_health == ["seat.z"]
    # a head signal 1.8 x the seat's is never "above the caution zone": it has no health zone at all
    assert rec["points"]["head"]["health"] is None and rec["points"]["head"]["measured_at"].startswith("body segment")
    assert "no health" in rec["note"]
    # an explicit location wins
    rec2 = iso.evaluate_record(t, {"head.z": a}, {"locations": {"head": "seat"}})
    assert rec2["signals"]["head.z"]["health"] is not None
    rec3 = iso.evaluate_record(t, {"acc_z": a, "occupant.head_az": a}, {"location": "seat"})
    assert rec3["signals"]["acc_z"]["health"] is not None  # told: the seat surface
    assert rec3["signals"]["occupant.head_az"]["location"] == "body segment"  # a results.csv name is recognised


def test_ride_study_health_only_at_the_seat():
    f = np.array([2.0, 5.0, 10.0])
    rms = {"head": np.array([0.5, 1.2, 0.4]), "seat": np.array([0.3, 0.7, 0.5])}
    out = iso1997_assessment(f, rms, exposure_hours=8.0)
    head, seat = out["segments"]["head"], out["segments"]["seat"]
    assert head["health_zone_at_exposure"] is None and head["health_caution_from_h"] is None
    assert "not a measuring point" in head["health_note"] and head["measured_at"].startswith("body segment")
    assert head["comfort_at_max"]  # comfort (the study's method) is kept
    from ridecomfort_core.iso2631 import magnitude

    aw = magnitude("Wk", f) * rms["seat"]
    awm = float(aw.max())
    assert_allclose(seat["aw_max"], awm, rtol=1e-12, atol=0)
    assert_allclose(seat["health_caution_from_h"], 8.0 * (0.45 / awm) ** 2, rtol=1e-12, atol=0)  # Eq. (B.1)
    assert seat["health_zone_at_exposure"] in ("below the caution zone", "in the caution zone")
    assert seat["measured_at"].startswith("seat surface")


def test_fdp_boundaries_scale_the_same_curves():
    f = np.array([2.0, 4.0, 6.3, 10.0])
    lim8 = iso.fdp_limit(f, "8h")
    # a response exactly on the 8 h reduced-comfort boundary is allowed 8 h before reduced comfort;
    # it is 3.15 x below the 8 h FDP curve, under the 24 h one (closed forms: scale factors 1/3.15 and 2)
    on_rc = lim8 / 3.15
    assert_allclose(iso.allowed_exposure_hours(f, on_rc, "reduced_comfort"), 8.0, rtol=1e-9, atol=0)
    assert_allclose(iso.allowed_exposure_hours(f, 2.0 * lim8, "exposure_limit"), 8.0, rtol=1e-9, atol=0)
    out = fdp_assessment(f, {"head": on_rc})["segments"]["head"]["boundaries"]
    assert_allclose(out["reduced_comfort"]["allowed_exposure_h"], 8.0, rtol=1e-9, atol=0)
    assert math.isinf(out["fdp"]["allowed_exposure_h"]) and math.isinf(out["exposure_limit"]["allowed_exposure_h"])
    assert iso.allowed_exposure_hours(6.3, lim8[2], "fdp")[0] == pytest.approx(8.0, rel=1e-9)
