"""The master as a generic FMI 2.0 host (issue 16, part 4), with a small C
FMU of our own (``tests/native/typed_ports_fmu.c``: value references reused
across types, a stop-time check, fmi2Discard on request, a log line for an
fmi2Terminate after fmi2Error), and the adaptive step and iterative coupling
on the ridecomfort FMUs (parts 1, 2, 5). Skipped without a C compiler."""

from __future__ import annotations

import copy
import json
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import shipped_experiment

from orchestrator.engine.fmuhost import CosimError, FmuInstance
from orchestrator.engine.master import Link, Master

pytestmark = pytest.mark.fmu

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "native" / "typed_ports_fmu.c"

_VARS = [  # name, type, vr, causality, variability, start
    ("time_out", "Real", 0, "output", "continuous", None),
    ("n_echo", "Real", 1, "output", "discrete", None),
    ("b_echo", "Real", 2, "output", "discrete", None),
    ("s_echo", "Real", 3, "output", "discrete", None),
    ("discard_at", "Real", 4, "parameter", "fixed", "1e300"),
    ("error_at", "Real", 5, "parameter", "fixed", "1e300"),
    ("x_in", "Real", 6, "input", "continuous", "0"),
    ("x_echo", "Real", 7, "output", "continuous", None),
    ("n_out", "Integer", 0, "output", "discrete", None),
    ("n_in", "Integer", 1, "input", "discrete", "0"),
    ("b_out", "Boolean", 0, "output", "discrete", None),
    ("b_in", "Boolean", 1, "input", "discrete", "false"),
    ("discard_terminates", "Boolean", 2, "parameter", "fixed", "false"),
    ("s_out", "String", 0, "output", "discrete", None),
    ("s_in", "String", 1, "input", "discrete", ""),
]


FMI3 = (
    '<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="3.0" modelName="typed_ports" '
    'instantiationToken="{typed-ports-0001}"><CoSimulation modelIdentifier="typed_ports"/>'
    '<ModelVariables><Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>'
    '<Float64 name="x" valueReference="1" causality="output" variability="continuous"/>'
    '</ModelVariables><ModelStructure><Output valueReference="1"/></ModelStructure></fmiModelDescription>'
)


def _model_description(variable_step=True, version="2.0"):
    if version == "3.0":
        return FMI3
    rows = []
    for name, typ, vr, caus, var, start in _VARS:
        attr = f' start="{start}"' if start is not None else ""
        init = ' initial="exact"' if caus == "parameter" else ""
        rows.append(
            f'<ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}" variability="{var}"{init}>'
            f"<{typ}{attr}/></ScalarVariable>"
        )
    outputs = "".join(f'<Unknown index="{i + 1}"/>' for i, v in enumerate(_VARS) if v[3] == "output")
    return (
        f'<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="{version}" modelName="typed_ports" '
        'guid="{typed-ports-0001}" variableNamingConvention="flat" numberOfEventIndicators="0">'
        '<CoSimulation modelIdentifier="typed_ports" canGetAndSetFMUstate="false" '
        f'canHandleVariableCommunicationStepSize="{"true" if variable_step else "false"}"/>'
        f"<ModelVariables>{''.join(rows)}</ModelVariables>"
        f"<ModelStructure><Outputs>{outputs}</Outputs></ModelStructure></fmiModelDescription>"
    )


