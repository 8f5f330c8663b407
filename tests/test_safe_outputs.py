"""Nothing outside the output folder, ever (issue 24): each test reproduces
one case of the second hostile-input audit, numbered as in the issue.

The rules and where they are enforced are listed in ``docs/input_checks.md``."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest

from orchestrator.cli.main import main

ROOT = Path(__file__).resolve().parents[1]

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
mode = "harmonic"
amplitude = 0.01
frequency = 5.0
{extra}
"""


def _scenario(tmp_path, name="s.toml", stop=0.2, extra=""):
    p = tmp_path / name
    p.write_text(SCENARIO.format(stop=stop, extra=extra))
    return p


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _victim(tmp_path, name="victim.txt", text="precious\n"):
    v = tmp_path / "elsewhere" / name
    v.parent.mkdir(exist_ok=True)
    v.write_text(text)
    return v


# --- 1. a symbolic link named as the lock ------------------------------------------------------------------


def test_a_lock_symlink_leaves_its_target_intact(tmp_path):
    from ridecomfort_analysis.outputs import LOCK, OutputFolder, OutputFolderError

    victim = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK).symlink_to(victim)
    with pytest.raises(OutputFolderError, match=f"its lock {LOCK} is a symbolic link"), OutputFolder(out, "run"):
        pass
    assert victim.read_text() == "precious\n"
    dangling = tmp_path / "elsewhere" / "not_there.txt"  # O_CREAT through a dangling link would create it
    (out / LOCK).unlink()
    (out / LOCK).symlink_to(dangling)
    with pytest.raises(OutputFolderError, match="symbolic link"), OutputFolder(out, "run"):
        pass
    assert not dangling.exists()


def test_a_lock_hard_link_is_not_truncated(tmp_path):
    from ridecomfort_analysis.outputs import LOCK, OutputFolder, OutputFolderError

    victim = _victim(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    os.link(victim, out / LOCK)
    with pytest.raises(OutputFolderError, match="hard link"), OutputFolder(out, "run"):
        pass
    assert victim.read_text() == "precious\n"


def test_the_cli_refuses_a_lock_symlink_and_writes_nothing_through_it(capsys, tmp_path):
    from ridecomfort_analysis.outputs import LOCK

    victim = _victim(tmp_path)
    out = tmp_path / "ride"
    out.mkdir()
    (out / LOCK).symlink_to(victim)
    code, _out, err = _cli(capsys, "ride-study", "--no-cosim", "--out", out)
    assert code == 2 and "is a symbolic link" in err and "Traceback" not in err, err
    assert victim.read_text() == "precious\n"
    assert sorted(p.name for p in out.iterdir()) == [LOCK]  # nothing else written


def test_no_lock_file_is_left_behind_in_a_used_or_refused_folder(capsys, tmp_path):
    from ridecomfort_analysis.outputs import LOCK, OutputFolder, OutputFolderError

    out = tmp_path / "out"
    with OutputFolder(out, "run") as folder:
        assert (out / LOCK).is_file()
        folder.expect("a.txt")
    assert not (out / LOCK).exists()
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine\n")
    with pytest.raises(OutputFolderError, match="not written by ridecomfort"), OutputFolder(foreign, "run"):
        pass
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]  # no stray lock


def test_a_claim_that_writes_nothing_leaves_the_folder_as_it_found_it(tmp_path):
    from ridecomfort_analysis.outputs import MARKER, OutputFolder

    new = tmp_path / "new"
    with pytest.raises(ValueError, match="bad input"), OutputFolder(new, "sweep") as folder:
        folder.subfolder("cases")
        raise ValueError("bad input")  # a command refused after its claim
    assert not new.exists()  # created by the claim: removed with its empty sub-folder and marker
    empty = tmp_path / "empty"
    empty.mkdir()
    with OutputFolder(empty, "run"):
        pass
    assert list(empty.iterdir()) == []  # the user's empty folder stays, empty
    used = tmp_path / "used"
    with OutputFolder(used, "run") as folder:
        folder.expect("a.txt")
        (used / "a.txt").write_text("1\n")
        folder.record("a.txt")
    with OutputFolder(used, "run"):  # a later claim that writes nothing keeps the earlier output and its mark
        pass
    assert sorted(p.name for p in used.iterdir()) == sorted([MARKER, "a.txt"])


@pytest.mark.fmu
def test_a_run_refused_for_its_input_leaves_no_folder_and_no_mark(capsys, tmp_path, built_fmus):
    scen = _scenario(tmp_path, extra="[fmus.vehicle.parameters]\nsprung_mass = -1.0")
    out = tmp_path / "out"
    code, _out, err = _cli(capsys, "run", scen, "--out", out, "--quiet")
    assert code == 2 and "sprung_mass" in err and not out.exists(), err
    out.mkdir()
    code, _out, err = _cli(capsys, "run", scen, "--out", out, "--quiet")
    assert code == 2 and list(out.iterdir()) == [], list(out.iterdir())  # it left a folder holding only the mark


def test_a_second_claim_is_still_refused_while_the_first_holds_the_lock(tmp_path):
    from ridecomfort_analysis.outputs import OutputFolder, OutputFolderError

    out = tmp_path / "out"
    in_use = f"in use by another run \\(process {os.getpid()}\\)"
    with OutputFolder(out, "run"), pytest.raises(OutputFolderError, match=in_use), OutputFolder(out, "run"):
        pass
    with OutputFolder(out, "run"):  # released (and its lock file removed): free again
        pass


# --- 3. a crafted marker names a file outside ----------------------------------------------------------------


def _marker(out, files, kind="run"):
    from ridecomfort_analysis.outputs import MARKER

    (out / MARKER).write_text(json.dumps({"kind": kind, "files": files}))


def test_a_crafted_marker_deletes_nothing_outside(tmp_path):
    from ridecomfort_analysis.outputs import OutputFolder

    victim = _victim(tmp_path, "victim.png", "a figure of mine\n")
    digest = hashlib.sha256(victim.read_bytes()).hexdigest()
    out = tmp_path / "out"
    out.mkdir()
    (out / "comfort_").mkdir()  # so that out/comfort_/../../elsewhere/victim.png resolves
    up = "comfort_/../../elsewhere/victim.png"
    assert (out / up).resolve() == victim.resolve()
    (out / "spectra_x.png").symlink_to(victim)  # a plain name, but a link to the same file
    _marker(out, {up: digest, str(victim): digest, "spectra_x.png": digest})
    with OutputFolder(out, "run") as folder:
        assert up not in folder.files and str(victim) not in folder.files  # never ours
        assert not folder.remove(up) and not folder.remove(str(victim))
        assert not folder.remove("spectra_x.png") and not folder.owns("spectra_x.png")
    assert victim.read_text() == "a figure of mine\n"
    assert (out / "spectra_x.png").is_symlink()


