"""The native loader (``fmus/native/fmi2_python_loader.c``,
``orchestrator/fmubuild/native_loader.py``): the built FMUs run in native hosts with a
clean environment, failures are logged instead of crashing, refused calls
return ``fmi2Error``, and resource paths with any character work.

The native host is ``tests/native/fmi2_test_host.c``, compiled here with the
system C compiler and run under an empty environment (no LD_PRELOAD, no
PYTHONPATH); the Ecos CLI from ``ecospy`` too when it runs here. Skipped, with
the reason, without a C compiler or Ecos.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from orchestrator.fmubuild import native_loader
from orchestrator.fmubuild.compliance import FmuInstance

pytestmark = pytest.mark.fmu

HERE = Path(__file__).resolve().parent
HOST_SOURCE = HERE / "native" / "fmi2_test_host.c"
H = 1e-3  # [s]
N = 40
AMPLITUDE, FREQUENCY = 1e-3, 4.0  # seat sine [m], [Hz]
SEAT = ("seat_z", "seat_vz", "seat_az")
OUTPUTS = ("head_az", "force_total_z")
PYENV = Path.home() / ".pyenv" / "versions"


# --- fixtures and helpers ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = native_loader.find_compiler()
    if cc is None:
        pytest.skip("no C compiler (cc, gcc or clang) for the native test host: apt-get install gcc")
    exe = tmp_path_factory.mktemp("host") / "fmi2_test_host"
    r = subprocess.run(
        [cc, "-O1", "-Wall", "-o", str(exe), str(HOST_SOURCE), "-ldl", "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    return exe


@pytest.fixture(scope="module")
def occupant(built_fmus):
    path = built_fmus["occupant"]
    with zipfile.ZipFile(path) as zf:
        info = json.loads(zf.read("resources/build_info.json"))
    entry = info.get("native_loader", {})
    if not entry.get("installed"):
        pytest.skip(f"the occupant FMU was built without the native loader: {entry.get('reason', 'no entry')}")
    return path


class Unpacked:
    """An FMU unpacked into ``folder``, with what the native host needs."""

    def __init__(self, fmu: Path, folder: Path):
        from fmpy import read_model_description

        folder.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
        self.folder = folder
        self.md = read_model_description(str(folder))
        self.ident = self.md.coSimulation.modelIdentifier
        self.binary = folder / "binaries" / "linux64" / f"{self.ident}.so"
        self.uri = (folder / "resources").as_uri()  # percent-encoded, as FMPy makes it
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}


class HostRun(NamedTuple):
    rc: int  # exit code: 0 all OK, 2 instantiate returned NULL, 3 a call failed
    logs: list  # "STATUS CATEGORY MESSAGE" per logger call
    out: np.ndarray  # per step: time and outputs
    status: list  # "status CALL CODE" of the failed call
    text: str  # everything printed
    stderr: str  # what went to stderr (the loader writes a failure to start there, whatever the host logs)
    env: str  # "PYTHONHOME=... PYTHONPATH=..." after instantiation


def run_host(host, fmu: Unpacked, env=None, uri=None, steps=N, nan_step=None):
    """Run the native host on ``fmu`` (empty environment unless ``env``)."""
    args = [
        str(host),
        str(fmu.binary),
        uri or fmu.uri,
        fmu.md.guid,
        str(steps),
        repr(H),
        ",".join(str(fmu.vr[n]) for n in SEAT),
        ",".join(str(fmu.vr[n]) for n in OUTPUTS),
        repr(AMPLITUDE),
        repr(FREQUENCY),
    ]
    if nan_step is not None:
        args.append(str(nan_step))
    r = subprocess.run(args, capture_output=True, text=True, env={} if env is None else env, timeout=120, check=False)
    assert r.returncode >= 0, f"the host died of signal {-r.returncode}:\n{r.stdout}\n{r.stderr}"
    lines = r.stdout.splitlines()
    return HostRun(
        r.returncode,
        [ln[4:] for ln in lines if ln.startswith("log ")],
        np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("out ")]),
        [ln for ln in lines if ln.startswith("status ")],
        r.stdout + r.stderr,
        r.stderr,
        next((ln[4:] for ln in lines if ln.startswith("env ")), ""),
    )


def fmpy_reference(fmu_path, unzipdir=None, steps=N):
    """The native host's inputs and outputs, through FMPy."""
    w = 2 * math.pi * FREQUENCY
    rows = []
    with FmuInstance(fmu_path, "reference", unzipdir=None if unzipdir is None else str(unzipdir)) as inst:
        inst.initialize()
        for k in range(steps):
            t = k * H
            s, c = math.sin(w * t), math.cos(w * t)
            inst.set(seat_z=AMPLITUDE * s, seat_vz=AMPLITUDE * w * c, seat_az=-AMPLITUDE * w * w * s)
            inst.slave.doStep(t, H)
            rows.append([t + H, *inst.get(*OUTPUTS)])
    return np.array(rows)