@pytest.fixture(scope="module")
def typed_so(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    import fmpy

    out = tmp_path_factory.mktemp("typed") / "typed_ports.so"
    inc = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", f"-I{inc}", str(SOURCE), "-o", str(out)], check=True)
    return out


def _fmu(tmp_path, so, name="typed.fmu", **kw):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", _model_description(**kw))
        z.write(so, "binaries/linux64/typed_ports.so")  # (an FMI 3.0 FMU would have x86_64-linux)
    return path


TYPED_LINKS = [
    Link("a", "n_out", "b", "n_in"),
    Link("a", "b_out", "b", "b_in"),
    Link("a", "s_out", "b", "s_in"),
]


def test_integer_boolean_string_links_and_records_use_their_own_calls(tmp_path, typed_so):
    """Value reference 0 is a Real, an Integer, a Boolean and a String here:
    each must move through its type's calls (oracle: a's step counter n,
    seen by b one step later under Jacobi)."""
    p = _fmu(tmp_path, typed_so)
    m = Master(
        {"a": p, "b": p},
        TYPED_LINKS,
        stop=0.01,
        step=1e-3,
        scheme="jacobi",
        record=["a.n_out", "a.b_out", "b.n_echo", "b.b_echo", "b.s_echo", "a.time_out"],
        echo=False,
    )
    res = m.run()
    assert res.complete, res.error
    k = np.arange(11)
    np.testing.assert_array_equal(res["a.n_out"], k)
    np.testing.assert_array_equal(res["a.b_out"], k % 2)
    np.testing.assert_array_equal(res["b.n_echo"][1:], k[:-1])  # a's count at the start of b's step
    np.testing.assert_array_equal(res["b.b_echo"][1:], k[:-1] % 2)
    np.testing.assert_array_equal(res["b.s_echo"][1:], [len("odd" if j % 2 else "even") for j in k[:-1]])
    np.testing.assert_allclose(res["a.time_out"], k * 1e-3, rtol=0, atol=1e-15)
    assert not any("not allowed" in msg for log in res.messages.values() for _, msg in log)


def test_a_string_record_holds_the_texts(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so)
    res = Master({"a": p}, [], stop=0.01, step=1e-3, record=["a.s_out", "a.n_out"], echo=False).run()
    assert res.complete, res.error
    assert list(res["a.s_out"]) == ["odd" if k % 2 else "even" for k in range(11)]
    np.testing.assert_array_equal(res["a.n_out"], np.arange(11))


def test_a_stop_time_between_steps_ends_on_it_with_a_shorter_last_step(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so)
    res = Master({"a": p}, [], stop=0.01, step=3e-3, record=["a.time_out"], echo=False).run()
    assert res.complete, res.error
    np.testing.assert_allclose(res.time, [0, 3e-3, 6e-3, 9e-3, 0.01], rtol=0, atol=1e-15)
    assert res["a.time_out"][-1] == 0.01 and res.steps == 4
    np.testing.assert_allclose([res.min_step, res.max_step], [1e-3, 3e-3], rtol=1e-12)


def test_a_stop_time_between_steps_is_refused_before_starting_without_variable_steps(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so, variable_step=False)
    res = Master({"a": p}, [], stop=0.01, step=6e-3, record=["a.time_out"], echo=False).run()
    assert not res.complete and res.steps == 0
    assert "canHandleVariableCommunicationStepSize is false" in res.error


def test_no_terminate_after_an_error(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so)
    res = Master({"a": p}, [], stop=0.01, step=1e-3, parameters={"a": {"error_at": 0.0045}}, echo=False).run()
    assert not res.complete and "error_at reached" in res.error
    assert not any("fmi2Terminate" in msg for _, msg in res.messages["a"]), res.messages["a"]


def test_terminate_is_called_on_a_normal_end(tmp_path, typed_so):
    """The other side of the test above: it can see an fmi2Terminate."""
    p = _fmu(tmp_path, typed_so)
    res = Master({"a": p}, [], stop=0.01, step=1e-3, echo=False).run()
    assert res.complete and any(msg == "fmi2Terminate" for _, msg in res.messages["a"])


def test_discard_asking_to_terminate_ends_the_run_cleanly(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so)
    pars = {"a": {"discard_at": 0.0055, "discard_terminates": True}}
    res = Master({"a": p}, [], stop=0.01, step=1e-3, parameters=pars, record=["a.time_out"], echo=False).run()
    assert res.complete and res.error is None
    assert "asked to terminate" in res.stop_reason and "0.005" in res.stop_reason
    assert res.time[-1] == pytest.approx(0.005, abs=1e-15)
    assert any(msg == "fmi2Terminate" for _, msg in res.messages["a"])  # terminated, completely


def test_discard_without_termination_is_an_error_at_a_fixed_step(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so)
    res = Master({"a": p}, [], stop=0.01, step=1e-3, parameters={"a": {"discard_at": 0.0055}}, echo=False).run()
    assert not res.complete and "DISCARD" in res.error and "last successful time 0.005" in res.error


@pytest.mark.parametrize(
    "pars",
    [{"error_at": 0.0045}, {"discard_at": 0.0055, "discard_terminates": True}, {"discard_at": 0.0055}, {}],
)
def test_the_native_loop_fails_and_ends_as_the_python_loop(tmp_path, typed_so, pars):
    """The C loop (orchestrator/engine/native_loop.py, forced on for this FMU)
    reports an fmi2Error, a discard that asks to terminate and one that does
    not exactly as the Python loop, and records the same values."""
    p = _fmu(tmp_path, typed_so)
    links = [Link("a", "x_echo", "b", "x_in"), Link("b", "x_echo", "a", "x_in", start_of_step=True)]
    out = {}
    for native in (False, True):
        m = Master(
            {"a": p, "b": p},
            links,
            stop=0.01,
            step=1e-3,
            parameters={"a": {"discard_at": 1e300, "error_at": 1e300, **pars}},
            record=["a.time_out", "b.x_echo", "a.n_echo"],
            record_every=2,
            echo=False,
            native_loop=native,
        )
        out[native] = m.run()
    py, c = out[False], out[True]
    assert py.master_loop == "python" and c.master_loop == "native"
    for key in ("complete", "steps", "error", "stop_reason"):
        assert getattr(py, key) == getattr(c, key), key
    np.testing.assert_array_equal(py.time, c.time)
    for col in py.columns:
        np.testing.assert_array_equal(py[col], c[col], err_msg=col)


def test_adaptive_refuses_an_fmu_without_state_support(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so)
    loop = [Link("a", "x_echo", "b", "x_in", iterate=True)]  # something to iterate (without, one pass: no state)
    for kw in ({"step_control": "adaptive"}, {"coupling_iterations": 3}):
        res = Master({"a": p, "b": p}, loop, stop=0.01, step=1e-3, echo=False, **kw).run()
        assert not res.complete and "canGetAndSetFMUstate = false" in res.error, kw
    res = Master({"a": p}, [], stop=0.01, step=1e-3, echo=False, coupling_iterations=3).run()
    assert res.complete and any("no link is iterated" in e for e in res.events)


def test_an_fmi3_fmu_is_refused_naming_its_version(tmp_path, typed_so):
    p = _fmu(tmp_path, typed_so, version="3.0")
    with pytest.raises(CosimError, match="FMI 3.0 FMU; this host runs FMI 2.0"):
        FmuInstance(p, "x")
    res = Master({"a": p}, [], stop=0.01, step=1e-3, echo=False).run()
    assert not res.complete and "FMI 3.0" in res.error


# -- adaptive step and iterative coupling on the ridecomfort FMUs ---------------------------------


@pytest.fixture(scope="module")
def harmonic(built_fmus):
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.run import resolve_fmus

    sc = scn.load(shipped.scenario("harmonic_5hz"))
    sc.stop = 0.3
    return sc, resolve_fmus(sc)


def test_rollback_repeats_rejected_steps_exactly(harmonic):
    """A tolerance no step meets: every step is cut to min_step after
    rejections from the saved states; the run must equal, bit for bit, the
    fixed run at min_step (rejected attempts leave no trace)."""
    from orchestrator.apps.run import simulate

    sc, paths = harmonic
    fixed = copy.copy(sc)
    fixed.link_timing = "start"
    ref = simulate(fixed, paths, echo=False, step=1e-4)
    ad = copy.copy(fixed)
    ad.step_control, ad.tolerance, ad.min_step, ad.max_step = "adaptive", 1e-15, 1e-4, 1e-2
    res = simulate(ad, paths, echo=False)
    assert res.complete, res.error
    assert res.rejected_steps >= 2
    assert res.min_step == pytest.approx(1e-4, rel=1e-9) and res.max_step == pytest.approx(1e-4, rel=1e-9)
    np.testing.assert_array_equal(res.time, ref.time)
    for name in ref.columns:
        np.testing.assert_array_equal(res[name], ref[name], err_msg=name)


def test_adaptive_steps_stay_in_bounds_and_land_on_the_record_times(harmonic):
    from orchestrator.apps.run import simulate

    sc, paths = harmonic
    ad = copy.copy(sc)
    ad.link_timing = "start"
    ad.step_control, ad.tolerance, ad.min_step, ad.max_step = "adaptive", 3e-2, 2e-4, 4e-3
    res = simulate(ad, paths, echo=False)
    assert res.complete, res.error
    assert 2e-4 * (1 - 1e-9) <= res.min_step and res.max_step <= 4e-3 * (1 + 1e-9)
    assert res.max_step > 1e-3  # it did take steps longer than the record interval (interpolated there)
    np.testing.assert_allclose(res.time, np.arange(301) * 1e-3, rtol=0, atol=1e-12)
    assert res.steps < 300


def test_a_non_converging_iteration_is_reported(harmonic):
    from orchestrator.apps.run import simulate

    sc, paths = harmonic
    it = copy.copy(sc)  # live Gauss-Seidel: the occupant sees the re-stepped vehicle, the force moves
    it.coupling_iterations, it.coupling_tolerance = 2, 0.0
    res = simulate(it, paths, echo=False)
    assert res.complete and res.iterations_max == 2
    assert res.events and "did not converge in 2 passes" in res.events[0]


def test_iteration_converges_where_the_loop_is_time_consistent(harmonic):
    from orchestrator.apps.run import simulate

    sc, paths = harmonic
    it = copy.copy(sc)
    it.link_timing, it.coupling_iterations, it.coupling_tolerance = "start", 4, 1e-12
    res = simulate(it, paths, echo=False)
    assert res.complete and res.events == []
    assert res.iterations_mean == 2.0 and res.iterations_max == 2  # the second pass reproduces the force


def test_summary_records_the_step_statistics(harmonic, tmp_path):
    from orchestrator.apps.run import run

    sc, _paths = harmonic
    ad = copy.copy(sc)
    ad.link_timing = "start"
    ad.step_control, ad.tolerance, ad.min_step, ad.max_step = "adaptive", 3e-2, 1e-4, 4e-3
    _res, summary = run(ad, tmp_path / "out", progress=False, echo=False)
    got = json.loads((tmp_path / "out" / "summary.json").read_text())
    for key in ("steps", "rejected_steps", "min_step_s", "max_step_s", "iterations_per_step"):
        assert key in got and got[key] == summary[key]
    assert got["iterations_per_step"] == {"mean": 1.0, "max": 1}
    assert got["min_step_s"] <= got["max_step_s"]


def test_adaptive_steps_extend_the_seat_force_linearly_unless_told():
    ad = shipped_experiment("harmonic_5hz", 5.0, step_control="adaptive")
    assert ad.fmus["vehicle"].parameters["seat_force_extension"] == "linear"
    assert "seat_force_extension" not in shipped_experiment("harmonic_5hz", 5.0).fmus["vehicle"].parameters
    doc = copy.deepcopy(ad.raw)
    doc["fmus"]["vehicle"]["parameters"] = {"seat_force_extension": "hold"}
    from orchestrator.apps import scenario as scn

    assert scn.parse(doc).fmus["vehicle"].parameters["seat_force_extension"] == "hold"
    doc["fmus"]["vehicle"]["parameters"] = {"input_extension": "linear"}  # no line without the Hermite road
    assert "seat_force_extension" not in scn.parse(doc).fmus["vehicle"].parameters


def test_the_error_estimate_leaves_out_the_rates_of_linked_values():
    from orchestrator.apps.scenario import standard_links

    sc = shipped_experiment("harmonic_5hz", 5.0)
    names = {"road": {f"{q}_{w}" for q in ("zr", "vr") for w in ("fl", "fr", "rl", "rr")}}
    names["vehicle"] = names["road"] | {f"seat_{q}" for q in ("x", "z", "vx", "vz", "ax", "az")}
    rates = {(ln.src, ln.src_var) for ln in standard_links(sc, names) if ln.rate}
    assert rates == {("road", f"vr_{w}") for w in ("fl", "fr", "rl", "rr")} | {
        ("vehicle", f"seat_{q}") for q in ("vx", "vz", "ax", "az")
    }


def test_adaptive_steps_keep_the_fixed_1_ms_accuracy_on_the_speed_bump_with_fewer_steps(built_fmus):
    """Issue 16's speed-bump target as a test (cost in steps, not time): every
    ISO 2631-1 metric of head and pelvis within 1 % of the monolithic
    reference, with at least 3x fewer communication steps than fixed 1 ms."""
    from orchestrator.apps.reference import simulate_reference
    from orchestrator.apps.run import resolve_fmus, simulate
    from ridecomfort_analysis.iso2631 import evaluate

    ad = shipped_experiment("speed_bump", 4.0, step_control="adaptive", tolerance=0.03, min_step=1e-4, max_step=2e-2)
    paths = resolve_fmus(ad)
    _t, ref, _ = simulate_reference(ad, paths, segments=("head", "pelvis"))
    res = simulate(ad, paths, echo=False)
    assert res.complete, res.error
    assert res.steps * 3 <= 4000
    for seg in ("head", "pelvis"):
        got = evaluate(np.asarray(res[f"occupant.{seg}_az"]), 1000.0, "Wk", axis="z", location="seat")
        want = evaluate(np.asarray(ref[f"{seg}_az"]), 1000.0, "Wk", axis="z", location="seat")
        for m in ("aw", "vdv", "mtvv"):
            assert got[m] == pytest.approx(want[m], rel=0.01), (seg, m)


def test_iterative_coupling_reads_the_seat_loop_at_the_end_of_the_step():
    """coupling_iterations > 1: the built-in vehicle and occupant take their
    inputs as end-of-step values unless told otherwise, and their links say so."""
    from orchestrator.apps.scenario import standard_links

    it = shipped_experiment("harmonic_5hz", 5.0, coupling_iterations=6)
    assert it.fmus["vehicle"].parameters["input_timing"] == "end"
    assert it.fmus["vehicle"].parameters["seat_force_extension"] == "linear"
    assert it.fmus["occupant"].parameters["input_timing"] == "end"
    assert "input_timing" not in shipped_experiment("harmonic_5hz", 5.0).fmus["occupant"].parameters
    from orchestrator.apps import scenario as scn

    doc = copy.deepcopy(it.raw)
    doc["fmus"]["occupant"]["parameters"]["input_timing"] = "start"
    doc["fmus"]["vehicle"]["parameters"] = {"seat_force_extension": "hold"}
    kept = scn.parse(doc)
    assert kept.fmus["occupant"].parameters["input_timing"] == "start"
    assert "input_timing" not in kept.fmus["vehicle"].parameters  # the line it needs was refused by the scenario
    names = {"road": {f"{q}_{w}" for q in ("zr", "vr") for w in ("fl", "fr", "rl", "rr")}}
    names["vehicle"] = names["road"] | {f"seat_{q}" for q in ("x", "z", "vx", "vz", "ax", "az")}
    names["occupant"] = {"force_total_x", "force_total_z"}
    from orchestrator.apps.scenario import links_for

    links = links_for(it, names)
    assert links and all(ln.end_of_step and not ln.start_of_step for ln in links)
    assert all(not ln.end_of_step for ln in standard_links(shipped_experiment("harmonic_5hz", 5.0), names))


def _coupling_error(sc, paths, h):
    """Largest relative deviation of the occupant's head and pelvis vertical
    accelerations from the monolithic reference at the same step, over the
    run (r.m.s. of the difference over r.m.s. of the reference)."""
    from orchestrator.apps.reference import simulate_reference
    from orchestrator.apps.run import simulate

    res = simulate(sc, paths, echo=False, step=h)
    assert res.complete, res.error
    _t, ref, _ = simulate_reference(sc, paths, h=h, segments=("head", "pelvis"))
    out = []
    for seg in ("head", "pelvis"):
        a, b = np.asarray(res[f"occupant.{seg}_az"]), np.asarray(ref[f"{seg}_az"])
        out.append(float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2))))
    return max(out), res


