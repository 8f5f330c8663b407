"""``python -m orchestrator iso2631``: results on synthetic CSV records and a
clear one-line error for every kind of bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from orchestrator.cli.main import main
from ridecomfort_core import iso2631 as core

ROOT = Path(__file__).resolve().parents[1]
G = 9.80665


def _write(path, columns: dict, header_comment="# synthetic record written by the test\n", fmt="%.9g", delim=","):
    names = list(columns)
    M = np.column_stack([columns[n] for n in names])
    with open(path, "w") as fh:
        fh.write(header_comment)
        fh.write(delim.join(names) + "\n")
        np.savetxt(fh, M, delimiter=delim, fmt=fmt)
    return path


@pytest.fixture
def record(tmp_path):
    """20 s at 1 kHz: az = 0.8 sin(2 pi 5 t) [m/s2], ax = 0.3 sin(2 pi 2 t), az_g = az / g."""
    fs = 1000.0
    t = np.arange(int(20 * fs)) / fs
    az = 0.8 * np.sin(2 * np.pi * 5 * t)
    ax = 0.3 * np.sin(2 * np.pi * 2 * t)
    return _write(tmp_path / "rec.csv", {"time": t, "az": az, "ax": ax, "az_g": az / G, "label_free": t * 0})


def _run(capsys, *argv):
    code = main(["iso2631", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def _error(capsys, *argv):
    code, out, err = _run(capsys, *argv)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err  # one line, no traceback
    return lines[0]


def test_json_single_column(capsys, record):
    code, out, _ = _run(capsys, record, "--column", "az", "--json")
    assert code == 0
    r = json.loads(out)
    for key in ("weighting", "aw", "vdv", "mtvv", "peak", "crest_factor", "comfort", "health", "one_third_octave"):
        assert key in r
    assert r["weighting"] == "Wk" and r["axis"] == "z"
    assert len(r["one_third_octave"]["center_hz"]) == len(r["one_third_octave"]["rms"]) == 23
    # 20 s from rest: the 0.4 Hz high-pass transient costs < 0.5 %
    assert_allclose(r["aw"], 0.8 * core.magnitude("Wk", 5.0)[0] / math.sqrt(2), rtol=5e-3)
    assert "fatigue-decreased proficiency" in r["fdp_1985"]["label"]


def test_units_g_converts_with_standard_gravity(capsys, record):
    _, out_si, _ = _run(capsys, record, "--column", "az", "--json")
    _, out_g, _ = _run(capsys, record, "--column", "az_g", "--units", "g", "--json")
    a, b = json.loads(out_si), json.loads(out_g)
    # az_g is written with 9 significant figures
    assert_allclose(b["aw"], a["aw"], rtol=1e-7)
    assert_allclose(b["vdv"], a["vdv"], rtol=1e-7)


def test_fs_instead_of_time_column(capsys, tmp_path):
    t = np.arange(5000) / 500.0
    p = _write(tmp_path / "nt.csv", {"acc": np.sin(2 * np.pi * 4 * t)})
    code, out, _ = _run(capsys, p, "--column", "acc", "--fs", 500, "--json")
    assert code == 0 and json.loads(out)["fs_hz"] == 500.0


def test_several_columns_are_combined(capsys, record):
    code, out, _ = _run(capsys, record, "--column", "az", "--column", "ax", "--location", "seat", "--json")
    assert code == 0
    r = json.loads(out)
    assert set(r["columns"]) == {"az", "ax"}
    assert r["columns"]["ax"]["weighting"] == "Wd" and r["columns"]["ax"]["axis"] == "x"
    awz, awx = r["columns"]["az"]["aw"], r["columns"]["ax"]["aw"]
    assert_allclose(r["combined"]["a_v_comfort"], math.hypot(awz, awx), rtol=1e-12)
    assert_allclose(r["combined"]["health"]["a_v_health"], math.hypot(awz, 1.4 * awx), rtol=1e-12)


def test_text_output(capsys, record):
    code, out, _ = _run(capsys, record, "--column", "az", "--exposure-hours", "4", "--location", "seat")
    assert code == 0
    assert "a_w" in out and "Eq. (B.1)" in out and "Directive 2002/44/EC" in out
    assert "NOT verified" in out  # the old curves are labelled as their header asks


def test_plot_is_written_atomically(capsys, record, tmp_path):
    png = tmp_path / "out" / "fig.png"
    png.parent.mkdir()
    code, _, _ = _run(capsys, record, "--column", "az", "--column", "ax", "--plot", png)
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in png.parent.iterdir()] == ["fig.png"]  # no temporary left behind


def test_error_missing_column_lists_available(capsys, record):
    line = _error(capsys, record, "--column", "accz")
    assert "no column 'accz'" in line and "available columns: time, az, ax, az_g, label_free" in line


def test_error_missing_time_column(capsys, tmp_path):
    p = _write(tmp_path / "nt.csv", {"acc": np.zeros(2000)})
    line = _error(capsys, p, "--column", "acc")
    assert "no time column 'time'" in line and "--fs" in line and "acc" in line


def test_error_decreasing_time(capsys, tmp_path):
    t = np.arange(3000) / 1000.0
    t[1500:1502] = t[1500:1502][::-1]
    p = _write(tmp_path / "dec.csv", {"time": t, "az": np.zeros_like(t)})
    assert "not increasing" in _error(capsys, p, "--column", "az")


def test_error_non_uniform_time(capsys, tmp_path):
    t = np.arange(3000) / 1000.0
    t[2000:] += 0.0004
    p = _write(tmp_path / "nu.csv", {"time": t, "az": np.zeros_like(t)})
    assert "not uniformly sampled" in _error(capsys, p, "--column", "az")


def test_error_nan(capsys, tmp_path):
    t = np.arange(3000) / 1000.0
    a = np.sin(t)
    a[1234] = np.nan
    p = _write(tmp_path / "nan.csv", {"time": t, "az": a})
    line = _error(capsys, p, "--column", "az")
    assert "NaN" in line and "data row 1235" in line
    # an empty field is a missing value too
    q = tmp_path / "empty.csv"
    q.write_text("time,az\n0,0\n0.001,\n" + "".join(f"{k / 1000},0\n" for k in range(2, 2000)))
    assert "data row 2" in _error(capsys, q, "--column", "az")
    r = tmp_path / "text.csv"
    r.write_text("time,az\n0,0\n0.001,abc\n")
    assert "'abc' is not a number" in _error(capsys, r, "--column", "az")


def test_error_shorter_than_the_window(capsys, tmp_path):
    t = np.arange(800) / 1000.0
    p = _write(tmp_path / "short.csv", {"time": t, "az": np.sin(t)})
    line = _error(capsys, p, "--column", "az")
    assert "0.8 s long" in line and "1 s" in line


def test_error_sampling_too_slow(capsys, tmp_path):
    t = np.arange(2000) / 100.0
    p = _write(tmp_path / "slow.csv", {"time": t, "az": np.sin(t)})
    line = _error(capsys, p, "--column", "az")
    assert "100 Hz is too low for Wk" in line and "200 Hz" in line
    # Wf (motion sickness) is fine at 100 Hz
    code, _, _ = _run(capsys, p, "--column", "az", "--weighting", "Wf", "--json")
    assert code == 0


def test_error_argument_mismatches(capsys, record, tmp_path):
    assert "once per column" in _error(capsys, record, "--column", "az", "--column", "ax", "--axis", "z")
    assert "unknown frequency weighting 'Wq'" in _error(capsys, record, "--column", "az", "--weighting", "Wq")
    assert "not one of" in _error(capsys, record, "--column", "az", "--axis", "w")
    assert "does not exist" in _error(capsys, tmp_path / "nope.csv", "--column", "az")
    assert "rotational" in _error(capsys, record, "--column", "az", "--axis", "rx", "--units", "g")
    assert "must end in .png" in _error(capsys, record, "--column", "az", "--plot", tmp_path / "f.txt")
    assert "positive" in _error(capsys, record, "--column", "az", "--exposure-hours", "-1")


def test_module_entry_point(record):
    """The documented command line, in a fresh interpreter."""
    p = subprocess.run(
        [sys.executable, "-m", "orchestrator", "iso2631", str(record), "--column", "az", "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["weighting"] == "Wk"


@pytest.fixture
def results_csv(tmp_path):
    """A record named as ``run`` names results.csv columns: ``<instance>.<variable>``."""
    fs = 500.0
    t = np.arange(int(12 * fs)) / fs
    z = 0.8 * np.sin(2 * np.pi * 5 * t)
    cols = {"time": t, "occupant.head_az": 1.7 * z, "occupant.head_ax": 0.2 * z, "vehicle.seat_az": z}
    cols |= {"vehicle.seat_az_1": z, "sensor": z}
    return _write(tmp_path / "results.csv", cols)


def test_results_csv_segment_gets_no_health_verdict(capsys, results_csv):
    """occupant.head_az is the head (a body segment), not the seat surface:
    no Annex B zone and no Directive A(8), in JSON and in text."""
    code, out, _ = _run(capsys, results_csv, "--column", "occupant.head_az", "--json")
    assert code == 0
    r = json.loads(out)
    assert r["location"] == "body segment" and r["health"] is None and r["k_health"] is None
    assert "not a measuring point" in r["health_note"]
    code, out, _ = _run(capsys, results_csv, "--column", "occupant.head_az")
    assert code == 0
    assert "A(8) =" not in out and "health (Annex B" not in out and "Eq. (B.1)" not in out
    assert "health: none (body segment" in out
    # two axes of the head combine, still without a health verdict
    code, out, _ = _run(capsys, results_csv, "--column", "occupant.head_az", "--column", "occupant.head_ax", "--json")
    assert code == 0 and json.loads(out)["combined"]["health"] is None


@pytest.mark.parametrize("column", ["vehicle.seat_az", "vehicle.seat_az_1"])
def test_results_csv_seat_point_is_the_seat_surface(capsys, results_csv, column):
    code, out, _ = _run(capsys, results_csv, "--column", column, "--json")
    r = json.loads(out)
    assert code == 0 and r["location"] == "seat surface" and r["health"]["directive_2002_44_ec"]["A8"] > 0


def test_a_column_of_unknown_place_gets_no_health_verdict_unless_told(capsys, results_csv):
    code, out, _ = _run(capsys, results_csv, "--column", "sensor", "--json")
    r = json.loads(out)
    assert code == 0 and r["location"] == "unknown place" and r["health"] is None
    assert "--location seat" in r["health_note"] and r["comfort"]  # comfort is still given
    code, out, _ = _run(capsys, results_csv, "--column", "sensor", "--location", "seat", "--json")
    assert code == 0 and json.loads(out)["health"] is not None
    # two columns at different places are not combined as axes of one point
    line = _error(capsys, results_csv, "--column", "occupant.head_ax", "--column", "vehicle.seat_az")
    assert "different places" in line and "occupant.head_ax: body segment" in line
