"""The master as a host for FMUs nobody here wrote (issue 25), with a small C
FMU of our own (``tests/native/probe_fmu.c``): it resets its parameters in
fmi2SetupExperiment as 20-sim's FMUs do, refuses a step from another time
than its own and a restore before a point announced with
noSetFMUStatePriorToCurrentPoint, has Integer, Boolean and String outputs,
a direct feedthrough ``y = gain u + offset`` for algebraic loops and a
discard that ends the run. Its model description is written here, with the
units and capabilities each test needs. Skipped without a C compiler."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestrator.engine.master import Link, Master

pytestmark = pytest.mark.fmu

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "native" / "probe_fmu.c"

_VARS = [  # name, type, vr, causality, variability, start
    ("time_out", "Real", 0, "output", "continuous", None),
    ("gain", "Real", 1, "parameter", "fixed", "1"),
    ("offset", "Real", 2, "parameter", "fixed", "0"),
    ("u", "Real", 3, "input", "continuous", "0"),
    ("y", "Real", 4, "output", "continuous", None),
    ("wave", "Real", 5, "output", "continuous", None),
    ("frequency", "Real", 6, "parameter", "fixed", "1"),
    ("amplitude", "Real", 7, "parameter", "fixed", "1"),
    ("stair_period", "Real", 8, "parameter", "fixed", "0.01"),
    ("discard_at", "Real", 9, "parameter", "fixed", "1e300"),
    ("stair", "Integer", 0, "output", "discrete", None),
    ("restores", "Integer", 1, "output", "discrete", None),
    ("odd", "Boolean", 0, "output", "discrete", None),
    ("discard_terminates", "Boolean", 1, "parameter", "fixed", "false"),
    ("label", "String", 0, "output", "discrete", None),
]


def model_description(units=None, state=True, variable_step=True, extra=""):
    """The probe's modelDescription.xml; ``units``: {variable: unit};
    ``extra``: attributes added to the first variable (outside the schema)."""
    units = units or {}
    rows = []
    for name, typ, vr, caus, var, start in _VARS:
        attr = f' start="{start}"' if start is not None else ""
        if name in units:
            attr += f' unit="{units[name]}"'
        init = ' initial="exact"' if caus == "parameter" else ""
        rows.append(
            f'<ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}" variability="{var}"{init}'
            f"{extra if vr == 0 and typ == 'Real' else ''}>"
            f"<{typ}{attr}/></ScalarVariable>"
        )
    outputs = "".join(f'<Unknown index="{i + 1}"/>' for i, v in enumerate(_VARS) if v[3] == "output")
    defs = "".join(f'<Unit name="{u}"/>' for u in sorted(set(units.values())))
    return (
        '<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" modelName="probe" '
        'guid="{probe-0001}" variableNamingConvention="flat" numberOfEventIndicators="0">'
        f'<CoSimulation modelIdentifier="probe" canGetAndSetFMUstate="{str(state).lower()}" '
        f'canHandleVariableCommunicationStepSize="{str(variable_step).lower()}"/>'
        + (f"<UnitDefinitions>{defs}</UnitDefinitions>" if defs else "")
        + f"<ModelVariables>{''.join(rows)}</ModelVariables>"
        f"<ModelStructure><Outputs>{outputs}</Outputs></ModelStructure></fmiModelDescription>"
    )


@pytest.fixture(scope="module")
def probe_so(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    import fmpy

    out = tmp_path_factory.mktemp("probe") / "probe.so"
    inc = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", f"-I{inc}", str(SOURCE), "-o", str(out), "-lm"], check=True)
    return out


def probe(folder, so, name="probe.fmu", platform="linux64", **kw) -> Path:
    """The probe FMU in ``folder`` (its binary for ``platform``)."""
    path = Path(folder) / name
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", model_description(**kw))
        z.write(so, f"binaries/{platform}/probe.so")
    return path


def cli(*args, cwd):
    """``python -m orchestrator ARGS`` as a user runs it: (exit code, stdout, stderr)."""
    p = subprocess.run(
        [sys.executable, "-m", "orchestrator", *args], check=False, cwd=cwd, capture_output=True, text=True
    )
    return p.returncode, p.stdout, p.stderr


def scenario(folder, body: str, name="s.toml") -> Path:
    path = Path(folder) / name
    path.write_text(body)
    return path


TWO_PROBES = """
title = "two probes"
[experiment]
stop = 0.5
step = 0.01
[fmus.a]
fmu = "a.fmu"
[fmus.b]
fmu = "b.fmu"
[[connections]]
from = "a.wave"
to = "b.u"
[outputs]
record = ["a.wave", "b.y"]
"""


# -- 2: a run without an occupant ------------------------------------------------------------------


def test_a_scenario_of_two_non_occupant_fmus_runs_from_the_cli(tmp_path, probe_so):
    """No occupant, vehicle or road: exit 0, the results complete, and the
    ISO 2631-1 evaluation says there is nothing to evaluate (no error)."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, TWO_PROBES)
    assert cli("validate", "s.toml", cwd=tmp_path)[0] == 0
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    assert "Traceback" not in err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["complete"] and "skipped" in summary["iso2631"]
    assert "nothing to evaluate" in summary["iso2631"]["skipped"]
    data = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)
    t = data["time"]
    np.testing.assert_allclose(t, np.arange(51) * 0.01, rtol=0, atol=1e-12)
    # b reads a's wave at the start of its step (timing "start"): b.y(t_k+1) = sin(2 pi t_k)
    np.testing.assert_allclose(data["by"][1:], np.sin(2 * np.pi * t[:-1]), rtol=0, atol=1e-9)
    assert (tmp_path / "out" / "plots.png").is_file()  # the recorded outputs, by unit