def test_iterative_coupling_at_5_ms_beats_one_pass_at_1_ms(built_fmus):
    """Issue 16's target for iterative coupling: at a 5 ms step no less
    accurate than one Gauss-Seidel pass at 1 ms, each against the monolithic
    reference at its own step (class C road, 3 s)."""
    from orchestrator.apps.run import resolve_fmus

    one = shipped_experiment("class_c_72kmh", 3.0)
    it = shipped_experiment(
        "class_c_72kmh", 3.0, step=5e-3, record_interval=5e-3, coupling_iterations=10, coupling_tolerance=1e-6
    )
    paths = resolve_fmus(one)
    e_one, _ = _coupling_error(one, paths, 1e-3)
    e_it, res = _coupling_error(it, paths, 5e-3)
    assert res.events == [] and 2.0 <= res.iterations_mean <= 6.0
    assert e_it <= e_one, (e_it, e_one)


def test_end_of_step_links_need_iterations(built_fmus, tmp_path):
    """An FMU told to read its inputs at the end of the step, in a run that
    does not iterate, is refused before the run, naming what would work."""
    from orchestrator.apps.run import resolve_fmus, simulate

    sc = shipped_experiment("harmonic_5hz", 5.0)
    sc.fmus["occupant"].parameters["input_timing"] = "end"
    res = simulate(sc, resolve_fmus(sc), echo=False)
    assert not res.complete
    assert "need coupling_iterations > 1" in res.error and "input_timing = 'start'" in res.error