# --- the build -----------------------------------------------------------------------------------------------


def test_loader_exports_what_pythonfmu_exports(occupant, tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm (binutils) to list the exported symbols")
    fmu = Unpacked(occupant, tmp_path / "fmu")
    real = fmu.binary.with_name(f"{fmu.ident}{native_loader.REAL_SUFFIX}.so")

    def exported(path):
        r = subprocess.run([nm, "-D", "--defined-only", str(path)], capture_output=True, text=True, check=True)
        return {ln.split()[-1] for ln in r.stdout.splitlines() if ln.split()[-1].startswith("fmi2")}

    assert exported(fmu.binary) == exported(real)
    assert len(exported(fmu.binary)) == 34
    hint = (fmu.folder / native_loader.HINT_FILE).read_text()
    assert f"version={sys.version_info.major}.{sys.version_info.minor}" in hint
    r = subprocess.run(["ldd", str(fmu.binary)], capture_output=True, text=True, check=False)
    if r.returncode == 0:
        assert "libpython" not in r.stdout and "libstdc++" not in r.stdout  # libc (and libdl) only


def test_without_a_compiler_the_fmu_ships_as_pythonfmu_made_it(occupant, tmp_path, monkeypatch):
    plain = native_loader.remove_from(occupant, tmp_path / "plain.fmu")
    with zipfile.ZipFile(plain) as zf:
        names = zf.namelist()
    assert "binaries/linux64/RidecomfortOccupant.so" in names and native_loader.HINT_FILE not in names
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    native_loader._compiled.cache_clear()
    try:
        with pytest.warns(UserWarning, match="without the native loader"):
            entry = native_loader.install_into(plain, "RidecomfortOccupant")
    finally:
        native_loader._compiled.cache_clear()
    assert entry["installed"] is False and "no-such-cc" in entry["reason"]
    with zipfile.ZipFile(plain) as zf:
        assert sorted(zf.namelist()) == sorted(names)
        assert json.loads(zf.read("resources/build_info.json"))["native_loader"] == entry
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(native_loader.CompilerNotFoundError, match="cc, gcc, clang"):
        native_loader.compile_loader(tmp_path / "x.so")


def test_the_build_stamp_covers_the_loader(monkeypatch, tmp_path):
    from orchestrator.fmubuild import builder

    before = builder.source_hash("occupant")
    other = tmp_path / native_loader.SOURCE.name
    other.write_text(native_loader.SOURCE.read_text() + "\n/* changed */\n")
    monkeypatch.setattr(native_loader, "SOURCES", (other, native_loader.SOURCES[1]))
    assert builder.source_hash("occupant") != before


def test_the_fmus_own_documentation_describes_the_loader(built_fmus):
    """What each FMU says of itself (documentation/README.md, written by the
    builder from the FMU's folder): no hand-preloaded libpython, NaN after
    an error, and the fmi2Error of the loader (not pythonfmu's fmi2Discard
    only)."""
    for name in ("occupant", "road", "full_car"):
        with zipfile.ZipFile(built_fmus[name]) as zf:
            text = zf.read("documentation/README.md").decode()
        assert "LD_PRELOAD" not in text and "native loader" in text, name
        assert "NaN" in text and "fmi2Error" in text and "RIDECOMFORT_LIBPYTHON" in text, name


def test_python_hint_names_this_interpreter():
    hint = native_loader.python_hint()
    assert hint["version"] == f"{sys.version_info.major}.{sys.version_info.minor}"
    assert hint["home"] == sys.base_prefix and hint["exec_home"] == sys.base_exec_prefix  # not a venv's prefix
    assert (Path(hint["home"]) / "lib" / f"python{hint['version']}" / "os.py").is_file()
    assert any((Path(p) / "numpy").is_dir() for p in hint["pythonpath"])
    if hint["libpython"]:
        assert Path(hint["libpython"]).is_file() and "libpython" in hint["libpython"]


# --- a native host, clean environment ---------------------------------------------------------------------------


@pytest.mark.parametrize("path", [None, "/usr/bin:/bin"], ids=["no PATH", "ordinary PATH"])
def test_native_host_runs_the_occupant_like_fmpy(host, occupant, tmp_path, path):
    """With no environment at all, and with an ordinary PATH whose python3
    (Debian's here) may be another installation of the same version: the
    interpreter gets the build's home, not one found from PATH; the
    environment is as it was once the instance exists."""
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, env=None if path is None else {"PATH": path})
    assert r.rc == 0 and not r.status, r.text
    assert r.env == "PYTHONHOME=(unset) PYTHONPATH=(unset)", r.env
    assert not [m for m in r.logs if m.startswith(("3 ", "4 "))], r.logs
    want = fmpy_reference(occupant)
    assert r.out.shape == want.shape == (N, 1 + len(OUTPUTS))
    assert np.max(np.abs(want[:, 1])) > 0.01  # the head moves
    np.testing.assert_allclose(r.out, want, rtol=1e-12, atol=0)


