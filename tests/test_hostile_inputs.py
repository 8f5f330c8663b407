"""Hostile and mistaken inputs (issue 14): one section per class of fault,
each test written against the unfixed behaviour first (see the report).

The checks themselves and where they run are listed in
``docs/input_checks.md``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "ridecomfort_analysis" / "data" / "params"

SCENARIO = """
title = "short harmonic"
[experiment]
stop = {stop}
step = 0.001
[fmus.road]
fmu = "road"
[fmus.vehicle]
fmu = "full_car"
[fmus.occupant]
fmu = "occupant"
[road]
{road}
"""
HARMONIC = 'mode = "harmonic"\namplitude = 0.01\nfrequency = 5.0'


def _scenario(tmp_path, name="s.toml", stop=0.2, road=HARMONIC, extra="", bom=False):
    p = tmp_path / name
    text = SCENARIO.format(stop=stop, road=road) + extra
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return p


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --- 8. one CSV and TOML reader: byte-order mark, repeated columns, encoding ---------------------


def _record(path, names=("time", "az"), bom=False, encoding="utf-8"):
    t = np.arange(5000) / 1000.0
    cols = {"time": t, "az": np.sin(2 * np.pi * 4 * t), "az2": 10 * np.sin(2 * np.pi * 4 * t)}
    lines = [",".join(names)] + [
        ",".join(f"{cols[n if n in cols else 'az2'][i]:.6g}" for n in names) for i in range(len(t))
    ]
    data = "\n".join(lines).encode(encoding)
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + data)
    return path


def test_iso2631_reads_a_file_with_a_byte_order_mark_like_one_without(capsys, tmp_path):
    plain = _record(tmp_path / "plain.csv")
    bom = _record(tmp_path / "bom.csv", bom=True)
    code_a, out_a, _err_a = _cli(capsys, "iso2631", plain, "--column", "az", "--json")
    code_b, out_b, err_b = _cli(capsys, "iso2631", bom, "--column", "az", "--json")
    assert (code_a, code_b) == (0, 0), err_b
    assert_allclose(json.loads(out_b)["aw"], json.loads(out_a)["aw"], rtol=1e-12)


def test_a_column_named_twice_is_refused_not_the_first_taken(capsys, tmp_path):
    path = _record(tmp_path / "dup.csv", names=("time", "az", "az"))
    code, _out, err = _cli(capsys, "iso2631", path, "--column", "az")
    assert code == 2
    assert "column 'az' appears twice (columns 2 and 3)" in err


def test_a_latin1_file_is_named_with_its_byte(capsys, tmp_path):
    path = tmp_path / "latin.csv"
    path.write_bytes("time,az\u00e9\n0,1\n0.001,2\n".encode("latin-1"))
    code, _out, err = _cli(capsys, "iso2631", path, "--column", "az")
    assert code == 2
    assert "is not UTF-8 text: byte 0xe9 at offset 7" in err


def test_scenario_parameter_set_and_target_files_with_a_byte_order_mark_load(tmp_path):
    from orchestrator.apps import scenario as scn
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_analysis.targets import DEFAULT_TARGET, load_target

    sc = scn.load(_scenario(tmp_path, bom=True))
    assert sc.stop == 0.2
    pset = tmp_path / "p.toml"
    pset.write_bytes(b"\xef\xbb\xbf" + (PARAMS / "identified.toml").read_bytes())
    assert_allclose(load_parameters(pset).total_mass, load_parameters("identified").total_mass, rtol=0)
    target = tmp_path / "t.csv"
    target.write_bytes(b"\xef\xbb\xbf" + Path(DEFAULT_TARGET).read_bytes())
    assert_allclose(load_target(target).frequency_hz, load_target().frequency_hz, rtol=0)


def test_profile_reader_shares_the_bom_and_duplicate_rules(tmp_path):
    from ridecomfort_core.errors import ParameterError
    from ridecomfort_core.road import read_profile_file

    p = tmp_path / "p.csv"
    p.write_bytes(b"\xef\xbb\xbfdistance,left\n0,0\n1,0.01\n")
    _x, left, _right = read_profile_file(p)
    assert_allclose(left, [0.0, 0.01], rtol=0)
    p.write_text("distance,left,left\n0,0,0\n1,0.01,0.02\n")
    with pytest.raises(ParameterError, match="column 'left' appears twice"):
        read_profile_file(p)


# --- 1. outputs stay inside the output folder ------------------------------------------------------

STUDY = """
[study]
title = "escape"
base = "s.toml"
[study.grid]
"road.frequency" = [4.0, 5.0]
[[study.plots]]
kind = "line"
x = "road.frequency"
metric = "head.z.aw"
file = {file!r}
"""


@pytest.mark.parametrize("name", ["../escaped", "/tmp/elsewhere.png", "sub/dir.png", "noext", ".hidden.png"])
def test_a_study_plot_file_cannot_leave_the_output_folder(capsys, tmp_path, name):
    _scenario(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(STUDY.format(file=name))
    code, _out, err = _cli(capsys, "validate", study)
    assert code == 1
    assert f"study.plots[0].file = {name!r} must" in err
    code, _out, err = _cli(capsys, "sweep", study, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and "study.plots[0].file" in err
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_plot_study_refuses_an_escaping_name_handed_to_it_directly(tmp_path):
    from orchestrator.apps.study import plot_study

    (tmp_path / "cases.csv").write_text("case_id,status,road.frequency,head.z.aw\nc0,ok,4,0.5\nc1,ok,5,0.6\n")

    class _Study:
        title, mode, parameters, plots = "s", "grid", ["road.frequency"], []

    plots = [{"kind": "line", "x": "road.frequency", "metric": "head.z.aw", "file": "../escaped.png"}]
    with pytest.raises(ValueError, match="must be a plain file name"):
        plot_study(_Study(), tmp_path, plots)
    assert not (tmp_path.parent / "escaped.png").exists()


# --- 2. run deletes nothing it did not write ---------------------------------------------------------


@pytest.mark.fmu
def test_run_refuses_a_folder_with_the_users_files_and_leaves_them(capsys, tmp_path, built_fmus):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "results.csv").write_text("my own data\n")
    code, _out, err = _cli(capsys, "run", _scenario(tmp_path), "--out", user, "--quiet")
    assert code == 2
    assert "not empty and was not written by ridecomfort (results.csv)" in err
    assert (user / "results.csv").read_text() == "my own data\n"
    assert sorted(p.name for p in user.iterdir() if not p.name.startswith(".")) == ["results.csv"]


@pytest.mark.fmu
def test_a_rerun_replaces_its_own_outputs_but_not_a_file_put_beside_them(capsys, tmp_path, built_fmus):
    out = tmp_path / "out"
    scen = _scenario(tmp_path)
    assert _cli(capsys, "run", scen, "--out", out, "--quiet")[0] == 0
    assert _cli(capsys, "run", scen, "--out", out, "--quiet")[0] == 0  # its own folder: fine
    (out / "notes.txt").write_text("kept\n")
    (out / "results.csv").unlink()
    (out / "results.csv").write_text("user's\n")  # a user file under a name run writes
    code, _out, err = _cli(capsys, "run", scen, "--out", out, "--quiet")
    assert code == 2 and "results.csv would be overwritten but was not written by ridecomfort" in err
    assert (out / "results.csv").read_text() == "user's\n" and (out / "notes.txt").read_text() == "kept\n"


# --- 3. one run at a time in an output folder ----------------------------------------------------------


@pytest.mark.fmu
def test_a_second_run_into_a_folder_in_use_is_refused(tmp_path, monkeypatch, built_fmus):
    import orchestrator.apps.run as run_mod
    from orchestrator.apps import scenario as scn

    out = tmp_path / "out"
    first = scn.load(_scenario(tmp_path, "a.toml"))
    second = scn.load(_scenario(tmp_path, "b.toml", road='mode = "harmonic"\namplitude = 0.02\nfrequency = 3.0'))
    real = run_mod.simulate
    seen = []

    def simulate_while_another_run_starts(sc, **kw):
        if not seen:  # the first run is simulating: a second run into the same folder starts now
            seen.append(True)
            with pytest.raises(ValueError, match="is in use by another run"):
                run_mod.run(second, out, progress=False, echo=False)
        return real(sc, **kw)

    monkeypatch.setattr(run_mod, "simulate", simulate_while_another_run_starts)
    run_mod.run(first, out, progress=False, echo=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["path"].endswith("a.toml")
    assert seen


def test_report_and_ride_study_claim_their_folder_before_the_work(capsys, tmp_path, monkeypatch):
    """report and ride-study take the same claim as run: a folder in use by
    another command is refused at once, a file of an output's name that the
    user put there is refused before the work and kept, and a rerun into its
    own folder replaces its own files."""
    import orchestrator.apps.report as report_mod
    from ridecomfort_analysis.outputs import OutputFolder

    def no_work(*a, **k):
        raise AssertionError("the report was built although its folder is refused")

    monkeypatch.setattr(report_mod, "_build_report", no_work)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.html").write_text("my notes\n")
    code, _out, err = _cli(capsys, "report", "--fast", "--out", mine)
    assert code == 2 and "not empty and was not written by ridecomfort (report.html)" in err, err
    assert (mine / "report.html").read_text() == "my notes\n"

    out = tmp_path / "ride"
    r = _cli(capsys, "ride-study", "--no-cosim", "--out", out)
    assert r[0] == 0, r[2]
    written = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert written == ["fig7_ride_study.png", "fig7_weighted.png", "ride_study.json"]
    assert _cli(capsys, "ride-study", "--no-cosim", "--out", out)[0] == 0  # its own folder: fine
    with OutputFolder(out, "ride-study"):  # another ride study is writing there
        code, _out, err = _cli(capsys, "ride-study", "--no-cosim", "--out", out)
    assert code == 2 and "is in use by another run" in err, err
    (out / "ride_study.json").write_text("{}\n")  # changed by the user: not replaced
    code, _out, err = _cli(capsys, "ride-study", "--no-cosim", "--out", out)
    assert code == 2 and "ride_study.json would be overwritten but was not written by ridecomfort" in err, err
    assert (out / "ride_study.json").read_text() == "{}\n"
    code, _out, err = _cli(capsys, "report", "--fast", "--out", out)  # another command's folder
    assert code == 2 and "holds the output of 'ride-study', not of 'report'" in err, err


# --- 4. shipped data is never written; fit checks its outputs first ----------------------------------------


def test_fit_refuses_to_overwrite_a_shipped_set_before_fitting(capsys, monkeypatch):
    import ridecomfort_analysis.identification as ident

    before = (PARAMS / "identified.toml").read_bytes()

    def no_fit(*a, **k):
        raise AssertionError("the fit ran although its --out cannot be written")

    monkeypatch.setattr(ident, "fit", no_fit)
    code, _out, err = _cli(capsys, "fit", "--swarm", 4, "--iterations", 1, "--out", PARAMS / "identified.toml")
    assert code == 2
    assert "inside the shipped package folder" in err
    assert (PARAMS / "identified.toml").read_bytes() == before
    for bad, message in (("nosuchdir/x.toml", "does not exist"), ("x.txt", "must end in .toml")):
        code, _out, err = _cli(capsys, "fit", "--swarm", 4, "--iterations", 1, "--out", bad)
        assert code == 2 and message in err


def test_no_writer_can_write_into_a_shipped_folder(tmp_path):
    from ridecomfort_analysis.atomic import atomic_write_text
    from ridecomfort_analysis.outputs import OutputPathError, shipped_folders
    from ridecomfort_analysis.params import load_parameters, save_parameters

    folders = {p.name for p in shipped_folders()}
    assert {
        "ridecomfort",
        "ridecomfort_analysis",
        "ridecomfort_core",
        "orchestrator",
        "fmus",
        "scenarios",
        "studies",
    } <= folders
    with pytest.raises(OutputPathError):
        save_parameters(load_parameters(), PARAMS / "new_set.toml")
    with pytest.raises(OutputPathError):
        atomic_write_text(ROOT / "scenarios" / "mine.toml", "x")
    with pytest.raises(OutputPathError):  # .. does not get around it
        up = Path(tmp_path, *[".."] * (len(tmp_path.parts) - 1))  # the root, reached through tmp_path
        atomic_write_text(up / ROOT.relative_to(ROOT.anchor) / "ridecomfort_analysis" / "x.txt", "x")
    assert not (PARAMS / "new_set.toml").exists() and not (ROOT / "scenarios" / "mine.toml").exists()


def _validate(capsys, path):
    code, _out, err = _cli(capsys, "validate", path)
    return code, err


# --- 5. integers that do not fit an FMI Integer ------------------------------------------------------------


@pytest.mark.fmu
@pytest.mark.parametrize("seed, wrapped", [(4294967297, 1), (2**31, -(2**31))])
def test_a_seed_beyond_32_bits_is_refused_with_its_own_value(capsys, tmp_path, built_fmus, seed, wrapped):
    scen = _scenario(tmp_path, road=f'mode = "iso8608"\nseed = {seed}')
    code, err = _validate(capsys, scen)
    assert code == 1
    assert f"fmus.road.parameters.seed = {seed} does not fit an FMI Integer (32 bits" in err
    assert f"the FMU would receive {wrapped}" in err
    code, _out, err = _cli(capsys, "run", scen, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and f"seed = {seed} does not fit" in err


# --- 6. excitation the communication step cannot resolve ----------------------------------------------------


@pytest.mark.fmu
def test_excitation_above_the_nyquist_frequency_of_the_step_is_refused(capsys, tmp_path, built_fmus):
    code, err = _validate(capsys, _scenario(tmp_path, road='mode = "harmonic"\namplitude = 0.001\nfrequency = 1e5'))
    assert code == 1
    assert "the road excites up to 100000 Hz (harmonic at 100000 Hz), above the 500 Hz" in err
    code, err = _validate(capsys, _scenario(tmp_path, road='mode = "iso8608"\nspeed_kmh = 1e6'))
    assert code == 1 and "cycles/m of profile at 277778 m/s" in err
    # 60 Hz at 1 ms: resolved, but with fewer than 10 steps per period only a warning
    code, err = _validate(capsys, _scenario(tmp_path, road='mode = "harmonic"\namplitude = 0.001\nfrequency = 150.0'))
    assert code == 0 and "fewer than 10 communication steps" in err


def test_highest_frequency_of_each_road_kind():
    from ridecomfort_core import road as rd

    assert rd.harmonic_road(0.01, 7.0).highest_frequency() == 7.0
    assert rd.sweep_road(0.01, 30.0, 2.0).highest_frequency() == 30.0
    # ISO 8608 tracks end at n_max = 2.83 cycles/m: at 20 m/s, 56.6 Hz
    assert_allclose(rd.iso8608_road("C", speed=20.0).highest_frequency(), 20.0 * 2.83, rtol=1e-12)
    # a half sine of 0.5 m at 5 m/s: 5 Hz
    assert_allclose(rd.bump_road(0.05, 0.5, speed=5.0).highest_frequency(), 5.0, rtol=1e-12)
    # a profile sampled every 0.1 m: its Nyquist spatial frequency 5 cycles/m, at 2 m/s 10 Hz
    x = np.arange(11) * 0.1
    assert_allclose(rd.measured_road(x, 0 * x, speed=2.0).highest_frequency(), 10.0, rtol=1e-9)


# --- 7. a measured profile must cover the drive, in metres --------------------------------------------------


@pytest.mark.fmu
def test_a_profile_shorter_than_the_drive_is_refused_and_one_that_covers_it_is_not(capsys, tmp_path, built_fmus):
    (tmp_path / "p.csv").write_text("distance,left\n" + "".join(f"{0.1 * i:.1f},0.0\n" for i in range(101)))
    road = 'mode = "csv"\nprofile_file = "{}"\nspeed = {}'.format(tmp_path / "p.csv", "{}")
    # 10 m of profile; the front axle starts at the wheelbase (2.885 m): 7.115 m left, at 20 m/s 0.356 s
    code, err = _validate(capsys, _scenario(tmp_path, stop=2.0, road=road.format(20.0)))
    assert code == 1
    assert "covers road distance 0 to 10 m, but the front axle reaches 42.885 m" in err
    assert "set experiment.stop to at most 0.35575 s" in err
    code, err = _validate(capsys, _scenario(tmp_path, stop=2.0, road=road.format(3.0)))
    assert code == 0, err


def test_a_profile_in_millimetres_under_a_metre_header_is_refused(tmp_path):
    from ridecomfort_core.errors import ParameterError
    from ridecomfort_core.road import read_profile_file

    p = tmp_path / "mm.csv"
    p.write_text("distance_m,left_m\n0,0\n0.1,12\n0.2,-8\n0.3,0\n")
    with pytest.raises(ParameterError, match=r"left elevation reaches 12 m, beyond the \+/- 1 m .* millimetres"):
        read_profile_file(p)


# --- 9. Ctrl-C is an interruption wherever it lands ------------------------------------------------------------

INTERRUPTING = """
import os
import signal

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class InterruptAt(Fmi2Slave):
    description = "sends SIGINT to its own process from inside its fifth doStep"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.n = 0
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="steps done"))

    def do_step(self, current_time, step_size):
        self.n += 1
        if self.n == 5:
            os.kill(os.getpid(), signal.SIGINT)
            total = 0
            for i in range(10000):  # Python code of the FMU runs on: the signal handler fires here
                total += i
        self.y = float(self.n)
        return True