def test_the_occupant_refuses_end_timing_without_interpolation(built_fmus):
    from orchestrator.apps.run import resolve_fmus, simulate

    sc = shipped_experiment("harmonic_5hz", 5.0, coupling_iterations=4)
    sc.fmus["occupant"].parameters["input_extension"] = "taylor2"
    res = simulate(sc, resolve_fmus(sc), echo=False)
    assert not res.complete and "input_timing = 'end' interpolates" in res.error
    assert "input_extension = 'hermite5', got 'taylor2'" in res.error


def test_end_timing_stays_with_our_master(built_fmus, tmp_path):
    """An SSP archive of an iterated scenario leaves input_timing = 'end' out
    (another host hands inputs at the start of the step) and gets it back when
    run here; the standalone C export refuses it, saying why."""
    from orchestrator.apps.run import resolve_fmus
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import read_ssp
    from orchestrator.fmubuild import standalone
    from orchestrator.fmubuild.builder import BuildError

    it = shipped_experiment("harmonic_5hz", 5.0, coupling_iterations=4)
    ssp = export_ssp(it, resolve_fmus(it), tmp_path / "it.ssp")
    with zipfile.ZipFile(ssp) as z:
        # (the settings annotation names it, for our master: master_parameters)
        texts = [z.read(n).split(b"<ssd:Annotations>")[0] for n in z.namelist() if n.endswith((".ssd", ".ssv"))]
        assert texts and not any(b"input_timing" in x for x in texts)
    back = read_ssp(ssp, tmp_path / "unpacked")
    assert back.coupling_iterations == 4 and back.fmus["occupant"].parameters["input_timing"] == "end"
    with pytest.raises(BuildError, match="input_timing = 'end' has no standalone export"):
        standalone.export("occupant", {"input_timing": "end"}, dest=tmp_path / "sa")


