"""``response`` and ``modes`` commands: JSON shape, single frequency, errors."""

import json
import subprocess
import sys

import pytest

from orchestrator.cli.main import main


def test_response_json(capsys):
    assert main(["response", "--points", "7", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"]["dofs"] == 32 and out["model"]["lower_limbs"] is True
    assert out["model"]["total_mass_kg"] == pytest.approx(77.3)
    assert len(out["frequency_hz"]) == 7
    for k in ("head", "thorax", "abdomen", "pelvis"):
        assert len(out["transmissibility"][k]["magnitude"]) == 7
    assert len(out["apparent_mass"]["magnitude_kg"]) == 7 and len(out["stht"]["phase_deg"]) == 7


def test_single_frequency(capsys):
    assert (
        main(
            [
                "response",
                "--points",
                "1",
                "--fmin",
                "5",
                "--fmax",
                "5",
                "--json",
                "--exclude-lower-limbs",
                "--backrest-angle",
                "0",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["frequency_hz"] == [5.0] and out["model"]["dofs"] == 20


@pytest.mark.parametrize(
    "argv, message",
    [
        (["response", "--points", "1"], "--points 1 needs"),
        (["response", "--fmin", "-1"], ">= 0 Hz"),
        (["response", "--fmin", "10", "--fmax", "2"], "must be >="),
        (["response", "--params", "nonexistent"], "neither a shipped set"),
        (["response", "--backrest-angle", "95"], "backrest angle"),
        (["response", "--plot", "x.jpg"], ".png"),
    ],
)
def test_errors(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and message in err


def test_plot_and_modes(tmp_path, capsys):
    png = tmp_path / "r.png"
    assert main(["response", "--points", "20", "--plot", str(png)]) == 0
    assert png.stat().st_size > 10000
    assert main(["modes", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert len(out["undamped"]) == 32


def test_module_entry_point():
    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", "response", "--points", "3"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0 and "STHT peak" in r.stdout