# ld.so's own strncmp over the rpath strings it copied reads 8 bytes at a time past their end
# (a known false positive of valgrind's memcheck in glibc's is_dst, nothing of ours)
VALGRIND_SUPPRESSIONS = """{
   ld.so-is_dst-wordwise-strncmp
   Memcheck:Addr8
   fun:strncmp
   fun:is_dst
}
"""


@pytest.mark.parametrize("nan_step", [None, 3], ids=["clean", "refused"])
def test_the_native_host_exits_without_a_memory_error(host, occupant, tmp_path, nan_step):
    """The host exits with the FMU still loaded, as most native hosts do
    (Ecos among them). pythonfmu 0.7 then released its interpreter state a
    second time at exit, a use-after-free that now and then aborted the host
    ("corrupted double-linked list", seen in Ecos on a refused value); the
    loader's exit handler prevents it. Under valgrind the use-after-free shows
    on every run, so this finds it deterministically: no memory error at all
    in the whole process, after a clean run and after a refused call."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("no valgrind for the memory check of the native host: apt-get install valgrind")
    supp = tmp_path / "ld.supp"
    supp.write_text(VALGRIND_SUPPRESSIONS)
    fmu = Unpacked(occupant, tmp_path / "fmu")
    log = tmp_path / "valgrind.txt"
    args = [str(fmu.binary), fmu.uri, fmu.md.guid, "6", repr(H)]
    args += [",".join(str(fmu.vr[n]) for n in SEAT), ",".join(str(fmu.vr[n]) for n in OUTPUTS)]
    args += [repr(AMPLITUDE), repr(FREQUENCY)] + ([] if nan_step is None else [str(nan_step)])
    r = subprocess.run(
        [valgrind, "-q", "--error-exitcode=99", f"--suppressions={supp}", f"--log-file={log}", str(host), *args],
        capture_output=True,
        text=True,
        env={},
        timeout=300,
        check=False,
    )
    report = log.read_text()
    assert r.returncode == (0 if nan_step is None else 3), f"exit {r.returncode}\n{r.stdout}\n{report[-4000:]}"
    assert "Invalid" not in report and "uninitialised" not in report, report[-4000:]


#: an FMPy host: the orchestrator's master, pickled by the test, co-simulates and the process exits as usual
_FMPY_HOST = """
import json, pickle, sys
import numpy as np
with open(sys.argv[1], "rb") as f:
    master = pickle.load(f)
res = master.run()
heads = [v for k, v in res.columns.items() if k.endswith(".head_az")]
print(json.dumps({"complete": res.complete, "rows": len(res.time), "heads": len(heads),
                  "finite": bool(all(np.isfinite(v).all() for v in heads))}))
