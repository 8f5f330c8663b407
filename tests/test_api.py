"""The Python API (``import ridecomfort as rc``, issue 28) against the command
line it wraps: the same scenario run both ways gives the same ISO 2631-1
numbers and time histories, the same checks give the same messages, and a run
without ``out`` writes nothing. Short standalone runs, one per module."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ridecomfort as rc
from orchestrator.cli.main import main as cli

#: a short ride: long enough for every ISO 2631-1 metric after the 2 s discarded, short enough for the suite
STOP = 4.0


def _cli(*argv) -> tuple:
    """``python -m orchestrator ARGV`` in this process: ``(exit code, stdout, stderr)``."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli(list(argv))
    return code, out.getvalue(), err.getvalue()


def _tree(folder: Path) -> dict:
    """Every file under ``folder`` with its size and modification time."""
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()
    }


@pytest.fixture(scope="module")
def ride(tmp_path_factory):
    """The default ride cut to :data:`STOP` s, saved as a file; run through
    the API without ``out`` from an empty working folder under an empty
    HOME (both snapshotted around it), and through the CLI into a folder."""
    base = tmp_path_factory.mktemp("api")
    path = rc.scenario(stop_time=STOP).save(base / "short.toml")
    sc = rc.scenario(path)
    work, home = base / "work", base / "home"
    work.mkdir()
    home.mkdir()
    (home / "keep.txt").write_text("untouched\n")
    before = {"work": _tree(work), "home": _tree(home)}
    cwd, saved_home = Path.cwd(), os.environ.get("HOME")
    os.chdir(work)
    os.environ["HOME"] = str(home)
    try:
        result = rc.run(sc, standalone=True, progress=False)
    finally:
        os.chdir(cwd)
        if saved_home is None:
            del os.environ["HOME"]
        else:
            os.environ["HOME"] = saved_home
    after = {"work": _tree(work), "home": _tree(home)}
    out = base / "cli"
    code, _, stderr = _cli("run", str(path), "--out", str(out), "--standalone", "--quiet", "--no-plots")
    assert code == 0, stderr
    return {
        "scenario": sc,
        "result": result,
        "before": before,
        "after": after,
        "cli_out": out,
        "cli_summary": json.loads((out / "summary.json").read_text()),
        "base": base,
    }


