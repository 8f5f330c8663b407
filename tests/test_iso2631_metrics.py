"""ISO 2631-1 metrics on signals with closed-form answers: sines, bursts and
multi-sines; the reference tables (comfort, health zones, k factors, old FDP
curves) against their CSVs; the record-level API used by ``run``."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis import iso2631 as ev
from ridecomfort_core import iso2631 as core
from ridecomfort_core.errors import ParameterError

DATA = Path(__file__).resolve().parents[1] / "ridecomfort_analysis" / "data"
#: VDV / (a_w T^1/4) of a steady sine: (int sin^4 / T)^(1/4) / (1/sqrt 2) = (3/8)^(1/4) sqrt(2)
SINE_VDV_RATIO = (3.0 / 8.0) ** 0.25 * math.sqrt(2.0)
#: digital error at 1 kHz stated in docs/iso2631.md, plus the 0.1 % of the 4-figure table
RTOL_1K = 2e-4 + 1e-3


def _rows(name):
    with open(DATA / name, newline="") as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def _annex_b(name):
    f, m = [], []
    for r in _rows("iso8041_1_annexB_weighting_factors.csv"):
        if r[f"{name}_mag"]:
            f.append(float(r["f_exact_Hz"]))
            m.append(float(r[f"{name}_mag"]))
    return np.array(f), np.array(m)


def _sine(f, amplitude, fs, settle, cycles_time=20.0, phase=0.3):
    """A sine with an integer number of cycles after ``settle`` seconds."""
    k = max(1, round(f * cycles_time))
    n_eval = round(k / f * fs)
    n0 = round(settle * fs)
    t = np.arange(n0 + n_eval) / fs
    return amplitude * np.sin(2 * np.pi * f * (t - n0 / fs) + phase), n_eval / fs


def test_sine_closed_form_constant():
    assert_allclose(SINE_VDV_RATIO, 1.107, atol=5e-4)


@pytest.mark.parametrize("name", ["Wk", "Wd", "Wc", "We", "Wj", "Wb", "Wm"])
def test_sine_gives_A_W_over_sqrt2(name):
    """a_w of A sin(2 pi f t) = A |W(f)| / sqrt(2), |W| from the ISO 8041-1 table."""
    f_tab, w_tab = _annex_b(name)
    lo, hi = core.WEIGHTINGS[name].frequency_range
    fs, A = 1000.0, 1.7
    picks = [i for i, f in enumerate(f_tab) if lo * 0.99 <= f <= hi * 1.01][::4]
    assert len(picks) >= 5
    for i in picks:
        x, _T = _sine(f_tab[i], A, fs, settle=10.0)
        r = ev.evaluate(x, fs, weighting=name, discard_s=10.0)
        assert_allclose(r["aw"], A * w_tab[i] / math.sqrt(2), rtol=RTOL_1K, err_msg=f"{name} at {f_tab[i]} Hz")
        # and against the analog definition itself
        assert_allclose(r["aw"], A * core.magnitude(name, f_tab[i])[0] / math.sqrt(2), rtol=3e-4)


def test_sine_motion_sickness_weighting():
    f_tab, w_tab = _annex_b("Wf")
    fs = 20.0
    for f, w in zip(f_tab, w_tab):
        if 0.1 <= f <= 0.5:
            x, _T = _sine(f, 1.0, fs, settle=120.0, cycles_time=200.0)
            r = ev.evaluate(x, fs, weighting="Wf", discard_s=120.0)
            assert_allclose(r["aw"], w / math.sqrt(2), rtol=1e-3 + 1e-4)


@pytest.mark.parametrize("fs", [400.0, 500.0, 5000.0])
def test_sine_at_other_sampling_rates(fs):
    stated = {400.0: 0.0035, 500.0: 0.0015, 5000.0: 0.0002}[fs]
    for f in (1.0, 5.0, 20.0, 63.0, 80.0):
        x, _ = _sine(f, 1.0, fs, settle=8.0, cycles_time=10.0)
        r = ev.evaluate(x, fs, weighting="Wk", discard_s=8.0)
        assert_allclose(r["aw"], core.magnitude("Wk", f)[0] / math.sqrt(2), rtol=stated + 1e-4)


def test_sine_crest_factor_vdv_ratio_and_mtvv():
    fs, A, f = 1000.0, 2.0, 8.0
    x, T = _sine(f, A, fs, settle=10.0, cycles_time=30.0)
    r = ev.evaluate(x, fs, discard_s=10.0)
    # sampled peak misses the true one by at most 1 - cos(pi f / fs) ~ 3e-4
    assert_allclose(r["crest_factor"], math.sqrt(2), rtol=5e-4)
    assert_allclose(r["vdv_ratio"], SINE_VDV_RATIO, rtol=1e-4)
    assert_allclose(r["vdv"], A * core.magnitude("Wk", f)[0] * (3 * T / 8) ** 0.25, rtol=3e-4)
    # steady signal: the 1 s running r.m.s. is constant = a_w (8 cycles per window)
    assert_allclose(r["mtvv"], r["aw"], rtol=1e-6)
    assert r["warnings"] == []


def test_running_rms_linear_and_exponential_closed_forms():
    fs, A = 1000.0, 3.0
    n = int(20 * fs)
    x = np.zeros(n)
    t = np.arange(n) / fs
    burst = (t >= 5.0) & (t < 6.0)  # exactly 1 s = 10 cycles of 10 Hz
    x[burst] = A * np.sin(2 * np.pi * 10 * (t[burst] - 5.0))
    lin = ev.running_rms(x, fs, 1.0, "linear")
    assert lin.size == n - 1000 + 1
    assert_allclose(lin.max(), A / math.sqrt(2), rtol=1e-9)  # the window that holds the whole burst
    # exponential, Eq. (3): a step of x^2 from 0 to c gives c (1 - exp(-t/tau))
    step = np.zeros(n)
    step[2000:] = 2.0
    ex = ev.running_rms(step, fs, 1.0, "exponential")
    tt = (np.arange(n) - 2000 + 1) / fs
    expect = np.sqrt(np.where(tt > 0, 4.0 * (1 - np.exp(-np.clip(tt, 0, None))), 0.0))
    assert_allclose(ex, expect, rtol=0, atol=1e-9)
    with pytest.raises(ev.RecordError, match="shorter than the 1 s"):
        ev.running_rms(np.ones(500), fs, 1.0)


def test_shocks_raise_the_clause_6_3_warnings():
    fs = 1000.0
    rng = np.random.default_rng(3)
    n = int(60 * fs)
    x = 0.05 * rng.normal(size=n)
    t = np.arange(n) / fs
    for t0 in (20.0, 40.0):  # two short 4 Hz shocks
        m = (t >= t0) & (t < t0 + 0.25)
        x[m] += 20.0 * np.sin(2 * np.pi * 4 * (t[m] - t0))
    r = ev.evaluate(x, fs, discard_s=2.0)
    text = " ".join(r["warnings"])
    assert r["crest_factor"] > 9 and "crest factor" in text
    assert r["mtvv_ratio"] > 1.5 and "MTVV/a_w" in text
    assert r["vdv_ratio"] > 1.75 and "VDV/(a_w T^1/4)" in text


def test_sine_band_rms_falls_in_its_band():
    fs = 1000.0
    bands = core.one_third_octave_bands()
    for n, fm in zip(bands.index, bands.center_hz):
        x, _ = _sine(fm, 1.0, fs, settle=0.0, cycles_time=40.0)
        s = ev.one_third_octave_spectrum(x, fs)
        rms = np.array(s["rms"])
        k = int(np.argmax(rms))
        assert s["nominal_hz"][k] == bands.nominal_hz[list(bands.index).index(n)]
        assert_allclose(rms[k], 1 / math.sqrt(2), rtol=1e-3)
        others = np.delete(rms, k)
        assert np.sum(others**2) < 1e-3 * rms[k] ** 2
    # off-centre sine (7 Hz lies in the 6.3 Hz band, 5.62-7.08 Hz): still in its band
    t = np.arange(int(60 * fs)) / fs
    s = ev.one_third_octave_spectrum(np.sin(2 * np.pi * 7.0 * t), fs)
    rms = np.array(s["rms"])
    assert s["nominal_hz"][int(np.argmax(rms))] == 6.3
    assert rms.max() ** 2 > 0.99 * np.sum(rms**2)


def test_parseval_time_domain_rms_equals_band_sum():
    fs = 1000.0
    rng = np.random.default_rng(7)
    t = np.arange(int(100 * fs)) / fs
    freqs = rng.uniform(0.7, 70.0, size=25)
    amps = rng.uniform(0.1, 1.0, size=25)
    x = sum(a * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) for a, f in zip(amps, freqs))
    s = ev.one_third_octave_spectrum(x, fs)
    band_ms = sum(v * v for v in s["rms"])
    # time-domain mean square (no FFT): non-integer cycles leak < 0.1 % outside 0.45-89 Hz
    assert_allclose(band_ms, np.mean((x - x.mean()) ** 2), rtol=1e-3)
    assert_allclose(band_ms, np.sum(amps**2) / 2, rtol=5e-3)


def test_weighted_band_sum_equals_time_domain_aw():
    """Frequency-domain a_w = sqrt(sum (W_i a_i)^2) agrees with the digital filter."""
    fs = 1000.0
    bands = core.one_third_octave_bands()
    T = 200.0  # every exact centre frequency gets ~integer cycles; leakage tiny
    t = np.arange(int((T + 10) * fs)) / fs
    rng = np.random.default_rng(11)
    x = sum(rng.uniform(0.2, 1.0) * np.sin(2 * np.pi * f * t + rng.uniform(0, 6)) for f in bands.center_hz[3:])
    r = ev.evaluate(x[int(10 * fs) :], fs, discard_s=0.0)
    r2 = ev.evaluate(x, fs, discard_s=10.0)
    assert_allclose(r["one_third_octave"]["aw_from_bands"], r2["aw"], rtol=2e-3)


def test_axis_factors_match_the_csv():
    for row in _rows("iso2631_1_axis_factors.csv"):
        loc = {"seat surface": "seat", "seat-back": "seat-back", "feet": "feet"}[row["location"]]
        axis = row["axis"].split()[0]
        assert ev.k_factor(row["purpose"], axis, loc) == float(row["k"])
        if row["purpose"] == "comfort":
            assert ev.weighting_for(axis, loc) == row["weighting"]
    assert ev.k_factor("health", "z", "feet") is None
    with pytest.raises(ParameterError, match="valid: seat, seat-back, feet"):
        ev.k_factor("health", "z", "roof")


def test_vibration_total_value_two_axes():
    fs, f = 1000.0, 4.0
    ax_, _T = _sine(f, 1.0, fs, settle=10.0)
    az_, _ = _sine(f, 0.8, fs, settle=10.0, phase=1.0)
    r = ev.evaluate_axes({"x": ax_, "z": az_}, fs, exposure_hours=4.0, discard_s=10.0)
    awx = core.magnitude("Wd", f)[0] / math.sqrt(2)
    awz = 0.8 * core.magnitude("Wk", f)[0] / math.sqrt(2)
    assert_allclose(r["a_v_comfort"], math.hypot(awx, awz), rtol=3e-4)  # k = 1, 1 (8.2)
    assert_allclose(r["a_v_health"], math.hypot(1.4 * awx, awz), rtol=3e-4)  # k = 1.4, 1 (7.2.3)
    h = r["health"]
    gov = "x" if 1.4 * awx > awz else "z"
    assert h["governing_axis_rms"] == gov
    assert_allclose(h["aw_health"], max(1.4 * awx, awz), rtol=3e-4)
    assert_allclose(h["directive_2002_44_ec"]["A8"], max(1.4 * awx, awz) * math.sqrt(4 / 8), rtol=3e-4)
    assert r["comfort"] == ev.comfort_reactions(r["a_v_comfort"])


def test_a_records_points_are_evaluate_axes_of_their_signals():
    """evaluate_record combines each point's signals from their own results
    (not evaluating them a second time): the combination is what
    evaluate_axes gives for the same signals, and the fdp boundary (which
    evaluate_axes does not take) changes only the signals' band comparison."""
    fs = 400.0
    t = np.arange(int(12 * fs)) / fs
    rng = np.random.default_rng(11)
    sig = {ax: rng.standard_normal(t.size) * s for ax, s in (("x", 0.4), ("y", 0.2), ("z", 0.9))}
    settings = {
        "exposure_hours": 4.0,
        "tau": 0.5,
        "discard_s": 2.0,
        "weighting_x": "Wd",
        "fdp_boundary": "exposure_limit",
    }
    rec = ev.evaluate_record(t, {f"seat.{ax}": a for ax, a in sig.items()}, settings)
    want = ev.evaluate_axes(sig, fs, "seat", 4.0, {"x": "Wd"}, 0.5, 2.0)
    got = dict(rec["points"]["seat"])
    assert got.pop("signals") == {ax: f"seat.{ax}" for ax in sig}
    assert set(want.pop("axes")) == set(sig)
    assert json.dumps(got, sort_keys=True) == json.dumps(want, sort_keys=True)
    assert rec["signals"]["seat.z"]["fdp_1985"]["boundary"] == "exposure_limit"


