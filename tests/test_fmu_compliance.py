"""FMU compliance: every built FMU passes the checks of
``orchestrator.fmubuild.compliance``, and the checks themselves catch broken FMUs."""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from orchestrator.engine.fmuhost import FmuInstance
from orchestrator.fmubuild import compliance as cp
from orchestrator.fmubuild.contract import check_vehicle_fmu

pytestmark = pytest.mark.fmu

FMUS = ["occupant", "road", "full_car", "full_car_4seats", "half_car", "quarter_car", "seat"]
ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", FMUS)
def test_model_description_validates_and_every_real_has_a_unit(built_fmus, name):
    assert cp.check_model_description(built_fmus[name]) == []


@pytest.mark.parametrize("name", FMUS)
def test_full_lifecycle_with_reset(built_fmus, name):
    assert cp.check_lifecycle(built_fmus[name]) == []


@pytest.mark.parametrize("name", FMUS)
def test_two_instances_with_different_parameters_are_independent(built_fmus, name):
    assert cp.check_two_instances(built_fmus[name]) == []


@pytest.mark.parametrize("name", FMUS)
def test_fmpy_simulate_without_options_in_a_fresh_process(built_fmus, name):
    assert cp.check_fmpy_simulate(built_fmus[name]) == []


@pytest.mark.parametrize("name", FMUS)
def test_bad_inputs_give_an_error_status_and_a_logged_message(built_fmus, name, tmp_path):
    assert cp.check_bad_inputs(built_fmus[name], tmpdir=tmp_path) == []


@pytest.mark.parametrize("name", FMUS)
def test_fmu_state_get_set_and_serialise_restore_exactly(built_fmus, name):
    assert cp.declares_fmu_state(built_fmus[name])
    assert cp.check_fmu_state(built_fmus[name]) == []


@pytest.mark.parametrize("name", ["full_car", "full_car_4seats", "half_car", "quarter_car"])
def test_vehicle_fmus_satisfy_the_contract(built_fmus, name):
    assert check_vehicle_fmu(built_fmus[name]) == []


def test_isolated_run_reports_per_check(built_fmus):
    res = cp.run_checks(built_fmus["quarter_car"], isolate=True)
    assert set(res) == set(cp.CHECKS) | {"vehicle contract"}  # FMU state included: the FMU declares it
    assert all(v == [] for v in res.values()), res


# --- the version stamp and incremental builds ----------------------------------------------------


def test_version_carries_the_core_stamp_and_builds_are_incremental(built_fmus):
    from fmpy import read_model_description

    from orchestrator.fmubuild import builder as build_fmus

    path = built_fmus["road"]
    info = build_fmus.read_build_info(path)
    md = read_model_description(str(path))
    assert md.version == info["version"]
    assert info["core_hash"] == build_fmus.core_hash()  # built from the core in this tree
    assert f".core{info['core_hash']}" in md.version and "+g" in md.version
    assert md.author and md.description
    mtime = path.stat().st_mtime_ns
    again = build_fmus.build(["road"])
    assert again["road"] == path and path.stat().st_mtime_ns == mtime  # up to date: not rebuilt
    assert not build_fmus.is_stale("road")


def test_every_python_module_of_an_fmu_carries_its_checked_hash_bytecode(built_fmus):
    """Beside every ``.py`` under ``resources/`` the FMU holds its pyc for
    this interpreter (``__pycache__/<name>.<cache tag>.pyc``), in PEP 552's
    checked-hash form (flags 0b11: valid whatever time stamps unpacking
    gives, checked against the source at import) and for that very source
    (its 8-byte hash is ``importlib.util.source_hash`` of the member)."""
    import importlib.util

    tag = sys.implementation.cache_tag
    with zipfile.ZipFile(built_fmus["occupant"]) as z:
        names = set(z.namelist())
        sources = sorted(n for n in names if n.startswith("resources/") and n.endswith(".py"))
        assert len(sources) > 10  # the script, the glue, the core and pythonfmu's package
        for name in sources:
            folder, _, filename = name.rpartition("/")
            pyc = z.read(f"{folder}/__pycache__/{filename[:-3]}.{tag}.pyc")
            assert pyc[:4] == importlib.util.MAGIC_NUMBER, name
            assert int.from_bytes(pyc[4:8], "little") == 0b11, name
            assert pyc[8:16] == importlib.util.source_hash(z.read(name)), name
        assert sum(n.endswith(".pyc") for n in names) == len(sources)