"""


@pytest.fixture(scope="module")
def interrupting_fmu(tmp_path_factory):
    import subprocess
    import sys
    import textwrap

    folder = tmp_path_factory.mktemp("interrupting")
    script = folder / "interrupt_at_fmu.py"
    script.write_text(textwrap.dedent(INTERRUPTING))
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(folder)],
        check=True,
        capture_output=True,
        cwd=folder,
    )
    return folder / "InterruptAt.fmu"


@pytest.fixture
def default_sigint():
    """Python's own Ctrl-C handler installed for the test (the master defers
    an interrupt only where it finds that handler): a test session started
    in the background of a non-interactive shell inherits SIGINT ignored, and
    Python then installs no handler at all."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.fmu
@pytest.mark.usefixtures("default_sigint")
def test_ctrl_c_inside_an_fmu_stops_the_master_as_an_interruption(interrupting_fmu):
    from orchestrator.engine.master import Master

    res = Master({"sig": str(interrupting_fmu)}, [], stop=1.0, step=0.01, record=["sig.y"], echo=False).run()
    assert res.interrupted, res.error
    assert res.master_loop == "native"  # a pythonfmu FMU: the C loop, which reads the handler's stop cell every step
    assert res.error == "interrupted at t = 0.05 s after 5 of 100 steps"
    assert res.steps == 5
    assert_allclose(res.time, np.arange(6) * 0.01, rtol=0, atol=1e-12)  # the fifth step is recorded
    assert_allclose(res["sig.y"], np.arange(6), rtol=0)


