"""The figures of a run and the seat-to-head transmissibility estimated from
it. Oracles: the H1 estimator recovers known digital filters from one and
two correlated inputs (and a single-input estimate on two-input data is
shown biased, so the two-input form is needed); the local polynomial
estimator recovers them from a short record started in motion, where H1's
leakage is several per cent; the STHT estimated from a
co-simulated ride agrees with the occupant model's frequency response where
the coherence is high; every figure a run lists exists, decodes, and is
known to the output-folder rules."""

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.signal import bilinear, freqz, lfilter

from ridecomfort_analysis.spectral import transmissibility_estimate, transmissibility_lpm
from ridecomfort_core.errors import ParameterError

ROOT = Path(__file__).resolve().parents[1]
FS = 200.0


def _oscillator(fn, zeta):
    """Digital 1-DOF base-excitation transmissibility (bilinear)."""
    wn = 2 * np.pi * fn
    return bilinear([2 * zeta * wn, wn**2], [1, 2 * zeta * wn, wn**2], FS)


def test_h1_recovers_two_paths_from_correlated_inputs():
    rng = np.random.default_rng(5)
    n = int(600 * FS)
    uz = rng.standard_normal(n)
    ux = 0.6 * uz + 0.8 * rng.standard_normal(n)  # correlated with uz, as a pitching body's seat motion
    (bz, az), (bx, ax) = _oscillator(5.0, 0.2), _oscillator(2.0, 0.3)
    y = lfilter(bz, az, uz) + 0.5 * lfilter(bx, ax, ux)
    est = transmissibility_estimate(y, {"z": uz, "x": ux}, FS, segment_s=20.0)
    band = (est["f"] >= 0.5) & (est["f"] <= 30.0)
    _, hz = freqz(bz, az, worN=est["f"][band], fs=FS)
    _, hx = freqz(bx, ax, worN=est["f"][band], fs=FS)
    # noise-free linear system: coherence 1 up to leakage (the response to input before a
    # segment); measured 0.75 % on z, 0.017 absolute (about 3 %) on the weaker x path, 29 segments
    assert est["coherence"][band].min() > 0.99
    assert_allclose(est["H"]["z"][band], hz, rtol=0.01, atol=0)
    assert_allclose(est["H"]["x"][band], 0.5 * hx, rtol=0, atol=0.025)
    # the control: the one-input estimate folds the x path into z (biased by far more than 1 %)
    one = transmissibility_estimate(y, {"z": uz}, FS, segment_s=20.0)
    assert np.max(np.abs(one["H"]["z"][band] / hz - 1)) > 0.1
    assert one["coherence"][band].min() < 0.99


def test_a_silent_input_is_dropped_and_bad_inputs_refused():
    rng = np.random.default_rng(1)
    u = rng.standard_normal(int(400 * FS))
    b, a = _oscillator(4.0, 0.25)
    est = transmissibility_estimate(lfilter(b, a, u), {"z": u, "x": np.zeros_like(u)}, FS, segment_s=20.0)
    assert est["inputs"] == ["z"] and est["dropped"] == ["x"]
    band = (est["f"] >= 0.5) & (est["f"] <= 30.0)
    _, h = freqz(b, a, worN=est["f"][band], fs=FS)
    assert_allclose(est["H"]["z"][band], h, rtol=0.01, atol=0)
    with pytest.raises(ParameterError, match="segment_s = 500"):
        transmissibility_estimate(u, {"z": u}, FS, segment_s=500.0)  # longer than the 400 s record
    with pytest.raises(ParameterError, match="one or two records"):
        transmissibility_estimate(u, {"a": u, "b": u, "c": u}, FS)
    with pytest.raises(ParameterError, match="every input record is zero"):
        transmissibility_estimate(u, {"z": 0 * u}, FS)


def _car_like_record(seed, seconds=60.0):
    """Two paths from inputs like a car's seat point (a weak fore-aft input,
    5 % of the vertical and mostly coherent with it), noise free, recorded
    from 20 s after rest (the record starts in motion): output, inputs and
    the two digital filters."""
    rng = np.random.default_rng(seed)
    n = int((20.0 + seconds) * FS)
    uz = rng.standard_normal(n)
    ux = 0.05 * (0.8 * uz + 0.6 * rng.standard_normal(n))
    (bz, az), (bx, ax) = _oscillator(2.25, 0.25), _oscillator(4.0, 0.3)
    y = lfilter(bz, az, uz) + 1.5 * lfilter(bx, ax, ux)
    k = slice(int(20.0 * FS), None)
    return y[k], {"z": uz[k], "x": ux[k]}, (bz, az), (bx, ax)