def test_iso2631_signals_named_in_the_scenario_are_evaluated(tmp_path, probe_so):
    """``[iso2631.signals]`` evaluates a recorded acceleration of any FMU:
    a 1 Hz sine of amplitude 1 m/s2 has the weighted r.m.s. |Wk(1 Hz)| / sqrt(2)
    (ISO 2631-1 Table 3: Wk = 0.482 at 1 Hz)."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    body = TWO_PROBES.replace("stop = 0.5", "stop = 30.0").replace("step = 0.01", "step = 0.002")
    body += '[iso2631]\ndiscard_initial = 5.0\nsignals = {"a.wave" = "z"}\n'
    scenario(tmp_path, body)
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    iso = json.loads((tmp_path / "out" / "summary.json").read_text())["iso2631"]
    assert iso["signals"]["a.wave"]["aw"] == pytest.approx(0.482 / np.sqrt(2), rel=0.02)
    scenario(tmp_path, body.replace('"a.wave" = "z"', '"a.time_out" = "z"'))
    code, _out, err = cli("validate", "s.toml", cwd=tmp_path)
    assert code == 1 and "iso2631.signals: 'a.time_out' is not recorded" in err


# -- 1: the set-up sequence --------------------------------------------------------------------------


def test_parameters_survive_an_fmu_that_resets_them_in_setup_experiment(tmp_path, probe_so):
    """The probe sets every parameter back to its start value in
    fmi2SetupExperiment (as 20-sim's FMUs do): the scenario's gain and offset
    must still be the ones it runs with, b.y = 2 sin(2 pi t_k) + 0.5."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    scenario(
        tmp_path, TWO_PROBES.replace('fmu = "b.fmu"\n', 'fmu = "b.fmu"\nparameters = {gain = 2.0, offset = 0.5}\n')
    )
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    data = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)
    np.testing.assert_allclose(data["by"][1:], 2 * np.sin(2 * np.pi * data["time"][:-1]) + 0.5, rtol=0, atol=1e-9)


def test_initialize_sets_parameters_after_setup_experiment(tmp_path, probe_so):
    from orchestrator.engine.fmuhost import FmuInstance

    with FmuInstance(probe(tmp_path, probe_so), "p") as inst:
        inst.initialize(gain=3.0, u=2.0)
        assert inst.get("y") == [6.0]


# -- 8: units ------------------------------------------------------------------------------------------