def test_build_rejects_unknown_names():
    from orchestrator.fmubuild import builder as build_fmus

    with pytest.raises(ValueError, match="unknown FMU.*known: .*occupant"):
        build_fmus.build(["no_such_fmu"])


def test_build_script_exits_zero_and_prints_its_time():
    r = subprocess.run(
        [sys.executable, str(ROOT / "build_fmus.py"), "road"], capture_output=True, text=True, check=False, cwd=ROOT
    )
    assert r.returncode == 0, r.stderr
    assert "FMU(s) OK in" in r.stdout and " s " in r.stdout


def test_output_dependencies_cover_every_direct_feedthrough(built_fmus):
    """Black box: an output that changes when an input is set (no step in
    between) must list that input in ModelStructure/Outputs."""
    from fmpy import read_model_description

    for name in FMUS:
        path = built_fmus[name]
        md = read_model_description(str(path))
        deps = {
            u.variable.name: (None if u.dependencies is None else {d.name for d in u.dependencies}) for u in md.outputs
        }
        with FmuInstance(path, "deps") as inst:
            inst.initialize()
            cp._run(inst, 20, 1e-3)
            outs = inst.real_outputs
            ins = inst.real_inputs
            if ins:  # outputs read after a step use extrapolated inputs; set them to compare like with like
                inst.set(**dict(zip(ins, inst.get(*ins))))
            y0 = np.array(inst.get(*outs))
            for u in inst.real_inputs:
                (u0,) = inst.get(u)
                inst.set(**{u: u0 + (100.0 if u.startswith("seat_force") else 1e-2)})
                y1 = np.array(inst.get(*outs))
                inst.set(**{u: u0})
                for o, a, b in zip(outs, y0, y1):
                    if a != b:
                        assert deps[o] is None or u in deps[o], f"{name}: {o} depends on {u} but does not say so"


# --- the checks catch broken FMUs ---------------------------------------------------------------


def _rewrite_description(src: Path, dst: Path, edit):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dst


def test_model_description_check_flags_a_missing_unit(built_fmus, tmp_path):
    bad = _rewrite_description(
        built_fmus["road"],
        tmp_path / "bad.fmu",
        lambda s: s.replace('unit="m/s" ', "", 1).replace(' unit="m/s"', "", 1),
    )
    problems = cp.check_model_description(bad)
    assert any("has no unit" in p for p in problems), problems


def test_validation_reports_what_fmpy_reports_and_parses_a_set_of_names_once(built_fmus, monkeypatch, tmp_path):
    """``compliance.validate_fmu`` gives FMPy's ``validate_fmu`` list for a
    good FMU, one with a bad variable name and one with a broken model
    structure; FMPy's name grammar runs once per set of names (a standalone
    export per road seed has the last one's names)."""
    import fmpy.validation

    road = built_fmus["road"]
    bad_name = _rewrite_description(
        road, tmp_path / "name.fmu", lambda s: s.replace('name="speed"', 'name="1speed"', 1)
    )
    bad_structure = _rewrite_description(
        road, tmp_path / "structure.fmu", lambda s: s.replace('<Unknown index="', '<Unknown index="9', 1)
    )
    for path in (road, bad_name, bad_structure):
        assert cp.validate_fmu(path)[0] == fmpy.validation.validate_fmu(str(path))
    assert cp.validate_fmu(bad_name)[0] and cp.validate_fmu(bad_structure)[0]
    parsed = []
    real = fmpy.validation._validate_variable_names
    monkeypatch.setattr(fmpy.validation, "_validate_variable_names", lambda md: parsed.append(1) or real(md))
    monkeypatch.setattr(cp, "_NAME_PROBLEMS", {})
    for path in (road, road, bad_name):
        cp.validate_fmu(path)
    assert len(parsed) == 2