def test_import_is_lazy():
    """``import ridecomfort`` loads none of FMPy, matplotlib, scipy, pandas, numpy or the orchestrator."""
    code = (
        "import sys, ridecomfort\n"
        "heavy = ('fmpy', 'matplotlib', 'scipy', 'pandas', 'numpy', 'orchestrator', 'ridecomfort_analysis')\n"
        "print(','.join(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_public_names_resolve_and_keep_to_the_layers():
    assert sorted(rc._LAZY) == rc.__all__
    for name in rc.__all__:
        assert getattr(rc, name) is not None
    assert not [m for m, _ in rc._LAZY.values() if m.startswith("orchestrator.cli")]
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        rc.nope  # noqa: B018


def test_errors_are_the_library_classes():
    from orchestrator.apps.run import EvaluationError
    from orchestrator.apps.scenario import ScenarioError
    from orchestrator.engine.fmuhost import CosimError

    assert rc.ScenarioError is ScenarioError
    assert rc.EvaluationError is EvaluationError
    assert rc.CosimError is CosimError


# --- scenarios ----------------------------------------------------------------------------------------


def test_default_scenario_and_repr():
    sc = rc.scenario()
    assert sc.path.name == "class_c_72kmh.toml"
    assert "class C road at 72.0 km/h" in repr(sc)
    assert "class_c_72kmh" in rc.scenarios()


def test_replace_returns_a_new_scenario_with_the_changes():
    sc = rc.scenario()
    fast = sc.replace(speed_kmh=90, road="D", stop_time=5, occupant={"backrest_angle": 10.0}, seed=3)
    doc = fast.document
    assert doc["road"] == {**sc.document["road"], "speed_kmh": 90, "road_class": "D", "mode": "iso8608", "seed": 3}
    assert doc["experiment"]["stop"] == 5
    assert doc["fmus"]["occupant"]["parameters"]["backrest_angle"] == 10.0
    assert sc.document["road"]["speed_kmh"] == 72.0  # the original is left as it was
    assert fast != sc and sc.replace() == sc


def test_step_moves_the_record_interval_that_was_one_step():
    sc = rc.scenario(step=0.002)
    assert sc.document["experiment"]["record_interval"] == 0.002


def test_seat_keyword_builds_the_shipped_seat_scenario():
    """``seat="cushion"`` on the default ride gives the FMUs, order and seat
    loop of the shipped ``cushion_seat`` scenario (written by hand)."""
    made = rc.scenario(seat="cushion").document
    shipped = rc.scenario("cushion_seat").document
    assert made["fmus"] == shipped["fmus"]
    assert list(made["fmus"]) == list(shipped["fmus"])
    assert made["experiment"] == shipped["experiment"]
    assert "seat" not in rc.scenario("cushion_seat", seat=None).document["fmus"]


def test_to_toml_round_trips_every_shipped_scenario(tmp_path):
    for name in rc.scenarios():
        sc = rc.scenario(name)
        assert tomllib.loads(sc.to_toml()) == sc.document, name
    again = rc.scenario(rc.scenario(speed_kmh=50).save(tmp_path / "s.toml"))
    assert again.document["road"]["speed_kmh"] == 50


def test_invalid_change_raises_the_validate_message(tmp_path):
    """A bad change raises rc.ScenarioError listing the problems ``validate``
    prints for the same document."""
    with pytest.raises(rc.ScenarioError) as exc:
        rc.scenario(stop_time=-1.0, step=0.0)
    doc = rc.scenario().document
    doc["experiment"].update(stop=-1.0, step=0.0, record_interval=0.0)
    bad = tmp_path / "bad.toml"
    from ridecomfort._scenario import _toml

    bad.write_text(_toml(doc))
    code, _, stderr = _cli("validate", str(bad))
    assert code == 1
    listed = [line[4:] for line in stderr.splitlines() if line.startswith("  - ")]
    assert exc.value.problems == listed


def test_validate_against_the_fmus_as_the_cli_does(tmp_path):
    sc = rc.scenario(occupant={"no_such_parameter": 1.0})
    with pytest.raises(rc.ScenarioError) as exc:
        sc.validate()
    path = sc.save(tmp_path / "unknown.toml")
    code, _, stderr = _cli("validate", str(path))
    assert code == 1
    assert exc.value.problems == [line[4:] for line in stderr.splitlines() if line.startswith("  - ")]
    assert "no_such_parameter" in str(exc.value)


def test_unknown_keyword_is_a_type_error():
    with pytest.raises(TypeError, match="unknown scenario change.*speed"):
        rc.scenario(speed=90)


# --- run ----------------------------------------------------------------------------------------------


def test_run_without_out_writes_nothing(ride):
    assert ride["after"] == ride["before"]


def test_iso_equals_the_cli_summary(ride):
    r, cli_iso = ride["result"], ride["cli_summary"]["iso2631"]["signals"]
    assert list(r.iso.index) == list(cli_iso)
    for name, row in r.iso.iterrows():
        for metric in ("aw", "vdv", "mtvv", "crest_factor"):
            assert row[metric] == cli_iso[name][metric], (name, metric)
        assert row["location"] == cli_iso[name]["location"]
        assert row["axis"] == cli_iso[name]["axis"]
    assert r.iso.attrs["units"]["aw"] == "m/s2"
    assert r.summary["iso2631"] == ride["cli_summary"]["iso2631"]


def test_summary_is_the_cli_document(ride):
    mine, theirs = ride["result"].summary, ride["cli_summary"]
    varying = {"wall_time_s", "total_time_s", "fmus", "plots"}  # timings, unpack folders; no figures without out
    assert set(mine) - varying == set(theirs) - varying
    for key in set(theirs) - varying:
        assert json.loads(json.dumps(mine[key], default=float)) == theirs[key], key


def test_histories_equal_results_csv(ride):
    h = ride["result"].histories
    table = np.genfromtxt(ride["cli_out"] / "results.csv", delimiter=",", names=True, deletechars="")
    assert h.index.name == "time"
    np.testing.assert_allclose(h.index.to_numpy(), table["time"], rtol=1e-9)
    assert list(h.columns) == list(table.dtype.names[1:])
    for c in h.columns:
        np.testing.assert_allclose(h[c].to_numpy(), table[c], rtol=1e-9, atol=1e-300)
    units = json.loads((ride["cli_out"] / "units.json").read_text())
    assert h.attrs["units"] == units


@pytest.mark.slow
def test_figures_on_demand(ride):
    from matplotlib.figure import Figure

    r = ride["result"]
    figs = r.figures()
    assert set(figs) == {"histories", "comfort", "spectra"}  # 4 s: too short for a transmissibility estimate
    assert all(isinstance(f, Figure) and f.axes for f in figs.values())
    assert isinstance(r.plot("comfort"), Figure)
    with pytest.raises(ValueError, match="no transmissibility figure"):
        r.plot("transmissibility")
    with pytest.raises(ValueError, match="unknown figure"):
        r.plot("nope")


def test_html_view_and_repr(ride):
    r = ride["result"]
    html = r._repr_html_()
    assert "head.z" in html and f"{r.iso.loc['head.z', 'aw']:.4f}" in html
    assert "SYNTHETIC" in html  # the data note
    assert f"{r.iso.loc['head.z', 'aw']:.4g}" in repr(r)


@pytest.mark.slow
def test_save_writes_the_cli_files(ride, tmp_path):
    r = ride["result"]
    out = r.save(tmp_path / "saved")
    written = json.loads((out / "summary.json").read_text())
    assert written["iso2631"] == ride["cli_summary"]["iso2631"]
    assert {"results.csv", "units.json", "summary.json", "plots.png", "comfort.png"} <= {p.name for p in out.iterdir()}


def test_run_refuses_an_ensemble_scenario():
    with pytest.raises(rc.ScenarioError, match="rc.ensemble"):
        rc.run("class_c_72kmh_ensemble", progress=False)


# --- sweep --------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_sweep_grid_matches_a_run_and_resumes(ride, tmp_path):
    """A two-speed grid over the short ride: the 72 km/h case is the
    fixture's run (same numbers), and a second call into the same folder
    runs nothing again."""
    speeds = [40.0, 72.0]
    out = tmp_path / "sweep"
    table = rc.sweep({"road.speed_kmh": speeds}, base=ride["scenario"], standalone=True, progress=False, out=out)
    assert list(table["road.speed_kmh"]) == speeds
    assert (table["status"] == "ok").all()
    aw = ride["result"].iso.loc["head.z", "aw"]
    assert table.loc[table["road.speed_kmh"] == 72.0, "head.z.aw"].item() == pytest.approx(aw, rel=1e-9)
    again = rc.sweep({"road.speed_kmh": speeds}, base=ride["scenario"], standalone=True, progress=False, out=out)
    assert again.attrs["summary"]["skipped"] == 2 and again.attrs["summary"]["ran"] == 0
    assert again.equals(table)


def test_sweep_refuses_bad_input():
    with pytest.raises(TypeError, match="a study name or file"):
        rc.sweep(42)
    with pytest.raises(ValueError, match="workers must be at least 1"):
        rc.sweep("quick_speed_class", workers=0)


# --- the passenger model ------------------------------------------------------------------------------


def test_response_equals_the_cli():
    r = rc.response(f=np.linspace(1.0, 10.0, 10), backrest_angle=10.0)
    code, stdout, _ = _cli(
        "response", "--json", "--fmin", "1", "--fmax", "10", "--points", "10", "--backrest-angle", "10"
    )
    assert code == 0
    doc = json.loads(stdout)
    frame = r.to_frame()
    np.testing.assert_allclose(frame["stht"], doc["stht"]["magnitude"], rtol=1e-12)
    np.testing.assert_allclose(frame["apparent_mass_kg"], doc["apparent_mass"]["magnitude_kg"], rtol=1e-12)
    np.testing.assert_allclose(frame["pelvis"], doc["transmissibility"]["pelvis"]["magnitude"], rtol=1e-12)
    assert r.peak()["frequency_hz"] == pytest.approx(frame["stht"].idxmax())
    assert r.plot().axes


def test_modes_equal_the_cli():
    m = rc.modes()
    code, stdout, _ = _cli("modes", "--json")
    assert code == 0
    doc = json.loads(stdout)
    frame = m.to_frame()
    np.testing.assert_allclose(frame["damped_hz"], [d["damped_hz"] for d in doc["damped"]], rtol=1e-12)
    np.testing.assert_allclose(frame["damping_ratio"], [d["damping_ratio"] for d in doc["damped"]], rtol=1e-12)
    assert frame["dominant"].iloc[0].startswith(doc["damped"][0]["dominant"][0]["dof"])


@pytest.mark.slow
def test_fit_equals_the_identification(tmp_path):
    """A one-iteration fit: the same optimum as the identification called
    directly with the same settings and seed."""
    from ridecomfort_analysis.identification import FireflySettings
    from ridecomfort_analysis.identification import fit as identify
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_analysis.targets import load_target

    f = rc.fit(swarm=4, iterations=1, seed=3, progress=False)
    direct = identify(
        load_target(None), load_parameters("initial"), settings=FireflySettings(swarm=4, iterations=1), seed=3
    )
    assert f.objective == direct.objective
    assert 0 < f.to_frame()["overall"].item() <= 1
    saved = rc.load_parameters(str(f.save(tmp_path / "fitted.toml")))
    np.testing.assert_allclose(saved.to_vector(), direct.params.to_vector(), rtol=1e-12)


@pytest.mark.slow
def test_failed_cases_are_a_warning_naming_the_error():
    """A case that cannot run (standalone with the iterated seat loop) is a
    failed row and a warning with the command line's reason, not silence."""
    seat = rc.scenario(seat="cushion", stop_time=3.0)
    with pytest.warns(RuntimeWarning, match=r"1 of 1 case\(s\) failed .*canGetAndSetFMUstate = false"):
        table = rc.sweep([{"road.speed_kmh": 50.0}], base=seat, standalone=True, progress=False)
    assert table["status"].tolist() == ["failed"]


def test_progress_bar_on_and_off(ride, capfd):
    """``progress=True`` draws the co-simulation's bar (tqdm.auto: text outside Jupyter), ``False`` none."""
    short = ride["scenario"].replace(stop_time=2.5)
    rc.run(short, standalone=True, progress=False)
    assert "co-simulation" not in capfd.readouterr().err
    rc.run(short, standalone=True, progress=True)
    assert "co-simulation" in capfd.readouterr().err


@pytest.mark.slow
def test_failure_mid_run_is_a_cosim_error_with_the_partial_result():
    """A bump so high that the road rate overflows when the wheels reach it
    (t ~ 1.8 s, as in tests/test_orchestrator.py): rc.CosimError with the
    CLI's reason, and the partial result on it."""
    sc = rc.scenario("speed_bump", stop_time=4.0, road={"bump_height": 1e306})
    with pytest.raises(rc.CosimError, match="t = ") as exc:
        rc.run(sc, progress=False, echo=False)
    partial = exc.value.result
    assert not partial.complete and partial.summary["error"] in str(exc.value)
    assert 1.0 < partial.histories.index[-1] < 3.0
    assert partial.iso.empty and partial.iso.attrs["note"] == "run incomplete"
