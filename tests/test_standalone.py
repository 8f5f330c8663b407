"""Standalone C FMUs (orchestrator/fmubuild/standalone.py, fmus/standalone/): parity
with the pythonfmu FMUs and with the core, no Python at run time, fixed
parameters, FMU state, every road mode, the compliance suite, ``run
--standalone``, ``fmpy compile`` from the FMU's own sources and third-party
hosts (libcosim, the Ecos CLI with an empty environment)."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import import_or_skip

from orchestrator.engine.fmuhost import FmuInstance
from orchestrator.fmubuild import builder, standalone
from orchestrator.fmubuild.compliance import _run, run_checks

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("occupant", "full_car", "half_car", "quarter_car", "road")


@pytest.fixture(scope="session")
def standalone_fmus(built_fmus):
    """Every FMU exported as a standalone FMU with its start values."""
    out = standalone.default_out_dir()
    jobs = {out / f"{n}.fmu": (n, {}) for n in NAMES}
    standalone.build(jobs)
    return {p.stem: p for p in jobs}


def _rel(a, b):
    """Largest difference over the largest magnitude, per output column."""
    scale = np.maximum(np.abs(a).max(axis=0), 1e-300)
    return float((np.abs(a - b).max(axis=0) / scale).max())


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2)))


@pytest.mark.parametrize("name", NAMES)
def test_standalone_fmu_matches_its_pythonfmu_fmu(built_fmus, standalone_fmus, name):
    """The compliance stimulus (2 Hz sines on every input) through both
    builds: the same outputs to 1e-9 (measured: <= 1e-11); the road bit for
    bit."""
    got = {}
    for label, path in (("py", built_fmus[name]), ("c", standalone_fmus[name])):
        with FmuInstance(path, label) as inst:
            inst.initialize()
            got[label] = _run(inst, 600, 1e-3)
            assert inst.errors() == []
    if name == "road":
        assert np.array_equal(got["py"], got["c"])
    else:
        assert _rel(got["py"], got["c"]) < 1e-9


@pytest.mark.parametrize("name", ("occupant", "full_car"))
def test_variable_steps_and_a_time_jump_match_the_pythonfmu_fmu(built_fmus, standalone_fmus, name):
    """Step sizes changing every few steps (the Hermite history scaled to the
    previous step in C) and a jump in time: still the pythonfmu results."""
    steps = [1e-3] * 40 + [5e-4] * 7 + [2e-3] * 9 + [1e-3, 3e-3, 7e-4] * 5 + [1e-3] * 20
    got = {}
    for label, path in (("py", built_fmus[name]), ("c", standalone_fmus[name])):
        with FmuInstance(path, label) as inst:
            inst.initialize()
            rows, t = [], 0.0
            for i, h in enumerate(steps):
                if i == 70:
                    t += 0.25  # a jump: no history across it
                rows.append(_run(inst, 1, h, t0=t)[0])
                t += h
            got[label] = np.array(rows)
            assert inst.errors() == []
    assert _rel(got["py"], got["c"]) < 1e-9


def test_standalone_occupant_matches_the_frequency_response(standalone_fmus):
    """The occupant on its own: a vertical seat sine gives the core's STHT
    and apparent mass (the pythonfmu FMU's test, on the C FMU)."""
    from test_fmu_parity import AMPLITUDE, _phasor, _seat_sine, _settle_time, _sine_run

    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel

    model = OccupantModel(load_parameters(), backrest_angle=24.0)
    t_settle = _settle_time(model.state_space().poles())
    freqs = [2.0, 5.0, 10.0]
    resp = model.response(freqs)
    for i, f in enumerate(freqs):
        seat_acc = -((2 * math.pi * f) ** 2) * AMPLITUDE
        t, Y = _sine_run(standalone_fmus["occupant"], 1e-3, f, _seat_sine(f), ["head_az", "force_seat_pan_z"], t_settle)
        for got, want in (
            (_phasor(t, Y[:, 0], f), resp["stht"][i] * seat_acc),
            (_phasor(t, Y[:, 1], f), resp["apparent_mass"][i] * -seat_acc),
        ):
            assert abs(abs(got) / abs(want) - 1) < 5e-3
            assert abs(math.degrees(np.angle(got / want))) < 0.5


@pytest.mark.slow
def test_class_c_ride_with_standalone_fmus_equals_the_pythonfmu_run(built_fmus):
    """The default 60 s class C ride at 1 ms, Gauss-Seidel, through the
    orchestrator with each build: head, pelvis and seat accelerations equal
    to 1e-9 relative r.m.s.; the summary says which build ran."""
    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    sc = scn.load(shipped.scenario("class_c_72kmh"))
    py = rn.simulate(sc, echo=False)
    c = rn.simulate(sc, echo=False, standalone=True)
    assert py.complete and c.complete
    assert rn.fmu_build(c.fmu_info) == {"road": "standalone", "vehicle": "standalone", "occupant": "standalone"}
    assert rn.fmu_build(py.fmu_info) == {"road": "pythonfmu", "vehicle": "pythonfmu", "occupant": "pythonfmu"}
    for col in ("occupant.head_az", "occupant.pelvis_az", "vehicle.seat_az"):
        err = _rel_rms(py[col], c[col])
        assert err < 1e-9, f"{col}: relative r.m.s. difference {err:.3g}"
    np.testing.assert_array_equal(py["road.zr_fl"], c["road.zr_fl"])


@pytest.mark.parametrize(
    "scheme, timing, step, abort_after",
    [
        ("gauss-seidel", "live", None, None),
        ("gauss-seidel", "start", None, None),
        ("jacobi", "live", None, None),
        ("gauss-seidel", "live", 7e-4, None),  # a shortened last step after the C loop
        ("gauss-seidel", "live", None, 1500),  # interrupted after a chunk boundary
    ],
)
def test_native_master_loop_gives_the_python_loops_results_bit_for_bit(
    built_fmus, monkeypatch, scheme, timing, step, abort_after
):
    """With every FMU standalone the fixed single pass runs in C
    (orchestrator/engine/native_loop.c); every recorded value, the time grid, the
    step count and the end state equal the Python loop's exactly
    (RIDECOMFORT_NATIVE_LOOP=0), decimated records included."""
    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    sc = scn.load(shipped.scenario("class_c_72kmh"))
    sc.stop, sc.record_every, sc.link_timing = 2.1, 3, timing
    paths = rn.resolve_fmus(sc, standalone=True)
    runs = {}
    for env in ("0", ""):
        monkeypatch.setenv("RIDECOMFORT_NATIVE_LOOP", env)
        runs[env] = rn.simulate(sc, paths, echo=False, scheme=scheme, step=step, abort_after=abort_after)
    py, c = runs["0"], runs[""]
    assert py.master_loop == "python" and c.master_loop == "native"
    assert (py.complete, py.interrupted, py.steps, py.error) == (c.complete, c.interrupted, c.steps, c.error)
    assert py.steps == (abort_after or py.steps) and (abort_after is None) == py.complete
    np.testing.assert_array_equal(py.time, c.time)
    assert sorted(py.columns) == sorted(c.columns)
    for col in py.columns:
        np.testing.assert_array_equal(py[col], c[col], err_msg=col)


def test_standalone_fmus_are_unpacked_once_per_file_version(built_fmus, standalone_fmus, tmp_path):
    """A run hosts a standalone FMU from one shared unpacked folder (it only
    reads it), kept after the run; a pythonfmu FMU is unpacked per instance
    as before; a new version of the file gets a new folder."""
    from orchestrator.apps import run as rn
    from orchestrator.engine.master import Master

    src = tmp_path / "occupant.fmu"
    shutil.copyfile(standalone_fmus["occupant"], src)
    first = standalone.unpacked(src, tmp_path / "out")
    assert first is not None and (first / "modelDescription.xml").is_file()
    assert standalone.unpacked(src, tmp_path / "out") == first
    shared = rn._shared_unpacked({"o": src, "p": built_fmus["occupant"]})
    assert list(shared) == ["o"] and shared["o"] == standalone.unpacked(src)
    res = Master({"o": src}, [], stop=0.01, step=1e-3, record=["o.head_az"], echo=False, unzipdirs=shared).run()
    assert res.complete, res.error
    assert (shared["o"] / "modelDescription.xml").is_file()  # used by the run and still there
    os.utime(src, ns=(1, 1))  # the same content at another time: the same folder (keyed on the content)
    assert standalone.unpacked(src, tmp_path / "out") == first
    with zipfile.ZipFile(src, "a") as z:  # another version of the file
        z.writestr("documentation/note.txt", "another version\n")
    assert standalone.unpacked(src, tmp_path / "out") not in (None, first)


def test_run_standalone_caches_by_values_and_records_the_build(built_fmus, tmp_path):
    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    sc = scn.load(shipped.scenario("harmonic_5hz"))
    sc.stop = 0.2
    paths = rn.resolve_fmus(sc, standalone=True)
    assert all(standalone.is_standalone(p) for p in paths.values())
    again = rn.resolve_fmus(sc, standalone=True)
    assert again == paths and all(again[n].stat().st_mtime == paths[n].stat().st_mtime for n in paths)
    sc.fmus["occupant"].parameters["backrest_angle"] = 10.0
    other = rn.resolve_fmus(sc, standalone=True)
    assert other["occupant"] != paths["occupant"] and other["road"] == paths["road"]
    _, summary = rn.run(sc, tmp_path, progress=False, echo=False, standalone=True)
    assert summary["complete"] and set(summary["fmu_build"].values()) == {"standalone"}
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["fmu_build"] == summary["fmu_build"]


def test_binaries_need_no_python(standalone_fmus, tmp_path):
    """No Py* symbol, no libpython: only libc and libm (nm -D, readelf -d)."""
    if shutil.which("nm") is None or shutil.which("readelf") is None:
        pytest.skip("binutils (nm, readelf) not installed")
    for name, path in standalone_fmus.items():
        with zipfile.ZipFile(path) as zf:
            so = [n for n in zf.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
            assert len(so) == 1
            target = tmp_path / f"{name}.so"
            target.write_bytes(zf.read(so[0]))
            assert any(n.startswith("sources/") for n in zf.namelist())
            assert 'needsExecutionTool="false"' in zf.read("modelDescription.xml").decode()
        syms = subprocess.run(["nm", "-D", str(target)], capture_output=True, text=True, check=True).stdout
        assert not [line for line in syms.splitlines() if line.split()[-1].startswith("Py")]
        assert " T fmi2DoStep" in syms
        needed = subprocess.run(["readelf", "-d", str(target)], capture_output=True, text=True, check=True).stdout
        libs = sorted(line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line)
        assert libs == ["libc.so.6", "libm.so.6"], libs


def _raw(inst):
    """The FMI functions as FMPy loaded them, returning statuses instead of
    raising: a host that discards statuses (the Ecos CLI) calls them so."""
    import ctypes

    f, c = inst.slave._functions, inst.slave.component

    def reals(n):
        return (ctypes.c_double * n)()

    def vrs(refs):
        return (ctypes.c_uint * len(refs))(*refs)

    def set_real(refs, values):
        return f["fmi2SetReal"](c, vrs(refs), len(refs), (ctypes.c_double * len(refs))(*values))

    def get_real(refs):
        buf = reals(len(refs))
        return f["fmi2GetReal"](c, vrs(refs), len(refs), buf), list(buf)

    return {
        "set_real": set_real,
        "get_real": get_real,
        "exit_init": lambda: f["fmi2ExitInitializationMode"](c),
        "do_step": lambda t, h: f["fmi2DoStep"](c, t, h, 1),
    }


def test_linux_binaries_load_on_glibc_2_17(standalone_fmus, tmp_path):
    """``objdump -T`` of every linux64 binary of every standalone FMU, and of
    the native master loop's library: no GLIBC_ symbol version above 2.17
    (the manylinux2014 floor; exp, log, log2, pow and fmod are bound to
    their first versions); build_info.json states the floor the binary has."""
    if shutil.which("objdump") is None:
        pytest.skip("binutils (objdump) not installed")
    from orchestrator.engine import native_loop

    assert native_loop.library() is not None, native_loop.last_problem
    binaries = {"native loop": _native_loop_path()}
    for name, path in standalone_fmus.items():
        with zipfile.ZipFile(path) as zf:
            (so,) = [n for n in zf.namelist() if n.startswith("binaries/linux64/")]
            binaries[name] = tmp_path / f"{name}.so"
            binaries[name].write_bytes(zf.read(so))
        floor = builder.read_build_info(path)["glibc_floor"]
        assert tuple(int(x) for x in floor.split(".")) <= (2, 17), (name, floor)
        assert floor == standalone.glibc_floor(binaries[name])
    for name, so in binaries.items():
        table = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True, check=True).stdout
        versions = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_([0-9]+(?:\.[0-9]+)+)", table)}
        assert versions, name  # it does name glibc versions: the check reads them
        assert max(versions) <= (2, 17), (name, sorted(versions))


def _native_loop_path():
    import hashlib

    from orchestrator.engine import native_loop

    digest = hashlib.sha256(native_loop.SOURCE.read_bytes()).hexdigest()
    return builder.default_out_dir() / "master" / f"native_loop-{digest[:16]}.so"


def test_fmu_members_and_files_are_readable_by_all(standalone_fmus, tmp_path):
    """Every member stored 0644 (0755 the binaries), the FMU file itself
    0644 as every FMU the project writes, not mkstemp's 0600, also under a
    private umask."""
    old = os.umask(0o077)
    try:
        dest = tmp_path / "road.fmu"
        standalone.build({dest: ("road", {"seed": 7})})
    finally:
        os.umask(old)
    assert dest.stat().st_mode & 0o777 == 0o644
    for path in [dest, *standalone_fmus.values()]:
        with zipfile.ZipFile(path) as zf:
            for item in zf.infolist():
                mode = (item.external_attr >> 16) & 0o777
                want = 0o755 if item.filename.startswith("binaries/") else 0o644
                assert mode == want, (path.name, item.filename, oct(mode))


def test_fixed_values_are_declared_constants(standalone_fmus):
    """What was fixed at export is declared so (FMI 2.0: a local constant with
    the exported value as start, no range): no standalone FMU has a
    causality="parameter" variable, each pythonfmu parameter is such a
    constant, and FMPy's validation finds nothing wrong."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for name, path in standalone_fmus.items():
        md = read_model_description(str(path))
        assert [v.name for v in md.modelVariables if v.causality == "parameter"] == [], name
        settings = builder.read_build_info(path)["settings"]
        fixed = {v.name: v for v in md.modelVariables if v.variability == "constant"}
        assert sorted(fixed) == sorted(settings), name
        for pname, v in fixed.items():
            assert v.causality == "local" and v.initial in (None, "exact"), (name, pname)
            assert (v.min, v.max) == (None, None), (name, pname)
            want = settings[pname]
            got = {"Real": float, "Integer": int, "Boolean": lambda x: x in ("true", "1"), "String": str}[v.type](
                v.start
            )
            assert got == want, (name, pname, v.start, want)
            assert "fixed at export" in v.description
        assert validate_fmu(str(path)) == [], name
    md = read_model_description(str(standalone_fmus["occupant"]))
    assert {v.name: v.start for v in md.modelVariables}["backrest_angle"] == "24.0"


@pytest.mark.parametrize(
    "what, how",
    [
        ("a constant set to another value", lambda fn, inst: fn["set_real"](inst.refs(["backrest_angle"]), [0.0])),
        ("an input that is not finite", lambda fn, inst: fn["set_real"](inst.refs(["seat_z"]), [math.nan])),
    ],
)
def test_after_an_error_every_real_output_reads_nan(standalone_fmus, what, how):
    """A host that discards every status (as the Ecos CLI does) and runs on
    after a refusal reads NaN from every Real output, never a plausible zero:
    the refusal is logged with a message saying how to export for the
    value and answers fmi2OK until the first step (libcosim's rule), every
    step is fmi2Error, and the
    messages are one per cause, not one per step. The exported value itself
    is accepted (a no-op), so a host that writes back every start value
    still runs."""
    with FmuInstance(standalone_fmus["occupant"], "discarding") as inst:
        fn = _raw(inst)
        inst.slave.setupExperiment(startTime=0.0)
        inst.slave.enterInitializationMode()
        inst.initialized = True
        assert fn["set_real"](inst.refs(["backrest_angle"]), [24.0]) == 0  # its own value: accepted
        # before the first step a refusal answers fmi2OK (libcosim aborts on an fmi2Error in initialisation),
        # its outputs read NaN already, and the first step returns fmi2Error
        assert how(fn, inst) == 0
        assert fn["exit_init"]() == 0
        outs = inst.real_outputs
        status, values = fn["get_real"](inst.refs(outs))
        assert status == 0 and all(math.isnan(v) for v in values)
        for k in range(20):
            assert fn["do_step"](k * 1e-3, 1e-3) == 3
            status, values = fn["get_real"](inst.refs(outs))
            assert status == 3 and len(values) == len(outs) == 72
            assert all(math.isnan(v) for v in values)
        errors = inst.errors()
        assert len(errors) == 2, errors  # the cause, then one note that the instance is in the error state
        if "constant" in what:
            assert "fixed at export" in errors[0] and "--set occupant." in errors[0]
        else:
            assert "not a finite number" in errors[0]
        assert "error state" in errors[1] and "NaN" in errors[1]
        inst.failed_status = 3  # only fmi2FreeInstance now (FMI 2.0)


def test_a_scenario_value_other_than_the_exported_one_is_refused_before_the_run(built_fmus):
    """A standalone FMU's constants are not set by the orchestrator; a
    scenario value equal to one is accepted (the export's own), another is
    a scenario problem naming the exported value and how to export."""
    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    sc = scn.load(shipped.scenario("harmonic_5hz"))
    sc.stop = 0.05
    paths = rn.resolve_fmus(sc, standalone=True)
    assert rn.simulate(sc, paths, echo=False).complete
    sc.fmus["occupant"].parameters["backrest_angle"] = 10.0
    with pytest.raises(scn.ScenarioError) as exc:
        rn.simulate(sc, paths, echo=False)
    msg = str(exc.value)
    assert "fmus.occupant.parameters.backrest_angle = 10.0" in msg and "fixed at" in msg and "--standalone" in msg
    # the master on its own (an SSP's or a library caller's run) refuses it the same way, and sets no constant
    from orchestrator.engine.master import Master

    def master(value):
        parameters = {"o": {"backrest_angle": value}}
        return Master({"o": paths["occupant"]}, [], stop=0.01, step=1e-3, parameters=parameters, echo=False).run()

    assert master(24.0).complete
    bad = master(10.0)
    assert not bad.complete and "o.backrest_angle = 10.0: backrest_angle is fixed at 24.0 in this FMU" in str(bad.error)


def test_fmu_state_is_saved_restored_and_serialised(standalone_fmus):
    from orchestrator.fmubuild.compliance import check_fmu_state

    for name in ("occupant", "full_car", "road"):
        assert check_fmu_state(standalone_fmus[name]) == [], name


@pytest.mark.slow
def test_compliance_suite_passes_on_every_standalone_fmu(standalone_fmus):
    for name, path in standalone_fmus.items():
        failed = {k: v for k, v in run_checks(path).items() if v}
        assert not failed, f"{name}: {failed}"


# --- the road, every mode, bit for bit --------------------------------------------------------------------


def _profile_file(tmp_path, cubic_nonuniform=False):
    x = np.cumsum(np.r_[0.0, 0.07 + 0.05 * np.abs(np.sin(np.arange(400)))])  # non-uniform knots
    left = 0.01 * np.sin(0.9 * x) + 0.002 * np.cos(5.1 * x)
    right = 0.008 * np.sin(1.3 * x + 0.4)
    p = tmp_path / "profile.csv"
    p.write_text(
        "# test profile\ndistance,left,right\n"
        + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(x, left, right))
    )
    return p


ROAD_CASES = {
    "iso8608": {"mode": "iso8608", "road_class": "C", "seed": 1, "fade_in": 10.0, "speed": 20.0},
    "iso8608_long": {"mode": "iso8608", "road_class": "D", "seed": 4, "length": 300.0, "start_position": 12.5},
    "sweep_log": {"mode": "sweep", "sweep_duration": 0.6, "rear_delayed": True, "speed": 15.0},
    "sweep_linear": {"mode": "sweep", "sweep_law": "linear", "sweep_duration": 0.7},
    "harmonic": {"mode": "harmonic", "frequency": 7.5, "right_phase": 180.0, "rear_delayed": True},
    "bump": {"mode": "bump", "bump_tracks": "left", "bump_position": 2.0, "speed": 8.0},
    "csv_linear": {"mode": "csv", "fade_in": 3.0},
    "csv_cubic": {"mode": "csv", "interpolation": "cubic", "speed": 30.0},
}


@pytest.mark.parametrize("case", list(ROAD_CASES))
def test_every_road_mode_is_bit_compatible_with_the_core(built_fmus, tmp_path, case):
    """The road FMU exported per mode gives exactly the core road's values
    (:func:`ridecomfort_core.road.road_from_parameters` with the same
    settings) at every communication point, knots included."""
    from ridecomfort_core.road import road_from_parameters

    values = dict(ROAD_CASES[case])
    if values["mode"] == "csv":
        values["profile_file"] = str(_profile_file(tmp_path))
    dest = tmp_path / f"road_{case}.fmu"
    standalone.build({dest: ("road", values)})
    road = road_from_parameters(standalone.model_settings("road", values))
    h = 1e-3 if values["mode"] != "iso8608" else 0.05 / 20.0 / 2  # iso8608: every knot under the front axle
    n = 1200
    with FmuInstance(dest, "road") as inst:
        inst.initialize(**values)
        got = _run(inst, n, h)
        assert inst.errors() == []
    want = np.array([road.values(k * h + h) for k in range(n)])
    np.testing.assert_array_equal(got, want)
    assert np.abs(want).max() > 0


def test_road_table_is_read_from_any_folder_and_a_wrong_one_is_refused(built_fmus, tmp_path, capfd):
    """The ISO 8608 table in resources/rc_road_table.bin: read from a folder
    whose name needs percent-encoding in the resource URI; a table that is
    not the export's (one value changed) is refused at instantiation with a
    logged error, not used, and the FMU says why on stderr too (a host may
    drop the messages of an instance it never got)."""
    values = dict(ROAD_CASES["iso8608"])
    dest = tmp_path / "road.fmu"
    standalone.build({dest: ("road", values)})
    odd = tmp_path / "a b%20ü#"
    with zipfile.ZipFile(dest) as zf:
        zf.extractall(odd)
    with FmuInstance(dest, "odd", unzipdir=odd) as inst:
        inst.initialize()
        assert np.abs(_run(inst, 50, 1e-3)).max() > 0
    table = odd / "resources" / "rc_road_table.bin"
    data = bytearray(table.read_bytes())
    data[80] ^= 1
    table.write_bytes(bytes(data))
    capfd.readouterr()
    with pytest.raises(Exception, match="(?i)instantiat"):
        FmuInstance(dest, "tampered", unzipdir=odd, echo=False).__enter__()
    err = capfd.readouterr().err
    assert "[tampered]" in err and "rc_road_table.bin is not this FMU's" in err, err
    table.write_bytes(bytes(data[: len(data) // 2]))  # cut short: refused the same way, naming the file
    with pytest.raises(Exception, match="(?i)instantiat"):
        FmuInstance(dest, "truncated", unzipdir=odd, echo=False).__enter__()
    err = capfd.readouterr().err
    assert "[truncated]" in err and f"{table.name} is not this FMU's" in err, err


def test_exports_of_one_model_structure_compile_the_runtime_once(built_fmus, monkeypatch, tmp_path):
    """A sweep over road seeds: the runtime (rc_runtime.c) is compiled once
    per model structure and platform and kept; each export compiles only its
    values (rc_model.c) and links, and gives its own seed's road (the core's
    values). The cached object is keyed by every file it reads but
    rc_model.c; one changed since it was cached is compiled again, not
    linked."""
    from ridecomfort_core.road import road_from_parameters

    objects = tmp_path / "objects"
    monkeypatch.setattr(
        standalone, "_objects_folder", lambda: objects if standalone.make_private_folder(objects) else None
    )
    compiled = []
    run = standalone._run_compiler

    def counting(cmd, what):
        compiled.append(Path(cmd[-1]).name if "-c" in cmd else "link")
        run(cmd, what)

    monkeypatch.setattr(standalone, "_run_compiler", counting)
    per_platform = len(standalone.platforms())
    for k, seed in enumerate((11, 12)):
        values = {**ROAD_CASES["iso8608"], "seed": seed}
        dest = tmp_path / f"road_{seed}.fmu"
        standalone.export("road", values, dest)
        assert compiled.count("rc_runtime.c") == per_platform, compiled  # the first export's only
        assert compiled.count("rc_model.c") == compiled.count("link") == (k + 1) * per_platform
        road = road_from_parameters(standalone.model_settings("road", values))
        with FmuInstance(dest, "road") as inst:
            inst.initialize()
            got = _run(inst, 200, 1e-3)
        np.testing.assert_array_equal(got, np.array([road.values(i * 1e-3 + 1e-3) for i in range(200)]))
    linux = next(objects.glob("linux64-*.o"))
    linux.write_bytes(linux.read_bytes() + b"\0")  # changed since it was cached: not linked again
    standalone.export("road", {**ROAD_CASES["iso8608"], "seed": 13}, tmp_path / "road_13.fmu")
    assert compiled.count("rc_runtime.c") == per_platform + 1, compiled
    src = tmp_path / "src"
    with zipfile.ZipFile(tmp_path / "road_13.fmu") as zf:
        zf.extractall(tmp_path / "unpacked")
    shutil.copytree(tmp_path / "unpacked" / "sources", src)
    key = standalone.runtime_object_key(src, "cc", standalone.CFLAGS, "linux64")
    (src / "rc_model.c").write_text("/* other values */\n" + (src / "rc_model.c").read_text())
    assert standalone.runtime_object_key(src, "cc", standalone.CFLAGS, "linux64") == key
    (src / "rc_model.h").write_text((src / "rc_model.h").read_text().replace("#endif", "#define RC_OTHER 1\n#endif"))
    assert standalone.runtime_object_key(src, "cc", standalone.CFLAGS, "linux64") != key
    assert standalone.runtime_object_key(src, "cc", standalone.CFLAGS[:-1], "linux64") != key


@pytest.mark.parametrize("name", ["full_car", "occupant"])
def test_instances_of_a_binary_kept_loaded_take_the_step_matrices_another_computed(standalone_fmus, name):
    """A sweep's worker keeps a standalone binary loaded
    (``executors._keep_loaded``): its instances share the step matrices of a
    step size (rc_runtime.c), the first instance computing them, the later
    taking a copy. A later instance's outputs are the first's, bit for bit,
    at two step sizes and after a change of step."""
    from orchestrator.apps import executors

    folder = standalone.unpacked(standalone_fmus[name])
    executors._keep_loaded(folder)
    assert folder in executors._LOADED
    got = []
    for label in ("computes", "takes", "takes again"):
        with FmuInstance(standalone_fmus[name], label, unzipdir=folder) as inst:
            inst.initialize()
            got.append(np.vstack([_run(inst, 30, 1e-3), _run(inst, 20, 2.5e-3), _run(inst, 10, 1e-3)]))
            assert inst.errors() == []
    np.testing.assert_array_equal(got[1], got[0])
    np.testing.assert_array_equal(got[2], got[0])
    assert np.abs(got[0]).max() > 0


def test_a_worker_keeps_the_last_binaries_used_loaded_and_unloads_the_others(standalone_fmus, monkeypatch):
    """Beyond ``executors.KEEP_LOADED`` binaries the least recently used is
    unloaded (its own handle closed); an FMU unloaded so runs again as
    before."""
    from orchestrator.apps import executors

    monkeypatch.setattr(executors, "_LOADED", executors.collections.OrderedDict())
    monkeypatch.setattr(executors, "KEEP_LOADED", 1)
    folders = [standalone.unpacked(standalone_fmus[n]) for n in ("road", "quarter_car")]
    for folder in folders:
        executors._keep_loaded(folder)
    assert list(executors._LOADED) == folders[1:]
    for name, folder in zip(("road", "quarter_car"), folders):
        with FmuInstance(standalone_fmus[name], name, unzipdir=folder) as inst:
            inst.initialize()
            assert np.all(np.isfinite(_run(inst, 5, 1e-3))) and inst.errors() == []


def test_without_mingw_the_export_is_linux64_only_and_says_why(built_fmus, monkeypatch, tmp_path):
    monkeypatch.setenv(standalone.MINGW_ENV, "0")
    dest = tmp_path / "road.fmu"
    standalone.build({dest: ("road", {})}, in_process=True)
    info = builder.read_build_info(dest)
    assert info["platforms"] == ["linux64"] and info["compile_win64"] is None
    assert info["not_built"] == {"win64": f"{standalone.MINGW_ENV}=0"}
    with zipfile.ZipFile(dest) as zf:
        assert not [n for n in zf.namelist() if n.startswith("binaries/win64/")]
    monkeypatch.setenv(standalone.MINGW_ENV, "/no/such/x86_64-w64-mingw32-gcc")
    assert standalone.mingw_compiler() is None and "is not a compiler found here" in standalone._no_mingw()


def test_export_refuses_bad_values_naming_them(built_fmus):
    from orchestrator.fmubuild.builder import BuildError

    with pytest.raises(BuildError, match="road_class"):
        standalone.model_settings("road", {"road_class": "Z"})
    with pytest.raises(BuildError, match="unknown parameter 'no_such'"):
        standalone.model_settings("occupant", {"no_such": 1})
    with pytest.raises(BuildError, match="backrest_angle = 99.0 is outside"):
        standalone.model_settings("occupant", {"backrest_angle": 99})
    with pytest.raises(BuildError, match="seat_z is an input"):
        standalone.model_settings("occupant", {"seat_z": 1.0})


def test_build_fmus_standalone_command(built_fmus, tmp_path):
    r = subprocess.run(
        [sys.executable, str(ROOT / "build_fmus.py"), "--standalone", "quarter_car", "--out", str(tmp_path)]
        + ["--set", "quarter_car.sprung_mass=300"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    path = tmp_path / "quarter_car.fmu"
    info = builder.read_build_info(path)
    assert info["settings"]["sprung_mass"] == 300.0
    assert f"({', '.join(info['platforms'])}; glibc >= {info['glibc_floor']})" in r.stdout
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "build_fmus.py"),
            "--standalone",
            "--set",
            "quarter_car.no_such=1",
            "--out",
            str(tmp_path),
            "quarter_car",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 1 and "unknown parameter 'no_such'" in r.stderr


# --- the FMU's own sources ----------------------------------------------------------------------------------


def test_fmpy_compile_from_the_fmus_sources_gives_the_same_results(standalone_fmus, tmp_path):
    """``fmpy compile`` (FMPy's build_platform_binary, CMake) on the unpacked
    FMU with its binary removed: the recompiled FMU gives identical outputs."""
    cmake = shutil.which("cmake") or (Path(sys.executable).parent / "cmake")
    if not Path(cmake).exists():
        pytest.skip("cmake is not installed (pip install cmake)")
    from fmpy.build import build_platform_binary

    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = os.pathsep.join([str(Path(cmake).parent), env_path])
    try:
        for name in ("occupant", "road"):
            unzipdir = tmp_path / name
            with zipfile.ZipFile(standalone_fmus[name]) as zf:
                zf.extractall(unzipdir)
            shutil.rmtree(unzipdir / "binaries")
            (tmp_path / f"build_{name}").mkdir()
            build_platform_binary(unzipdir, build_dir=tmp_path / f"build_{name}")
            assert list((unzipdir / "binaries" / "linux64").glob("*.so"))
            recompiled = tmp_path / f"{name}_recompiled.fmu"
            with zipfile.ZipFile(recompiled, "w") as zf:
                for f in sorted(unzipdir.rglob("*")):
                    if f.is_file():
                        zf.write(f, f.relative_to(unzipdir).as_posix())
            got = {}
            for label, path in (("shipped", standalone_fmus[name]), ("recompiled", recompiled)):
                with FmuInstance(path, label) as inst:
                    inst.initialize()
                    got[label] = _run(inst, 400, 1e-3)
            np.testing.assert_array_equal(got["shipped"], got["recompiled"])
    finally:
        os.environ["PATH"] = env_path


# --- third-party hosts ---------------------------------------------------------------------------------------


def _export_ssp(tmp_path, standalone_flag):
    ssp = tmp_path / ("standalone.ssp" if standalone_flag else "pythonfmu.ssp")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "orchestrator", "export-ssp", "class_c_72kmh", str(ssp)]
    r = subprocess.run(
        cmd + (["--standalone"] if standalone_flag else []),
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return ssp


def test_libcosim_runs_the_standalone_ssp_like_the_pythonfmu_one(built_fmus, tmp_path):
    import_or_skip("libcosimpy.CosimExecution", "pip install libcosimpy; it is in the test extra")
    from orchestrator.apps.libcosim import run_ssp

    record = ["occupant.head_az", "occupant.pelvis_az", "vehicle.seat_az"]
    runs = {flag: run_ssp(_export_ssp(tmp_path, flag), 3.0, 1e-3, record) for flag in (False, True)}
    for col in record:
        err = _rel_rms(runs[False][1][col], runs[True][1][col])
        assert err < 1e-9, f"{col}: {err:.3g}"


def test_ecos_cli_runs_the_standalone_ssp_with_no_environment(built_fmus, tmp_path):
    """``env -i``: the Ecos CLI, a native host, with an empty environment and
    no Python anywhere in the FMUs (started by :func:`orchestrator.apps.hosts.run_ecos`)."""
    from orchestrator.apps import hosts, shipped
    from orchestrator.apps import scenario as scn

    try:
        hosts.ecos_executable(tmp_path)
    except hosts.HostUnavailable as exc:
        pytest.skip(str(exc))
    sc = scn.load(shipped.scenario("class_c_72kmh"))
    sc.stop = 1.0
    run = hosts.run_ecos(_export_ssp(tmp_path, True), sc, record=["occupant.head_az"], workdir=tmp_path / "ecos_run")
    assert len(run.time) >= round(sc.stop / sc.step)
    values = run.columns["occupant.head_az"]
    assert np.all(np.isfinite(values)) and np.max(np.abs(values)) > 0


def test_ecos_setting_a_constant_records_nan_not_zeros(built_fmus, tmp_path):
    """The issue's case: an SSP whose occupant binding sets backrest_angle =
    10 on a standalone FMU exported with 24 (the export binds no constant;
    the binding is added by hand, as a user editing the archive would).
    The Ecos CLI discards the refusal and runs on; every recorded value is
    NaN (the occupant's, and the vehicle's fed by its NaN forces), not 0."""
    from orchestrator.apps import hosts, shipped, ssp
    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn

    try:
        hosts.ecos_executable(tmp_path)
    except hosts.HostUnavailable as exc:
        pytest.skip(str(exc))
    sc = scn.load(shipped.scenario("class_c_72kmh"))
    sc.stop = 0.2
    paths = rn.resolve_fmus(sc, standalone=True)
    with zipfile.ZipFile(ssp.export_ssp(sc, paths, tmp_path / "exported.ssp")) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    ssd = members[ssp.SSD_FILE].decode()
    assert "backrest_angle" not in ssd  # a constant: not bound by the export
    binding = (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        f'<ssv:ParameterSet version="1.0" name="{ssp.PARAMETER_SET}"><ssv:Parameters>'
        '<ssv:Parameter name="backrest_angle"><ssv:Real value="10.0"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>\n"
    )
    end = re.search(r'<ssd:Component name="occupant".*?</ssd:Connectors>\n', ssd, re.DOTALL).end()
    members[ssp.SSD_FILE] = (ssd[:end] + binding + ssd[end:]).encode()
    edited = tmp_path / "edited.ssp"
    with zipfile.ZipFile(edited, "w") as zf:
        for n, data in members.items():
            zf.writestr(n, data)
    record = ["occupant.head_az", "vehicle.seat_az"]
    run = hosts.run_ecos(edited, sc, record=record, workdir=tmp_path / "ecos_run")
    assert len(run.time) >= round(sc.stop / sc.step)
    for col in record:
        assert np.all(np.isnan(run.columns[col])), col


def test_sweep_standalone_gives_the_pythonfmu_sweeps_results(built_fmus, tmp_path):
    """Two rides (two road seeds, a vehicle parameter) on the local pool with
    standalone FMUs exported in the workers: the pythonfmu sweep's ISO 2631-1
    values to 1e-9, and each record names its standalone FMUs."""
    from orchestrator.apps import study as S
    from orchestrator.apps.executors import LocalExecutor, load_records, run_study

    st = S.parse(
        {
            "study": {
                "title": "standalone sweep",
                "base": "class_c_72kmh",
                "set": {"experiment.stop": 1.5, "iso2631.discard_initial": 0.2},
                "cases": [
                    {"road.seed": 1, "fmus.vehicle.parameters.sprung_mass": 1600.0},
                    {"road.seed": 2, "fmus.vehicle.parameters.sprung_mass": 1700.0},
                    {"road.seed": 3, "fmus.vehicle.parameters.sprung_mass": 1700.0},
                ],
            }
        }
    )
    got = {}
    for flag in (False, True):
        out = tmp_path / f"sweep_{flag}"
        s = run_study(st, out, LocalExecutor(1), progress=False, plots=False, standalone=flag)
        assert s["ok"] == 3, s
        got[flag] = load_records(out)
    # built-in FMUs only, pythonfmu or standalone: one worker runs case after case
    assert len({r["pid"] for r in got[False].values()}) == 1
    assert len({r["pid"] for r in got[True].values()}) == 1
    for cid, rec in got[True].items():
        assert set(rec["standalone_fmus"]) == {"road", "vehicle", "occupant"}
        for sig, r in rec["iso2631"]["signals"].items():
            want = got[False][cid]["iso2631"]["signals"][sig]["aw"]
            assert abs(r["aw"] - want) <= 1e-9 * abs(want), (cid, sig)


def test_a_standalone_sweep_exports_one_scaled_occupant_for_cases_that_share_its_scale(built_fmus, tmp_path):
    """Two rides on other road seeds with the same occupant_scale: the scaled
    set is written where every case finds it under one path, so both cases
    run the same occupant export (the export is keyed by its values, the
    set's path among them; it was one export per case)."""
    from orchestrator.apps import study as S
    from orchestrator.apps.executors import LocalExecutor, load_records, run_study

    st = S.parse(
        {
            "study": {
                "title": "scaled occupant",
                "base": "class_c_72kmh",
                "set": {"experiment.stop": 1.5, "iso2631.discard_initial": 0.2, "occupant_scale.mass": 1.1},
                "grid": {"road.seed": [1, 2]},
            }
        }
    )
    s = run_study(st, tmp_path / "out", LocalExecutor(1), progress=False, plots=False, standalone=True)
    assert s["ok"] == 2, s
    recs = load_records(tmp_path / "out")
    assert len({r["standalone_fmus"]["occupant"] for r in recs.values()}) == 1
    assert len({r["standalone_fmus"]["road"] for r in recs.values()}) == 2


def test_a_worker_unpacks_each_fmu_file_once_and_again_when_it_changes(built_fmus, tmp_path):
    from orchestrator.apps.executors import unpacked_once

    fmu = tmp_path / "road.fmu"
    shutil.copyfile(built_fmus["road"], fmu)
    first = unpacked_once({"a": fmu, "b": fmu})
    assert first["a"] == first["b"] and (first["a"] / "modelDescription.xml").is_file()
    assert unpacked_once({"c": fmu})["c"] == first["a"]  # the next case: the same folder
    shutil.copyfile(built_fmus["road"], tmp_path / "new.fmu")
    os.replace(tmp_path / "new.fmu", fmu)  # replaced (a rebuild): another inode, unpacked again
    assert unpacked_once({"a": fmu})["a"] != first["a"]


#: the wheels of each built-in vehicle
WHEELS = {"quarter_car": ("fl",), "half_car": ("fl", "rl"), "full_car": ("fl", "fr", "rl", "rr")}
WHEELS["full_car_4seats"] = WHEELS["full_car"]


def _hop_road(nw):
    """25 mm-ish at 12 Hz (wheel hop), each wheel its own amplitude and phase
    (on a full car body pitch and roll join in): ``t -> (zr, vr)``."""
    amp = np.array([0.025, 0.02, 0.03, 0.022])[:nw]
    phase = np.array([0.0, 0.9, 1.7, 2.6])[:nw]
    w = 2 * math.pi * 12.0

    def road(t):
        return amp * np.sin(w * t + phase), amp * w * np.cos(w * t + phase)

    return road


def _hop(path, label, kind, steps, h=1e-3, state_at=None, jump=None, road=None):
    """The vehicle FMU at ``path`` on :func:`_hop_road` (or ``road``: ``t ->
    (zr, vr)``): ``(names, every
    Real output after every step, error messages)``. ``steps``: their
    number (of ``h`` each) or the step sizes; ``jump``: ``(step index, time
    [s])`` skipped before that step; ``state_at``: the FMU state is got
    after that many steps, the rest run, the state set and the rest run
    again (``(names, first run, repeat)``)."""
    wheels = WHEELS[kind]
    road = _hop_road(len(wheels)) if road is None else road
    sizes = [h] * steps if isinstance(steps, int) else list(steps)
    starts = np.concatenate([[0.0], np.cumsum(sizes)[:-1]])
    if jump is not None:
        starts[jump[0] :] += jump[1]
    with FmuInstance(path, label) as inst:
        inst.initialize()
        ins = inst.refs([f"zr_{w}" for w in wheels] + [f"vr_{w}" for w in wheels])
        names = inst.real_outputs
        outs = inst.refs(names)

        def run(k0, k1):
            rows = []
            for k in range(k0, k1):
                z, v = road(starts[k])
                inst.slave.setReal(ins, [*z, *v])
                inst.slave.doStep(starts[k], sizes[k])
                rows.append(inst.slave.getReal(outs))
            return np.array(rows)

        if state_at is None:
            return names, run(0, len(sizes)), inst.errors()
        run(0, state_at)
        state = inst.slave.getFMUstate()
        first = run(state_at, len(sizes))
        data = inst.slave.serializeFMUstate(state)
        inst.slave.setFMUstate(inst.slave.deSerializeFMUstate(data))
        return names, first, run(state_at, len(sizes))


@pytest.mark.parametrize("kind", ["quarter_car", "half_car", "full_car", "full_car_4seats"])
def test_standalone_vehicles_leave_the_road_as_the_pythonfmu_fmus(built_fmus, standalone_fmus, kind):
    """Every built-in vehicle exported with its default (unilateral) tyre, on
    a 20-30 mm road sine at 12 Hz (0.3 s at 1 ms): its wheels leave the road
    and land again as in the pythonfmu FMU. The C runtime takes the Python
    stepper's path (the same samples, regimes and Illinois iterations; its
    own exponentials and sums, equal to rounding): contact flags identical
    at every step, each wheel's time in the air to 1e-9 s (each instant is
    located to 1e-10 s, so rounding may move it by that much: measured
    1.3e-10 s after some 10 events), every output to 1e-9 of its largest
    value (measured 1e-11); never a tensile load and no error."""
    path = standalone_fmus[kind] if kind in standalone_fmus else standalone.fmu_path(kind, {})
    names, py, py_err = _hop(built_fmus[kind], "py", kind, 300)
    names_c, c, c_err = _hop(path, "c", kind, 300)
    assert names == names_c and py_err == [] and c_err == []
    col = {n: i for i, n in enumerate(names)}
    wheels = WHEELS[kind]
    air = [col[f"airborne_time_{w}"] for w in wheels]
    flags = [col[f"lift_off_{w}"] for w in wheels]
    loads = [col[f"tyre_load_{w}"] for w in wheels]
    assert py[-1, air].min() > 0.03  # every wheel flew, several times
    np.testing.assert_array_equal(py[:, flags], c[:, flags])
    np.testing.assert_allclose(c[:, air], py[:, air], rtol=0, atol=1e-9)
    rest = [i for i in range(len(names)) if i not in air]
    assert _rel(py[:, rest], c[:, rest]) < 1e-9
    assert c[:, loads].min() >= 0.0 and np.all(c[:, loads][c[:, flags] == 1.0] == 0.0)  # exactly 0 in the air


def test_standalone_vehicle_in_flight_follows_variable_steps_and_a_time_jump(built_fmus, standalone_fmus):
    """The full car on the wheel-hop road with step sizes changing every few
    steps, up to 4 ms (the regimes' sample matrices made again per step
    size, the Hermite history scaled to the previous step) and a jump in
    time: the pythonfmu FMU's times in the air to 1e-9 s and outputs to
    1e-9 relative (measured 2e-13 s and 6e-11)."""
    steps = [1e-3] * 40 + [5e-4] * 7 + [2e-3] * 9 + [1e-3, 3e-3, 7e-4] * 5 + [1e-3] * 20 + [4e-3] * 30
    wheels = WHEELS["full_car"]
    got = {}
    for label, path in (("py", built_fmus["full_car"]), ("c", standalone_fmus["full_car"])):
        names, got[label], errors = _hop(path, label, "full_car", steps, jump=(70, 0.0123))  # no history across it
        assert errors == []
    air = [names.index(f"airborne_time_{w}") for w in wheels]
    assert got["py"][-1, air].min() > 0.03
    np.testing.assert_allclose(got["c"][:, air], got["py"][:, air], rtol=0, atol=1e-9)
    rest = [i for i in range(len(names)) if i not in air]
    assert _rel(got["py"][:, rest], got["c"][:, rest]) < 1e-9


def test_standalone_flight_state_is_saved_and_restored(standalone_fmus):
    """The contact state and the time in the air are part of the FMU state:
    got while a wheel is off the road, serialised and set again, the same
    steps repeat bit for bit."""
    names, first, again = _hop(standalone_fmus["quarter_car"], "c", "quarter_car", 120, state_at=40)
    flag = names.index("lift_off_fl")
    assert first[0, flag] == 1.0 and 0.0 in first[:, flag]  # in the air when saved; lands after
    np.testing.assert_array_equal(first, again)


def test_a_step_with_too_many_contact_changes_is_refused_in_one_line(built_fmus, monkeypatch, tmp_path):
    """A wheel that changes contact more often within one step than the
    core allows (ridecomfort_core.tyre.MAX_EVENTS_PER_STEP; here an export
    whose limit is set to 0, so that the first lift-off exceeds it) gets the
    core's refusal: fmi2Error at that step with one message naming the limit
    and what to do, and NaN from every Real output after it."""
    from ridecomfort_core import tyre

    monkeypatch.setattr(tyre, "MAX_EVENTS_PER_STEP", 0)
    monkeypatch.setenv(standalone.MINGW_ENV, "0")  # linux64 only: one compile
    path = standalone.export("quarter_car", {}, tmp_path / "quarter_car.fmu")
    road = _hop_road(1)
    with FmuInstance(path, "c") as inst:
        inst.initialize()
        fn = _raw(inst)
        ins = inst.refs(["zr_fl", "vr_fl"])
        statuses = []
        for k in range(200):
            z, v = road(k * 1e-3)
            fn["set_real"](ins, [*z, *v])
            statuses.append(fn["do_step"](k * 1e-3, 1e-3))
            if statuses[-1]:
                break
        assert statuses[-1] == 3 and set(statuses[:-1]) == {0} and len(statuses) > 10
        status, values = fn["get_real"](inst.refs(inst.real_outputs))
        assert status == 3 and all(math.isnan(v) for v in values)
        (message, *_) = inst.errors()
        assert "the tyres changed contact more than 0 times within one step of 0.001 s" in message
        assert "take a shorter step" in message and "\n" not in message
        inst.failed_status = 3  # only fmi2FreeInstance now (FMI 2.0)


def _events_from_outputs(t_end, air, flag, h):
    """Lift-offs and touch-downs ``(time, wheel, 1 | 0)`` from the outputs
    after every step: a wheel's time in the air grows in the step it lifts
    off by the time from the instant to the step's end, in the step it lands
    by the time from the step's start to the instant (one event per wheel
    and step: flights and contacts here last many steps)."""
    events = []
    prev_air, prev_flag = np.zeros(air.shape[1]), np.zeros(air.shape[1])
    for k in range(len(t_end)):
        for j in range(air.shape[1]):
            d = air[k, j] - prev_air[j]
            if flag[k, j] != prev_flag[j]:
                t = t_end[k] - d if flag[k, j] else t_end[k] - h + d
                events.append((t, j, int(flag[k, j])))
            else:
                assert d in (0.0, h) or abs(d - h) < 1e-12, "a flight or a contact within one step"
        prev_air, prev_flag = air[k], flag[k]
    return sorted(events)


def test_standalone_tension_at_the_start_of_a_step_leaves_the_road_there(built_fmus, standalone_fmus):
    """tests/test_tyre.py's held road drop (0.3 m under the quarter car from
    t = 0, two steps of 0.5 s: the tyre in tension at the first step's
    start) through the standalone export and the pythonfmu FMU: the wheel
    leaves the road at t = 0 and lands within the first step, at the
    instant of the independent integration to 1e-6 s (the time in the air
    after the step is that instant), seat and suspension motion to 1e-6 of
    its range; the two builds as in the wheel-hop comparison (1e-9)."""
    from test_tyre import DROP, _held_drop, _independent

    from ridecomfort_core.vehicle import vehicle_from_parameters, vehicle_static_loads

    settings = builder.read_build_info(standalone_fmus["quarter_car"])["settings"]
    model = vehicle_from_parameters("quarter_car", settings)
    road = _held_drop(DROP)
    got = {}
    for label, path in (("py", built_fmus["quarter_car"]), ("c", standalone_fmus["quarter_car"])):
        names, got[label], errors = _hop(path, label, "quarter_car", [0.5, 0.5], road=road)
        assert errors == []
    col = {n: i for i, n in enumerate(names)}
    X, ref_events = _independent(model, road, 1.0, vehicle_static_loads(model, settings), [0.5, 1.0])
    assert [(j, k) for _, j, k in ref_events] == [(0, 1), (0, 0)]
    c = got["c"]
    np.testing.assert_array_equal(c[:, col["lift_off_fl"]], [0.0, 0.0])  # landed within the first step
    np.testing.assert_allclose(c[:, col["airborne_time_fl"]], ref_events[1][0], rtol=0, atol=1e-6)
    ss = model.state_space()
    for name in ("seat_z", "suspension_travel_fl"):
        r = ss.output_index(name)
        want = X @ ss.Cy[r]
        assert np.abs(c[:, col[name]] - want).max() <= 1e-6 * np.abs(ss.Cy[r]) @ np.abs(X).max(axis=0), name
    air = [col["airborne_time_fl"]]
    np.testing.assert_allclose(c[:, air], got["py"][:, air], rtol=0, atol=1e-9)
    rest = [i for i in range(len(names)) if i not in air]
    assert _rel(got["py"][:, rest], c[:, rest]) < 1e-9


def test_standalone_flight_between_two_load_samples_is_found(built_fmus, standalone_fmus):
    """tests/test_tyre.py's grazing rebound (the quarter car on a road held
    just high enough from t = 0: a flight of under a millisecond, between two
    of the step's load samples at 20 ms steps) through the standalone
    export and the pythonfmu FMU: both find it (from the loads' rates), the
    time in the air after it is the independent integration's flight to
    1e-6 s, and the two builds agree to 1e-9."""
    from test_tyre import _held_drop, _independent, grazing_rise

    from ridecomfort_core.vehicle import vehicle_from_parameters, vehicle_static_loads

    settings = builder.read_build_info(standalone_fmus["quarter_car"])["settings"]
    model = vehicle_from_parameters("quarter_car", settings)
    W = vehicle_static_loads(model, settings)
    road = _held_drop(grazing_rise(model, W))
    h = 0.02
    got = {}
    for label, path in (("py", built_fmus["quarter_car"]), ("c", standalone_fmus["quarter_car"])):
        names, got[label], errors = _hop(path, label, "quarter_car", [h] * 5, road=road)
        assert errors == []
    col = {n: i for i, n in enumerate(names)}
    _, ref_events = _independent(model, road, 5 * h, W, [h])
    assert [(j, k) for _, j, k in ref_events] == [(0, 1), (0, 0)]
    (up, _, _), (down, _, _) = ref_events
    assert math.floor(up / (h / 8)) == math.floor(down / (h / 8))  # between two of the step's samples
    air = [col["airborne_time_fl"]]
    for label in ("py", "c"):
        np.testing.assert_allclose(got[label][-1, air], [down - up], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got["c"][:, air], got["py"][:, air], rtol=0, atol=1e-9)
    rest = [i for i in range(len(names)) if i not in air]
    assert _rel(got["py"][:, rest], got["c"][:, rest]) < 1e-9


@pytest.mark.parametrize("kind, T, h", [("quarter_car", 1.0, 5e-4), ("full_car", 0.5, 2.5e-4)])
def test_standalone_contact_times_against_an_independent_integration(standalone_fmus, kind, T, h):
    """The standalone vehicle against tests/test_tyre.py's oracle (scipy
    solve_ivp, DOP853, with the tyre force max(0, W + k_t (zr - z)) written
    out and its own event location), built from the FMU's exported values,
    at steps where the hermite3 road extension's own error (the linear
    tyre's too) is below 1e-6 (the full car here, without its passenger's
    weight, 3.8e-6 of a state's range at 0.5 ms, 4.8e-7 at 0.25 ms):
    every lift-off and touch-down, read from the FMU's airborne_time and
    lift_off outputs, to 1e-6 s; seat and suspension motion as the core's
    stepper is checked there, each state to 1e-6 of its range (an output
    ``Cy x`` to ``1e-6 sum_i |Cy_i| range(x_i)``: seat_vz, the body's
    heave plus its pitch and roll rates at the seat, has a smaller range
    than its terms)."""
    from test_tyre import _independent

    from ridecomfort_core.vehicle import vehicle_from_parameters, vehicle_static_loads

    wheels = WHEELS[kind]
    settings = builder.read_build_info(standalone_fmus[kind])["settings"]
    model = vehicle_from_parameters(kind, settings)
    road = _hop_road(len(wheels))
    steps = int(round(T / h))
    names, got, errors = _hop(standalone_fmus[kind], "c", kind, steps, h)
    assert errors == []
    col = {n: i for i, n in enumerate(names)}
    t_end = h * np.arange(1, steps + 1)
    X, ref_events = _independent(model, road, T, vehicle_static_loads(model, settings), t_end)
    events = _events_from_outputs(
        t_end, got[:, [col[f"airborne_time_{w}"] for w in wheels]], got[:, [col[f"lift_off_{w}"] for w in wheels]], h
    )
    assert len(ref_events) >= 6 * len(wheels)
    assert [(j, k) for _, j, k in events] == [(j, k) for _, j, k in ref_events]
    np.testing.assert_allclose([t for t, _, _ in events], [t for t, _, _ in ref_events], rtol=0, atol=1e-6)
    ss = model.state_space()
    for name in ["seat_z", "seat_vz", *(f"suspension_travel_{w}" for w in wheels)]:
        r = ss.output_index(name)
        assert not np.any(ss.Dy[r]), name  # a function of the state alone
        want = X @ ss.Cy[r]
        tol = 1e-6 * np.abs(ss.Cy[r]) @ np.ptp(X, axis=0)
        assert np.abs(got[:, col[name]] - want).max() <= tol, name


@pytest.mark.slow
def test_standalone_class_c_is_the_linear_tyre_where_no_wheel_lifts(built_fmus, tmp_path):
    """Class C at 72 km/h (3 s) with standalone FMUs: no wheel leaves the
    road (``tyre_contact``, as ``run`` writes it), and every recorded column
    with the default (unilateral) tyre is the ``tyre = "linear"`` export's
    to 1e-12 of its range (the unilateral runtime keeps the linear step
    where no sampled load is negative: the same bits)."""
    from test_tyre import _scenario

    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn

    got = {}
    for tyre in (None, "linear"):
        sc = scn.load(_scenario(tmp_path, str(tyre), "C", 72.0, 3.0, tyre=tyre))
        res = rn.simulate(sc, echo=False, standalone=True)
        assert res.complete and set(rn.fmu_build(res.fmu_info).values()) == {"standalone"}
        got[tyre] = (res, rn.tyre_contact(sc, res), rn.tyre_lift_off(sc, res))
    (uni, c_uni, _), (lin, c_lin, lifted) = got[None], got["linear"]
    assert c_uni["tyre"] == "unilateral" and c_lin["tyre"] == "linear" and lifted is None
    assert set(c_uni["airborne_time_s"].values()) == {0.0} and c_uni["message"] is None
    assert sorted(uni.columns) == sorted(lin.columns) and "vehicle.airborne_time_fl" in uni.columns
    for name in uni.columns:
        scale = max(float(np.ptp(lin[name])), 1e-300)
        assert np.abs(uni[name] - lin[name]).max() <= 1e-12 * scale, name


@pytest.mark.slow
def test_run_standalone_reports_time_in_the_air_as_the_pythonfmu_run(built_fmus, tmp_path, capsys):
    """Class E at 100 km/h (1 s), where the wheels leave the road: ``python
    -m orchestrator run --standalone`` writes summary.json's
    ``tyre_contact`` of the pythonfmu run (each wheel's time in the air and
    first lift-off to 1e-9 s), no tensile load and no "not physical"
    warning. Every ISO 2631-1 a_w to 1e-5 relative (measured: 4e-9 at the
    seat, 4e-8 head, 7e-7 pelvis.x): in flight the C and Python steps round
    differently (the vehicle's outputs agree to 1e-10 relative), and the
    occupant's exact input extension amplifies step-to-step noise on its
    seat inputs (1e-11 relative noise gives 4e-6 r.m.s. of its pelvis
    acceleration); with the linear tyre the two builds agree to 1e-10
    there."""
    from test_tyre import _run, _scenario

    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn

    path = _scenario(tmp_path, "e", "E", 100.0, 1.0)
    sc = scn.load(path)
    py = rn.simulate(sc, echo=False)
    a, iso_py = rn.tyre_contact(sc, py), rn.evaluate_iso(sc, py)
    c, s_c, err = _run(path, tmp_path / "c", capsys, "--standalone")
    assert set(s_c["fmu_build"].values()) == {"standalone"}
    assert s_c["tyre_lift_off"] is None and "not physical" not in err and "tyre lift-off" not in err
    b = s_c["tyre_contact"]
    assert b["tyre"] == "unilateral" and max(b["airborne_time_s"].values()) > 0.01 and b["message"]
    assert set(a["airborne_time_s"]) == set(b["airborne_time_s"]) == {"fl", "fr", "rl", "rr"}
    for w, t in a["airborne_time_s"].items():
        assert abs(b["airborne_time_s"][w] - t) <= 1e-9, w
        first = a["first_lift_off_s"][w]
        assert (first is None) == (b["first_lift_off_s"][w] is None)
        assert first is None or abs(b["first_lift_off_s"][w] - first) <= 1e-9, w
    loads = np.column_stack([c[f"vehicletyre_load_{w}"] for w in a["airborne_time_s"]])
    assert loads.min() >= 0.0
    for sig, r in iso_py["signals"].items():
        assert abs(s_c["iso2631"]["signals"][sig]["aw"] / r["aw"] - 1) <= 1e-5, sig


def test_tyre_lift_off_flags_and_warning_match_the_pythonfmu_fmu(built_fmus, tmp_path):
    """With ``tyre = "linear"`` exported: a road that throws the quarter car's
    wheel off the ground gives the static load, the lift-off flag and the
    one warning of the pythonfmu FMU."""
    linear = standalone.build({tmp_path / "quarter_car.fmu": ("quarter_car", {"tyre": "linear"})})
    c_path = next(iter(linear.values()))
    w = 2 * math.pi * 12.0
    got, warns = {}, {}
    for label, path, start in (("py", built_fmus["quarter_car"], {"tyre": "linear"}), ("c", c_path, {})):
        with FmuInstance(path, label) as inst:
            inst.initialize(**start)
            refs = inst.refs(["zr_fl", "vr_fl"])
            outs = inst.refs(["tyre_load_fl", "lift_off_fl", "seat_az"])
            rows = []
            for k in range(400):
                t = k * 1e-3
                inst.slave.setReal(refs, [0.05 * math.sin(w * t), 0.05 * w * math.cos(w * t)])
                inst.slave.doStep(t, 1e-3)
                rows.append(inst.slave.getReal(outs))
            got[label] = np.array(rows)
            warns[label] = [m for s, _, m in inst.log if "lift-off" in m]
    assert got["py"][:, 1].max() == 1.0 and np.array_equal(got["py"][:, 1], got["c"][:, 1])
    assert _rel(got["py"], got["c"]) < 1e-9
    assert len(warns["c"]) == 1 and warns["c"] == warns["py"]


# --- Windows: win64 binaries under Wine ----------------------------------------------------------------------

HOST_SOURCE = Path(__file__).resolve().parent / "native" / "fmi_host_main.c"
#: what a win64 standalone FMU may import: the system's own DLLs
SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll", "ucrtbase.dll"}


def _wine():
    """``(wine, MinGW objdump)``, or a skip naming what is missing (Debian:
    apt-get install gcc-mingw-w64-x86-64 wine64)."""
    missing = []
    if standalone.mingw_compiler() is None:
        missing.append(f"{standalone.MINGW_CC} (gcc-mingw-w64-x86-64)")
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if objdump is None:
        missing.append("x86_64-w64-mingw32-objdump (binutils-mingw-w64-x86-64)")
    wine = shutil.which("wine64") or shutil.which("wine") or shutil.which("/usr/lib/wine/wine64")
    if wine is None:
        missing.append("wine (wine64)")
    if missing:
        pytest.skip("win64 standalone FMUs need " + " and ".join(missing) + " (Debian package names in brackets)")
    return wine, objdump


def _wine_env():
    """Wine with its own prefix in the build folder (made on the first run,
    a few seconds), quiet, without the Mono and Gecko installers."""
    prefix = builder.default_out_dir().parent / "wine"
    return {**os.environ, "WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}


def _windows_path(path) -> str:
    return "Z:" + str(Path(path).resolve()).replace("/", "\\")


def _write_host_plan(file, plan, sc, steps, folders, windows, csv):
    from fmpy import read_model_description

    lines = ["rc-host-plan 1", f"{sc.start!r} {sc.step!r} {steps} {sc.stop!r} {plan['jacobi']} {sc.record_every}"]
    lines.append(str(len(plan["order"])))
    for name in plan["order"]:
        folder = folders[name]
        md = read_model_description(str(folder))
        ident = md.coSimulation.modelIdentifier
        resources = (folder / "resources").resolve().as_uri()
        if windows:
            lines += [name, _windows_path(folder / "binaries" / "win64" / f"{ident}.dll")]
            lines.append("file:///Z:" + resources[len("file://") :])
        else:
            lines += [name, str(folder / "binaries" / "linux64" / f"{ident}.so"), resources]
        lines.append(md.guid)
    for key in ("read_off", "read_vr", "in_off", "in_vr", "in_src", "in_src_inst", "in_live", "rec_src"):
        lines.append(" ".join(str(x) for x in [len(plan[key]), *plan[key]]))
    lines.append(_windows_path(csv) if windows else str(csv))
    Path(file).write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("scenario", ["class_c_72kmh", "harmonic_5hz", "wheel_hop"])
def test_win64_fmus_under_wine_match_the_linux64_run(built_fmus, monkeypatch, tmp_path, scenario):
    """The class C system (road, full car, occupant; and the 5 Hz harmonic
    road, whose sin and cos come from msvcrt's libm on win64) as standalone
    FMUs with win64 DLLs cross-compiled by MinGW-w64: each DLL imports only
    system DLLs (objdump -p); a host of our own (tests/native/fmi_host_main.c
    around the master's native loop) compiled for win64 runs them under
    Wine, and for linux64 runs the linux64 binaries. The linux64 host gives
    the orchestrator's run bit for bit (the same loop and initialisation);
    the win64 run equals it to 1e-12 relative (msvcrt's libm is not glibc's
    in the last bits). ``wheel_hop``: the quarter car's wheel leaves the
    road and lands again (the unilateral tyre's event location in the
    DLL). 0.3 s of simulated time each: one short Wine run per system."""
    wine, objdump = _wine()
    from orchestrator.apps import run as rn
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.engine import native_loop
    from orchestrator.fmubuild import native_loader

    if scenario == "wheel_hop":  # the quarter car's wheel leaves the road: the tyres' event location on win64
        from test_tyre_lift_off import wheel_hop_scenario

        sc = scn.parse(wheel_hop_scenario(0.0))
    else:
        sc = scn.load(shipped.scenario(scenario))
    sc.stop = 0.3
    paths = rn.resolve_fmus(sc, standalone=True)
    folders = {}
    for name, path in paths.items():
        assert builder.read_build_info(path)["platforms"] == ["linux64", "win64"], name
        folders[name] = standalone.unpacked(path)
        (dll,) = (folders[name] / "binaries" / "win64").glob("*.dll")
        dump = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True, check=True).stdout
        imports = {m.lower() for m in re.findall(r"DLL Name:\s*(\S+)", dump)}
        assert imports and imports <= SYSTEM_DLLS, (name, imports)
        assert "fmi2DoStep" in dump  # exported

    plans = []

    class Capture(native_loop.NativeLoop):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            plans.append(self.describe())

    monkeypatch.setattr(native_loop, "NativeLoop", Capture)
    ref = rn.simulate(sc, paths, echo=False)
    assert ref.complete and ref.master_loop == "native" and len(plans) == 1
    (plan,) = plans
    steps = ref.steps
    want = np.column_stack([ref.time, *(ref[c] for c in ref.columns)])

    exe = {"linux64": tmp_path / "fmi_host", "win64": tmp_path / "fmi_host.exe"}
    compilers = {"linux64": [native_loader.find_compiler(), "-ldl"], "win64": [standalone.mingw_compiler()]}
    for platform, out in exe.items():
        cc, *libs = compilers[platform]
        cmd = [cc, "-O2", "-ffp-contract=off", "-D__USE_MINGW_ANSI_STDIO=1", f"-I{native_loop.SOURCE.parent}"]
        r = subprocess.run([*cmd, "-o", str(out), str(HOST_SOURCE), *libs], capture_output=True, text=True, check=False)
        assert r.returncode == 0, r.stderr
    got = {}
    for platform, out in exe.items():
        plan_file, csv = tmp_path / f"plan_{platform}.txt", tmp_path / f"{platform}.csv"
        _write_host_plan(plan_file, plan, sc, steps, folders, platform == "win64", csv)
        if platform == "win64":
            cmd = [wine, str(out), _windows_path(plan_file)]
        else:
            cmd = [str(out), str(plan_file)]
        r = subprocess.run(cmd, capture_output=True, text=True, env=_wine_env(), timeout=300, check=False)
        assert r.returncode == 0, f"{platform}: {r.stdout}\n{r.stderr}"
        got[platform] = np.loadtxt(csv, delimiter=",", ndmin=2)
    assert got["linux64"].shape == want.shape == got["win64"].shape
    np.testing.assert_array_equal(got["linux64"], want)
    np.testing.assert_array_equal(got["win64"][:, 0], want[:, 0])
    moving = np.abs(want).max(axis=0) > 0
    assert moving[1:].sum() >= 3  # the head, pelvis and seat move: the comparison is not of zeros
    if scenario == "wheel_hop":  # the wheel flew, on both platforms
        air = 1 + list(ref.columns).index("vehicle.airborne_time_fl")
        assert want[-1, air] > 0.05 and got["win64"][-1, air] > 0.05
    err = _rel(want[:, moving], got["win64"][:, moving])
    print(f"{scenario}: win64 under Wine against linux64, {steps} steps: largest relative difference {err:.3g}")
    assert err <= 1e-12


@pytest.mark.parametrize("value", [1e-3, math.nan], ids=["accepted", "refused"])
def test_libcosim_survives_a_refused_initial_value_in_a_standalone_fmu(standalone_fmus, tmp_path, value):
    """A NaN initial value for an input, refused by the standalone occupant:
    libcosim makes the calls of initialisation in threads that catch nothing,
    so an fmi2Error there aborted its process (SIGABRT). The runtime answers
    fmi2OK until the first step, which returns fmi2Error: the process lives,
    every step fails, the reason is in the log and the outputs are NaN. In a
    subprocess, where an abort cannot take the test run with it."""
    from conftest import import_or_skip, libcosim_initial_value

    import_or_skip("libcosimpy", "pip install libcosimpy")
    code, out, log = libcosim_initial_value(standalone_fmus["occupant"], "seat_z", value, tmp_path)
    assert code == 0, f"exit {code}\n{log[-3000:]}"
    if math.isfinite(value):
        assert out["steps"] == [True, True, True] and math.isfinite(out["head_az"][0])
    else:
        assert out["steps"] == [False, False, False], out
        assert "seat_z = nan is not a finite number" in log, log[-2000:]
        assert math.isnan(out["head_az"][0])


def test_exporting_every_fmu_gives_the_evaluator_the_default_step_s_rate(monkeypatch, tmp_path, capsys):
    """``build_fmus.py --standalone`` with no names exports every FMU; the
    ISO 2631-1 evaluator's filters need a sample rate, which it gets from the
    shipped scenarios' 1 ms step unless ``--set`` gives one (it failed the
    whole export before)."""
    from orchestrator.cli import export_standalone as es

    jobs = {}
    monkeypatch.setattr(es.builder, "build", lambda names: {})
    monkeypatch.setattr(es, "_export_jobs", lambda j, force, verbose: jobs.update(j) or {p: p for p in j})
    assert es.command([], out=str(tmp_path)) == 0
    assert jobs[tmp_path / "iso2631.fmu"] == ("iso2631", {"sample_rate": 1000.0})
    assert "iso2631: exported for sample_rate = 1000 Hz" in capsys.readouterr().out
    jobs.clear()
    assert es.command([], out=str(tmp_path), sets=["iso2631.sample_rate=200"]) == 0
    assert jobs[tmp_path / "iso2631.fmu"] == ("iso2631", {"sample_rate": "200"})
    jobs.clear()
    assert es.command(["iso2631"], out=str(tmp_path)) == 0  # named: its own start values, as asked
    assert jobs[tmp_path / "iso2631.fmu"] == ("iso2631", {})