def test_lazy_checkpoints_replay_to_the_same_results(harmonic, monkeypatch):
    """A single-pass adaptive run saves FMU states only before risky steps and
    replays from the last checkpoint on a rejection without one; its results
    must equal, bit for bit, those of a run that saves before every step."""
    from orchestrator.apps.run import simulate
    from orchestrator.engine.master import Master

    sc, paths = harmonic
    ad = copy.copy(sc)
    ad.link_timing = "start"
    ad.step_control, ad.tolerance, ad.min_step, ad.max_step = "adaptive", 3e-3, 1e-4, 4e-3
    lazy = simulate(ad, paths, echo=False)
    monkeypatch.setattr(Master, "lazy_checkpoints", False)
    every = simulate(ad, paths, echo=False)
    assert lazy.complete and every.complete
    assert lazy.replayed_steps > 0 and every.replayed_steps == 0 and lazy.events == []
    assert lazy.fmu_calls["fmi2GetFMUstate"] < every.fmu_calls["fmi2GetFMUstate"]
    assert (lazy.steps, lazy.rejected_steps) == (every.steps, every.rejected_steps)
    np.testing.assert_array_equal(lazy.time, every.time)
    for name in every.columns:
        np.testing.assert_array_equal(lazy[name], every[name], err_msg=name)