"""


@pytest.mark.slow
def test_fmpy_runs_two_occupants_without_a_memory_error(built_fmus, tmp_path):
    """driver_and_rear_passenger (road, full car and two occupant instances:
    four pythonfmu FMUs) for five steps in FMPy, the whole process under
    valgrind. FMPy unloads each FMU in fmi2FreeInstance, but glibc keeps the
    first pythonfmu binary of a process loaded to the end (it defines C++
    unique symbols), and with its loader gone pythonfmu 0.7 released its
    interpreter state twice at exit: about one run in fifty of the scenario
    ended in "corrupted double-linked list", and valgrind showed the invalid
    read in finalizePythonInterpreter on every run. No invalid read, write or
    free in the whole process, its exit included (uninitialised values are
    not checked: CPython's start-up has some valgrind cannot follow)."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("no valgrind for the memory check of the FMPy host: apt-get install valgrind")
    from conftest import shipped_experiment

    from orchestrator.apps.run import master_for
    from orchestrator.apps.scenario import validate

    sc = shipped_experiment("driver_and_rear_passenger", 0.005, iso2631={"discard_initial": 0.0})
    paths = {name: built_fmus[entry.fmu] for name, entry in sc.fmus.items()}
    assert sorted(e.fmu for e in sc.fmus.values()) == ["full_car_4seats", "occupant", "occupant", "road"]
    assert not validate(sc, paths)
    (tmp_path / "master.pickle").write_bytes(pickle.dumps(master_for(sc, paths, echo=False)))
    supp = tmp_path / "ld.supp"
    supp.write_text(VALGRIND_SUPPRESSIONS)
    log = tmp_path / "valgrind.txt"
    cmd = [valgrind, "-q", "--undef-value-errors=no", "--error-exitcode=99", f"--suppressions={supp}"]
    cmd += [f"--log-file={log}", sys.executable, "-c", _FMPY_HOST, str(tmp_path / "master.pickle")]
    # PYTHONMALLOC=malloc: every Python object from malloc, which valgrind watches (pymalloc's arenas it cannot)
    env = {**os.environ, "PYTHONMALLOC": "malloc"}
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=900, check=False)
    report = log.read_text()
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout}\n{r.stderr[-2000:]}\n{report[-6000:]}"
    for error in ("Invalid read", "Invalid write", "Invalid free", "Mismatched free"):
        assert error not in report, report[-6000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out == {"complete": True, "rows": 6, "heads": 2, "finite": True}, out


def test_missing_libpython_is_logged_and_instantiate_returns_null(host, occupant, tmp_path):
    fmu = Unpacked(occupant, tmp_path / "fmu")
    (fmu.folder / native_loader.HINT_FILE).write_text("libpython=/no/such/libpython3.11.so.1.0\n")
    missing = str(tmp_path / "nowhere" / "libpython3.11.so.1.0")
    r = run_host(host, fmu, env={"RIDECOMFORT_LIBPYTHON": missing})
    assert r.rc == 2 and "instantiate NULL" in r.text, r.text
    assert len(r.logs) == 1 and r.logs[0].startswith("3 logStatusError "), r.logs
    assert missing in r.logs[0] and "RIDECOMFORT_LIBPYTHON" in r.logs[0] and "Python >= 3.11" in r.logs[0]
    # on stderr too, whatever the host does with its log (Ecos shows FMU messages at --logLevel debug only)
    assert "logStatusError" in r.stderr and missing in r.stderr, r.stderr


def test_unusable_hint_falls_back_or_says_why(host, occupant, tmp_path):
    """Hint broken, no override: the well-known sonames are tried; either one
    of them runs the FMU or the log says what was tried. Never a crash."""
    fmu = Unpacked(occupant, tmp_path / "fmu")
    (fmu.folder / native_loader.HINT_FILE).write_text("libpython=/no/such/libpython3.11.so.1.0\n")
    r = run_host(host, fmu, steps=3)
    if r.rc == 0:
        assert r.out.shape == (3, 3)
    else:  # no libpython found (the log lists the hint's), or another one without numpy
        assert r.rc == 2, r.text
        assert any(m.startswith("3 logStatusError") and "RIDECOMFORT_" in m for m in r.logs), r.logs


def test_missing_numpy_is_logged_with_the_fix(host, occupant, tmp_path):
    fake = tmp_path / "no_numpy" / "numpy"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text('raise ImportError("numpy is not installed here (test)")\n')
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, env={"RIDECOMFORT_PYTHONPATH": str(fake.parent)})
    assert r.rc == 2 and "instantiate NULL" in r.text, r.text
    err = [m for m in r.logs if m.startswith("3 logStatusError ")]
    assert err and "numpy is not installed here (test)" in err[-1] and "RIDECOMFORT_PYTHONPATH" in err[-1], r.logs