def test_contract_check_names_missing_and_feedthrough_variables(built_fmus, tmp_path):
    def edit(s):
        s = s.replace('name="seat_force_z"', 'name="seat_force_vertical"')
        s = s.replace('name="zr_rr"', 'name="zr_rear_right"')
        return s

    bad = _rewrite_description(built_fmus["full_car"], tmp_path / "bad_vehicle.fmu", edit)
    problems = check_vehicle_fmu(bad)
    assert any("missing required input 'seat_force_z'" in p for p in problems), problems
    assert any("missing required input 'zr_rr'" in p for p in problems), problems
    # seat_z depending on an input
    import re

    def feedthrough(s):
        md = s
        idx = [m.start() for m in re.finditer("<ScalarVariable ", md)]
        names = [re.search(r'name="([^"]+)"', md[i:]).group(1) for i in idx]
        i_seat_z = names.index("seat_z") + 1
        i_force = names.index("seat_force_z") + 1
        return re.sub(
            rf'<Unknown index="{i_seat_z}" dependencies="[^"]*"',
            f'<Unknown index="{i_seat_z}" dependencies="{i_force}"',
            md,
            count=1,
        )

    bad2 = _rewrite_description(built_fmus["full_car"], tmp_path / "bad_vehicle2.fmu", feedthrough)
    problems = check_vehicle_fmu(bad2)
    assert any("'seat_z' depends directly on input(s) seat_force_z" in p for p in problems), problems
    assert check_vehicle_fmu(built_fmus["occupant"])  # not a vehicle at all


def _build_test_fmu(tmp_path, source, stem, model, *options):
    """Build the pythonfmu script ``source`` (saved as ``<stem>.py``) into
    ``tmp_path/<model>.fmu``. In a fresh process: this one may hold the
    pythonfmu copy embedded in an FMU, which cannot build."""
    script = tmp_path / f"{stem}.py"
    script.write_text(textwrap.dedent(source))
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(tmp_path), *options],
        check=True,
        capture_output=True,
        cwd=tmp_path,
    )
    return tmp_path / f"{model}.fmu"


SLOPPY = """
from pythonfmu import Fmi2Slave, Fmi2Causality, Real


class SloppyCompliance(Fmi2Slave):
    description = "accepts anything"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="input"))
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="output"))

    def do_step(self, current_time, step_size):
        self.y = self.y + self.u * step_size
        return True
"""


def test_bad_input_check_flags_an_fmu_that_accepts_nan(tmp_path):
    path = _build_test_fmu(tmp_path, SLOPPY, "sloppy_compliance_fmu", "SloppyCompliance")
    problems = cp.check_bad_inputs(path, tmpdir=tmp_path)
    assert any("input u = nan: accepted with status OK" in p for p in problems), problems
    assert any("step size 0.0: accepted with status OK" in p for p in problems), problems
    # and pythonfmu 0.7 writes no units
    assert any("has no unit" in p for p in cp.check_model_description(path))


@pytest.mark.parametrize("name", FMUS)
def test_random_call_sequences_neither_crash_nor_leave_a_trace(built_fmus, name):
    assert cp.check_random_calls(built_fmus[name], seeds=(0, 1, 2)) == []


BRITTLE = """
from pythonfmu import Fmi2Slave, Fmi2Causality, Real


class BrittleSteps(Fmi2Slave):
    description = "raises on a step size it does not like"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="input"))
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="output"))

    def do_step(self, current_time, step_size):
        if not step_size > 0:
            raise ValueError("bad step")
        self.y += self.u * step_size
        return True
"""


def test_random_call_check_flags_an_fmu_that_fails_fatally(tmp_path):
    path = _build_test_fmu(tmp_path, BRITTLE, "brittle_steps_fmu", "BrittleSteps")
    # isolated: after pythonfmu's fmi2Fatal the process may not survive further calls
    problems = cp.run_checks(path, isolate=True, names=["random calls"])["random calls"]
    assert problems and ("fmi2Fatal from fmi2DoStep" in problems[0] or "the host process died" in problems[0]), problems


def test_freed_instances_leave_no_sys_path_entries(built_fmus):
    """pythonfmu puts each instance's resources folder on sys.path for good;
    the hosts take it off again when the folder goes."""
    before = list(sys.path)
    for k in range(5):
        for name in ("occupant", "road"):
            with FmuInstance(built_fmus[name], f"{name}{k}") as inst:
                inst.initialize()
                inst.slave.doStep(0.0, 1e-3)
                assert any(str(inst.unzipdir) in p for p in sys.path)  # what pythonfmu did
    assert sys.path == before