@pytest.mark.fmu
@pytest.mark.usefixtures("default_sigint")
def test_run_exits_130_and_keeps_the_last_completed_step(capsys, tmp_path, interrupting_fmu):
    scen = tmp_path / "sig.toml"
    scen.write_text(
        "connections = []\n[experiment]\nstop = 1.0\nstep = 0.01\nrecord_interval = 0.03\n"
        f'[fmus.sig]\nfmu = "{interrupting_fmu}"\nrole = "other"\n[outputs]\nrecord = ["sig.y"]\n'
    )
    code, _out, err = _cli(capsys, "run", scen, "--out", tmp_path / "out", "--quiet")
    assert code == 130, err
    assert "interrupted: interrupted at t = 0.05 s after 5 of 100 steps" in err
    rows = (tmp_path / "out" / "results.partial.csv").read_text().splitlines()
    assert [float(r.split(",")[0]) for r in rows[1:]] == pytest.approx([0.0, 0.03, 0.05], abs=1e-12)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["steps"] == 5


# --- 10. sizes have limits, named, checked before anything is allocated ----------------------------------------


def test_a_run_too_long_or_recording_too_much_is_refused_by_validate_and_run(capsys, tmp_path):
    from orchestrator.engine.master import Master

    code, err = _validate(capsys, _scenario(tmp_path, stop=1e9))
    assert code == 1
    assert "1e+12 communication steps, more than the 1e+08 allowed (MAX_STEPS)" in err
    assert "(MAX_RECORDED_VALUES)" in err
    # 2e7 steps are allowed, but recording 15 outputs at each is 3.2e8 values
    code, err = _validate(capsys, _scenario(tmp_path, stop=2e4))
    assert code == 1 and "MAX_STEPS" not in err and "MAX_RECORDED_VALUES" in err
    with pytest.raises(ValueError, match="MAX_STEPS"):  # the master refuses before allocating
        Master({"a": "x.fmu"}, [], stop=1e9, step=1e-3, record=["a.y"])