def test_a_syntax_error_in_the_fmus_code_is_named_first_without_advice_on_python(host, occupant, tmp_path):
    """The FMU's own module does not compile (issue 24, point 9): the log names
    the SyntaxError, its file and its line first, and does not send the user
    after numpy or the Python environment (which the message did before)."""
    fmu = Unpacked(occupant, tmp_path / "fmu")
    module = (fmu.folder / "resources" / "slavemodule.txt").read_text().strip()
    script = fmu.folder / "resources" / f"{module}.py"
    lines = script.read_text().splitlines(keepends=True)
    script.write_text("".join(lines) + "def broken(:\n")  # the line after the module's last
    r = run_host(host, fmu)
    assert r.rc == 2 and "instantiate NULL" in r.text, r.text
    err = [m for m in r.logs if m.startswith("3 logStatusError ")]
    assert err, r.logs
    first = err[-1].split("\n")[0]
    assert (
        f"the FMU's own Python code is broken: SyntaxError: invalid syntax ({module}.py, line {len(lines) + 1})"
        in first
    ), err
    assert (
        "numpy" not in err[-1]
        and "RIDECOMFORT_" not in err[-1]
        and "the Python environment is not the cause" in err[-1]
    )


@pytest.mark.parametrize("version", ["3.13", "3.12"])
def test_another_python_without_numpy_is_logged(host, occupant, tmp_path, version):
    libs = sorted(PYENV.glob(f"{version}*/lib/libpython{version}.so.1.0"))
    if not libs:
        pytest.skip(f"no Python {version} with a shared libpython under {PYENV}")
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, env={"RIDECOMFORT_LIBPYTHON": str(libs[-1])})
    if r.rc == 0:  # that Python has numpy after all: the FMU runs on it
        assert r.out.shape == (N, 3)
        return
    assert r.rc == 2, r.text
    assert any("No module named 'numpy'" in m and f"Python {version}" in m for m in r.logs), r.logs


def test_a_host_process_with_python_3_10_gets_advice_that_helps(host, occupant, tmp_path):
    """A host that brings its own Python 3.10 (a Python host, or a native
    one with that libpython preloaded): the FMU runs in that interpreter, so
    the loader's variables cannot help; the message says to run the host
    with Python >= 3.11 instead of pointing to them."""
    libs = sorted(PYENV.glob("3.10*/lib/libpython3.10.so.1.0"))
    if not libs:
        pytest.skip(f"no Python 3.10 with a shared libpython under {PYENV}")
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, env={"LD_PRELOAD": str(libs[-1])})
    assert r.rc == 2 and "instantiate NULL" in r.text, r.text
    (msg,) = [m for m in r.logs if m.startswith("3 logStatusError")]
    assert "host process's Python, which is Python 3.10" in msg and "run the host with Python 3.11 or newer" in msg
    assert "RIDECOMFORT_PYTHONPATH" not in msg, msg  # no advice that cannot take effect


def test_a_too_old_python_is_refused_with_the_reason(host, occupant, tmp_path):
    libs = sorted(PYENV.glob("3.10*/lib/libpython3.10.so.1.0"))
    if not libs:
        pytest.skip(f"no Python 3.10 with a shared libpython under {PYENV}")
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, env={"RIDECOMFORT_LIBPYTHON": str(libs[-1])})
    assert r.rc == 2 and any("needs Python >= 3.11" in m for m in r.logs), r.text


# --- r.status that tells the truth ---------------------------------------------------------------------------


def test_refused_set_real_returns_error_in_fmpy(occupant):
    from fmpy.fmi1 import FMICallException

    with FmuInstance(occupant, "nan") as inst:
        inst.initialize()
        inst.slave.doStep(0.0, H)
        with pytest.raises(FMICallException) as exc:
            inst.set(seat_z=math.nan)
        assert exc.value.status == 3  # fmi2Error, not the OK pythonfmu alone returns
        assert any("seat_z = nan" in m for m in inst.errors())
        with pytest.raises(FMICallException) as exc:
            inst.slave.doStep(H, H)
        assert exc.value.status == 3  # the instance is in its error state
        with pytest.raises(FMICallException) as exc:  # a bad step size alone: refused, instance usable
            inst.slave.reset()
            inst.initialize()
            inst.slave.doStep(0.0, 0.0)
        assert exc.value.status == 2
        inst.slave.doStep(0.0, H)
        with pytest.raises(FMICallException) as exc:  # after fmi2Reset the channel is attached again
            inst.set(seat_vz=math.inf)
        assert exc.value.status == 3


def test_refused_set_real_returns_error_in_the_native_host(host, occupant, tmp_path):
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, steps=10, nan_step=4)
    assert r.rc == 3 and r.status == ["status fmi2SetReal 3"], r.text
    assert len(r.out) == 4  # four good steps, then the host stopped
    assert any(m.startswith("3 logStatusError") and "seat_z = nan" in m for m in r.logs), r.logs