def test_each_instance_gets_its_own_log_messages(built_fmus):
    """FMPy's logger proxy keeps one logger per process; the callbacks of
    orchestrator.engine.fmilog still deliver every message to its own instance,
    whichever was set up last and whichever has been freed."""
    with FmuInstance(built_fmus["occupant"], "occ") as occ:
        occ.initialize()
        with FmuInstance(built_fmus["road"], "road") as road:
            road.initialize()
            last = FmuInstance(built_fmus["full_car"], "car")
            last.initialize()
            last.close()  # the callback registered last is gone: messages must still arrive, and not crash
            occ.set(seat_z=math.nan)  # before the first step: refused with fmi2OK, as pythonfmu's binary does
            assert any("seat_z = nan" in m for m in occ.errors()), occ.log
            assert road.log == [] and last.log == []
            with pytest.raises(FMICallException):
                road.slave.doStep(0.0, -1.0)
            assert any("step size must be a positive" in m for m in road.errors()), road.log
            assert not any("step size" in m for m in occ.errors())


FORGETFUL = """
import math

from pythonfmu import Fmi2Slave, Fmi2Causality, Real


class ForgetfulState(Fmi2Slave):
    description = "declares FMU state support but forgets its step counter"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.n = 0  # not a variable: pythonfmu's default FMU state does not hold it
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="output"))

    def do_step(self, current_time, step_size):
        self.n += 1
        self.y = math.sin(0.1 * self.n)
        return True
"""


def test_fmu_state_check_flags_a_state_that_misses_part_of_the_model(tmp_path):
    path = _build_test_fmu(
        tmp_path, FORGETFUL, "forgetful_state_fmu", "ForgetfulState", "--handle-state", "--serialize-state"
    )
    assert cp.declares_fmu_state(path) and "FMU state" in cp.default_checks(path)
    # in a child process: pythonfmu's own deserialiser raises on the junk bytes (fmi2Fatal), which can
    # leave a process unusable
    problems = cp.run_checks(path, isolate=True, names=["FMU state"])["FMU state"]
    assert any("after fmi2SetFMUstate the same steps give different outputs" in p for p in problems), problems
    # an FMU without the capability: not run by default, and a failure when asked for
    sloppy = _build_test_fmu(tmp_path, SLOPPY, "sloppy_compliance_fmu", "SloppyCompliance")
    assert not cp.declares_fmu_state(sloppy) and "FMU state" not in cp.default_checks(sloppy)
    assert "does not declare canGetAndSetFMUstate" in cp.check_fmu_state(sloppy)[0]


def test_occupant_state_restores_mid_run_in_another_instance(built_fmus):
    """A serialised state taken mid-run (Hermite history, extrapolated
    outputs pending) continues bit for bit in a fresh instance, whose own
    parameters it replaces; a state of another FMU is refused."""
    occ = built_fmus["occupant"]
    with FmuInstance(occ, "a") as a, FmuInstance(occ, "b") as b, FmuInstance(built_fmus["road"], "r") as r:
        a.initialize(backrest_angle=18.0)
        b.initialize(backrest_angle=0.0, lower_limbs=False)
        r.initialize()
        outs = ["head_az", "pelvis_z", "force_total_z", "left_thigh_az"]
        cp._run(a, 30, 2e-3)  # 2 ms steps: the state carries the step size and the input history
        data = a.slave.serializeFMUstate(a.slave.getFMUstate())
        before = a.get(*outs)  # outputs right after a step (inputs extrapolated)
        want = cp._run(a, 30, 2e-3, t0=0.06, outputs=outs)
        state = b.slave.deSerializeFMUstate(data)
        b.slave.setFMUstate(state)
        assert b.get(*outs) == before
        assert b.get("backrest_angle", "lower_limbs") == [18.0, True]
        got = cp._run(b, 30, 2e-3, t0=0.06, outputs=outs)
        np.testing.assert_array_equal(got, want)
        assert a.errors() == [] and b.errors() == []
        # the road's state in the occupant: refused, named, and the instance stops stepping
        road_state = r.slave.deSerializeFMUstate(r.slave.serializeFMUstate(r.slave.getFMUstate()))
        with pytest.raises(FMICallException):  # fmi2Error (the native loader's status channel)
            b.slave.setFMUstate(road_state)
        assert any("belongs to 'RidecomfortRoad'" in m for m in b.errors()), b.errors()
        with pytest.raises(FMICallException):
            b.slave.doStep(0.12, 2e-3)


