"""FMU compliance checks: what every ridecomfort FMU (and any FMU the
orchestrator is asked to trust) must pass.

Each check takes an FMU path and returns a list of problems (empty = pass):

* :func:`check_model_description` -- FMPy's ``validate_fmu`` finds nothing,
  every Real has a unit defined in ``UnitDefinitions``, every variable a
  description, a ``DefaultExperiment`` exists;
* :func:`check_lifecycle` -- instantiate, setup, enter/exit initialisation,
  steps, reset, the same again (same results), terminate, free;
* :func:`check_two_instances` -- two instances in one process with different
  parameters give the results each gives alone;
* :func:`check_fmu_state` -- for FMUs declaring ``canGetAndSetFMUstate``
  (run by default only for those):
  restoring a state repeats the steps exactly; a serialised state restored
  into another instance gives the same steps; unreadable bytes are refused;
* :func:`check_fmpy_simulate` -- ``fmpy simulate FMU`` with no options, in a
  fresh process, gives a finite result over the default experiment (and for
  known FMUs the expected one);
* :func:`check_bad_inputs` -- NaN and Inf inputs, zero and negative step
  sizes and, for known FMUs, a negative mass, an unknown parameter set and a
  bad profile file, each give a non-OK status with a logged error message;
* :func:`check_random_calls` -- a seeded random mix of good and bad FMI
  calls (inputs, steps, reads, parameter changes, FMU states, resets): no
  crash, no fmi2Fatal, and a reset instance then matches a fresh one;
* :func:`check_vehicle_contract` (vehicle FMUs) -- the variables of
  :func:`ridecomfort_core.vehicle.vehicle_contract`.

:func:`run_checks` runs them all, optionally in a child process so that a
crashing FMU is reported as a failure instead of taking the caller down.

pythonfmu 0.7 can only return fmi2OK, fmi2Discard (a refused step) or
fmi2Fatal (an escaped exception), so "non-OK status" means Discard or worse;
the ridecomfort FMUs log the reason with status fmi2Error, and through their
native loader return fmi2Error from the first step on.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from orchestrator.engine.files import run_child
from orchestrator.engine.fmuhost import FmuInstance
from orchestrator.fmubuild.buildinfo import read_build_info

__all__ = [
    "CHECKS",
    "FmuInstance",
    "check_bad_inputs",
    "check_fmpy_simulate",
    "check_fmu_state",
    "check_lifecycle",
    "check_model_description",
    "check_random_calls",
    "check_seat_contract",
    "check_two_instances",
    "check_vehicle_contract",
    "is_seat",
    "is_vehicle",
    "run_checks",
]

FMI_OK = 0
FMI_ERROR = 3

#: per model: a parameter change that must change the results
#: (name, value A, value B)
_VARIANTS = {
    "RidecomfortOccupant": ("backrest_angle", 24.0, 0.0),
    "RidecomfortRoad": ("amplitude", 0.025, 0.01),
    "RidecomfortFullCar": ("sprung_mass", 1730.38, 1200.0),
    "RidecomfortFullCar4Seats": ("sprung_mass", 1730.38, 1200.0),
    "RidecomfortQuarterCar": ("sprung_mass", 432.6, 300.0),
    "RidecomfortHalfCar": ("sprung_mass", 1730.38, 1200.0),
    "RidecomfortSeat": ("preset", "rigid", "cushion"),
    "RidecomfortIso2631": (
        "integration_time",
        1.0,
        0.05,
    ),  # short enough to change MTVV within the check  # the default preset is rigid: its stiffness does nothing
}


def _status_of(exc) -> int | None:
    return getattr(exc, "status", None)


# --- stimulus ------------------------------------------------------------------------------------


_PHASE = {"x": 0.7, "z": 0.0, "fl": 0.0, "fr": 0.7, "rl": 1.3, "rr": 1.9}


def _stimulus(md, t):
    """Input values at time ``t`` [s]: consistent displacement / velocity /
    acceleration sines of 2 Hz for the ridecomfort port names (``seat_x``,
    ``seat_vx``, ``seat_ax``; ``zr_fl``, ``vr_fl``; ``seat_force_z``), small
    distinct sines for any other Real input."""
    w = 2 * math.pi * 2.0
    out = {}
    names = [v.name for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    for i, name in enumerate(names):
        order = key = None
        if name.startswith("seat_force_"):
            out[name] = 50.0 * math.sin(w * t + 0.3 * i)
            continue
        if name.startswith("seat_") and name[5:-1] in ("", "v", "a") and name[-1] in "xz":
            order, key = {"": 0, "v": 1, "a": 2}[name[5:-1]], name[-1]
        elif name[:3] in ("zr_", "vr_") and name[3:] in _PHASE:
            order, key = (0 if name[0] == "z" else 1), name[3:]
        if order is None:
            out[name] = 1e-3 * math.sin(w * t + 0.3 * i)
            continue
        a = w * t + _PHASE[key]
        out[name] = 1e-3 * (math.sin(a), w * math.cos(a), -w * w * math.sin(a))[order]
    return out


def _run(inst, n_steps, h, t0=0.0, outputs=None):
    outputs = outputs or inst.real_outputs
    out_refs = inst.refs(outputs)
    in_names = inst.real_inputs
    in_refs = inst.refs(in_names)
    rows = []
    for k in range(n_steps):
        t = t0 + k * h
        if in_refs:
            stim = _stimulus(inst.md, t)
            inst.slave.setReal(in_refs, [stim[n] for n in in_names])
        inst.slave.doStep(t, h)
        rows.append(inst.slave.getReal(out_refs))
    return np.array(rows)


# --- checks ----------------------------------------------------------------------------------------------


#: FMPy's checks of the variable names (its grammar for the structured naming convention, an Earley
#: parse per name: about 13 ms each) by (convention, names and their lines): the same for every export of
#: one model, whatever its values
_NAME_PROBLEMS: dict = {}


def validate_fmu(path) -> tuple:
    """``(problems, model description or None)``: what ``fmpy.validation.validate_fmu``
    reports for the FMU at ``path``, with its check of the variable names made
    once per set of names in a process (:data:`_NAME_PROBLEMS`; a standalone
    export per road seed or occupant repeats the names of the last). Every other
    check runs on every call; when one of them finds a problem FMPy's own
    ``validate_fmu`` reports (the same list it always gives)."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu as fmpy_validate

    try:
        from fmpy.validation import _validate_variable_names as name_problems
    except ImportError:  # another FMPy: its own validation, names and all
        name_problems = None
    if name_problems is not None and isinstance(path, (str, Path)) and zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as zf:
            backslash = [f.orig_filename for f in zf.filelist if "\\" in f.orig_filename]
        if not backslash:
            try:
                md = read_model_description(
                    str(path), validate=True, validate_variable_names=False, validate_model_structure=True
                )
            except Exception:  # noqa: BLE001 - FMPy's own call below reports it as validate_fmu does
                md = None
            if md is not None:
                key = (md.variableNamingConvention, tuple((v.name, v.sourceline) for v in md.modelVariables))
                if key not in _NAME_PROBLEMS:
                    _NAME_PROBLEMS[key] = list(name_problems(md))
                return list(_NAME_PROBLEMS[key]), md
    return fmpy_validate(str(path)), None