def test_status_channel_takes_only_its_own_message():
    sys.path.insert(0, str(HERE.parent / "fmus"))
    try:
        import ridecomfort_fmi as glue
    finally:
        sys.path.pop(0)
    import ctypes

    class Adapter:
        status_cell = None

    a = Adapter()
    cell = ctypes.c_int(0)
    assert not glue.attach_status_cell(a, [3], [glue.STATUS_CHANNEL_PREFIX + str(ctypes.addressof(cell))])
    assert not glue.attach_status_cell(a, [glue.STATUS_CHANNEL_VR], ["something else"])
    assert a.status_cell is None
    assert glue.attach_status_cell(a, [glue.STATUS_CHANNEL_VR], [glue.STATUS_CHANNEL_PREFIX + "x"])
    assert a.status_cell is None  # malformed: taken, nothing attached
    assert glue.attach_status_cell(
        a, [glue.STATUS_CHANNEL_VR], [glue.STATUS_CHANNEL_PREFIX + str(ctypes.addressof(cell))]
    )
    glue.report_error_status(a.status_cell)
    assert cell.value == 1


# --- resource paths --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["dir ü#%", "a%20b ü#%"])
def test_any_resource_path_works_in_fmpy_and_the_native_host(host, occupant, tmp_path, name):
    fmu = Unpacked(occupant, tmp_path / name / "occupant")
    want = fmpy_reference(occupant)
    got = fmpy_reference(occupant, unzipdir=fmu.folder)  # FMPy percent-encodes the URI
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    raw = "file://" + str(fmu.folder / "resources")  # a host that pastes the path without encoding it
    for uri in (fmu.uri, raw, str(fmu.folder / "resources")):
        r = run_host(host, fmu, env={"TMPDIR": str(tmpdir)}, uri=uri)
        assert r.rc == 0, r.text
        np.testing.assert_allclose(r.out, want, rtol=1e-12, atol=0)
    assert list(tmpdir.iterdir()) == []  # the link for a literal %20 went with fmi2FreeInstance


def test_a_resource_location_that_is_no_local_folder_is_refused(host, occupant, tmp_path):
    fmu = Unpacked(occupant, tmp_path / "fmu")
    r = run_host(host, fmu, uri="file://elsewhere/x/resources")
    assert r.rc == 2 and any("remote host" in m for m in r.logs), r.text


# --- Ecos --------------------------------------------------------------------------------------------------------


def _ecos(tmp: Path) -> Path:
    """The Ecos CLI (:func:`orchestrator.apps.hosts.ecos_executable`), or the test
    skipped naming what is missing (ecospy, or Debian's libtbb12)."""
    from orchestrator.apps.hosts import HostUnavailable, ecos_executable

    try:
        return ecos_executable(tmp)
    except HostUnavailable as exc:
        pytest.skip(str(exc))


def test_ecos_runs_the_exported_ssp_with_no_environment(built_fmus, tmp_path):
    exe = _ecos(tmp_path)
    ssp = tmp_path / "class_c.ssp"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", "export-ssp", "class_c_72kmh", str(ssp)],
        capture_output=True,
        text=True,
        cwd=HERE.parent,
        env=env,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    with zipfile.ZipFile(ssp) as zf:
        fmus = [n for n in zf.namelist() if n.endswith(".fmu")]
        for n in fmus:
            info = json.loads(zipfile.ZipFile(zf.open(n)).read("resources/build_info.json"))
            if not info.get("native_loader", {}).get("installed"):
                pytest.skip(f"{n} was built without the native loader")
    stop = 0.2
    r = subprocess.run(
        [str(exe), "simulate", "--path", str(ssp), "--stopTime", repr(stop), "--stepSize", repr(H), "--noParallel"]
        + ["--parameterSet", "initialValues", "--logLevel", "warn"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={},
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    csvs = list(tmp_path.glob("*.csv"))
    assert csvs, r.stdout + r.stderr
    data = np.genfromtxt(csvs[0], delimiter=",", names=True, autostrip=True)
    assert len(data) >= round(stop / H)
    head = [n for n in data.dtype.names if n.endswith("head_az") or "head_azREAL" in n]
    assert head, data.dtype.names
    values = np.concatenate([data[n] for n in head])
    assert np.all(np.isfinite(values)) and np.max(np.abs(values)) > 0