@pytest.mark.fmu
def test_run_with_a_crafted_marker_deletes_nothing_outside(capsys, tmp_path, built_fmus):
    victim = _victim(tmp_path, "victim.png", "a figure of mine\n")
    digest = hashlib.sha256(victim.read_bytes()).hexdigest()
    out = tmp_path / "out"
    out.mkdir()
    (out / "comfort_").mkdir()
    _marker(out, {"comfort_/../../elsewhere/victim.png": digest})
    code, _out, err = _cli(capsys, "run", _scenario(tmp_path), "--out", out, "--quiet")
    assert code == 0, err
    assert victim.read_text() == "a figure of mine\n"


# --- 4. a symbolic link for a sweep's cases/ or fmus/ folder --------------------------------------------------


@pytest.mark.parametrize("sub", ["cases", "fmus"])
def test_a_symlinked_sweep_subfolder_is_refused(capsys, tmp_path, sub):
    from orchestrator.apps import study as st
    from orchestrator.apps.executors import run_study
    from ridecomfort_analysis.outputs import OutputFolderError

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "c0000.json").write_text("not yours\n")
    out = tmp_path / "out"
    out.mkdir()
    _marker(out, {}, kind="sweep")
    (out / sub).symlink_to(elsewhere, target_is_directory=True)
    study = st.parse({"study": {"title": "t", "base": "class_c_72kmh", "grid": {"road.speed_kmh": [36.0]}}})

    def no_work(*a, **k):
        raise AssertionError("a case ran although the sweep folder is refused")

    with pytest.raises(OutputFolderError, match=f"{sub}/ is a symbolic link"):
        run_study(study, out, runner=no_work, fmu_files={}, progress=False, plots=False)
    assert sorted(p.name for p in elsewhere.iterdir()) == ["c0000.json"]
    assert (elsewhere / "c0000.json").read_text() == "not yours\n"


def test_a_planted_fmu_snapshot_is_replaced_not_used(tmp_path):
    from orchestrator.apps.executors import snapshot_fmus

    src = tmp_path / "road.fmu"
    src.write_bytes(b"the real one")
    digest = hashlib.sha256(b"the real one").hexdigest()[:16]
    planted = tmp_path / "out" / "fmus" / digest / "road.fmu"
    planted.parent.mkdir(parents=True)
    planted.write_bytes(b"planted")
    paths, _ = snapshot_fmus({"road": str(src)}, tmp_path / "out")
    assert Path(paths["road"]).read_bytes() == b"the real one"


# --- 10. summaries that tell the truth; single files not replaced without --force ---------------------------


@pytest.mark.fmu
@pytest.mark.parametrize(
    "fault, code", [(OSError(28, "No space left on device"), 2), (KeyboardInterrupt(), 130)], ids=["full", "ctrl-c"]
)
def test_a_figure_that_fails_leaves_a_summary_listing_only_what_exists(
    capsys, tmp_path, monkeypatch, built_fmus, fault, code
):
    import ridecomfort_analysis.run_figures as figs

    def fail(*a, **k):
        raise fault

    monkeypatch.setattr(figs, "plot_spectra", fail)
    out = tmp_path / "out"
    scen = _scenario(tmp_path, stop=3.0, extra="[iso2631]\ndiscard_initial = 0.5")
    got = _cli(capsys, "run", scen, "--out", out, "--quiet")[0]
    assert got == code
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and "the figures were not all written" in summary["error"]
    assert summary["interrupted"] is isinstance(fault, KeyboardInterrupt)
    assert "plots.png" in summary["plots"] and "spectra.png" not in summary["plots"]
    assert all((out / f).is_file() for f in summary["plots"])
    assert not (out / "spectra.png").exists()


@pytest.mark.fmu
def test_a_results_table_that_cannot_be_written_leaves_no_summary(capsys, tmp_path, monkeypatch, built_fmus):
    import orchestrator.apps.run as run_mod

    def full(*a, **k):  # results.csv is written by a child process: its error must still reach the CLI
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(run_mod, "_csv", full)
    out = tmp_path / "out"
    code, _out, err = _cli(capsys, "run", _scenario(tmp_path, stop=3.0), "--out", out, "--quiet")
    assert code == 2 and "No space left on device" in err and "Traceback" not in err
    assert not (out / "summary.json").exists() and not (out / "results.csv").exists()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".results")]  # no temporary file left


@pytest.mark.fmu
def test_a_stale_summary_does_not_survive_a_failed_rerun(capsys, tmp_path, monkeypatch, built_fmus):
    import orchestrator.apps.run as run_mod

    out = tmp_path / "out"
    scen = _scenario(tmp_path)
    assert _cli(capsys, "run", scen, "--out", out, "--quiet")[0] == 0
    assert json.loads((out / "summary.json").read_text())["complete"] is True

    def broken(*a, **k):
        raise OSError("the disk went away")

    monkeypatch.setattr(run_mod, "evaluate_iso", broken)
    assert _cli(capsys, "run", scen, "--out", out, "--quiet")[0] != 0
    assert not (out / "summary.json").exists()  # the earlier run's complete: true is not left to be read


def test_single_file_outputs_are_not_replaced_without_force(capsys, tmp_path):
    mine = tmp_path / "mine.png"
    mine.write_bytes(b"my figure")
    code, _out, err = _cli(capsys, "response", "--plot", mine, "--points", 50)
    assert code == 2 and f"--plot {mine} exists already and is not replaced; add --force" in err, err
    assert mine.read_bytes() == b"my figure"
    code, _out, err = _cli(capsys, "response", "--plot", mine, "--points", 50, "--force")
    assert code == 0, err
    assert mine.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    archive = tmp_path / "mine.ssp"
    archive.write_bytes(b"my archive")
    code, _out, err = _cli(capsys, "export-ssp", "class_c_72kmh", archive)
    assert code == 2 and "exists already" in err and archive.read_bytes() == b"my archive", err
    params = tmp_path / "mine.toml"
    params.write_text("# mine\n")
    code, _out, err = _cli(capsys, "fit", "--swarm", 4, "--iterations", 1, "--out", params)
    assert code == 2 and "--out" in err and "exists already" in err and params.read_text() == "# mine\n", err


# --- 9. what validate calls OK starts; a failure at t = 0 leaves a true summary --------------------------------


def _seat_scenario(tmp_path, seat_lines, stop=0.3):
    import tomllib

    with open(ROOT / "scenarios" / "cushion_seat.toml", "rb") as fh:
        text = (ROOT / "scenarios" / "cushion_seat.toml").read_text()
        tomllib.load(fh)  # it parses
    text = text.replace("stop = 60.0", f"stop = {stop}").replace("discard_initial = 2.0", "discard_initial = 0.1")
    text = text.replace('preset = "cushion"', 'preset = "cushion"\n' + seat_lines)
    p = tmp_path / "seat.toml"
    p.write_text(text)
    return p