def check_model_description(path) -> list:
    """FMPy's validation (:func:`validate_fmu`) plus: a defined unit on every
    Real, a description on every variable, a DefaultExperiment."""
    from fmpy import read_model_description

    found, md = validate_fmu(path)
    problems = [f"fmpy.validate_fmu: {p}" for p in found]
    try:
        md = md or read_model_description(str(path))
    except Exception as exc:  # noqa: BLE001 - reported
        return problems + [f"cannot read the model description: {exc}"]
    defined = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Real":
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
            if not unit:
                problems.append(f"Real variable {v.name!r} has no unit")
            elif unit not in defined:
                problems.append(f"Real variable {v.name!r}: unit {unit!r} is not in UnitDefinitions")
        if not v.description:
            problems.append(f"variable {v.name!r} has no description")
    if md.defaultExperiment is None:
        problems.append("no DefaultExperiment")
    if md.coSimulation is None:
        problems.append("not a co-simulation FMU")
    return problems


def check_lifecycle(path, n_steps=50, h=1e-3) -> list:
    """Instantiate, setup, enter/exit initialisation, steps, reset, the same
    steps again (identical results), terminate, free."""
    problems = []
    try:
        with FmuInstance(path, "lifecycle") as inst:
            inst.initialize()
            first = _run(inst, n_steps, h)
            if not np.all(np.isfinite(first)):
                problems.append("non-finite outputs during the first run")
            inst.slave.reset()
            inst.initialize()
            second = _run(inst, n_steps, h)
            if not np.array_equal(first, second):
                d = float(np.max(np.abs(first - second)))
                problems.append(f"after fmi2Reset the same steps give different outputs (max difference {d:g})")
            inst.slave.terminate()  # raises (reported below) if the FMU refuses it
            inst.initialized = False
            inst.close()  # free; leaving the with block then has nothing left to do
            errs = inst.errors()
            if errs:
                problems.append(f"errors logged during a normal lifecycle: {errs[:3]}")
    except Exception as exc:  # noqa: BLE001 - reported
        problems.append(f"lifecycle failed: {type(exc).__name__}: {exc}")
    return problems