@pytest.mark.parametrize("seed", [0, 2])
def test_lpm_recovers_two_paths_where_h1_leaks(seed):
    """60 s of a noise-free two-input record: the local polynomial estimate
    is the filters' response within 0.5 % (z; measured 0.10-0.17 % over five
    seeds) and 0.15 absolute on the weak x path (peak 3.0); Welch H1 on the
    same record (8 s segments) is off by 5-12 % on z at single frequencies:
    leakage, amplified by the coherent inputs."""
    y, u, (bz, az), (bx, ax) = _car_like_record(seed)
    est = transmissibility_lpm(y, u, FS, f_max=20.0)
    assert est["inputs"] == ["z", "x"] and est["half_width"] == 6 and est["order"] == 2
    assert est["resolution_hz"] == pytest.approx(1 / 60.0) and est["f"][-1] <= 20.0
    band = (est["f"] >= 1.0) & (est["f"] <= 10.0)
    _, hz = freqz(bz, az, worN=est["f"][band], fs=FS)
    _, hx = freqz(bx, ax, worN=est["f"][band], fs=FS)
    assert_allclose(est["H"]["z"][band], hz, rtol=0.005, atol=0)
    assert_allclose(est["H"]["x"][band], 1.5 * hx, rtol=0, atol=0.15)
    assert est["coherence"][band].min() > 0.999
    h1 = transmissibility_estimate(y, u, FS, segment_s=8.0)
    b1 = (h1["f"] >= 1.0) & (h1["f"] <= 10.0)
    _, hz1 = freqz(bz, az, worN=h1["f"][b1], fs=FS)
    assert np.max(np.abs(np.abs(h1["H"]["z"][b1]) / np.abs(hz1) - 1)) > 0.03  # the control


def test_lpm_coherence_sees_output_noise_and_bad_settings_are_refused():
    """Output noise of the output's own power: the coherence is about 1/2
    (the share of the output the inputs explain); and the settings a fit
    cannot have are refused, naming what would do."""
    y, u, _, _ = _car_like_record(1)
    rng = np.random.default_rng(9)
    noisy = y + np.std(y) * rng.standard_normal(y.size)
    coh = transmissibility_lpm(noisy, u, FS, f_max=20.0)["coherence"]
    assert 0.4 < np.median(coh) < 0.6
    with pytest.raises(ParameterError, match="half_width = 4 gives 9 bins .* at least 5"):
        transmissibility_lpm(y, u, FS, half_width=4)  # 9 coefficients for order 2 and two inputs
    with pytest.raises(ParameterError, match="order must be 0 to 4"):
        transmissibility_lpm(y, u, FS, order=5)
    with pytest.raises(ParameterError, match="too few for fits of 13 bins below 0.1 Hz"):
        transmissibility_lpm(y, u, FS, f_max=0.1)
    with pytest.raises(ParameterError, match="one or two records"):
        transmissibility_lpm(y, {"a": y, "b": y, "c": y}, FS)


@pytest.mark.fmu
def test_run_stht_matches_the_model_and_figures_decode(tmp_path, built_fmus):
    from PIL import Image

    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import OUTPUT_FILES, PLOT_FILES
    from orchestrator.apps.run import run as run_scenario
    from ridecomfort_analysis.outputs import MARKER

    path = ROOT / "scenarios" / "class_c_72kmh_quarter_car.toml"
    with open(path, "rb") as fh:
        d = copy.deepcopy(tomllib.load(fh))
    d["experiment"]["stop"] = 20.0  # 18 s after the discarded 2 s: above STHT_MIN_RECORD_S
    sc = scn.parse(d, path)
    res, summary = run_scenario(sc, tmp_path, progress=False, echo=False)
    assert res.complete, res.error
    seatless = [n for n in PLOT_FILES if n != "seat_transmissibility.png"]  # no seat FMU here
    assert summary["plots"] == seatless and set(PLOT_FILES) <= set(OUTPUT_FILES)
    marker = json.loads((tmp_path / MARKER).read_text())
    for name in seatless:
        with Image.open(tmp_path / name) as im:
            im.load()  # decodes the whole image
            assert im.format == "PNG" and im.size[0] > 500 and im.size[1] > 300
        assert marker["files"][name]  # the folder rules know it (its SHA-256 is recorded)
    assert json.loads((tmp_path / "summary.json").read_text())["plots"] == seatless

    from orchestrator.apps.run import STHT_BAND_HZ, run_transmissibility

    s = run_transmissibility(sc, res)
    est, model = s["estimate"], s["model_at_estimate"]
    f = est["f"]
    good = (f >= STHT_BAND_HZ[0]) & (f <= STHT_BAND_HZ[1]) & (est["coherence"] >= 0.9)
    assert good.sum() >= 100  # nearly the whole 0.5-20 Hz band (a linear chain: coherence ~1)
    H = est["H"]["z"][good]
    # magnitude within 1 %: the local polynomial estimate has no leakage (measured: 0.36 % largest,
    # at 7.8 Hz, median 0.32 %; the Welch H1 estimate the check used before flattened the resonance
    # peak by about 1.5 %)
    assert_allclose(np.abs(H), np.abs(model[good]), rtol=0.01, atol=0)
    # phase: the record's head leads its seat by about one communication step h (measured
    # 0.98 ms at h = 1 ms), a lead of 360 f h deg; allowed up to 1.2 h plus 1 deg
    dphi = np.rad2deg(np.angle(H / model[good]))
    h = sc.step
    assert np.all(np.abs(dphi) <= 360.0 * f[good] * 1.2 * h + 1.0), dphi
    assert summary["transmissibility"]["frequencies_compared"] == int(good.sum())