@pytest.mark.fmu
@pytest.mark.parametrize(
    "lines, message",
    [
        ("cushion_stiffness_z = 0.0", "cushion_stiffness_z = 0.0 N/m: a compliant seat needs a stiffness > 0"),
        ("pan_mass = 0.0", "pan_mass = 0.0 kg and backrest_mass"),
        ("frame_mass = 5.0\nsuspension_stiffness = 2e4\nfree_travel = 0.0", "free_travel = 0.0 m"),
    ],
)
def test_validate_runs_the_seat_fmus_own_checks(capsys, tmp_path, built_fmus, lines, message):
    code, _out, err = _cli(capsys, "validate", _seat_scenario(tmp_path, lines))
    assert code == 1 and "fmus.seat: invalid seat parameters 'cushion'" in err and message in err, err


@pytest.mark.fmu
@pytest.mark.parametrize("mass", ["1e308", "5e-324"])
def test_validate_refuses_a_finite_mass_the_vehicle_fmu_overflows_on(capsys, tmp_path, built_fmus, mass):
    scen = _scenario(tmp_path, extra=f"[fmus.vehicle.parameters]\nsprung_mass = {mass}")
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 1 and "fmus.vehicle: the vehicle's state-space matrices or static tyre loads are not finite" in err
    assert f"sprung_mass = {float(mass)!r}" in err, err
    ok = _scenario(tmp_path, "ok.toml", extra="[fmus.vehicle.parameters]\nsprung_mass = 1500.0")
    assert _cli(capsys, "validate", ok)[0] == 0


def test_an_instance_name_that_is_a_path_is_refused():
    from orchestrator.apps import scenario as scn

    doc = {
        "experiment": {"stop": 0.1, "step": 0.001},
        "fmus": {"x/y": {"fmu": "road"}, "a.b": {"fmu": "occupant"}},
        "road": {"mode": "harmonic"},
    }
    with pytest.raises(scn.ScenarioError) as info:
        scn.parse(doc)
    text = str(info.value)
    assert "fmus.'x/y': an instance name is a letter" in text and "fmus.'a.b': an instance name" in text


@pytest.mark.fmu
def test_a_failure_at_t0_leaves_partial_results_and_a_complete_false_summary(tmp_path, monkeypatch, built_fmus):
    import orchestrator.apps.run as run_mod
    from orchestrator.apps import scenario as scn

    # an FMU that refuses its parameters at initialisation, as a third-party FMU may where no host check
    # foresees it: the seat's own refusal with the host's checks switched off
    monkeypatch.setattr(run_mod, "validate", lambda *a, **k: [])
    sc = scn.load(_seat_scenario(tmp_path, "cushion_stiffness_z = 0.0"))
    out = tmp_path / "out"
    res, _summary = run_mod.run(sc, out, progress=False, echo=False)
    assert not res.complete
    saved = json.loads((out / "summary.json").read_text())
    assert saved["complete"] is False and saved["results_file"] == "results.partial.csv"
    assert "instance 'seat'" in saved["error"] and "cushion_stiffness_z = 0.0 N/m" in saved["error"]
    assert "reshape" not in saved["error"]
    header = (out / "results.partial.csv").read_text().splitlines()
    assert header[0].startswith("time,") and len(header) == 1  # no step completed: the columns, no rows
    assert saved["plots"] == [] and not list(out.glob("*.png"))


def _fmu_with_a_syntax_error(tmp_path, built_fmus) -> tuple:
    """``(path, module file, line)``: a copy of the road FMU whose own module
    does not compile (a line appended after its last)."""
    import shutil
    import zipfile

    fmu = tmp_path / "road_bad.fmu"
    shutil.copyfile(built_fmus["road"], fmu)
    with zipfile.ZipFile(fmu) as z:
        module = z.read("resources/slavemodule.txt").decode().strip()
        line = len(z.read(f"resources/{module}.py").decode().splitlines()) + 1
    _rewrite_member(fmu, lambda n: n == f"resources/{module}.py", lambda data: data + b"\ndef broken(:\n")
    return fmu, f"{module}.py", line + 1  # the blank line appended first


@pytest.mark.fmu
def test_validate_refuses_an_fmu_whose_python_does_not_compile(capsys, tmp_path, built_fmus):
    fmu, module, line = _fmu_with_a_syntax_error(tmp_path, built_fmus)
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.2, extra="").replace('fmu = "road"', f'fmu = "{fmu}"\nrole = "road"'))
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 1, err
    assert (
        f"fmus.road: road_bad.fmu: its Python code does not compile: SyntaxError in resources/{module}, line {line}"
        in err
    )
    code, _out, err = _cli(capsys, "run", scen, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and f"resources/{module}, line {line}" in err and "Traceback" not in err, err


@pytest.mark.fmu
def test_a_syntax_error_at_t0_is_named_first_in_a_complete_false_summary(tmp_path, monkeypatch, built_fmus):
    """Past validate (an FMU whose fault no check foresees): the summary's
    error names the instance, the FMU file, the SyntaxError, its file and
    line, before any advice; it used to send the user after numpy."""
    import orchestrator.apps.run as run_mod
    from orchestrator.apps import scenario as scn

    fmu, module, line = _fmu_with_a_syntax_error(tmp_path, built_fmus)
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.2, extra="").replace('fmu = "road"', f'fmu = "{fmu}"\nrole = "road"'))
    monkeypatch.setattr(run_mod, "validate", lambda *a, **k: [])
    out = tmp_path / "out"
    res, _summary = run_mod.run(scn.load(scen), out, progress=False, echo=False)
    saved = json.loads((out / "summary.json").read_text())
    assert not res.complete and saved["complete"] is False and (out / "results.partial.csv").is_file()
    error = saved["error"]
    assert error.startswith("instance 'road' (road_bad.fmu): instantiate failed"), error
    head = error.split("\n")[0]
    assert f"the FMU's own Python code is broken: SyntaxError: invalid syntax ({module}, line {line})" in head, error
    assert "numpy" not in error and "RIDECOMFORT_" not in error


#: a sound FMU instantiated, then a copy of it whose module does not compile, in one FMPy host process
_SOUND_THEN_BROKEN = """
import sys
from orchestrator.engine.fmuhost import CosimError, FmuInstance
with FmuInstance(sys.argv[1], "road", echo=False) as sound:
    sound.initialize()
try:
    FmuInstance(sys.argv[2], "road", echo=False)
except CosimError as exc:
    print(exc)
"""