@pytest.mark.parametrize(
    "a_v, labels",
    [
        (0.1, ["not uncomfortable"]),
        (0.4, ["a little uncomfortable"]),
        (0.55, ["a little uncomfortable", "fairly uncomfortable"]),
        (0.9, ["fairly uncomfortable", "uncomfortable"]),
        (1.3, ["uncomfortable", "very uncomfortable"]),
        (2.2, ["very uncomfortable", "extremely uncomfortable"]),
        (5.0, ["extremely uncomfortable"]),
    ],
)
def test_comfort_reports_every_matching_label(a_v, labels):
    # read off the Annex C rows of iso2631_1_annexC_comfort.csv by hand
    assert ev.comfort_reactions(a_v) == labels


def test_health_zones_match_the_csv():
    for row in _rows("iso2631_1_annexB_health_zones.csv"):
        T = float(row["T_h"])
        h = ev.health_guidance(0.5, 5.0, 60.0, T)
        # the CSV rounds to 3 decimals and its 10 min row uses T = 0.1667 h
        tol = dict(rtol=2e-4, atol=5.1e-4)
        assert_allclose(h["eq_B1"]["lower"], float(row["eqB1_lower_from_0.45at8h"]), **tol)
        assert_allclose(h["eq_B1"]["upper"], float(row["eqB1_upper_from_0.90at8h"]), **tol)
        assert_allclose(h["eq_B2"]["lower"], float(row["eqB2_lower_from_VDV8.5"]), **tol)
        assert_allclose(h["eq_B2"]["upper"], float(row["eqB2_upper_from_VDV17"]), **tol)
    h = ev.health_guidance(0.3, 5.0, 60.0, 8.0)
    assert h["eq_B1"]["zone"].startswith("below")
    assert ev.health_guidance(0.6, 5.0, 60.0, 8.0)["eq_B1"]["zone"].startswith("in the caution zone")
    assert ev.health_guidance(1.0, 5.0, 60.0, 8.0)["eq_B1"]["zone"].startswith("above")
    assert ev.health_guidance(0.5, 5.0, 60.0, 30.0)["warnings"]  # outside Figure B.1