# --- occupant-specific behaviour -----------------------------------------------------------------


def test_occupant_lower_limbs_off_zeroes_their_outputs(built_fmus):
    from ridecomfort_core.occupant import LOWER_LIMB_SEGMENTS

    with FmuInstance(built_fmus["occupant"], "no_limbs") as inst:
        inst.initialize(lower_limbs=False)
        cp._run(inst, 50, 1e-3)
        for seg in LOWER_LIMB_SEGMENTS:
            assert inst.get(f"{seg}_z", f"{seg}_az", f"{seg}_x", f"{seg}_ax") == [0.0] * 4
        assert abs(inst.get("head_az")[0]) > 0  # the rest moves
        assert inst.get("force_floor_z") == [0.0]  # feet gone: nothing on the floor


def test_occupant_expected_total_mass_accepts_the_sets_own_total(built_fmus):
    from ridecomfort_analysis.params import load_parameters

    total = load_parameters().total_mass  # the default set, loaded by the analysis layer
    with FmuInstance(built_fmus["occupant"], "mass") as inst:
        inst.initialize(expected_total_mass=total)
        inst.slave.doStep(0.0, 1e-3)
        assert inst.errors() == []
    with FmuInstance(built_fmus["occupant"], "mass_off") as inst:
        inst.initialize(expected_total_mass=total + 1e-5)  # 1e-5 kg off: above the 1e-6 kg tolerance
        assert any("expected_total_mass" in m for m in inst.errors())
        assert all(math.isnan(v) for v in inst.get("head_az", "force_total_z"))
        with pytest.raises(FMICallException) as exc:  # fmi2Error (the native loader's status channel)
            inst.slave.doStep(0.0, 1e-3)
        assert exc.value.status == 3


def test_occupant_outputs_follow_the_current_inputs(built_fmus):
    """Forces have direct feedthrough: a static seat offset dz with the body
    at rest pulls the seat pan by the static stiffness path at once."""
    with FmuInstance(built_fmus["occupant"], "feedthrough") as inst:
        inst.initialize()
        assert inst.get("force_total_z") == [0.0]
        inst.set(seat_z=1e-3)
        (f1,) = inst.get("force_total_z")
        inst.set(seat_z=2e-3)
        (f2,) = inst.get("force_total_z")
        assert f1 < 0  # seat pushed up into a body at rest: the body pushes the seat down
        np.testing.assert_allclose(f2, 2 * f1, rtol=1e-12)  # linear in the input, no step taken


def test_default_parameter_set_is_the_project_default(built_fmus):
    from ridecomfort_analysis.params import DEFAULT_SET, PARAMS_DIR

    expected = DEFAULT_SET if (PARAMS_DIR / f"{DEFAULT_SET}.toml").exists() else "initial"
    with FmuInstance(built_fmus["occupant"], "default_set") as inst:
        assert inst.get("parameter_set") == [expected]