@pytest.mark.fmu
def test_a_broken_copy_of_an_fmu_loaded_before_does_not_crash_the_host(tmp_path, built_fmus):
    """pythonfmu 0.7 imports an FMU's module by name (a sound copy's, loaded
    earlier in the process), compiles the file itself and, when that fails,
    finalises the host's Python: the FMPy host died of SIGSEGV. The loader
    compiles the module first and refuses the instance with the reason."""
    import subprocess
    import sys

    fmu, module, line = _fmu_with_a_syntax_error(tmp_path, built_fmus)
    r = subprocess.run(
        [sys.executable, "-c", _SOUND_THEN_BROKEN, str(built_fmus["road"]), str(fmu)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, f"exit {r.returncode}: {r.stderr[-2000:]}"
    assert f"the FMU's own Python code is broken: SyntaxError: invalid syntax ({module}, line {line})" in r.stdout


# --- 6. a document type declaration in any encoding --------------------------------------------------------


def _xml_archive(tmp_path, ssd: bytes, name="x.ssp"):
    import zipfile

    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
    return path


DTD_SSD = '<?xml version="1.0" encoding="{enc}"?><!DOCTYPE x [<!ENTITY a "0.5">]><x v="&a;"/>'


@pytest.mark.parametrize(
    "codec, declared",
    [
        ("utf-16", "UTF-16"),
        ("utf-16-le", "UTF-16"),
        ("utf-16-be", "UTF-16"),
        ("utf-8", "UTF-8"),
        ("latin-1", "ISO-8859-1"),
    ],
)
def test_a_dtd_is_refused_in_every_encoding(tmp_path, codec, declared):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    data = DTD_SSD.format(enc=declared).encode(codec)
    assert b"<!DOCTYPE" not in data or codec in ("utf-8", "latin-1")  # the bytes a search looked for
    with pytest.raises(SSPError) as exc:
        read_ssp(_xml_archive(tmp_path, data), tmp_path / "fmus")
    assert "a document type declaration (<!DOCTYPE/<!ENTITY) is not accepted" in str(exc.value), str(exc.value)


def test_a_utf16_document_without_a_dtd_is_parsed(tmp_path):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    data = '<?xml version="1.0" encoding="UTF-16"?><root/>'.encode("utf-16")
    with pytest.raises(SSPError, match="the root element is root, expected ssd:SystemStructureDescription"):
        read_ssp(_xml_archive(tmp_path, data), tmp_path / "fmus")


# --- 7. an archive's file parameters name files inside it ----------------------------------------------------

_OPENED = []


def _record_opens(event, args):
    if event == "open" and _OPENED and isinstance(args[0], (str, os.PathLike)):
        _OPENED.append(os.fspath(args[0]))


@pytest.fixture
def opened_files():
    import sys

    if not getattr(sys, "_rc_test_open_hook", False):  # an audit hook cannot be removed: add it once
        sys.addaudithook(_record_opens)
        sys._rc_test_open_hook = True
    _OPENED[:] = ["(recording)"]
    yield _OPENED
    _OPENED.clear()


def _archive_naming(tmp_path, profile_value):
    import zipfile

    base = tmp_path / "base.ssp"
    assert main(["export-ssp", "harmonic_5hz", str(base)]) == 0
    path = tmp_path / "hostile.ssp"
    with zipfile.ZipFile(base) as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                old = '<ssv:Parameter name="mode"><ssv:String value="harmonic"/></ssv:Parameter>'
                assert old in text
                text = text.replace(
                    old,
                    '<ssv:Parameter name="mode"><ssv:String value="csv"/></ssv:Parameter>'
                    f'<ssv:Parameter name="profile_file"><ssv:String value="{profile_value}"/></ssv:Parameter>',
                )
                data = text.encode()
            dst.writestr(item, data)
    return path


@pytest.mark.fmu
@pytest.mark.parametrize("how", ["absolute", "dotdot", "not-carried"])
def test_validate_of_an_archive_naming_a_host_file_refuses_it_without_reading_it(
    capsys, tmp_path, monkeypatch, built_fmus, opened_files, how
):
    secret = tmp_path / "secret" / "profile.csv"
    secret.parent.mkdir()
    secret.write_text("SECRET-FIRST-LINE\n0,0\n1,0\n")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    value = {
        "absolute": str(secret),
        "dotdot": "../" * 12 + str(secret).lstrip("/"),
        "not-carried": "../secret/profile.csv",  # relative to the working folder, where the FMU would look next
    }[how]
    archive = _archive_naming(tmp_path, value)
    capsys.readouterr()
    opened_files[:] = ["(recording)"]  # from here: what validate and run open
    code, out, err = _cli(capsys, "validate", archive)
    assert code == 1, err
    assert f"parameter profile_file = {value!r}" in err and "names a file its FMU carries" in err, err
    assert "SECRET" not in out + err
    assert not [p for p in opened_files if Path(p).name == "profile.csv"], opened_files
    code, _out, err = _cli(capsys, "run", archive, "--out", tmp_path / "out", "--quiet")
    assert code == 2 and "SECRET" not in err and "names a file its FMU carries" in err


# --- 8. bounds checked before the work ----------------------------------------------------------------------


def test_a_ten_million_case_grid_is_refused_before_any_per_axis_work(monkeypatch):
    import time

    from orchestrator.apps import study as st

    calls = []
    real = st._canon
    monkeypatch.setattr(st, "_canon", lambda obj: calls.append(1) or real(obj))
    doc = {
        "study": {
            "base": "class_c_72kmh",
            "grid": {"road.speed_kmh": [float(i) for i in range(2000)], "road.seed": list(range(5000))},
        }
    }
    t0 = time.perf_counter()
    with pytest.raises(st.StudyError) as exc:
        st.parse(doc)
    elapsed = time.perf_counter() - t0
    assert "study.grid: 2000 x 5000 = 10000000 cases, more than the 100000 allowed" in str(exc.value)
    assert calls == []  # no value of either axis was looked at (the duplicate check was quadratic)
    assert elapsed < 10.0  # generous: the work is the document's lengths (measured well under 0.1 s)


def test_a_repeated_grid_value_is_still_found(monkeypatch):
    from orchestrator.apps import study as st

    doc = {"study": {"base": "class_c_72kmh", "grid": {"road.speed_kmh": [36.0, 72.0, 36.0]}}}
    with pytest.raises(st.StudyError, match=r"study.grid.'road.speed_kmh': repeated value\(s\) 36.0"):
        st.parse(doc)


def test_adaptive_steps_are_bounded_by_min_step():
    from orchestrator.apps import scenario as scn

    doc = {
        "experiment": {"stop": 1.0, "step": 0.001, "step_control": "adaptive", "min_step": 1e-12, "tolerance": 1e-14},
        "fmus": {"road": {"fmu": "road"}, "vehicle": {"fmu": "full_car"}, "occupant": {"fmu": "occupant"}},
        "road": {"mode": "harmonic"},
        "outputs": {"record": ["occupant.head_az"]},
    }
    with pytest.raises(scn.ScenarioError, match=r"min_step = 1e-12 s may take .* = 1e\+12 communication steps"):
        scn.parse(doc)
    doc["experiment"].update(min_step=1e-4, tolerance=1e-2)
    doc["experiment"]["record_interval"] = 0.001
    scn.parse(doc)  # a tenth of the step: 1e4 steps at most


@pytest.mark.fmu
def test_what_an_archive_unpacks_is_bounded_in_all(tmp_path, monkeypatch, built_fmus):
    import zipfile

    import orchestrator.apps.ssp_import as si

    archive = tmp_path / "a.ssp"
    assert main(["export-ssp", "harmonic_5hz", str(archive)]) == 0
    with zipfile.ZipFile(archive) as z:
        members = sum(i.file_size for i in z.infolist())
    monkeypatch.setattr(si, "MAX_UNPACKED_BYTES", members - 1)
    with pytest.raises(si.SSPError, match=f"unpack to {members} bytes, above the {members - 1} allowed in all"):
        si.read_ssp(archive, tmp_path / "f1")
    monkeypatch.setattr(si, "MAX_UNPACKED_BYTES", members + 1)  # the members pass, the FMUs' contents do not
    with pytest.raises(si.SSPError, match="its FMU unpacks to .* above the .* allowed .MAX_UNPACKED_BYTES"):
        si.read_ssp(archive, tmp_path / "f2")


# --- 2. caches that check what they hand out -----------------------------------------------------------------


def _rewrite_member(fmu: Path, predicate, change):
    """Rewrite the zip ``fmu`` with each member whose name satisfies ``predicate`` replaced by ``change(bytes)``."""
    import zipfile

    tmp = fmu.with_name(fmu.name + ".new")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            dst.writestr(item, change(data) if predicate(item.filename) else data)
    tmp.replace(fmu)


def _binary(fmu: Path) -> bytes:
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        return next(z.read(n) for n in z.namelist() if n.startswith("binaries/") and n.endswith(".so"))


@pytest.mark.fmu
def test_a_tampered_cached_standalone_fmu_is_rebuilt_not_run(capsys, tmp_path, built_fmus):
    from orchestrator.engine.files import cached_entry_ok
    from orchestrator.fmubuild import standalone

    path = standalone.fmu_path("road", {"amplitude": 0.02}, out_dir=tmp_path)
    original = _binary(path)
    assert cached_entry_ok(path) and not standalone.is_stale(path, "road", {"amplitude": 0.02})
    # the binary swapped for another one (here: the original with a changed byte), build_info.json untouched
    tampered = original[:-1] + bytes([original[-1] ^ 0xFF])
    _rewrite_member(path, lambda n: n.startswith("binaries/"), lambda data: tampered)
    capsys.readouterr()
    assert standalone.is_stale(path, "road", {"amplitude": 0.02})
    assert "is not the file exported there" in capsys.readouterr().err
    again = standalone.fmu_path("road", {"amplitude": 0.02}, out_dir=tmp_path)
    assert again == path and _binary(path) != tampered and cached_entry_ok(path)


def test_a_cache_entry_others_can_write_is_not_trusted(tmp_path):
    from orchestrator.engine.files import cached_entry_ok, record_digest, sha256_file

    folder = tmp_path / "cache"
    folder.mkdir(mode=0o755)
    entry = folder / "x.fmu"
    entry.write_bytes(b"made here")
    record_digest(entry, sha256_file(entry))
    assert cached_entry_ok(entry)
    folder.chmod(0o777)  # anyone could have replaced the entry and its record
    assert not cached_entry_ok(entry)
    folder.chmod(0o755)
    entry.write_bytes(b"made elsewhere")
    assert not cached_entry_ok(entry)


@pytest.mark.fmu
def test_a_changed_shared_unpacked_folder_is_unpacked_again(tmp_path, built_fmus):
    import shutil

    from orchestrator.engine.files import sha256_file
    from orchestrator.fmubuild import standalone

    src = standalone.fmu_path("road", {"amplitude": 0.03}, out_dir=tmp_path)
    first = standalone.unpacked(src, tmp_path / "shared")
    so = next((first / "binaries").rglob("*.so"))
    good = sha256_file(so)
    so.write_bytes(so.read_bytes()[:100])  # truncated in the shared folder (the audit's SIGBUS)
    again = standalone.unpacked(src, tmp_path / "shared")
    assert again is not None
    assert sha256_file(next((again / "binaries").rglob("*.so"))) == good
    shutil.rmtree(tmp_path / "shared")


def test_a_truncated_native_loop_library_is_compiled_again(tmp_path):
    """In fresh processes, as the audit found it: a library truncated after
    it was made crashed the next run with SIGBUS when loaded."""
    import subprocess
    import sys

    from orchestrator.engine.files import cached_entry_ok

    env = {**os.environ, "RIDECOMFORT_FMU_DIR": str(tmp_path)}
    probe = [sys.executable, "-c", "from orchestrator.engine import native_loop as n; print(n.library() is not None)"]

    def load():
        return subprocess.run(probe, env=env, capture_output=True, text=True, timeout=300, cwd=ROOT, check=False)

    r = load()
    assert (r.returncode, r.stdout.strip()) == (0, "True"), r.stderr
    (lib,) = (tmp_path / "master").glob("native_loop-*.so")
    size = lib.stat().st_size
    lib.write_bytes(lib.read_bytes()[: size // 3])  # truncated after it was made
    assert not cached_entry_ok(lib)
    r = load()
    assert (r.returncode, r.stdout.strip()) == (0, "True"), (r.returncode, r.stderr)
    assert lib.stat().st_size == size and cached_entry_ok(lib)


# --- 5. nothing written into the package's own folders by any route --------------------------------------------


def _listing(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_standalone_export_into_a_shipped_folder_is_refused_before_any_work(capsys):
    from orchestrator.cli import export_standalone

    folder = ROOT / "fmus" / "road"
    before = _listing(folder)
    assert export_standalone.command(["road"], out=str(folder)) == 1
    err = capsys.readouterr().err
    assert "is inside the shipped package folder" in err and "FAILED after" in err, err
    assert _listing(folder) == before  # no FMU, no lock file


def test_an_fmu_folder_inside_the_package_is_refused(capsys, tmp_path, monkeypatch):
    from orchestrator.fmubuild import builder
    from ridecomfort_analysis.outputs import OutputPathError

    data = ROOT / "ridecomfort_analysis" / "data"
    before = _listing(data)
    with pytest.raises(OutputPathError, match="inside the shipped package folder"):
        builder.build(["road"], out_dir=data)
    assert builder.main(["road", "--out", str(data)]) == 1
    monkeypatch.setenv("RIDECOMFORT_FMU_DIR", str(data))
    code, _out, err = _cli(capsys, "run", "harmonic_5hz", "--out", tmp_path / "out", "--quiet")
    assert code == 2 and "RIDECOMFORT_FMU_DIR" in err and "inside the shipped package folder" in err, err
    code, _out, err = _cli(capsys, "run", "harmonic_5hz", "--standalone", "--out", tmp_path / "out2", "--quiet")
    assert code == 2 and "inside the shipped package folder" in err, err
    assert _listing(data) == before


# --- 11. control characters refused where they enter -----------------------------------------------------------


@pytest.mark.parametrize(
    "edit, path",
    [
        (lambda d: d.update(title="short\x01harmonic"), "title"),
        (lambda d: d["road"].update(mode="harm\x1bonic"), "road.mode"),
        (lambda d: d["fmus"]["occupant"].setdefault("parameters", {}).update(parameter_set="a\x7fb"), "parameter_set"),
    ],
    ids=["title", "road-string", "fmu-string"],
)
def test_a_control_character_is_refused_naming_the_field(capsys, tmp_path, edit, path):
    import tomllib

    from orchestrator.apps import scenario as scn

    doc = tomllib.loads(SCENARIO.format(stop=0.2, extra=""))
    edit(doc)
    with pytest.raises(scn.ScenarioError) as exc:
        scn.parse(doc)
    assert any(path in p and "control character" in p for p in exc.value.problems), exc.value.problems


def test_export_ssp_of_a_title_with_a_control_character_writes_nothing(capsys, tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.2, extra="").replace('"short harmonic"', '"short\\u0007harmonic"'))
    archive = tmp_path / "out.ssp"
    code, _out, err = _cli(capsys, "export-ssp", scen, archive)
    assert code == 2 and "title: the value holds the control character '\\x07' at position 5" in err, err
    assert "Traceback" not in err and not archive.exists()


# --- 12. SIGTERM leaves no temporary folder and no lock -----------------------------------------------------


def _terminate_when(cmd, tmpdir: Path, ready, cwd, timeout=180.0):
    """Start ``cmd`` with ``TMPDIR=tmpdir``, send it SIGTERM once
    ``ready(tmpdir)`` holds, and return ``(exit code, stderr)``."""
    import signal
    import subprocess
    import time

    env = {**os.environ, "TMPDIR": str(tmpdir), "PYTHONPATH": str(ROOT)}
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not ready(tmpdir) and p.poll() is None and time.monotonic() - t0 < timeout:
            time.sleep(0.05)
        assert p.poll() is None, "the command ended before it could be terminated"
        p.send_signal(signal.SIGTERM)
        _out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    return p.returncode, err


def _has(pattern):
    return lambda folder: any(folder.glob(pattern))


@pytest.mark.fmu
def test_sigterm_of_run_archive_leaves_no_temp_folder_and_a_true_summary(tmp_path, built_fmus):
    import sys

    from ridecomfort_analysis.outputs import LOCK

    archive = tmp_path / "h.ssp"
    assert main(["export-ssp", "harmonic_5hz", str(archive)]) == 0
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "orchestrator", "run", str(archive), "--out", str(out), "--quiet"]
    code, err = _terminate_when(cmd, tmpdir, _has("ridecomfort-occupant-*"), tmp_path)
    assert code == 143, err
    assert list(tmpdir.iterdir()) == [], err  # the archive's folder and every unpacked FMU removed
    assert not (out / LOCK).exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["interrupted"] is True
    assert (out / "results.partial.csv").is_file()


@pytest.mark.fmu
def test_sigterm_of_check_leaves_no_temp_folder(tmp_path, built_fmus):
    import sys

    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    cmd = [sys.executable, "-m", "orchestrator", "check", "road"]
    code, err = _terminate_when(cmd, tmpdir, _has("rc_child_*/*"), tmp_path)  # the checks have begun
    assert code == 143 and "terminated" in err, err
    assert list(tmpdir.iterdir()) == [], err


# --- 12. one-line messages, not tracebacks --------------------------------------------------------------------


def _unwritable(folder: Path, how: str):
    """``(prefix of the command, undo)`` that makes ``folder`` unwritable for
    the command: ``read-only`` (mode 0555; as root, the child also loses
    CAP_DAC_OVERRIDE, which writes through any mode) or ``immutable``
    (``chattr +i``, root only); the test is skipped where that cannot be done."""
    import shutil
    import subprocess

    if how == "immutable":
        if os.geteuid() != 0 or not shutil.which("chattr"):
            pytest.skip("chattr +i needs root and chattr")
        if subprocess.run(["chattr", "+i", str(folder)], capture_output=True, check=False).returncode != 0:
            pytest.skip("this file system does not take the immutable attribute")
        return [], lambda: subprocess.run(["chattr", "-i", str(folder)], check=False)
    folder.chmod(0o555)
    if os.geteuid() != 0:
        return [], lambda: folder.chmod(0o755)
    if not shutil.which("setpriv"):
        folder.chmod(0o755)
        pytest.skip("as root a read-only folder needs setpriv to drop CAP_DAC_OVERRIDE")
    return ["setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--"], lambda: folder.chmod(0o755)


@pytest.mark.fmu
@pytest.mark.parametrize("how", ["read-only", "immutable"])
@pytest.mark.parametrize("standalone", [False, True], ids=["pythonfmu", "standalone"])
def test_an_fmu_folder_that_cannot_be_written_is_one_line_naming_the_variable(tmp_path, built_fmus, how, standalone):
    import shutil
    import subprocess
    import sys

    fmus = tmp_path / "fmus"
    fmus.mkdir()
    if standalone:  # the pythonfmu FMUs up to date there (they are used as they are): the export cannot be written
        for name in ("road", "full_car", "occupant"):
            shutil.copyfile(built_fmus[name], fmus / f"{name}.fmu")
    scen = _scenario(tmp_path)
    prefix, undo = _unwritable(fmus, how)
    try:
        cmd = [sys.executable, "-m", "orchestrator", "run", str(scen), "--out", str(tmp_path / "out"), "--quiet"]
        r = subprocess.run(
            prefix + cmd + (["--standalone"] if standalone else []),
            capture_output=True,
            text=True,
            env={**os.environ, "RIDECOMFORT_FMU_DIR": str(fmus), "PYTHONPATH": str(ROOT)},
            timeout=300,
            check=False,
        )
    finally:
        undo()
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    (line,) = [x for x in r.stderr.splitlines() if x.startswith("error:")]
    what = "standalone FMUs must be exported" if standalone else "full_car, occupant, road must be built"
    assert f"error: FMU folder ($RIDECOMFORT_FMU_DIR, where {what}) {fmus}" in line, line
    assert "cannot be created or written" in line, line


def test_a_lock_symlink_in_an_fmu_folder_leaves_its_target_intact(tmp_path):
    from orchestrator.fmubuild import builder

    victim = _victim(tmp_path)
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    (fmus / ".build.lock").symlink_to(victim)
    with pytest.raises(builder.BuildError, match=r"the lock file .*\.build\.lock is a symbolic link"):
        builder.build(["road"], out_dir=fmus)
    assert victim.read_text() == "precious\n"


@pytest.mark.fmu
@pytest.mark.parametrize("info", [b"[1, 2]", b'"a string"', b"not json"])
def test_a_build_info_of_another_kind_is_not_ours_and_no_traceback(capsys, tmp_path, built_fmus, info):
    import shutil

    from orchestrator.apps.ssp_import import builtin_kind
    from orchestrator.fmubuild import builder, compliance, standalone

    fmu = tmp_path / "road.fmu"
    shutil.copyfile(built_fmus["road"], fmu)
    _rewrite_member(fmu, lambda n: n == "resources/build_info.json", lambda data: info)
    assert builder.read_build_info(fmu) == {}
    assert builtin_kind(fmu) is None and not compliance.fixed_at_export(fmu)
    assert standalone.is_stale(fmu, "road")
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.2, extra="").replace('fmu = "road"', f'fmu = "{fmu}"'))
    code, _out, err = _cli(capsys, "validate", scen)
    assert code in (0, 1) and "Traceback" not in err, err


@pytest.mark.fmu
@pytest.mark.parametrize(
    "experiment, given",
    [
        ("coupling_iterations = 3", "coupling_iterations = 3"),
        ('step_control = "adaptive"', "step_control = 'adaptive'"),
    ],
)
def test_run_standalone_with_iterations_or_adaptive_steps_names_the_setting(
    capsys, tmp_path, built_fmus, experiment, given
):
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.2, extra="").replace("step = 0.001", "step = 0.001\n" + experiment))
    code, _out, err = _cli(capsys, "run", scen, "--standalone", "--out", tmp_path / "out", "--quiet")
    assert code == 2 and "Traceback" not in err, err
    assert f"--standalone: experiment.{given} repeats steps from saved FMU states" in err, err
    assert "input_timing" not in err and not (tmp_path / "out").exists()  # it named a setting the user never gave