def test_health_vdv_is_scaled_to_the_exposure():
    fs, f, A = 1000.0, 5.0, 1.2
    x, _T = _sine(f, A, fs, settle=10.0)
    r = ev.evaluate(x, fs, discard_s=10.0, exposure_hours=2.0)
    W = core.magnitude("Wk", f)[0]
    # a steady sine for the whole exposure: VDV = A W (3 T_exp / 8)^(1/4)
    assert_allclose(r["health"]["vdv"]["value"], A * W * (3 * 2 * 3600 / 8) ** 0.25, rtol=3e-4)
    d = r["health"]["directive_2002_44_ec"]
    assert_allclose(d["A8"], A * W / math.sqrt(2) * math.sqrt(2 / 8), rtol=3e-4)
    # fore-aft on the seat: health k = 1.4 (7.2.3)
    rx = ev.evaluate(x, fs, axis="x", discard_s=10.0)
    assert rx["weighting"] == "Wd" and rx["k_health"] == 1.4
    assert_allclose(rx["health"]["aw_health"], 1.4 * rx["aw"], rtol=1e-12)


def test_fdp_interpolation_between_curves():
    rows = _rows("iso2631_1985_fdp_boundary_vertical.csv")
    at5 = next(r for r in rows if r["f_Hz"] == "5")
    at10 = next(r for r in rows if r["f_Hz"] == "10")
    spec = {
        "nominal_hz": [0.5, 5.0, 10.0, 80.0],
        "rms": [1.0, math.sqrt(float(at5["8h"]) * float(at5["4h"])), float(at10["16h"]), 100.0],
    }
    out = ev.fdp_comparison(spec)
    assert out["nominal_hz"] == [5.0, 10.0, 80.0]  # 0.5 Hz is not tabulated
    # geometric mean of the 8 h and 4 h levels -> sqrt(8 * 4) h in log-log
    assert_allclose(out["allowed_exposure_h"][0], math.sqrt(32.0), rtol=1e-9)
    assert_allclose(out["allowed_exposure_h"][1], 16.0, rtol=1e-9)  # exactly on the 16 h curve
    assert out["allowed_exposure"][2] == "< 1 min"
    assert out["governing"]["allowed_exposure"] == "< 1 min" and out["governing"]["band_hz"] == 80.0
    assert "fatigue-decreased proficiency" in out["label"] and "NOT verified" in out["label"]
    low = ev.fdp_comparison({"nominal_hz": [5.0], "rms": [0.01]})
    assert low["allowed_exposure"] == ["> 24 h"] and low["governing"]["allowed_exposure"] == "> 24 h"
    limit = ev.fdp_comparison({"nominal_hz": [5.0], "rms": [2 * float(at5["8h"])]}, boundary="exposure_limit")
    assert_allclose(limit["allowed_exposure_h"][0], 8.0, rtol=1e-9)