def test_a_link_from_a_unit_to_no_unit_is_accepted_and_two_units_warn(tmp_path, probe_so):
    """BouncingBall.h [m] into a unitless input runs (FMPy, libcosim and
    Ecos accept it); [m] into [s] warns, naming both, and still runs."""
    probe(tmp_path, probe_so, "a.fmu", units={"wave": "m"})
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, TWO_PROBES)
    code, out, err = cli("validate", "s.toml", cwd=tmp_path)
    assert code == 0 and "warning" not in err, err
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    probe(tmp_path, probe_so, "b.fmu", units={"u": "s"})
    code, out, err = cli("validate", "s.toml", cwd=tmp_path)
    assert code == 0 and "units m -> s differ" in err, (out, err)
    res = Master(
        {"a": tmp_path / "a.fmu", "b": tmp_path / "b.fmu"},
        [Link("a", "wave", "b", "u")],
        stop=0.1,
        step=0.01,
        echo=False,
    ).run()
    assert res.complete and any("units m -> s differ" in e for e in res.events)


# -- 7: a shortened last step from scenario files and archives -------------------------------------


def test_a_10_s_run_at_3_ms_from_toml_ends_at_10_s(tmp_path, probe_so):
    """3333 steps of 3 ms and a last one of 1 ms; every row's a.time_out is
    the FMU's own time, so the rows end where the FMU does."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, TWO_PROBES.replace("stop = 0.5", "stop = 10.0").replace("step = 0.01", "step = 0.003"))
    assert cli("validate", "s.toml", cwd=tmp_path)[0] == 0
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["steps"] == 3334
    assert summary["min_step_s"] == pytest.approx(1e-3, rel=1e-9) and summary["max_step_s"] == 0.003
    t = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)["time"]
    assert t[-1] == 10.0 and t[-2] == pytest.approx(9.999, abs=1e-12) and len(t) == 3335


@pytest.mark.parametrize("stop", [10.000005, 10.0000000001])
def test_validate_and_run_agree_on_what_a_whole_number_of_steps_is(tmp_path, probe_so, stop):
    """One tolerance (relative 1e-9) for both: 10.000005 s at 1 ms needs a
    shortened last step (refused by both for an FMU that cannot vary its
    step), 10.0000000001 s is 10 000 steps (accepted by both)."""
    from orchestrator.apps import scenario as scn

    probe(tmp_path, probe_so, "a.fmu", variable_step=False)
    probe(tmp_path, probe_so, "b.fmu")
    path = scenario(
        tmp_path, TWO_PROBES.replace("stop = 0.5", f"stop = {stop!r}").replace("step = 0.01", "step = 0.001")
    )
    sc = scn.load(path)
    problems = scn.validate(sc, {n: e.fmu for n, e in sc.fmus.items()})
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    shortened = stop == 10.000005
    assert bool(problems) == shortened and (code != 0) == shortened, (problems, err)
    if shortened:
        assert "fmus.a: instance 'a' (a.fmu) cannot take a shorter last step" in problems[0]
        assert "cannot take a shorter last step" in err and "Traceback" not in err


# -- 10: a binary for this platform --------------------------------------------------------------------


def test_validate_refuses_an_fmu_without_a_binary_for_this_platform(tmp_path, probe_so):
    """An FMU with Windows binaries only: validate names what is missing and
    what it has (it passed validate and failed at t = 0 before), and so does
    the master, before instantiating anything."""
    from fmpy import platform

    probe(tmp_path, probe_so, "a.fmu", platform="win64")
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, TWO_PROBES)
    code, _out, err = cli("validate", "s.toml", cwd=tmp_path)
    assert code == 1
    assert f"fmus.a: a.fmu has no binary for this platform (binaries/{platform}/probe.so is missing" in err
    assert "it has binaries for win64" in err
    res = Master({"a": tmp_path / "a.fmu"}, [], stop=0.1, step=0.01, echo=False).run()
    assert not res.complete and res.steps == 0
    assert "instance 'a': a.fmu has no binary for this platform" in res.error


# -- 5: iterated links from scenario files and archives --------------------------------------------

LOOP = """
title = "algebraic loop"
[experiment]
stop = 0.1
step = 0.01
coupling_iterations = 40
coupling_tolerance = 1e-13
[fmus.a]
fmu = "a.fmu"
parameters = {gain = 0.5, offset = 1.0}
[fmus.b]
fmu = "b.fmu"
parameters = {gain = -0.4, offset = 2.0}
[[connections]]
from = "a.y"
to = "b.u"
[[connections]]
from = "b.y"
to = "a.u"
[outputs]
record = ["a.y", "b.y"]
"""


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_an_iterated_loop_from_toml_converges_to_its_closed_form(tmp_path, probe_so, scheme):
    """y_a = 0.5 u_a + 1 and y_b = -0.4 u_b + 2 with u_a = y_b and u_b = y_a:
    y_a = (g_a o_b + o_a) / (1 - g_a g_b) = 5/3, y_b = 4/3 at every point after
    the first step. The two connections form a loop, so with
    coupling_iterations > 1 they are iterated by default."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, LOOP.replace("coupling_tolerance", f'scheme = "{scheme}"\ncoupling_tolerance'))
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    data = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)
    np.testing.assert_allclose(data["ay"][1:], 5 / 3, rtol=1e-9)  # results.csv: 10 digits
    np.testing.assert_allclose(data["by"][1:], 4 / 3, rtol=1e-9)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["iterations_per_step"]["max"] > 2 and summary["coupling_events"] == []