def test_study_and_response_sizes_have_limits(capsys, tmp_path):
    _scenario(tmp_path)
    study = tmp_path / "big.toml"
    study.write_text(
        '[study]\nbase = "s.toml"\n[study.random]\nsamples = 100000000\nseed = 1\n'
        '[study.random.parameters]\n"road.frequency" = { uniform = [1.0, 10.0] }\n'
    )
    code, err = _validate(capsys, study)
    assert code == 1 and "study.random.samples = 100000000 is more than the 100000 cases allowed" in err
    grid = tmp_path / "grid.toml"
    values = ", ".join(f"{1 + i / 1000:.4f}" for i in range(400))
    grid.write_text(
        f'[study]\nbase = "s.toml"\n[study.grid]\n"road.frequency" = [{values}]\n"road.amplitude" = [{values}]\n'
    )
    code, err = _validate(capsys, grid)
    assert code == 1 and "400 x 400 = 160000 cases, more than the 100000 allowed (MAX_STUDY_CASES)" in err
    code, _out, err = _cli(capsys, "response", "--points", 50000000)
    assert code == 2 and "--points 50000000 is more than the 100000 allowed (MAX_RESPONSE_POINTS)" in err


# --- 11. validate runs the checks run does ----------------------------------------------------------------------


@pytest.mark.fmu
def test_validate_refuses_what_the_fmus_initialisation_would(capsys, tmp_path, built_fmus):
    extra = '[fmus.occupant.parameters]\nparameter_set = "no_such_set.toml"\n'
    road = 'mode = "csv"\nprofile_file = "missing_profile.csv"'
    text = _scenario(tmp_path, road=road).read_text().replace('fmu = "occupant"\n', 'fmu = "occupant"\n' + extra)
    scen = tmp_path / "bad.toml"
    scen.write_text(text)
    code, err = _validate(capsys, scen)
    assert code == 1
    assert "fmus.road: profile_file 'missing_profile.csv' does not exist" in err
    assert "fmus.occupant: parameter set 'no_such_set.toml' is neither a shipped set" in err
    # declared minimum 0 in the FMU, but the core needs > 0
    code, err = _validate(capsys, _scenario(tmp_path, road=f"{HARMONIC}\nwheelbase = 0.0\nrear_delayed = true"))
    assert code == 1 and "fmus.road: wheelbase" in err