def test_fdp_from_a_sine_on_the_8h_curve():
    fs = 1000.0
    f = 10 ** (7 / 10)  # band "5 Hz"
    x, _ = _sine(f, 0.315 * math.sqrt(2), fs, settle=0.0, cycles_time=40.0)
    r = ev.evaluate(x, fs)
    fdp = r["fdp_1985"]
    assert_allclose(fdp["governing"]["allowed_exposure_h"], 8.0, rtol=5e-3)
    assert fdp["governing"]["band_hz"] == 5.0
    assert ev.evaluate(x, fs, axis="x")["fdp_1985"] is None  # vertical curves only


def test_evaluate_record_as_run_calls_it():
    fs = 500.0
    t = 2.0 + np.arange(int(30 * fs)) / fs
    z = 0.5 * np.sin(2 * np.pi * 5 * t)
    x = 0.2 * np.sin(2 * np.pi * 2 * t)
    sig = {"head.z": z, "head.x": x, "pelvis.z": 1.2 * z, "seat.z": 0.9 * z, "seat.x": x}
    out = ev.evaluate_record(t, sig, {"exposure_hours": 4.0, "weighting_z": "Wk", "weighting_x": "Wd"})
    json.dumps(out, allow_nan=False)  # JSON-serialisable, no NaN
    assert out["fs_hz"] == pytest.approx(fs, rel=1e-9)
    assert set(out["signals"]) == set(sig)
    assert set(out["points"]) == {"head", "seat"}
    for r in out["signals"].values():
        for key in ("aw", "vdv", "mtvv", "peak", "crest_factor", "comfort", "warnings", "one_third_octave"):
            assert key in r
        assert isinstance(r["comfort"], list)
    assert_allclose(out["signals"]["pelvis.z"]["aw"], 1.2 * out["signals"]["head.z"]["aw"], rtol=1e-9)
    assert out["signals"]["head.x"]["weighting"] == "Wd"
    assert_allclose(
        out["points"]["head"]["a_v_comfort"],
        math.hypot(out["signals"]["head.z"]["aw"], out["signals"]["head.x"]["aw"]),
        rtol=1e-12,
    )
    # other spellings of the same names
    alt = ev.evaluate_record(t, {"acc(head.z)": z, "pelvis_az": z}, None)
    assert {r["axis"] for r in alt["signals"].values()} == {"z"}


