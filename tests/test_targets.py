"""Target files: the shipped synthetic target loads; malformed files get a
clear error naming what is wrong."""

import numpy as np
import pytest

from orchestrator.cli.main import main
from ridecomfort_analysis.targets import DEFAULT_TARGET, TargetError, load_target

HEADER = "frequency_hz,stht_magnitude,stht_phase_deg,apparent_mass_kg,apparent_mass_phase_deg"
ROWS = ["1.0,1.05,-2.0,60.0,-1.5", "2.0,1.20,-8.0,66.0,-6.0", "4.0,1.70,-30.0,85.0,-25.0", "6.0,1.40,-75.0,70.0,-65.0"]


def _write(tmp_path, lines, name="t.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_shipped_target_is_flagged_synthetic():
    t = load_target()
    assert t.name == DEFAULT_TARGET.name
    assert t.synthetic and "SYNTHETIC" in t.label
    assert t.responses == ("stht", "apparent_mass")
    # the header's 0.5-20 Hz grid at 0.25 Hz
    assert len(t.frequency_hz) == 79
    assert t.frequency_hz[0] == 0.5 and t.frequency_hz[-1] == 20.0
    assert "Boileau" in t.provenance


def test_valid_user_file_and_complex(tmp_path):
    t = load_target(_write(tmp_path, ["# measured on a rig", HEADER] + ROWS))
    assert not t.synthetic and t.label == "t.csv"
    z = t.complex("stht")
    np.testing.assert_allclose(abs(z), [1.05, 1.2, 1.7, 1.4], rtol=1e-15)
    np.testing.assert_allclose(np.angle(z, deg=True), [-2.0, -8.0, -30.0, -75.0], rtol=1e-12)


def test_either_response_may_be_absent(tmp_path):
    am_only = [",".join(r.split(",")[i] for i in (0, 3, 4)) for r in ROWS]
    t = load_target(_write(tmp_path, ["frequency_hz,apparent_mass_kg,apparent_mass_phase_deg"] + am_only))
    assert t.responses == ("apparent_mass",)
    st_only = [",".join(r.split(",")[:3]) for r in ROWS]
    t = load_target(_write(tmp_path, ["frequency_hz,stht_magnitude,stht_phase_deg"] + st_only, "s.csv"))
    assert t.responses == ("stht",)


@pytest.mark.parametrize(
    "header, rows, message",
    [
        (
            "frequency_hz,stht_magnitude,apparent_mass_kg,apparent_mass_phase_deg",
            [",".join(r.split(",")[i] for i in (0, 1, 3, 4)) for r in ROWS],
            r"missing column 'stht_phase_deg'",
        ),
        (
            "stht_magnitude,stht_phase_deg",
            [",".join(r.split(",")[1:3]) for r in ROWS],
            r"missing column 'frequency_hz'",
        ),
        ("frequency_hz", [r.split(",")[0] for r in ROWS], "no response columns"),
        (HEADER + ",colour", [r + ",red" for r in ROWS], r"unknown column\(s\) \['colour'\]"),
        (HEADER, ROWS[:2] + ["1.5,1.1,-5,62,-4"] + ROWS[2:], r"strictly increasing; row 3 \(1.5 Hz\)"),
        (HEADER, ROWS[:3] + ["6.0,1.40,-75.0,70.0,-65.0"] * 2, "strictly increasing"),
        (HEADER, ROWS[:2] + ["4.0,nan,-30.0,85.0,-25.0"] + ROWS[3:], r"line 5, column 'stht_magnitude'.*NaN"),
        (HEADER, ROWS[:2] + ["4.0,1.7,abc,85.0,-25.0"] + ROWS[3:], r"'abc' is not a number"),
        (HEADER, ROWS[:2] + ["4.0,1.7,-30.0"] + ROWS[3:], r"line 5: 3 value\(s\), expected 5"),
        (
            HEADER,
            [",".join(r.split(",")[:2] + [str(float(r.split(",")[2]) * np.pi / 180)] + r.split(",")[3:]) for r in ROWS],
            r"stht_phase_deg looks like radians.*multiply by 180/pi",
        ),
        (HEADER, ROWS[:2], "at least 3 are needed"),
        (HEADER, ["0.0,1.0,0.0,60.0,0.0"] + ROWS, r"frequency_hz must be > 0 Hz"),
        (HEADER, ROWS[:1] + ["2.0,-1.20,-8.0,66.0,-6.0"] + ROWS[2:], r"stht_magnitude must be >= 0"),
    ],
)
def test_malformed_files(tmp_path, header, rows, message):
    with pytest.raises(TargetError, match=message):
        load_target(_write(tmp_path, ["# provenance", header] + rows))


def test_every_problem_reported_at_once(tmp_path):
    rows = ["1.0,nan,-2.0,60.0,-1.5", "2.0,1.2,xx,66.0,-6.0"] + ROWS[2:]
    with pytest.raises(TargetError) as exc:
        load_target(_write(tmp_path, [HEADER] + rows))
    assert "2 problem(s)" in str(exc.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_target(tmp_path / "nope.csv")
    with pytest.raises(TargetError, match="is a directory"):
        load_target(tmp_path)


def test_cli_reports_bad_target_without_traceback(tmp_path, capsys):
    bad = _write(tmp_path, [HEADER] + ROWS[:2] + ["1.5,1.1,-5,62,-4"] + ROWS[2:])
    assert main(["fit", "--target", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: target file") and "strictly increasing" in err and "Traceback" not in err