def test_clip_line_keeps_the_head_and_says_how_much_was_cut():
    from orchestrator.cli.main import MAX_MESSAGE_LINE, clip_line

    assert clip_line("short") == "short"
    line = "a" * 10 + "b" * (MAX_MESSAGE_LINE + 90)
    assert clip_line(line) == line[:MAX_MESSAGE_LINE] + " ... [100 more characters cut]"


@pytest.mark.fmu
@pytest.mark.parametrize("command", ["validate", "run"])
def test_an_80_kb_value_gives_bounded_lines_that_say_what_was_cut(capsys, tmp_path, built_fmus, command):
    from orchestrator.cli.main import MAX_MESSAGE_LINE

    scen = _scenario(tmp_path)
    scen.write_text(scen.read_text().replace('mode = "harmonic"', f'mode = "{"x" * 80_000}"'))
    argv = [command, scen] + (["--out", tmp_path / "out", "--quiet"] if command == "run" else [])
    code, _out, err = _cli(capsys, *argv)
    assert code in (1, 2) and "Traceback" not in err, err[:3000]
    lines = err.splitlines()
    assert max(len(x) for x in lines) <= MAX_MESSAGE_LINE + 40, [len(x) for x in lines]
    (cut,) = [x for x in lines if "more characters cut]" in x]
    assert "fmus.road.parameters.mode = 'xxx" in cut  # the head: what is wrong, where


