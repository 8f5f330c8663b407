"""Harmonic ride study (ridecomfort_analysis.ride_study) and the study's qualitative
claims our model reproduces.

Oracles: the segmental-transmissibility claims are the source study's text
(../shared/source-study, "Segmental vibration transmissibility": all four
segments peak between 4 and 6 Hz; head highest at resonance); the FDP
numbers come from the cited reference CSV (flat 4-8 Hz levels 0.53 / 0.315 /
0.212 m/s2 for 4 / 8 / 16 h, ~f^-1/2 below 4 Hz, ~f above 8 Hz); the low-
frequency limit is rigid-body motion, a_rms = Z (2 pi f)^2 / sqrt(2); the
co-simulation is checked against the independent monolithic reference.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.apps.ride_study import cosim_stepped_sine
from ridecomfort_analysis.iso2631 import allowed_exposure_hours
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.ride_study import (
    SEGMENTS,
    RideStudySettings,
    fdp_assessment,
    monolithic_response,
    stepped_sine_amplitude,
    stepped_sine_plan,
)
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import OccupantModel

ROOT = Path(__file__).resolve().parents[1]


# --- the study's qualitative claims (identified set, 24 deg, lower limbs) --------------


@pytest.fixture(scope="module")
def svt():
    """Vertical seat-to-segment transmissibility magnitude on a 0.01 Hz grid."""
    f = np.arange(0.5, 20.0 + 1e-9, 0.01)
    r = OccupantModel(load_parameters(), backrest_angle=24.0, lower_limbs=True).response(f)
    return f, {s: np.abs(r["transmissibility"][s]["z"]) for s in SEGMENTS}


def test_claim_segmental_peaks_between_4_and_6_hz(svt):
    # study: "all the critical organs ... represent maximum vibration transmissibility between 4 and 6 Hz"
    f, T = svt
    for s in SEGMENTS:
        fp = f[np.argmax(T[s])]
        assert 4.0 <= fp <= 6.0, f"{s} transmissibility peaks at {fp:.2f} Hz, outside the study's 4-6 Hz"
        assert T[s].max() > 1.2, f"{s}: no resonant amplification (peak {T[s].max():.2f})"


def test_claim_head_highest_at_resonance(svt):
    # study: "the input vibration has maximum influence on the head ... at the resonance frequency"
    _, T = svt
    peaks = {s: T[s].max() for s in SEGMENTS}
    assert max(peaks, key=peaks.get) == "head", peaks
    # and at the head's own resonance frequency, the head moves more than every other segment
    i = int(np.argmax(T["head"]))
    assert all(T["head"][i] > T[s][i] for s in SEGMENTS if s != "head")


def test_claim_head_highest_in_ride_at_occupant_resonance():
    # in the car, at the occupant's resonance band (4-6 Hz) the head acceleration leads the others
    st = RideStudySettings(cosim=False)
    f = np.linspace(4.0, 6.0, 21)
    r = monolithic_response(st, f=f)["rms"]
    for s in ("thorax", "abdomen", "pelvis"):
        assert np.all(r["head"] > r[s]), f"head not above {s} in 4-6 Hz"


# --- closed forms and reference data ---------------------------------------------------


def test_low_frequency_limit_is_rigid_body_motion():
    # f -> 0: suspension and body follow the road, a = Z w^2, r.m.s. = Z w^2 / sqrt(2)
    st = RideStudySettings(amplitude=0.025, cosim=False, fmin=0.005, fmax=1.0)
    f = np.array([0.01, 0.02])
    r = monolithic_response(st, f=f)["rms"]
    expected = 0.025 * (2 * np.pi * f) ** 2 / math.sqrt(2)
    for s in list(SEGMENTS) + ["seat"]:
        np.testing.assert_allclose(r[s], expected, rtol=1e-3)  # (f / f_lowest mode)^2 = (0.02/0.88)^2 ~ 0.05 %


def test_response_is_linear_in_amplitude():
    f = np.array([2.0, 7.0])
    a = monolithic_response(RideStudySettings(amplitude=0.01, cosim=False), f=f)["rms"]
    b = monolithic_response(RideStudySettings(amplitude=0.03, cosim=False), f=f)["rms"]
    for s in SEGMENTS:
        np.testing.assert_allclose(b[s], 3 * a[s], rtol=1e-12)


def test_rear_delay_of_a_whole_period_equals_in_phase():
    st0 = RideStudySettings(cosim=False)
    tau = st0.wheelbase / st0.speed
    f = np.array([1.0 / tau, 2.0 / tau])  # delay = 1 and 2 periods
    a = monolithic_response(st0, f=f)["rms"]
    b = monolithic_response(RideStudySettings(cosim=False, rear_delayed=True), f=f)["rms"]
    c = monolithic_response(RideStudySettings(cosim=False, rear_delayed=True), f=f * 0.75)["rms"]
    d = monolithic_response(st0, f=f * 0.75)["rms"]
    for s in SEGMENTS:
        np.testing.assert_allclose(b[s], a[s], rtol=1e-9)
        assert np.all(np.abs(c[s] / d[s] - 1) > 1e-3), "a fractional delay must change the response"


def test_allowed_exposure_from_reference_curves():
    # flat part 4-8 Hz of the reference CSV: 0.53 (4 h), 0.315 (8 h), 0.212 (16 h) m/s2
    T = allowed_exposure_hours([5.0, 5.0, 6.3, 4.0], [0.53, 0.315, 0.212, 0.1])
    np.testing.assert_allclose(T[:3], [4.0, 8.0, 16.0], rtol=1e-9)
    assert T[3] == np.inf  # below the 24 h curve (0.14)
    assert allowed_exposure_hours([5.0], [3.0])[0] == 0.0  # beyond the 1 min curve (2.8)
    assert np.isnan(allowed_exposure_hours([0.6], [1.0])[0])  # curves start at 1 Hz


def test_fdp_exceedance_band_of_a_flat_spectrum():
    # a = 0.63 m/s2 everywhere is 2x the flat 8 h level; the 8 h curve reaches 0.63 at 1 Hz
    # (0.315 (4/f)^0.5) and at 16 Hz (0.315 f/8), so it is exceeded in 1-16 Hz
    f = np.geomspace(0.5, 20.0, 400)
    res = fdp_assessment(f, {"x": np.full_like(f, 0.63)})["segments"]["x"]
    (band,) = res["exceeded"]["8h"]
    np.testing.assert_allclose(band, [1.0, 16.0], rtol=5e-3)  # grid crossing interpolation
    np.testing.assert_allclose(res["max_ratio_to_8h"], 2.0, rtol=1e-9)
    assert 4.0 <= res["worst_frequency_hz"] <= 8.0


def test_per_band_exposure_agrees_with_the_iso_module():
    # two implementations of the FDP interpolation (ours along frequency, the ISO module per band)
    st = RideStudySettings(cosim=False)
    m = monolithic_response(st)
    # scaled to a level at which the 5-8 Hz bands fall inside the curves (1 min to 24 h of exposure)
    res = fdp_assessment(m["frequency_hz"], {"head": m["rms"]["head"] * 0.1})["segments"]["head"]
    pb = res["per_band"]
    assert pb["nominal_hz"][0] == 1.0 and pb["nominal_hz"][-1] == 20.0
    checked = 0
    for fn, h in zip(pb["nominal_hz"], pb["allowed_exposure_h"]):
        if h is not None and 5.0 <= fn <= 8.0:  # the 4 Hz band (centre 3.98 Hz) is on the slope
            checked += 1  # flat part: nominal and exact centre share one level
            fm = 10 ** (round(10 * np.log10(fn)) / 10)
            a = np.exp(np.interp(np.log(fm), np.log(m["frequency_hz"]), np.log(m["rms"]["head"] * 0.1)))
            np.testing.assert_allclose(h, allowed_exposure_hours([fm], [a])[0], rtol=1e-6)
    assert checked >= 3


def test_stepped_sine_amplitude_rejects_transient_and_offset():
    t = np.arange(0, 8.0, 1e-3)
    f = 3.0
    y = 1.7 * np.sin(2 * np.pi * f * t + 0.4) + 0.3 + 2.0 * np.exp(-0.8 * t) * np.sin(2 * np.pi * 0.9 * t)
    plan = stepped_sine_plan(f)
    a = stepped_sine_amplitude(t, y, f, t_from=8.0 - plan["window_s"])
    np.testing.assert_allclose(a, 1.7, rtol=5e-3)  # residual transient e^-5 ~ 0.7 %, half averaged out


def test_plan_covers_whole_periods():
    for f in (0.5, 1.0, 6.3, 20.0):
        p = stepped_sine_plan(f)
        np.testing.assert_allclose(p["window_s"] * f, p["periods"], rtol=1e-12)
        assert p["stop_s"] >= p["settle_s"] + p["window_s"] - 1e-9
    with pytest.raises(ParameterError):
        stepped_sine_plan(0.0)


def test_settings_errors_name_the_field():
    with pytest.raises(ParameterError, match="amplitude"):
        RideStudySettings(amplitude=-1).check()
    with pytest.raises(ParameterError, match="fmax"):
        RideStudySettings(fmin=5, fmax=2).check()
    with pytest.raises(ParameterError, match="vehicle"):
        RideStudySettings(vehicle="bus").check()


def test_cli_rejects_too_few_cosim_frequencies():
    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", "ride-study", "--cosim-frequencies", "1,2,3"],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert "at least 8 frequencies" in r.stderr


def test_cli_monolithic_json():
    import json

    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", "ride-study", "--no-cosim", "--json"],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert set(SEGMENTS) <= set(d["fdp"]["segments"])
    assert len(d["comparison"]) >= 5


# --- co-simulation against the monolithic reference ---------------------------------


@pytest.mark.fmu
def test_cosim_matches_monolithic_within_2_percent(built_fmus):
    st = RideStudySettings()
    fs = [2.0, 5.0, 12.5]
    paths = {"road": built_fmus["road"], "vehicle": built_fmus["full_car"], "occupant": built_fmus["occupant"]}
    cos = cosim_stepped_sine(st, fs, fmu_paths=paths)
    ref = monolithic_response(st, f=fs)
    for s in list(SEGMENTS) + ["seat"]:
        np.testing.assert_allclose(cos["rms"][s], ref["rms"][s], rtol=0.02)
