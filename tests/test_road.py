"""Road inputs: ISO 8608 spectra and profiles, time-signal modes, bump,
measured profiles, the scalar and vector evaluation paths."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_core import road as rd
from ridecomfort_core.errors import ParameterError

DATA = Path(__file__).resolve().parents[1] / "ridecomfort_analysis" / "data"


def _reference_classes():
    with open(DATA / "iso8608_road_classes.csv", newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    header, body = rows[0], rows[1:]
    return [dict(zip(header, r)) for r in body]


# --- ISO 8608 constants and closed forms --------------------------------------------


def test_class_values_match_reference_csv_and_are_geometric_means():
    rows = _reference_classes()
    assert [r["class"] for r in rows] == list(rd.ISO8608_CLASS_GD_N0)
    for r in rows:
        c = r["class"]
        assert_allclose(rd.ISO8608_CLASS_GD_N0[c], float(r["Gd_n0_geomean_1e-6_m3"]) * 1e-6, rtol=1e-12)
        lo, hi = rd.ISO8608_CLASS_LIMITS[c]
        if lo is not None and hi is not None:
            # class value = geometric mean of its limits (not the upper limit)
            assert_allclose(rd.ISO8608_CLASS_GD_N0[c], math.sqrt(lo * hi), rtol=1e-12)
        # Gd at Omega0 = 1 rad/m is Gd(n0) / (2 pi) * (n0 / (1/(2 pi)))^2, CSV last column (4 digits)
        g_omega = rd.ISO8608_CLASS_GD_N0[c] * (rd.ISO8608_N0 * 2 * math.pi) ** 2 / (2 * math.pi)
        assert_allclose(g_omega, float(r["Gd_Omega0_geomean_1e-6_m3"]) * 1e-6, rtol=2e-3)


@pytest.mark.parametrize("cls, rms_mm, digit", [("A", 3.81, 0.01), ("B", 7.61, 0.01), ("C", 15.2, 0.1)])
def test_class_rms_matches_reference_header(cls, rms_mm, digit):
    # CSV header: expected r.m.s. over 0.011-2.83 cycles/m, rounded to 3 digits:
    # agree to half a unit of the last digit given
    assert_allclose(rd.iso8608_rms(cls) * 1e3, rms_mm, atol=0.5 * digit + 1e-9)


def test_band_variance_closed_form_matches_quadrature():
    n = np.geomspace(0.05, 0.4, 200001)
    g = rd.iso8608_psd(n, "D")
    quad = np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(n))
    assert_allclose(rd.iso8608_band_variance(0.05, 0.4, "D"), quad, rtol=1e-8)


def test_octave_bands_tile_the_range():
    bands = rd.octave_bands(0.011, 2.83)
    assert bands[0][0] == 0.011 and bands[-1][1] == 2.83
    for (a, b), (c, _) in itertools.pairwise(bands):
        assert b == c
    for lo, hi in bands:
        assert 1.4 < hi / lo < 2.9  # octaves, the last possibly widened by a short fragment


def test_bad_class_is_named():
    with pytest.raises(ParameterError, match=r"'Z'.*A, B, C, D, E, F, G, H"):
        rd.iso8608_gd_n0("Z")
    with pytest.raises(ParameterError, match="dx"):
        rd.iso8608_profile("C", dx=0.2)
    with pytest.raises(ParameterError, match="seed"):
        rd.iso8608_profile("C", seed=-1)
    with pytest.raises(ParameterError, match="shorter length"):
        rd.iso8608_profile("C", length=1e6)


# --- generated ISO 8608 profile ----------------------------------------------------------


def _one_period_through_road(road, speed):
    """Sample the left track of a road over exactly one period through the
    public RoadInput API (front-left wheel, positions x = v t). The grid is
    offset by 0.37 knot spacings, so every sample is an interpolated value,
    not a knot of the generator."""
    prof = road.left
    x = (np.arange(round(prof.period / prof.dx)) + 0.37) * prof.dx
    Z, _ = road.evaluate(x / speed)
    return x, Z


@pytest.mark.parametrize("cls, seed", [("C", 0), ("C", 7), ("A", 3), ("E", 11)])
def test_profile_periodogram_matches_gd_in_every_octave(cls, seed):
    speed = 20.0
    road = rd.iso8608_road(cls, speed=speed, seed=seed)
    x, Z = _one_period_through_road(road, speed)
    dx = x[1] - x[0]
    for col in (0, 1):  # left and right tracks
        z = Z[:, col]
        N = z.size
        X = np.fft.rfft(z)
        dn = 1.0 / (N * dx)
        psd = 2.0 * np.abs(X) ** 2 / N**2 / dn  # one-sided periodogram [m^3]
        n = np.arange(X.size) * dn
        for lo, hi in rd.octave_bands(rd.ISO8608_DEFAULT_N_MIN, rd.ISO8608_DEFAULT_N_MAX):
            sel = (n >= lo) & (n < hi)
            measured = psd[sel].sum() * dn
            expected = rd.iso8608_band_variance(lo, hi, cls)
            assert_allclose(measured, expected, rtol=0.10, err_msg=f"band {lo:.3f}-{hi:.3f} c/m")
        # r.m.s. over a period: the class value over the generated range
        assert_allclose(np.sqrt(np.mean(z**2)), rd.iso8608_rms(cls), rtol=0.01)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_profile_welch_matches_gd_in_every_octave(seed):
    from scipy.signal import welch

    road = rd.iso8608_road("C", speed=20.0, seed=seed, length=6000.0)
    prof = road.left
    x = np.arange(0.0, 6000.0, prof.dx) + 0.37 * prof.dx  # between knots
    z, _ = prof.evaluate(x)
    n, psd = welch(z, fs=1.0 / prof.dx, nperseg=2**15)  # 1638 m segments, Hann, 50 % overlap
    dn = n[1] - n[0]
    for lo, hi in rd.octave_bands(0.011, 2.83):
        sel = (n >= lo) & (n < hi)
        assert_allclose(
            psd[sel].sum() * dn, rd.iso8608_band_variance(lo, hi, "C"), rtol=0.10, err_msg=f"band {lo:.3f}-{hi:.3f} c/m"
        )


def test_class_c_rms_is_15_2_mm():
    road = rd.iso8608_road("C", speed=20.0, seed=5)
    _, Z = _one_period_through_road(road, 20.0)
    assert_allclose(np.sqrt(np.mean(Z[:, :2] ** 2, axis=0)) * 1e3, [15.2, 15.2], atol=0.1)


def test_seed_determinism_and_track_independence():
    a = rd.iso8608_road("C", seed=42)
    b = rd.iso8608_road("C", seed=42)
    c = rd.iso8608_road("C", seed=43)
    t = np.linspace(0.0, 30.0, 3001)
    assert np.array_equal(a.evaluate(t)[0], b.evaluate(t)[0])
    assert not np.allclose(a.evaluate(t)[0], c.evaluate(t)[0])
    # left and right: independent phases; correlation of the short-wave part
    # (n > 0.5 c/m, thousands of lines) must be near zero
    zl, zr = a.left.z[:-1], a.right.z[:-1]
    n = np.fft.rfftfreq(zl.size, a.left.dx)
    hp = lambda z: np.fft.irfft(np.where(n > 0.5, np.fft.rfft(z), 0.0), n=z.size)
    rho = np.corrcoef(hp(zl), hp(zr))[0, 1]
    assert abs(rho) < 0.05


# --- wheel geometry, rates, scalar vs vector path ----------------------------------------------


def _all_roads():
    x = np.linspace(0.0, 50.0, 101)
    rng = np.random.default_rng(0)
    return {
        "harmonic": rd.harmonic_road(0.025, 5.0, rear_delayed=True, speed=10.0, wheelbase=2.885, right_phase=90.0),
        "sweep_lin": rd.sweep_road(0.01, 0.5, 20.0, 10.0, law="linear", rear_delayed=True, speed=10.0, wheelbase=2.885),
        "sweep_log": rd.sweep_road(0.01, 0.5, 20.0, 10.0, law="log"),
        "iso": rd.iso8608_road("C", speed=20.0, seed=3),
        "iso_faded": rd.iso8608_road("C", speed=20.0, seed=3, fade_in=30.0),
        "bump": rd.bump_road(0.08, 0.5, 5.0, speed=5.0),
        "measured_lin": rd.measured_road(x, rng.normal(0, 0.01, x.size), rng.normal(0, 0.01, x.size), speed=10.0),
        "measured_cubic": rd.measured_road(x, rng.normal(0, 0.01, x.size), speed=10.0, interpolation="cubic"),
    }


@pytest.mark.parametrize("name", list(_all_roads()))
def test_rate_is_time_derivative_of_elevation(name):
    road = _all_roads()[name]
    t = np.linspace(0.013, 9.7, 2001)
    h = 1e-7
    _, V = road.evaluate(t)
    Zp, _ = road.evaluate(t + h)
    Zm, _ = road.evaluate(t - h)
    fd = (Zp - Zm) / (2 * h)
    # kinks (bump ends, linear knots, sweep start) make a few samples differ; they
    # are measure-zero: require agreement at all but 1 % of the samples
    ok = np.abs(fd - V) <= 1e-5 * max(1.0, np.abs(V).max())
    assert ok.mean() > 0.99, f"{name}: rate differs from d/dt elevation at {np.count_nonzero(~ok)} samples"


@pytest.mark.parametrize("name", list(_all_roads()))
def test_scalar_path_equals_vector_path(name):
    road = _all_roads()[name]
    t = np.linspace(-0.5, 12.0, 777)
    Z, V = road.evaluate(t)
    S = np.array([road.values(float(tt)) for tt in t])
    assert_allclose(S[:, :4], Z, rtol=1e-12, atol=1e-15)
    assert_allclose(S[:, 4:], V, rtol=1e-12, atol=1e-13)
    assert all(type(v) is float for v in road.values(1.234))


@pytest.mark.parametrize("name", ["iso", "iso_faded", "bump", "measured_lin", "harmonic", "sweep_lin"])
def test_rear_is_front_delayed_by_wheelbase_over_speed(name):
    road = _all_roads()[name]
    tau = 2.885 / 10.0 if name in ("harmonic", "sweep_lin", "measured_lin") else 2.885 / road.speed
    assert_allclose(road.rear_delay, tau, rtol=1e-15)
    # times at which no wheel sits on a knot of the measured profile (0.5 m grid),
    # where the rate of a linear profile is one-sided
    t = np.linspace(1.0, 9.0, 501) + 0.0123
    Zr, Vr = road.evaluate(t)
    Zf, Vf = road.evaluate(t - tau)
    assert_allclose(Zr[:, 2:], Zf[:, :2], atol=1e-12)
    assert_allclose(Vr[:, 2:], Vf[:, :2], atol=1e-10)


def test_harmonic_closed_form():
    road = rd.harmonic_road(0.025, 5.0)
    t = np.linspace(0, 1, 101)
    Z, V = road.evaluate(t)
    for j in range(4):
        assert_allclose(Z[:, j], 0.025 * np.sin(2 * np.pi * 5 * t), atol=1e-15)
        assert_allclose(V[:, j], 0.025 * 2 * np.pi * 5 * np.cos(2 * np.pi * 5 * t), atol=1e-13)
    anti = rd.harmonic_road(0.01, 2.0, right_phase=180.0)
    Z, _ = anti.evaluate(t)
    assert_allclose(Z[:, 1], -Z[:, 0], atol=1e-15)


@pytest.mark.parametrize("law", ["linear", "log"])
def test_sweep_instantaneous_frequency(law):
    road = rd.sweep_road(0.01, 1.0, 16.0, 8.0, law=law)
    # zero crossings of z: local frequency = 1 / (2 * gap between crossings)
    t = np.linspace(0.0, 8.0, 800001)
    z = road.evaluate(t)[0][:, 0]
    cross = t[:-1][np.sign(z[:-1]) != np.sign(z[1:])]
    mid = 0.5 * (cross[1:] + cross[:-1])
    f_est = 0.5 / np.diff(cross)
    if law == "linear":
        f_true = 1.0 + 15.0 * mid / 8.0
    else:
        f_true = 1.0 * 16.0 ** (mid / 8.0)
    assert_allclose(f_est[2:], f_true[2:], rtol=2e-3)
    assert road.evaluate([-1.0])[0][0, 0] == 0.0
    # continues at f1 with continuous phase after the sweep
    za = road.evaluate([8.0 - 1e-9, 8.0 + 1e-9])[0][:, 0]
    assert abs(za[1] - za[0]) < 1e-8


def test_bump_shape():
    road = rd.bump_road(height=0.1, length=0.6, position=3.0, speed=2.0, wheelbase=2.5)
    # front axle over the bump centre at t = 3.3 / 2
    Z, V = road.evaluate([3.3 / 2.0, 0.0, 10.0])
    assert_allclose(Z[0, :2], 0.1, rtol=1e-12)
    assert_allclose(V[0, :2], 0.0, atol=1e-12)
    assert_allclose(Z[1:], 0.0)
    left_only = rd.bump_road(0.1, 0.6, 3.0, speed=2.0, tracks="left")
    Z, _ = left_only.evaluate([3.3 / 2.0])
    assert Z[0, 0] > 0 and Z[0, 1] == 0.0


def test_measured_profile_passes_through_data_and_holds_ends():
    x = np.array([0.0, 1.0, 2.5, 4.0])
    zl = np.array([0.0, 0.01, -0.02, 0.005])
    road = rd.measured_road(x, zl, -zl, speed=1.0, wheelbase=2.0, start_position=0.0)
    Z, V = road.evaluate(x)  # front axle at the knots
    assert_allclose(Z[:, 0], zl, atol=1e-15)
    assert_allclose(Z[:, 1], -zl, atol=1e-15)
    Z, V = road.evaluate([10.0])
    assert_allclose(Z[0, :2], [0.005, -0.005])
    assert_allclose(V[0], 0.0)
    # linear: rate = speed * segment slope
    Z, V = road.evaluate([0.5])
    assert_allclose(V[0, 0], 0.01, rtol=1e-12)


@pytest.mark.parametrize(
    "x, z, match",
    [
        ([0.0, 1.0, 1.0, 2.0], [0, 0, 0, 0], r"strictly increasing; x\[2\]"),
        ([0.0, 2.0, 1.0], [0, 0, 0], "strictly increasing"),
        ([0.0, np.nan, 2.0], [0, 0, 0], "distance is not finite at index 1"),
        ([0.0, 1.0, 2.0], [0, np.inf, 0], "elevation is not finite at index 1"),
        ([0.0, 1.0, 2.0], [0, 0], "3 points but elevation has 2"),
        ([0.0], [0.0], "at least 2 points"),
    ],
)
def test_measured_profile_validation(x, z, match):
    with pytest.raises(ParameterError, match=match):
        rd.measured_road(x, z)


def test_road_from_settings():
    r = rd.road_from_settings("iso8608", road_class="B", speed=15.0, seed=2)
    assert r.mode == "iso8608"
    with pytest.raises(ParameterError, match=r"mode 'gravel' unknown; valid: harmonic, sweep, iso8608"):
        rd.road_from_settings("gravel")
    with pytest.raises(ParameterError, match=r"unknown setting\(s\) colour"):
        rd.road_from_settings("harmonic", colour="red")
    with pytest.raises(ParameterError, match="frequency must be > 0"):
        rd.road_from_settings("harmonic", frequency=0.0)
    with pytest.raises(ParameterError, match="speed"):
        rd.road_from_settings("harmonic", rear_delayed=True, wheelbase=2.8)


# --- measured-profile files -------------------------------------------------------------


def test_parse_profile_text_with_header_comments_and_units():
    text = "# measured on a test track\ndistance [m],right_m,left [m]\n0,0.0,0.001\n0.5,0.002,0.003\n# gap\n1.0,0.001,-0.001\n"
    x, left, right = rd.parse_profile_text(text, "track.csv")
    assert_allclose(x, [0.0, 0.5, 1.0])
    assert_allclose(left, [0.001, 0.003, -0.001])
    assert_allclose(right, [0.0, 0.002, 0.001])
    x, left, right = rd.parse_profile_text("0 0.1\n1 0.2\n2 0.3\n")
    assert right is left


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "no data rows"),
        ("distance,height\n0,1\n1,2\n", r"line 1: header .* lacks left"),
        ("distance,left\n0,0.1\n1,abc\n", r"line 3: left value 'abc' is not a number"),
        ("distance,left\n0,0.1\n1\n", r"line 3: 1 values, expected 2"),
        ("distance,left\n0,0.1\n0,0.2\n", "strictly increasing"),
        ("0,0.1\n1,nan\n", "elevation is not finite at index 1"),
        ("0,1,2,3\n1,2,3,4\n", "4 columns without a header"),
    ],
)
def test_parse_profile_text_errors(text, match):
    with pytest.raises(ParameterError, match=match):
        rd.parse_profile_text(text, "bad.csv")


def test_measured_road_from_csv(tmp_path):
    from ridecomfort_analysis.roads import measured_road_from_csv

    p = tmp_path / "profile.csv"
    x = np.arange(0.0, 20.0, 0.25)
    z = 0.01 * np.sin(2 * np.pi * x / 5.0)
    p.write_text("distance,left\n" + "".join(f"{a},{float(b)!r}\n" for a, b in zip(x, z)))
    road = measured_road_from_csv(p, speed=5.0, wheelbase=2.0, start_position=2.0)
    Z, _ = road.evaluate([0.0, 1.0])
    assert_allclose(Z[:, 0], [z[8], z[28]], atol=1e-15)  # front at 2 m and 7 m
    assert_allclose(Z[:, 2], [z[0], z[20]], atol=1e-15)  # rear 2 m behind
    with pytest.raises(ParameterError, match="does not exist"):
        measured_road_from_csv(tmp_path / "missing.csv")


def test_fade_in_starts_every_wheel_at_zero_and_reaches_full_profile():
    full = rd.iso8608_road("C", speed=20.0, seed=3)
    faded = rd.iso8608_road("C", speed=20.0, seed=3, fade_in=30.0)
    Z, V = faded.evaluate([0.0])
    assert_allclose(Z, 0.0, atol=0.0)
    assert_allclose(V, 0.0, atol=0.0)
    t = np.linspace((30.0 + 2.885) / 20.0, 10.0, 50)  # all wheels past the fade
    for a, b in zip(faded.evaluate(t), full.evaluate(t)):
        assert_allclose(a, b, rtol=0, atol=1e-15)