@pytest.mark.fmu
def test_standalone_export_failures_are_one_line(capsys, tmp_path, built_fmus):
    scen = _scenario(tmp_path, extra="[fmus.vehicle.parameters]\nsprung_mass = 1e308")
    code, _out, err = _cli(capsys, "run", scen, "--standalone", "--out", tmp_path / "out", "--quiet")
    assert code == 2 and "Traceback" not in err, err  # the reason the export gives (it names the values)
    assert "shape (28,), expected (28,)" not in err
    assert len([line for line in err.splitlines() if line.startswith("error:")]) == 1


@pytest.fixture
def tcp_service():
    """A TCP service on localhost that is not a Dask scheduler: ``start(reply)``
    returns its address; it accepts and sends ``reply`` (b"": stays silent)."""
    import socket
    import threading

    servers = []

    def start(reply: bytes) -> str:
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen(4)
        servers.append(s)
        held = []

        def serve():
            while True:
                try:
                    c, _ = s.accept()
                except OSError:
                    return
                held.append(c)
                if reply:
                    c.sendall(reply)

        threading.Thread(target=serve, daemon=True).start()
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"

    yield start
    for s in servers:
        s.close()


@pytest.mark.parametrize(
    "reply, message",
    [
        (b"", "nothing answered as a Dask scheduler within 3 s"),
        (b"HTTP/1.1 200 OK\r\n\r\n" * 64, "a service answers there, but not in Dask's protocol"),
    ],
    ids=["silent", "another-protocol"],
)
def test_a_scheduler_address_of_another_service_is_a_bounded_one_line_error(tcp_service, reply, message):
    import time

    from orchestrator.apps.executors import DaskExecutor, ExecutorError

    address = tcp_service(reply)
    t0 = time.monotonic()
    with pytest.raises(ExecutorError, match=message) as exc:
        DaskExecutor(scheduler=address, timeout=1.0).client()
    assert "\n" not in str(exc.value)
    assert time.monotonic() - t0 < 60  # bounded (about the timeout plus 2 s; it hung without end)