def fixed_at_export(path) -> bool:
    """Whether the FMU's parameters are fixed at export (a standalone FMU of
    :mod:`orchestrator.fmubuild.standalone`, marked in its ``resources/build_info.json``):
    the checks then vary no parameter (every other value is refused by design)."""
    return bool(read_build_info(path).get("standalone"))


def _variant(md, path=None):
    if path is not None and fixed_at_export(path):
        return None, False
    known = _VARIANTS.get(md.modelName)
    if known:
        return known, True
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type == "Real" and v.start not in (None, "", 0, "0"):
            a = float(v.start)
            if a != 0.0:
                return (v.name, a, a * 1.1), False
    return None, False


def check_two_instances(path, n_steps=200, h=1e-3) -> list:
    """Two instances with different parameters, stepped interleaved in one
    process, must each give what they give alone."""
    from fmpy import extract, read_model_description

    problems = []
    unzipdir = extract(str(path))
    try:
        md = read_model_description(unzipdir)
        variant, known = _variant(md, path)
        offsets = (0.0, 0.0)
        if variant is None and fixed_at_export(path):
            # parameters fixed at export: the two instances differ in their inputs (and time) instead
            variant, offsets = (None, None, None), (0.0, 0.37)
        if variant is None:
            return ["no Real parameter to vary: cannot test instance independence"]
        name, a, b = variant

        def settings(value):
            return {} if name is None else {name: value}

        def alone(value, label, offset):
            with FmuInstance(path, label, unzipdir=unzipdir) as inst:
                inst.initialize(**settings(value))
                return np.array([_run_one(inst, offset + k * h, h, inst.real_outputs) for k in range(n_steps)])

        ref_a = alone(a, "alone_a", offsets[0])
        ref_b = alone(b, "alone_b", offsets[1])
        with FmuInstance(path, "pair_a", unzipdir=unzipdir) as ia, FmuInstance(path, "pair_b", unzipdir=unzipdir) as ib:
            ia.initialize(**settings(a))
            ib.initialize(**settings(b))
            ra, rb = [], []
            outs = ia.real_outputs
            for k in range(n_steps):
                t = k * h
                ra.append(_run_one(ia, offsets[0] + t, h, outs))
                rb.append(_run_one(ib, offsets[1] + t, h, outs))
        ra, rb = np.array(ra), np.array(rb)
        if not np.array_equal(ra, ref_a):
            problems.append(
                f"instance A ({name} = {a}) changed when run beside instance B "
                f"(max difference {float(np.max(np.abs(ra - ref_a))):g})"
            )
        if not np.array_equal(rb, ref_b):
            problems.append(
                f"instance B ({name} = {b}) changed when run beside instance A "
                f"(max difference {float(np.max(np.abs(rb - ref_b))):g})"
            )
        if known and np.allclose(ref_a, ref_b, rtol=1e-9, atol=1e-15):
            problems.append(f"{name} = {a} and {name} = {b} give the same results: the parameter is ignored")
    except Exception as exc:  # noqa: BLE001 - reported
        problems.append(f"two-instance run failed: {type(exc).__name__}: {exc}")
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return problems