# --- 12. implausible values are warned about, impossible ones refused ----------------------------------------------


@pytest.mark.fmu
def test_a_heavy_head_is_warned_about_and_a_daily_exposure_beyond_24_h_refused(capsys, tmp_path, built_fmus):
    import re

    heavy = tmp_path / "heavy.toml"
    text = re.sub(r"(?m)^head = .*$", "head = 1000000.0", (PARAMS / "identified.toml").read_text(), count=1)
    heavy.write_text(re.sub(r"(?m)^total_mass_kg = .*\n", "", text))
    extra = f'[fmus.occupant.parameters]\nparameter_set = "{heavy}"\n'
    text = _scenario(tmp_path).read_text().replace('fmu = "occupant"\n', 'fmu = "occupant"\n' + extra)
    scen = tmp_path / "heavy_scenario.toml"
    scen.write_text(text)
    code, err = _validate(capsys, scen)
    assert code == 0
    assert "total mass 1.00007e+06 kg is outside the 20-250 kg plausible" in err and "masses.head" in err
    code, _out, err = _cli(capsys, "run", scen, "--out", tmp_path / "out", "--quiet")
    assert code == 0 and "warning: fmus.occupant: parameter_set heavy.toml: total mass" in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert any("plausible" in w for w in summary["input_warnings"])
    code, err = _validate(capsys, _scenario(tmp_path, extra="[iso2631]\nexposure_hours = 1e6\n"))
    assert code == 1 and "a daily exposure is at most 24 h (MAX_DAILY_EXPOSURE_H)" in err


def test_an_apparent_mass_target_in_grams_is_warned_about(tmp_path):
    from ridecomfort_analysis.targets import DEFAULT_TARGET, TargetWarning, load_target

    lines = Path(DEFAULT_TARGET).read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if ln and not ln.startswith("#"))
    j = lines[head].split(",").index("apparent_mass_kg")
    out = lines[: head + 1]
    for ln in lines[head + 1 :]:
        c = ln.split(",")
        c[j] = repr(1000 * float(c[j]))
        out.append(",".join(c))
    (tmp_path / "g.csv").write_text("\n".join(out) + "\n")
    with pytest.warns(TargetWarning, match="apparent_mass_kg reaches .* kg, more than the 500 kg .* grams"):
        load_target(tmp_path / "g.csv")
