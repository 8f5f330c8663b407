"""ISO 2631-1 frequency weightings: analog definition against the ISO 8041-1
Annex B table, digital filters against the analog definition, the numpy SOS
filter against scipy, and the one-third-octave band definitions."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from ridecomfort_core import iso2631 as iso
from ridecomfort_core.errors import ParameterError

DATA = Path(__file__).resolve().parents[1] / "ridecomfort_analysis" / "data"

#: the digital-filter error stated in docs/iso2631.md (largest relative
#: magnitude error over 0.5-80 Hz, any whole-body weighting), per sampling rate
STATED_ERROR = {400.0: 0.0035, 500.0: 0.0015, 1000.0: 0.0002, 5000.0: 0.0002}
#: stated phase error [deg] over the same range
STATED_PHASE_DEG = {400.0: 0.7, 500.0: 0.3, 1000.0: 0.05, 5000.0: 0.05}
WHOLE_BODY = ["Wk", "Wd", "Wc", "We", "Wj", "Wb", "Wm"]


def _rows(name):
    with open(DATA / name, newline="") as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def _annex_b():
    """{weighting: (f_exact, magnitude, phase_deg)} from the ISO 8041-1 table."""
    rows = _rows("iso8041_1_annexB_weighting_factors.csv")
    out = {}
    for w in iso.weighting_names():
        f, m, p = [], [], []
        for r in rows:
            if r.get(f"{w}_mag"):
                f.append(float(r["f_exact_Hz"]))
                m.append(float(r[f"{w}_mag"]))
                p.append(float(r[f"{w}_phase_deg"]))
        out[w] = (np.array(f), np.array(m), np.array(p))
    return out


ANNEX_B = _annex_b()


def test_constants_match_the_reference_csv():
    rows = _rows("iso2631_1_weighting_filter_parameters.csv")
    assert {r["weighting"] for r in rows} == set(iso.WEIGHTINGS)
    for r in rows:
        p = iso.WEIGHTINGS[r["weighting"]]
        for key in ("f1", "f2", "f3", "f4", "f5", "f6"):
            assert getattr(p, key) == float(r[f"{key}_Hz"]), (p.name, key)
        for key in ("Q4", "Q5", "Q6", "K"):
            assert getattr(p, key) == float(r[key]), (p.name, key)


def test_every_weighting_is_tabulated():
    for w in iso.weighting_names():
        assert len(ANNEX_B[w][0]) >= 20, w


@pytest.mark.parametrize("name", iso.weighting_names())
def test_analog_magnitude_within_0p1_percent_of_iso8041_annex_b(name):
    f, mag, _ = ANNEX_B[name]
    # the table has 4 significant figures: 0.05 % rounding at worst
    assert_allclose(iso.magnitude(name, f), mag, rtol=1e-3, atol=0)


@pytest.mark.parametrize("name", iso.weighting_names())
def test_analog_phase_matches_iso8041_annex_b(name):
    f, _, ph = ANNEX_B[name]
    # tabulated to 0.1 deg or 4 significant figures
    assert_allclose(iso.phase_deg(name, f), ph, rtol=0, atol=0.1)


def test_analog_limits():
    # band-limited: |W| -> 0 at DC and at high frequency; Wk ~ 1 in 5-10 Hz
    for name in iso.weighting_names():
        assert iso.magnitude(name, 1e-4)[0] < 1e-4
        assert iso.magnitude(name, 1e5)[0] < 1e-3
    assert_allclose(iso.magnitude("Wk", [6.3, 8.0]), 1.05, rtol=0.02)


@pytest.mark.parametrize("fs", sorted(STATED_ERROR))
@pytest.mark.parametrize("name", WHOLE_BODY)
def test_digital_matches_analog_within_stated_error(name, fs):
    err = iso.digital_error(name, fs)
    assert err["max_magnitude_error"] < STATED_ERROR[fs]
    assert err["max_phase_error_deg"] < STATED_PHASE_DEG[fs]
    if fs >= 500:
        assert err["max_magnitude_error"] < 0.02  # the requirement


@pytest.mark.parametrize("fs", [400.0, 1000.0, 5000.0])
@pytest.mark.parametrize("name", WHOLE_BODY + ["Wf"])
def test_digital_against_iso8041_table(name, fs):
    f, mag, _ = ANNEX_B[name]
    lo, hi = iso.WEIGHTINGS[name].frequency_range
    keep = (f >= lo * 0.99) & (f <= hi * 1.01)
    sos = iso.design_sos(name, fs)
    dig = np.abs(iso.sos_frequency_response(sos, f[keep], fs))
    # stated digital error plus the table's 0.1 %
    assert_allclose(dig, mag[keep], rtol=STATED_ERROR[fs] + 1e-3, atol=0)


def test_hand_arm_and_motion_sickness_digital():
    assert iso.digital_error("Wh", 5000)["max_magnitude_error"] < 0.006
    assert iso.digital_error("Wh", 10000)["max_magnitude_error"] < 0.0005
    for fs in (10.0, 50.0, 1000.0):
        assert iso.digital_error("Wf", fs)["max_magnitude_error"] < 1e-3


def test_bilinear_is_worse_near_80_hz():
    # why the matched design is the default: bilinear errs by > 2 % at 500 Hz
    assert iso.digital_error("Wk", 500, method="bilinear")["max_magnitude_error"] > 0.02
    assert iso.digital_error("Wk", 5000, method="bilinear")["max_magnitude_error"] < 0.002


@pytest.mark.parametrize("fs", [250.0, 400.0, 1000.0, 4096.0, 20000.0])
def test_digital_filters_are_stable_and_well_scaled(fs):
    for name in WHOLE_BODY + ["Wf"]:
        sos = iso.design_sos(name, fs)
        assert sos.shape == (len(iso.analog_sections(name)), 6)
        assert_allclose(sos[:, 3], 1.0, rtol=0, atol=0)
        poles = np.concatenate([np.roots(r[3:]) for r in sos])
        assert np.all(np.abs(poles) < 1.0)
        # no gain above the band that the analog weighting does not have
        fh = np.linspace(80.0, fs / 2, 200) if name != "Wf" else np.linspace(2.0, fs / 2, 200)
        dig = np.abs(iso.sos_frequency_response(sos, fh, fs))
        assert dig.max() < 1.1 * iso.magnitude(name, fh).max() + 1e-3


def test_bad_sampling_rate_and_name():
    with pytest.raises(ParameterError, match="too low for Wk.*200 Hz"):
        iso.design_sos("Wk", 100.0)
    with pytest.raises(ParameterError, match="positive finite"):
        iso.design_sos("Wk", -1.0)
    with pytest.raises(ParameterError, match="known: Wk, Wd"):
        iso.design_sos("Wx", 1000.0)
    assert iso.get_weighting("wk").name == "Wk"


def test_sos_filter_equals_scipy_sample_and_block_wise():
    rng = np.random.default_rng(1)
    x = rng.normal(size=2000)
    sos = iso.design_sos("Wk", 1000.0)
    ref = signal.sosfilt(sos, x)
    flt = iso.SosFilter(sos)
    y = np.r_[flt.process(x[:700]), [flt.step(v) for v in x[700:1500]], flt.process(x[1500:])]
    assert_allclose(y, ref, rtol=1e-12, atol=1e-14)
    # state layout is scipy's zi
    _, zf = signal.sosfilt(sos, x, zi=np.zeros((sos.shape[0], 2)))
    assert_allclose(flt.state, zf, rtol=1e-12, atol=1e-14)
    flt2 = iso.SosFilter(sos)
    flt2.state = zf
    more = rng.normal(size=50)
    assert_allclose(flt2.process(more), signal.sosfilt(sos, more, zi=zf)[0], rtol=1e-12, atol=1e-14)
    with pytest.raises(ParameterError):
        iso.SosFilter(np.ones((2, 5)))


def test_streaming_accumulator_matches_batch():
    fs = 500.0
    t = np.arange(0, 4.0, 1 / fs)
    x = np.sin(2 * np.pi * 5 * t) + 0.3 * np.sin(2 * np.pi * 13 * t)
    acc = iso.WeightedMetricsAccumulator("Wk", fs)
    acc.push(x[:1000])
    acc.push(x[1000])
    acc.push(x[1001:])
    y = signal.sosfilt(iso.design_sos("Wk", fs), x)
    assert_allclose(acc.aw, np.sqrt(np.mean(y**2)), rtol=1e-12)
    assert_allclose(acc.vdv, (np.sum(y**4) / fs) ** 0.25, rtol=1e-12)
    assert_allclose(acc.peak, np.abs(y).max(), rtol=1e-12)
    assert 0 < acc.running_rms <= acc.mtvv_exponential


def test_one_third_octave_bands_0p5_to_80_hz():
    b = iso.one_third_octave_bands()
    nominal = [0.5, 0.63, 0.8, 1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8, 10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80]
    assert list(b.nominal_hz) == nominal
    assert list(b.index) == list(range(-3, 20))
    assert_allclose(b.center_hz, 10.0 ** (np.arange(-3, 20) / 10), rtol=1e-14)
    assert_allclose(b.upper_hz[:-1], b.lower_hz[1:], rtol=1e-14)  # contiguous
    assert_allclose(b.upper_hz / b.lower_hz, 10**0.1, rtol=1e-14)
    assert_allclose(b.center_hz, np.sqrt(b.lower_hz * b.upper_hz), rtol=1e-14)
    # nominal and exact centres differ by less than 3 % (IEC 61260-1 Annex E)
    assert np.all(np.abs(b.nominal_hz / b.center_hz - 1) < 0.03)
    assert math.isclose(iso.one_third_octave_bands(1, 1).nominal_hz[0], 1.0)