def test_evaluate_record_bad_input():
    fs = 500.0
    t = np.arange(int(5 * fs)) / fs
    z = np.sin(2 * np.pi * 5 * t)
    with pytest.raises(ParameterError, match="unknown setting"):
        ev.evaluate_record(t, {"head.z": z}, {"exposure": 8})
    with pytest.raises(ParameterError, match="cannot tell the axis"):
        ev.evaluate_record(t, {"head": z})
    bad = z.copy()
    bad[100] = np.nan
    with pytest.raises(ev.RecordError, match="non-finite.*sample 100"):
        ev.evaluate_record(t, {"head.z": bad})
    t2 = t.copy()
    t2[50] += 0.5 / fs
    with pytest.raises(ev.RecordError, match="not uniformly sampled"):
        ev.evaluate_record(t2, {"head.z": z})
    with pytest.raises(ev.RecordError, match="not increasing"):
        ev.evaluate_record(t[::-1], {"head.z": z})
    with pytest.raises(ev.RecordError, match="shorter than the 1 s"):
        ev.evaluate_record(t[:200], {"head.z": z[:200]})
    with pytest.raises(ParameterError, match="too low for Wk"):
        ev.evaluate_record(t[::4], {"head.z": z[::4]})
    with pytest.raises(ev.RecordError, match="has 10 samples"):
        ev.evaluate_record(t, {"head.z": z[:10]})


def test_a_ratio_warning_prints_its_ratio_above_the_limit():
    """A ratio just above its limit is printed with the digits that show it
    (MTVV/a_w = 1.5003 read "1.50 > 1.5")."""
    from ridecomfort_analysis.iso2631 import _above

    assert _above(1.5003, 1.5) == "1.5003"
    assert _above(1.59, 1.5) == "1.59"
    rng = np.random.default_rng(3)
    for limit in (1.5, 1.75, 9.0):
        for v in limit + 10.0 ** rng.uniform(-8, 0, 200):
            assert float(_above(v, limit)) > limit