def check_fmu_state(path, n_steps=40, h=1e-3) -> list:
    """``fmi2GetFMUstate``/``fmi2SetFMUstate`` (if the FMU declares
    ``canGetAndSetFMUstate``): steps after restoring a state repeat exactly
    the steps taken after it was got; with ``canSerializeFMUstate`` the
    serialised state, restored into a second instance set up with different
    parameters, gives the same steps again (the state carries everything),
    and unreadable bytes give a logged error, not a crash."""
    from fmpy import extract, read_model_description

    md = read_model_description(str(path))
    cs = md.coSimulation
    if not cs.canGetAndSetFMUstate:
        return ["the FMU does not declare canGetAndSetFMUstate (a master cannot save and restore its state)"]
    problems = []
    unzipdir = extract(str(path))
    try:
        variant, _ = _variant(md, path)
        with FmuInstance(path, "state_a", unzipdir=unzipdir) as ia:
            ia.initialize()
            _run(ia, n_steps, h)
            state = ia.slave.getFMUstate()
            t1 = n_steps * h
            after = _run(ia, n_steps, h, t0=t1)
            ia.slave.setFMUstate(state)
            again = _run(ia, n_steps, h, t0=t1)
            if not np.array_equal(after, again):
                problems.append(
                    "after fmi2SetFMUstate the same steps give different outputs "
                    f"(max difference {float(np.max(np.abs(after - again))):g})"
                )
            if cs.canSerializeFMUstate:
                data = ia.slave.serializeFMUstate(state)
                with FmuInstance(path, "state_b", unzipdir=unzipdir) as ib:
                    ib.initialize(**({variant[0]: variant[2]} if variant else {}))
                    restored = ib.slave.deSerializeFMUstate(data)
                    ib.slave.setFMUstate(restored)
                    other = _run(ib, n_steps, h, t0=t1)
                    ib.slave.freeFMUstate(restored)
                    if not np.array_equal(after, other):
                        problems.append(
                            "a serialised FMU state restored into another instance (other parameters) gives "
                            f"different outputs (max difference {float(np.max(np.abs(after - other))):g})"
                        )
                    if ib.errors():
                        problems.append(f"errors logged while restoring a serialised state: {ib.errors()[:2]}")
                with FmuInstance(path, "state_bad", unzipdir=unzipdir) as ic:
                    ic.initialize()
                    try:
                        junk = ic.slave.deSerializeFMUstate(b"\x00not a state\xff" * 4)
                        ic.slave.setFMUstate(junk)
                        refused = False
                    except Exception:  # noqa: BLE001 - an error status is the right answer
                        refused = True
                    if not refused and not ic.errors():
                        problems.append("an unreadable serialised FMU state was accepted without an error")
            ia.slave.freeFMUstate(state)
            if ia.errors():
                problems.append(f"errors logged while getting and setting FMU states: {ia.errors()[:2]}")
    except Exception as exc:  # noqa: BLE001 - reported
        problems.append(f"FMU state check failed: {type(exc).__name__}: {exc}")
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return problems


def _run_one(inst, t, h, outs):
    in_names = inst.real_inputs
    if in_names:
        stim = _stimulus(inst.md, t)
        inst.slave.setReal(inst.refs(in_names), [stim[n] for n in in_names])
    inst.slave.doStep(t, h)
    return inst.slave.getReal(inst.refs(outs))