def test_iterate_false_and_a_loop_free_scenario_take_one_pass_and_save_no_state(tmp_path, probe_so):
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import simulate

    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    body = LOOP.replace('to = "a.u"\n', 'to = "a.u"\niterate = false\n').replace(
        'to = "b.u"\n', 'to = "b.u"\niterate = false\n'
    )
    warnings = []
    res = simulate(scn.load(scenario(tmp_path, body)), echo=False, warnings=warnings)
    assert res.complete and res.iterations_max == 1
    assert res.fmu_calls["fmi2GetFMUstate"] == 0 and res.fmu_calls["fmi2SetFMUstate"] == 0
    assert any("no connection is iterated" in w for w in warnings)
    assert any("no link is iterated" in e for e in res.events)
    body = LOOP.replace("coupling_iterations = 40", "coupling_iterations = 1").replace(
        'to = "a.u"\n', 'to = "a.u"\niterate = true\n'
    )
    code, _out, err = cli("validate", scenario(tmp_path, body).name, cwd=tmp_path)
    assert code == 1 and "connections[1].iterate = true" in err and "coupling_iterations > 1 (got 1)" in err


# -- SSP archives of the probe -------------------------------------------------------------------------

_SSD_NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
_SSC_TYPE = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}


def ssp(folder, so, connections, parameters=None, stop=1.0, step=0.01, name="probes.ssp", **md) -> Path:
    """An SSP 1.0 archive as another tool writes it (no ridecomfort
    annotation): probe components ``a`` and ``b`` with every input and
    output as a connector, ``connections`` ``[("a.y", "b.u"), ...]``, inline
    parameter values ``{component: {name: value}}`` and OSP's base step."""
    parameters = parameters or {}
    connectors = "".join(
        f'<ssd:Connector name="{n}" kind="{c}"><ssc:{_SSC_TYPE[t]}/></ssd:Connector>'
        for n, t, _vr, c, *_ in _VARS
        if c in ("input", "output")
    )
    comps = ""
    for comp in ("a", "b"):
        values = "".join(
            f'<ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
            for k, v in parameters.get(comp, {}).items()
        )
        bindings = (
            "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            f'<ssv:ParameterSet version="1.0" name="values"><ssv:Parameters>{values}</ssv:Parameters>'
            "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
            if values
            else ""
        )
        comps += (
            f'<ssd:Component name="{comp}" source="resources/probe.fmu">'
            f"<ssd:Connectors>{connectors}</ssd:Connectors>{bindings}</ssd:Component>"
        )
    links = "".join(
        f'<ssd:Connection startElement="{a.split(".")[0]}" startConnector="{a.split(".")[1]}" '
        f'endElement="{b.split(".")[0]}" endConnector="{b.split(".")[1]}"/>'
        for a, b in connections
    )
    ssd = (
        f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {_SSD_NS} version="1.0" '
        f'name="probes"><ssd:System name="system"><ssd:Elements>{comps}</ssd:Elements>'
        f"<ssd:Connections>{links}</ssd:Connections></ssd:System>"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{stop!r}"><ssd:Annotations>'
        '<ssc:Annotation type="com.opensimulationplatform">'
        f'<osp:SimulationInformation xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
        f'<osp:FixedStepAlgorithm baseStepSize="{step!r}"/></osp:SimulationInformation>'
        "</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment></ssd:SystemStructureDescription>"
    )
    fmu = probe(folder, so, "probe_in_ssp.fmu", **md)
    path = Path(folder) / name
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(fmu, "resources/probe.fmu")
    return path