def test_after_a_refused_input_every_output_reads_nan_and_the_read_fails(built_fmus, tmp_path):
    """A host that ignores statuses (Ecos) must record NaN after an error,
    never plausible numbers: after a refused NaN input every Real output
    reads NaN and, through the native loader, each read and step returns
    fmi2Error; parameters still read their values. The reason is logged
    once, not once per call."""
    with FmuInstance(built_fmus["occupant"], "nan") as inst:
        inst.initialize()
        cp._run(inst, 10, 1e-3)
        before = inst.get("head_az", "pelvis_az")
        assert all(math.isfinite(v) for v in before) and any(v != 0 for v in before)
        with pytest.raises(FMICallException) as exc:
            inst.set(seat_z=math.nan)
        assert exc.value.status == 3
        for _ in range(3):
            with pytest.raises(FMICallException) as exc:
                inst.get("head_az")
            assert exc.value.status == 3
        with pytest.raises(FMICallException):
            inst.slave.doStep(0.01, 1e-3)
        (angle,) = inst.get("backrest_angle")  # a parameter is no output: it still reads its value
        assert math.isfinite(angle)
        assert len(inst.errors()) == 1 and "seat_z = nan" in inst.errors()[0], inst.errors()
    # the values themselves, without the loader (pythonfmu's binary returns fmi2OK, so FMPy hands them over)
    from orchestrator.fmubuild.native_loader import remove_from

    plain = remove_from(built_fmus["occupant"], tmp_path / "plain.fmu")
    with FmuInstance(plain, "nan_plain") as inst:
        inst.initialize()
        cp._run(inst, 10, 1e-3)
        assert all(math.isfinite(v) for v in inst.get(*inst.real_outputs))
        inst.set(seat_z=math.nan)
        with pytest.raises(FMICallException) as exc:
            inst.slave.doStep(0.01, 1e-3)
        assert exc.value.status == 2  # fmi2Discard: all pythonfmu's binary can say
        outputs = inst.get(*inst.real_outputs)
        assert len(outputs) > 50 and all(math.isnan(v) for v in outputs)
        assert len(inst.errors()) == 1, inst.errors()


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
def test_overflow_stops_the_instance_with_a_logged_error(built_fmus):
    """Finite but absurd inputs overflow the state: the outputs read say so in
    the log and the next step is refused instead of running on infinities."""
    with FmuInstance(built_fmus["quarter_car"], "overflow") as inst:
        inst.initialize()
        inst.set(zr_fl=1e307, vr_fl=1e307)
        with contextlib.suppress(FMICallException):
            inst.slave.doStep(0.0, 1e-3)
        with pytest.raises(FMICallException):  # fmi2Error (the native loader's status channel)
            inst.get("tyre_force_fl")
        assert any("no longer finite" in m for m in inst.errors()), inst.log
        with pytest.raises(FMICallException):
            inst.slave.doStep(1e-3, 1e-3)


def test_fmu_scripts_have_unique_module_names_and_no_mutable_module_state():
    """Every FMU in one process shares one interpreter and sys.modules: unique
    module names, and nothing mutable at module level (a list, dict or set, or
    an array, that two instances could share)."""
    import importlib.util
    import inspect

    from orchestrator.fmubuild import builder as build_fmus

    scripts = build_fmus.scripts()
    stems = [p.stem for p in scripts.values()]
    assert len(set(stems)) == len(stems) and all(s.endswith("_fmu") for s in stems)
    for path in [*scripts.values(), build_fmus.GLUE]:
        spec = importlib.util.spec_from_file_location(f"_state_check_{path.stem}", path)
        mod = importlib.util.module_from_spec(spec)
        sys.path.insert(0, str(build_fmus.FMU_SOURCES))
        try:
            spec.loader.exec_module(mod)
        finally:
            sys.path.remove(str(build_fmus.FMU_SOURCES))
        for name, value in vars(mod).items():
            if name.startswith("__") or inspect.ismodule(value) or inspect.isclass(value) or callable(value):
                continue
            assert not isinstance(value, (list, dict, set, bytearray, np.ndarray)), f"{path.name}: {name} is mutable"


CRASHING = """
import os
import signal

from pythonfmu import Fmi2Slave, Fmi2Causality, Real


class CrashingCompliance(Fmi2Slave):
    description = "kills its host in doStep"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output, description="output"))

    def do_step(self, current_time, step_size):
        os.kill(os.getpid(), signal.SIGSEGV)
        return True
"""


def test_isolated_checks_report_a_crashing_fmu(tmp_path):
    path = _build_test_fmu(tmp_path, CRASHING, "crashing_compliance_fmu", "CrashingCompliance")
    res = cp.run_checks(path, isolate=True, names=["model description", "lifecycle"])
    assert res["model description"]  # no units, no DefaultExperiment ...
    assert any("the host process died (signal 11) during this check" in p for p in res["lifecycle"]), res