# --- 12. settings that were silently ignored ------------------------------------------------------------------


@pytest.mark.fmu
def test_a_seat_told_another_occupant_than_the_one_it_carries_is_refused(capsys, tmp_path, built_fmus):
    scen = _seat_scenario(tmp_path, 'backrest_angle = 10.0\noccupant_parameter_set = "initial"')
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 1, err
    assert "fmus.seat.parameters.backrest_angle = 10.0 differs from the backrest_angle of the occupant" in err
    assert "fmus.seat.parameters.occupant_parameter_set = 'initial' differs from the parameter_set" in err
    same = _seat_scenario(tmp_path, 'backrest_angle = 24.0\noccupant_parameter_set = "identified"')
    assert _cli(capsys, "validate", same)[0] == 0  # the occupant's own values (24 deg, the default set)


@pytest.mark.fmu
def test_the_finite_value_check_takes_every_seat_point_of_a_vehicle(capsys, built_fmus):
    code, _out, err = _cli(capsys, "validate", "driver_and_rear_passenger")  # full_car_4seats: 4 seat points
    assert code == 0, err


@pytest.mark.fmu
@pytest.mark.parametrize(
    "experiment, unused",
    [
        ("tolerance = 1e-4", "experiment.tolerance = 0.0001 is not used: it is for step_control = 'adaptive'"),
        ("coupling_tolerance = 1e-3", "experiment.coupling_tolerance = 0.001 is not used: it is for iterated"),
        (
            "coupling_tolerance = 1e-3\ncoupling_relaxation = 0.5",
            "experiment.coupling_tolerance = 0.001, coupling_relaxation = 0.5 are not used: they are for iterated",
        ),
        ('step_control = "adaptive"\ntolerance = 1e-4', None),
        ("coupling_iterations = 3\ncoupling_tolerance = 1e-3\ncoupling_relaxation = 0.5", None),
    ],
)
def test_settings_where_they_do_not_apply_are_warned_about(capsys, tmp_path, built_fmus, experiment, unused):
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.2, extra="").replace("step = 0.001", "step = 0.001\n" + experiment))
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 0, err
    if unused is None:
        assert "is not used" not in err and "are not used" not in err, err
        return
    assert f"warning: {unused}" in err, err
    code, _out, err = _cli(capsys, "run", scen, "--out", tmp_path / "out", "--quiet")
    assert code == 0 and unused in err, err
    assert any(unused in w for w in json.loads((tmp_path / "out" / "summary.json").read_text())["input_warnings"])