# -- 3: records of every type, String included --------------------------------------------------------


def test_a_string_output_is_recorded_from_an_ssp(tmp_path, probe_so):
    """Every output connector is recorded by default, the String one
    included (a text column of results.csv); --record picks some; the stop
    time 0.105 s at 10 ms ends with a 5 ms step (item 7 from an archive)."""
    import csv

    path = ssp(tmp_path, probe_so, [("a.wave", "b.u")], stop=0.105)
    code, _out, err = cli("run", path.name, "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    with open(tmp_path / "out" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time"]) for r in rows])
    np.testing.assert_allclose(t, list(np.arange(11) * 0.01) + [0.105], rtol=0, atol=1e-12)
    stair = [int(float(r["a.stair"])) for r in rows]
    assert stair == [int(np.floor(x / 0.01 + 1e-9)) for x in t]
    assert [r["a.label"] for r in rows] == ["odd" if k % 2 else "even" for k in stair]
    assert [r["b.label"] for r in rows] == [r["a.label"] for r in rows]
    code, _out, err = cli("run", path.name, "--out", "out2", "--quiet", "--record", "a.label,b.y", cwd=tmp_path)
    assert code == 0, err
    header = (tmp_path / "out2" / "results.csv").read_text().splitlines()[0]
    assert header == "time,a.label,b.y"
    code, _out, err = cli("run", path.name, "--out", "out3", "--quiet", "--record", "label", cwd=tmp_path)
    assert code == 2 and "expected instance.variable" in err


def test_an_iterated_loop_from_an_ssp_converges_to_its_closed_form(tmp_path, probe_so):
    """An archive of another tool has no iterate flag: with
    --coupling-iterations its loop's connections are iterated by default."""
    pars = {"a": {"gain": 0.5, "offset": 1.0}, "b": {"gain": -0.4, "offset": 2.0}}
    path = ssp(tmp_path, probe_so, [("a.y", "b.u"), ("b.y", "a.u")], pars, stop=0.1)
    args = ("run", path.name, "--quiet", "--record", "a.y,b.y")
    code, _out, err = cli(*args, "--out", "one", cwd=tmp_path)
    assert code == 0, err
    one = np.genfromtxt(tmp_path / "one" / "results.csv", delimiter=",", names=True)
    assert abs(one["ay"][1] - 5 / 3) > 1e-2  # one pass per step lags the loop
    code, _out, err = cli(*args, "--out", "it", "--coupling-iterations", "40", cwd=tmp_path)
    assert code == 0, err
    it = np.genfromtxt(tmp_path / "it" / "results.csv", delimiter=",", names=True)
    # to the default coupling_tolerance, 1e-6 (relative change of the loop's values between passes)
    np.testing.assert_allclose(it["ay"][1:], 5 / 3, rtol=1e-6)
    np.testing.assert_allclose(it["by"][1:], 4 / 3, rtol=1e-6)


# -- 4: typed records under adaptive steps -------------------------------------------------------------

ADAPTIVE = """
title = "adaptive probes"
[experiment]
stop = 2.0
step = 0.001
record_interval = 0.001
step_control = "adaptive"
tolerance = 0.01
min_step = 0.0005
max_step = 0.05
[fmus.a]
fmu = "a.fmu"
parameters = {frequency = 0.5, stair_period = 0.0437}
[fmus.b]
fmu = "b.fmu"
[[connections]]
from = "a.wave"
to = "b.u"
[outputs]
record = ["a.time_out", "a.wave", "a.stair", "a.odd", "a.label", "b.y"]
"""