def test_check_command_report_and_exit_codes(built_fmus, tmp_path, capsys):
    from orchestrator.cli.main import main

    assert main(["check", str(built_fmus["road"]), "--only", "lifecycle", "--only", "model-description"]) == 0
    out = capsys.readouterr().out
    assert "PASS  lifecycle" in out and "PASS  model description" in out
    assert "OK: 1 FMU(s), 2 check(s), 0 failed" in out
    bad = _rewrite_description(built_fmus["road"], tmp_path / "unitless.fmu", lambda s: s.replace(' unit="m/s"', ""))
    assert main(["check", str(bad), "--only", "model description", "--no-isolate"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  model description" in out and "has no unit" in out and "FAILED: 1 FMU(s)" in out
    assert main(["check", "no_such_fmu"]) == 2
    assert "unknown FMU(s) no_such_fmu" in capsys.readouterr().err
    not_fmu = tmp_path / "notes.fmu"
    not_fmu.write_text("not a zip archive")
    assert main(["check", str(not_fmu), str(built_fmus["road"]), "--only", "lifecycle"]) == 1
    out = capsys.readouterr().out
    assert "cannot read it as an FMU (BadZipFile" in out and "PASS  lifecycle" in out  # the next FMU still checked


_BARE_HOST = textwrap.dedent(
    """
    import importlib.abc, sys

    class NoProject(importlib.abc.MetaPathFinder):  # a host where only numpy and FMPy are installed
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("ridecomfort", "ridecomfort_analysis", "ridecomfort_core", "ridecomfort_fmi", "orchestrator", "pythonfmu"):
                raise ModuleNotFoundError(name)
            return None

    sys.meta_path.insert(0, NoProject())
    from fmpy import simulate_fmu

    for path, params in zip(sys.argv[1::2], sys.argv[2::2]):
        start = dict(item.split("=") for item in params.split(",") if item)
        r = simulate_fmu(path, stop_time=0.05, start_values={k: float(v) for k, v in start.items()})
        print(path, len(r), r[r.dtype.names[-1]][-1])
    print("plain names loaded:", sorted(m for m in sys.modules if m in ("ridecomfort_core", "ridecomfort_fmi", "pythonfmu")))
    """
)


def test_fmus_run_one_after_another_in_a_host_without_the_project(built_fmus):
    """FMPy deletes an FMU's unpacked folder after each run while its modules
    stay loaded: every FMU carries its code under private module names (and
    imports it whole), so the next FMU, or the same one again, still runs."""
    runs = [
        ("road", ""),
        ("occupant", ""),
        ("full_car", ""),
        ("occupant", "backrest_angle=0"),
        ("quarter_car", ""),
        ("road", "amplitude=0.01"),
    ]
    args = [x for name, params in runs for x in (str(built_fmus[name]), params)]
    r = subprocess.run(
        [sys.executable, "-c", _BARE_HOST, *args], capture_output=True, text=True, cwd="/", timeout=300, check=False
    )
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    assert len(lines) == len(runs) + 1 and lines[-1] == "plain names loaded: []", r.stdout


def _other_build(src: Path, dst: Path, tag: str, patch):
    """A copy of a built FMU as another build would be: its private module
    names carry another suffix; ``patch(source of its core's stepping.py) -> source`` changes it."""
    import json as _json

    with zipfile.ZipFile(src) as zin:
        info = _json.loads(zin.read("resources/build_info.json"))
        mods = info["python_modules"]
        core, glue, script = mods["ridecomfort_core"], mods["ridecomfort_fmi"], mods["script"]

        def retag(text):
            return text.replace(core, core + tag).replace(glue, glue + tag).replace(script, script + tag)

        with zipfile.ZipFile(dst, "w") as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                name = retag(item.filename)
                if name.endswith((".py", "slavemodule.txt")):
                    text = retag(data.decode())
                    # the stepper (whose outputs the patch changes) is the core's, ridecomfort_core/stepping.py
                    data = (patch(text) if name.endswith(f"{core}{tag}/stepping.py") else text).encode()
                zout.writestr(name, data)
    return dst


def test_two_builds_of_an_fmu_run_their_own_code_side_by_side(built_fmus, tmp_path):
    """One process, two builds of the occupant (the other one's outputs
    doubled): each instance runs its own build's code."""
    marker = "        return self._C_dot(self._xu).tolist()"
    other = _other_build(
        built_fmus["occupant"],
        tmp_path / "occupant_other.fmu",
        "x2",
        lambda t: t.replace(marker, "        return (2.0 * self._C_dot(self._xu)).tolist()"),
    )
    with FmuInstance(built_fmus["occupant"], "this") as a, FmuInstance(other, "other") as b:
        a.initialize()
        b.initialize()
        ya = cp._run(a, 40, 1e-3)
        yb = cp._run(b, 40, 1e-3)
    assert np.abs(ya).max() > 0
    np.testing.assert_array_equal(yb, 2.0 * ya)
    with FmuInstance(built_fmus["occupant"], "again") as c:
        c.initialize()
        np.testing.assert_array_equal(cp._run(c, 40, 1e-3), ya)