def check_fmpy_simulate(path, timeout=120) -> list:
    """``fmpy simulate FMU`` (no options) in a fresh process: exit 0, the
    default experiment's time span, finite values; for the ridecomfort FMUs
    the expected values at rest (zero) or of the default road."""
    from fmpy import read_model_description

    problems = []
    md = read_model_description(str(path))
    with tempfile.TemporaryDirectory(prefix="rc_fmpy_") as tmp:
        out = Path(tmp) / "result.csv"
        cmd = [sys.executable, "-m", "fmpy", "simulate", str(Path(path).resolve()), "--output-file", str(out)]
        try:
            r = run_child(cmd, timeout=timeout, cwd=tmp)
        except subprocess.TimeoutExpired:
            return [f"fmpy simulate did not finish within {timeout} s"]
        if r.returncode != 0:
            return [f"fmpy simulate exited with {r.returncode}: {(r.stderr or r.stdout).strip()[-500:]}"]
        try:
            # dtype None: a Boolean output is written True/False, which a float reading would make NaN
            data = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
        except Exception as exc:  # noqa: BLE001
            return [f"cannot read fmpy's result file: {exc}"]
    t = data["time"]
    de = md.defaultExperiment
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else 1.0
    if abs(t[0]) > 1e-12 or abs(t[-1] - stop) > 1e-9 * max(1.0, stop):
        problems.append(f"result spans {t[0]:g}..{t[-1]:g} s, expected 0..{stop:g} s (DefaultExperiment)")
    names = [n for n in data.dtype.names if n != "time"]
    if not names:
        problems.append("fmpy recorded no outputs")
    for n in names:
        col = data[n]
        if col.dtype.kind == "b":
            continue
        if col.dtype.kind not in "fiu" or not np.all(np.isfinite(col)):
            problems.append(f"output {n} is not finite")
    at_rest = ("RidecomfortOccupant", "RidecomfortFullCar", "RidecomfortFullCar4Seats", "RidecomfortHalfCar")
    if md.modelName in (*at_rest, "RidecomfortQuarterCar"):
        # no excitation: the model must stay at its static equilibrium (zero; a total tyre load,
        # static plus dynamic, stays at its static value)
        dynamic = [n for n in names if not n.startswith("tyre_load_")]
        worst = max(float(np.max(np.abs(data[n]))) for n in dynamic)
        worst = max([worst] + [float(np.ptp(data[n])) for n in names if n.startswith("tyre_load_")])
        if worst > 1e-12 * max([1.0] + [float(np.max(np.abs(data[n]))) for n in names if n not in dynamic]):
            problems.append(f"without excitation the outputs leave static equilibrium (max |y| = {worst:g})")
    if md.modelName == "RidecomfortRoad":
        amp = float(np.max(np.abs(data["zr_fl"])))
        if abs(amp - 0.025) > 0.025 * 1e-3:  # the default harmonic road: 0.025 m; 2 Hz sampled at fmpy's interval
            problems.append(f"default road amplitude is {amp:g} m, expected 0.025 m")
    return problems


def _expect_refusal(inst, what, action, problems, step_after=True, t=0.0, h=1e-3):
    """``action()`` (and a doStep after it) must give a non-OK status and log
    an error message."""
    before = len(inst.log)
    status = None
    try:
        action()
        if step_after:
            inst.slave.doStep(t, h)
        status = FMI_OK
    except Exception as exc:  # noqa: BLE001 - FMICallException carries the status
        status = _status_of(exc)
        if status is None:
            problems.append(f"{what}: unexpected {type(exc).__name__}: {exc}")
            return
    if status == FMI_OK:
        problems.append(f"{what}: accepted with status OK")
    errs = [m for s, _, m in inst.log[before:] if s >= FMI_ERROR]
    if not errs:
        problems.append(f"{what}: no error message was logged")
    return errs