def test_integer_boolean_and_string_records_hold_inside_adaptive_steps(tmp_path, probe_so):
    """Record times inside a long step: the Integer stair counter, the
    Boolean and the String hold their value from the step's start (integers,
    never a value between two counts); a Real still follows its parabola
    (the sine within its tolerance)."""
    import csv

    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, ADAPTIVE)
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["max_step_s"] >= 0.008 and summary["steps"] < 1000  # long steps, record times inside them
    with open(tmp_path / "out" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time"]) for r in rows])
    np.testing.assert_allclose(t, np.arange(2001) * 1e-3, rtol=0, atol=1e-12)
    stair = np.array([float(r["a.stair"]) for r in rows])
    assert np.array_equal(stair, np.round(stair))
    # held from a step's start: never ahead of the count at the record time, at most one count behind
    true = np.floor(t / 0.0437 + 1e-9)
    assert np.all(stair <= true) and np.all(stair >= true - 1)
    odd = np.array([float(r["a.odd"]) for r in rows])
    np.testing.assert_array_equal(odd, stair % 2)
    assert [r["a.label"] for r in rows] == ["odd" if k % 2 else "even" for k in stair.astype(int)]
    wave = np.array([float(r["a.wave"]) for r in rows])
    np.testing.assert_allclose(wave, np.sin(np.pi * t), rtol=0, atol=2e-3)


# -- 6: noSetFMUStatePriorToCurrentPoint -----------------------------------------------------------------


def test_no_restore_before_a_point_announced_with_no_set_fmu_state_prior(tmp_path, probe_so):
    """Lazy checkpoints restore states older than the step being retried:
    the steps after such a checkpoint must say noSetFMUStatePriorToCurrentPoint
    = fmi2False. The probe refuses (fmi2Error) a restore to before a point
    announced with fmi2True, so a complete run with replays shows it never
    happened; the restores did happen (its own count)."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    body = ADAPTIVE.replace("frequency = 0.5", "frequency = 3.0").replace('"b.y"]', '"b.y", "a.restores"]')
    scenario(tmp_path, body)
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["replayed_steps"] > 0 and summary["rejected_steps"] > 0
    restores = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)["arestores"]
    assert restores[-1] >= summary["rejected_steps"]


# -- 9: a discard that ends the run ------------------------------------------------------------------------


def test_a_terminating_discard_under_adaptive_steps_keeps_the_last_successful_point(tmp_path, probe_so):
    """The probe gets as far as discard_at = 1.0413 s inside a long step and
    asks to terminate: every FMU is taken there from the saved state, the
    rows end at that time (the FMU's own clock says so), and stop_reason
    says the same time."""
    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    body = ADAPTIVE.replace("frequency = 0.5,", "frequency = 0.5, discard_at = 1.0413, discard_terminates = true,")
    scenario(tmp_path, body.replace('"b.y"]', '"b.y", "b.time_out"]'))
    code, _out, err = cli("run", "s.toml", "--out", "out", "--quiet", cwd=tmp_path)
    assert code == 0, err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["complete"] and "the results end at t = 1.0413 s" in summary["stop_reason"]
    assert "its last successful time: 1.0413 s" in summary["stop_reason"]
    data = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True)
    assert data["time"][-1] == pytest.approx(1.0413, abs=1e-12)
    assert data["atime_out"][-1] == pytest.approx(1.0413, abs=1e-12) and data["btime_out"][-1] == data["atime_out"][-1]
    np.testing.assert_allclose(data["time"][:-1], np.arange(1042) * 1e-3, rtol=0, atol=1e-12)


def test_a_terminating_discard_at_a_fixed_step(tmp_path, probe_so):
    """One FMU: its last successful point is recorded (as FMPy does). Two
    FMUs at a fixed step: the results end at the last point both reached,
    and stop_reason says that time, not the FMU's own."""
    p = probe(tmp_path, probe_so)
    pars = {"a": {"discard_at": 0.55, "discard_terminates": True}}
    res = Master({"a": p}, [], stop=1.0, step=0.1, parameters=pars, record=["a.time_out"], echo=False).run()
    assert res.complete and res.time[-1] == 0.55 and res["a.time_out"][-1] == 0.55
    assert "the results end at t = 0.55 s" in res.stop_reason
    links = [Link("a", "wave", "b", "u")]
    res = Master({"a": p, "b": p}, links, stop=1.0, step=0.1, parameters=pars, record=["b.time_out"], echo=False).run()
    assert res.complete and res.time[-1] == pytest.approx(0.5) and res["b.time_out"][-1] == pytest.approx(0.5)
    assert "its last successful time: 0.55 s" in res.stop_reason and "the results end at t = 0.5 s" in res.stop_reason


# -- 11: a model description outside the schema -------------------------------------------------------------


def test_a_model_description_outside_the_schema_runs_with_a_warning(tmp_path, probe_so):
    """A vendor attribute on a variable (as a Simulink export has) fails
    FMPy's strict reading: read leniently, the problem a warning of
    validate and of the run, which runs."""
    probe(tmp_path, probe_so, "a.fmu", extra=' simulinkPort="3"')
    probe(tmp_path, probe_so, "b.fmu")
    scenario(tmp_path, TWO_PROBES)
    code, _out, err = cli("validate", "s.toml", cwd=tmp_path)
    assert code == 0, err
    assert "warning: fmus.a (a.fmu): modelDescription.xml does not pass FMPy's strict reading" in err
    assert "attribute 'simulinkPort'" in err
    res = Master({"a": tmp_path / "a.fmu"}, [], stop=0.1, step=0.01, record=["a.wave"], echo=False).run()
    assert res.complete and any("simulinkPort" in e for e in res.events)


def test_a_model_description_unreadable_even_leniently_is_refused_naming_why(tmp_path, probe_so):
    path = tmp_path / "bad.fmu"
    xml = model_description(extra=' simulinkPort="3"').replace("<Real/>", '<Real declaredType="Missing"/>', 1)
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.write(probe_so, "binaries/linux64/probe.so")
    scenario(tmp_path, TWO_PROBES.replace('"a.fmu"', '"bad.fmu"'))
    probe(tmp_path, probe_so, "b.fmu")
    code, _out, err = cli("validate", "s.toml", cwd=tmp_path)
    assert code == 1 and "Traceback" not in err
    assert "its modelDescription.xml cannot be read" in err and 'declaredType="Missing"' in err
    assert "export the FMU again" in err


def test_iterate_flags_travel_through_an_ssp_export(tmp_path, probe_so):
    """Our export's settings annotation carries each connection's iterate
    flag, explicit or defaulted, and the archive reads back with the same."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import read_ssp

    probe(tmp_path, probe_so, "a.fmu")
    probe(tmp_path, probe_so, "b.fmu")
    sc = scn.load(scenario(tmp_path, LOOP.replace('to = "a.u"\n', 'to = "a.u"\niterate = false\n')))
    assert sc.connections == [("a.y", "b.u", "start", True), ("b.y", "a.u", "start", False)]
    path = export_ssp(sc, {n: e.fmu for n, e in sc.fmus.items()}, tmp_path / "loop.ssp")
    back = read_ssp(path, tmp_path / "unpacked")
    assert back.connections == sc.connections and back.coupling_iterations == 40


def test_the_first_pass_predictor_is_the_lagrange_parabola():
    """The end values the first pass of an iterated step hands its end-of-step
    links: exact for a quadratic in time through three unequally spaced
    points, the line with two, the value itself with one."""
    from orchestrator.engine.master import _extrapolated

    def q(t):
        return {"a": np.array([1.0 + 2.0 * t - 3.0 * t * t, -0.5 * t * t])}

    t, tb, tbb, h = 0.7, 0.65, 0.58, 0.03
    got = _extrapolated(h, t, q(t), tb, q(tb), tbb, q(tbb))
    assert np.allclose(got["a"], q(t + h)["a"], rtol=0, atol=1e-13)
    lin = _extrapolated(h, t, {"a": np.array([2.0])}, tb, {"a": np.array([1.0])}, None, None)
    assert np.allclose(lin["a"], 2.0 + h / (t - tb), rtol=0, atol=1e-13)
    now = {"a": np.array([4.0])}
    alone = _extrapolated(h, t, now, None, None, None, None)
    assert alone["a"][0] == 4.0 and alone["a"] is not now["a"]