@pytest.mark.fmu
def test_a_record_shorter_than_the_running_rms_window_is_warned_about(capsys, tmp_path, built_fmus):
    """A run whose evaluated part is shorter than ISO 2631-1's 1 s running
    r.m.s. window works but can give no ISO 2631-1 result (nor can any case
    of a sweep on it): validate says so before, run in its input warnings."""
    short = "the record ISO 2631-1 evaluates is 0.5 s"
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(stop=0.5, extra=""))
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 0 and f"warning: {short}" in err and "1 s running r.m.s. window (clause 6.3.1)" in err, err
    code, _out, err = _cli(capsys, "run", scen, "--out", tmp_path / "out", "--quiet", "--no-plots")
    assert code == 0, err
    assert any(short in w for w in json.loads((tmp_path / "out" / "summary.json").read_text())["input_warnings"])
    scen.write_text(SCENARIO.format(stop=1.2, extra=""))  # 1.2 s evaluated: no warning
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 0 and "running r.m.s. window" not in err, err


def test_an_ssp_export_carries_only_the_settings_that_apply():
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.ssp import scenario_settings

    def experiment(**ex):
        fmus = {"road": {"fmu": "road"}, "vehicle": {"fmu": "full_car"}, "occupant": {"fmu": "occupant"}}
        doc = {"experiment": {"stop": 0.1, "step": 0.001, **ex}, "fmus": fmus, "road": {"mode": "harmonic"}}
        return scenario_settings(scn.parse(doc))["experiment"]

    fixed = experiment()
    assert not {"tolerance", "min_step", "max_step", "coupling_tolerance", "coupling_relaxation"} & set(fixed)
    adaptive = experiment(step_control="adaptive", tolerance=1e-3)
    assert adaptive["tolerance"] == 1e-3 and "coupling_tolerance" not in adaptive
    iterated = experiment(coupling_iterations=4, coupling_tolerance=1e-4)
    assert iterated["coupling_tolerance"] == 1e-4 and iterated["coupling_relaxation"] == 1.0
    assert "tolerance" not in iterated


STUDY_WITH_PLOT = """
[study]
title = "tiny"
base = "{base}"
[study.set]
"experiment.stop" = 1.3
"iso2631.discard_initial" = 0.2
[study.grid]
"road.speed_kmh" = [36.0, 72.0]
[[study.plots]]
kind = "line"
x = "road.speed_kmh"
metric = "{metric}"
"""


@pytest.mark.parametrize(
    "base, metric, near",
    [
        ("class_c_72kmh", "head.z.nonsense", None),
        ("class_c_72kmh", "hed.z.aw", "did you mean head.z.aw"),
        ("class_c_72kmh", "head.y.aw", "did you mean head.z.aw"),  # an axis the scenario does not evaluate
        ("cushion_seat", "seats.seat.seat_rms_percen", "did you mean seats.seat.seat_rms_percent"),
        ("driver_and_rear_passenger", "occupants.passenger.head.z.aw", None),  # no occupant of that name
    ],
)
def test_an_unknown_plot_metric_is_refused_before_the_study_runs(tmp_path, base, metric, near):
    from orchestrator.apps.study import StudyError, load

    path = tmp_path / "st.toml"
    path.write_text(STUDY_WITH_PLOT.format(base=base, metric=metric))
    with pytest.raises(StudyError) as info:
        load(path)
    assert f"study.plots[0].metric = {metric!r} is not a column of cases.csv" in str(info.value)
    if near:
        assert near in str(info.value), info.value


@pytest.mark.parametrize(
    "base, metric",
    [
        ("class_c_72kmh", "seat.z.health.eq_B1.zone_code"),
        ("class_c_72kmh", "head.a_v_comfort"),
        ("cushion_seat", "seats.seat.seat_rms_percent"),
        ("driver_and_rear_passenger", "occupants.rear_passenger.head.z.aw"),
    ],
)
def test_a_plot_metric_of_a_column_the_cases_get_is_accepted(tmp_path, base, metric):
    from orchestrator.apps.study import load

    path = tmp_path / "st.toml"
    path.write_text(STUDY_WITH_PLOT.format(base=base, metric=metric))
    assert load(path).plots[0]["metric"] == metric


@pytest.mark.fmu
def test_a_parameter_given_twice_in_one_set_is_refused(tmp_path, built_fmus):
    import zipfile

    from orchestrator.apps.ssp_import import SSPError, read_ssp

    base = tmp_path / "base.ssp"
    assert main(["export-ssp", "harmonic_5hz", str(base)]) == 0
    path = tmp_path / "twice.ssp"
    one = '<ssv:Parameter name="amplitude"><ssv:Real value="0.025" unit="m"/></ssv:Parameter>'
    with zipfile.ZipFile(base) as src, zipfile.ZipFile(path, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                text = data.decode()
                assert one in text
                data = text.replace(one, one + one.replace("0.025", "0.5")).encode()
            dst.writestr(item, data)
    with pytest.raises(SSPError, match="ssv:Parameter 'amplitude' is given twice in one parameter set"):
        read_ssp(path, tmp_path / "fmus")


@pytest.mark.fmu
def test_seat_parameters_the_seat_does_not_use_are_refused(capsys, tmp_path, built_fmus):
    scen = _seat_scenario(tmp_path, "suspension_stiffness = 2e4\nfree_travel = 0.05")  # a cushion seat: no suspension
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 1 and "suspension_stiffness, free_travel would be ignored: a seat without a suspension" in err
    text = scen.read_text().replace('preset = "cushion"', 'preset = "rigid"')
    scen.write_text(text.replace("suspension_stiffness = 2e4\nfree_travel = 0.05", "cushion_damping_z = 300.0"))
    code, _out, err = _cli(capsys, "validate", scen)
    assert code == 1 and "cushion_damping_z would be ignored: a rigid seat" in err, err