def check_bad_inputs(path, tmpdir=None) -> list:
    """Bad inputs give a non-OK status and a logged error, and never crash."""
    from fmpy import extract, read_model_description

    problems = []
    unzipdir = extract(str(path))
    tmp = Path(tmpdir or tempfile.mkdtemp(prefix="rc_bad_"))
    try:
        md = read_model_description(unzipdir)
        inputs = [v.name for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        for bad in (math.nan, math.inf, -math.inf):
            if not inputs:
                break
            with FmuInstance(path, "bad_input", unzipdir=unzipdir) as inst:
                inst.initialize()
                _expect_refusal(
                    inst,
                    f"input {inputs[0]} = {bad}",
                    lambda inst=inst, bad=bad: inst.set(**{inputs[0]: bad}),
                    problems,
                )
        for h in (0.0, -1e-3, math.nan):
            with FmuInstance(path, "bad_step", unzipdir=unzipdir) as inst:
                inst.initialize()
                _expect_refusal(
                    inst,
                    f"doStep with step size {h}",
                    lambda inst=inst, h=h: inst.slave.doStep(0.0, h),
                    problems,
                    step_after=False,
                )
                try:  # a refused step must leave the instance usable
                    inst.slave.doStep(0.0, 1e-3)
                except Exception as exc:  # noqa: BLE001
                    problems.append(f"after a refused step of {h} s the instance no longer steps: {exc}")
        for label, params in _bad_parameters(md.modelName, tmp):
            with FmuInstance(path, "bad_parameter", unzipdir=unzipdir) as inst:

                def init(params=params):
                    inst.initialize(**params)

                _expect_refusal(inst, label, init, problems)
    except Exception as exc:  # noqa: BLE001 - reported
        problems.append(f"bad-input checks failed: {type(exc).__name__}: {exc}")
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
        if tmpdir is None:
            shutil.rmtree(tmp, ignore_errors=True)
    return problems


def check_random_calls(path, seeds=(0, 1), n_calls=600, h=1e-3) -> list:
    """A seeded random sequence of FMI calls, good and bad mixed: inputs
    (mostly sane, sometimes NaN, infinite or huge), steps (sometimes of zero,
    negative or non-finite size, or jumping in time), output reads (some with
    an unknown value reference), parameter changes after initialisation,
    FMU states (saved, serialised, truncated, restored) and resets. The host
    must survive (the suite runs in a child process, so a crash is reported),
    no call may return fmi2Fatal, and afterwards ``fmi2Reset`` must give
    exactly the results of a fresh instance. For the ridecomfort FMUs no
    unexpected exception may have been logged either."""
    import random

    from fmpy import extract

    problems = []
    unzipdir = extract(str(path))
    try:
        with FmuInstance(path, "clean", unzipdir=unzipdir) as ref:
            ref.initialize()
            want = _run(ref, 50, h)
        for seed in seeds:
            rng = random.Random(seed)
            with FmuInstance(path, f"random{seed}", unzipdir=unzipdir) as inst:
                fatal = _random_calls(inst, rng, n_calls, h)
                if fatal:
                    problems.append(f"seed {seed}: fmi2Fatal from {fatal[0]} ({len(fatal)} fatal call(s))")
                    continue
                if inst.md.modelName in _VARIANTS:
                    odd = [m for _, _, m in inst.log if "unexpected" in m or "Traceback" in m]
                    if odd:
                        problems.append(f"seed {seed}: an unexpected exception was logged: {odd[0].splitlines()[0]}")
                inst.slave.reset()
                inst.initialize()
                got = _run(inst, 50, h)
                if not np.array_equal(got, want):
                    problems.append(
                        f"seed {seed}: after the random calls and fmi2Reset the results differ from a fresh "
                        f"instance's (max difference {float(np.nanmax(np.abs(got - want))):g})"
                    )
    except Exception as exc:  # noqa: BLE001 - reported
        problems.append(f"random-call check failed: {type(exc).__name__}: {exc}")
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    return problems


def _random_calls(inst, rng, n_calls, h):
    """Drive ``inst`` with ``n_calls`` random FMI calls; the calls that
    returned fmi2Fatal."""
    from fmpy.fmi1 import FMICallException

    md = inst.md
    ins, outs = inst.real_inputs, inst.real_outputs
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    n_vars = len(md.modelVariables)
    cs = md.coSimulation
    fatal, states = [], []
    t = 0.0

    def call(label, fn, *args):
        try:
            return fn(*args)
        except FMICallException as exc:
            if _status_of(exc) == 4:
                fatal.append(label)
        return None

    inst.initialize()
    for _ in range(n_calls):
        r = rng.random()
        if r < 0.3 and ins:
            names = rng.sample(ins, rng.randint(1, len(ins)))
            pool = [1e300, -1e300, math.nan, math.inf] if rng.random() < 0.15 else [0.0]
            values = [rng.choice([rng.gauss(0.0, 1e-2), rng.gauss(0.0, 1e-2), *pool]) for _ in names]
            call("fmi2SetReal", inst.slave.setReal, inst.refs(names), values)
        elif r < 0.6:
            step = rng.choice([h, h, 2 * h, h / 2, 0.0, -h, math.nan, math.inf])
            at = t if rng.random() < 0.85 else rng.choice([t + 1.0, max(t - 0.5, 0.0), math.nan])
            call("fmi2DoStep", inst.slave.doStep, at, step)
            if math.isfinite(at) and math.isfinite(step) and step > 0:
                t = at + step
        elif r < 0.75 and outs:
            refs = inst.refs(rng.sample(outs, rng.randint(1, min(8, len(outs)))))
            if rng.random() < 0.2:
                refs.append(n_vars + 3)  # no such variable
            call("fmi2GetReal", inst.slave.getReal, refs)
        elif r < 0.8 and params:
            v = rng.choice(params)
            setter = {
                "Real": (inst.slave.setReal, [-1.0, 1e9, 0.5]),
                "Integer": (inst.slave.setInteger, [-5, 7]),
                "Boolean": (inst.slave.setBoolean, [True, False]),
                "String": (inst.slave.setString, ["x", ""]),
            }
            fn, choices = setter[v.type]
            call(f"fmi2Set{v.type}({v.name})", fn, [v.valueReference], [rng.choice(choices)])
        elif r < 0.9 and cs.canGetAndSetFMUstate:
            state = call("fmi2GetFMUstate", inst.slave.getFMUstate)
            if state is not None:
                states.append(state)
                if cs.canSerializeFMUstate and rng.random() < 0.5:
                    data = call("fmi2SerializeFMUstate", inst.slave.serializeFMUstate, state)
                    if data is not None:
                        data = bytes(data)
                        if rng.random() < 0.3:
                            data = data[: rng.randint(0, len(data))]  # truncated
                        back = call("fmi2DeSerializeFMUstate", inst.slave.deSerializeFMUstate, data)
                        if back is not None:
                            states.append(back)
            if states and rng.random() < 0.5:
                call("fmi2SetFMUstate", inst.slave.setFMUstate, rng.choice(states))
        elif r < 0.95:
            call("fmi2Reset", inst.slave.reset)
            try:
                inst.initialize()
            except FMICallException as exc:
                if _status_of(exc) == 4:
                    fatal.append("initialisation after fmi2Reset")
            t = 0.0
    for state in states:
        call("fmi2FreeFMUstate", inst.slave.freeFMUstate, state)
    return fatal


def _bad_parameters(model_name, tmp: Path):
    """Model-specific bad parameter values: ``[(label, {name: value})]``."""
    if model_name == "RidecomfortOccupant":
        out = [("unknown parameter set 'no_such_set'", {"parameter_set": "no_such_set"})]
        try:
            from ridecomfort_analysis.params import resolve

            text = Path(resolve("initial")).read_text()
            lines = text.splitlines()
            for i, line in enumerate(lines):  # the first mass in [masses] made negative
                if line.strip().startswith("head ="):
                    lines[i] = "head = -4.5"
                    break
            bad = tmp / "negative_mass.toml"
            bad.write_text("\n".join(lines) + "\n")
            out.append(("negative mass in a parameter file", {"parameter_set": str(bad)}))
        except Exception:  # noqa: BLE001, S110 - the analysis package may be absent: skip this case
            pass
        out.append(("expected_total_mass not matching the set", {"expected_total_mass": 1.0}))
        return out
    no_history = (
        "a linear seat force without the input history it needs",
        {"seat_force_extension": "linear", "input_extension": "linear"},
    )
    if model_name == "RidecomfortFullCar":
        return [
            ("negative sprung mass", {"sprung_mass": -10.0}),
            ("negative tyre stiffness", {"tyre_stiffness_front": -1.0}),
            no_history,
        ]
    if model_name == "RidecomfortQuarterCar":
        return [("negative sprung mass", {"sprung_mass": -10.0}), no_history]
    if model_name == "RidecomfortRoad":
        missing = tmp / "no_such_profile.csv"
        bad_col = tmp / "bad_columns.csv"
        bad_col.write_text("# measured profile\ndistance,height\n0,0\n1,0.01\n")
        bad_num = tmp / "bad_number.csv"
        bad_num.write_text("distance,left\n0,0\n1,abc\n2,0\n")
        return [
            ("csv mode with a missing file", {"mode": "csv", "profile_file": str(missing)}),
            ("csv mode with a file lacking the 'left' column", {"mode": "csv", "profile_file": str(bad_col)}),
            ("csv mode with a non-numeric value", {"mode": "csv", "profile_file": str(bad_num)}),
            ("negative bump length", {"mode": "bump", "bump_length": -0.5}),
            ("unknown ISO 8608 class", {"mode": "iso8608", "road_class": "Z"}),
        ]
    return []


def declares_fmu_state(path) -> bool:
    """Whether the FMU declares ``canGetAndSetFMUstate``."""
    from fmpy import read_model_description

    try:
        cs = read_model_description(str(path), validate=False).coSimulation
    except Exception:  # noqa: BLE001 - the model-description check reports it
        return False
    return bool(cs is not None and cs.canGetAndSetFMUstate)


def is_vehicle(path) -> bool:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    names = {v.name for v in md.modelVariables}
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    return (
        "seat_force_z" in inputs
        or "seat_force_z_1" in inputs
        or "zr_fl" in names
        and md.modelName != "RidecomfortRoad"
        and any(v.causality == "input" for v in md.modelVariables)
    )


def is_seat(path) -> bool:
    """A seat FMU: the seat contract's surface outputs and force inputs."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    outs = {v.name for v in md.modelVariables if v.causality == "output"}
    return "seat_pan_z" in outs and "seat_force_z" in outs


def check_seat_contract(path) -> list:
    from orchestrator.fmubuild.contract import check_seat_fmu

    return check_seat_fmu(path)


def check_vehicle_contract(path) -> list:
    from orchestrator.fmubuild.contract import check_vehicle_fmu

    return check_vehicle_fmu(path)


#: name -> check, in report order
CHECKS = {
    "model description": check_model_description,
    "lifecycle": check_lifecycle,
    "two instances": check_two_instances,
    "FMU state": check_fmu_state,
    "fmpy simulate": check_fmpy_simulate,
    "bad inputs": check_bad_inputs,
    "random calls": check_random_calls,
}


def _run_in_process(path, names, report=False):
    """Run the checks ``names``; with ``report`` print each result as one JSON
    line on stdout as soon as it is known (what the isolating parent reads)."""
    results = {}
    for name in names:
        if name == "vehicle contract":
            results[name] = check_vehicle_contract(path)
        elif name == "seat contract":
            results[name] = check_seat_contract(path)
        else:
            results[name] = CHECKS[name](path)
        if report:
            print(json.dumps({"check": name, "problems": results[name]}), flush=True)
    return results


def default_checks(path) -> list:
    """The checks :func:`run_checks` runs when none are named: every check,
    the FMU-state one only if the FMU declares the capability, and the
    vehicle contract for vehicle FMUs."""
    names = [n for n in CHECKS if n != "FMU state" or declares_fmu_state(path)]
    if is_vehicle(path):
        names.append("vehicle contract")
    elif is_seat(path):
        names.append("seat contract")
    return names


def run_checks(path, isolate: bool = True, names=None) -> dict:
    """All checks on one FMU: ``{check: [problems]}``. ``isolate`` runs them
    in a child process so a crash (signal) is reported, not suffered."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"FMU {str(path)!r} does not exist")
    names = default_checks(path) if names is None else list(names)
    if not isolate:
        return _run_in_process(path, names)
    code = (
        "import json, sys; from orchestrator.fmubuild.compliance import _run_in_process; "
        "_run_in_process(sys.argv[1], json.loads(sys.argv[2]), report=True)"
    )
    r = run_child([sys.executable, "-c", code, str(path.resolve()), json.dumps(names)])  # SIGINT first if stopped
    results = {}
    for line in r.stdout.splitlines():
        try:
            item = json.loads(line)
        except ValueError:
            continue  # an FMU printed something
        if isinstance(item, dict) and item.get("check") in names:
            results[item["check"]] = list(item.get("problems", []))
    pending = [n for n in names if n not in results]
    if pending:
        how = f"signal {-r.returncode}" if r.returncode < 0 else f"exit code {r.returncode}"
        tail = " | ".join(r.stderr.strip().splitlines()[-5:])
        results[pending[0]] = [f"the host process died ({how}) during this check" + (f": {tail}" if tail else "")]
        for n in pending[1:]:
            results[n] = ["not run: the host process died in an earlier check"]
    return {n: results[n] for n in names}


def native_host_environment(base=None) -> dict:
    """Environment for running a pythonfmu FMU in a native (non-Python)
    FMI host such as the Ecos CLI: the host process has no Python, so the
    FMU's binary needs libpython preloaded (``LD_PRELOAD``) and the
    site-packages holding numpy on ``PYTHONPATH``.

    Raises ``FileNotFoundError`` if this Python has no shared libpython."""
    import sysconfig

    env = dict(os.environ if base is None else base)
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    lib = Path(libdir) / soname
    if not soname.endswith((".so", ".so.1.0")) and ".so" not in soname or not lib.is_file():
        raise FileNotFoundError(
            f"no shared libpython for {sys.executable} (looked for {lib}); a native host "
            "cannot run pythonfmu FMUs with a statically linked Python"
        )
    paths = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    old = env.get("PYTHONPATH")
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths + ([old] if old else [])))
    env["LD_PRELOAD"] = " ".join([str(lib)] + ([env["LD_PRELOAD"]] if env.get("LD_PRELOAD") else []))
    return env
