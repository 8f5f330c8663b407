"""SSP 1.0 archives as scenarios (orchestrator.apps.ssp_import, ``run``/``validate ARCHIVE.ssp``).

Oracles: the TOML scenario an archive was exported from, run by the same
master; for hand-written archives, the TOML scenario that states the same
system in SI units. Refusals are checked for naming the element at fault
and what would be accepted."""

from __future__ import annotations

import json
import math
import tomllib
import zipfile

import numpy as np
import pytest

from orchestrator.apps.scenario import ROLES

pytestmark = pytest.mark.fmu

SIGNALS = ("head_az", "pelvis_az")  # of the occupant; and the vehicle's seat_az where there is one


def _shipped(name, stop, discard, **experiment):
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    path = shipped.scenario(name)
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    doc["experiment"].update(stop=stop, **experiment)
    doc["iso2631"]["discard_initial"] = discard
    return scn.parse(doc, path), doc


def _rel(a, b) -> float:
    """max |a - b| / max |b| [-]"""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# --- our own exports run back to their scenario ---------------------------------------------------------------


def _explicit(sc, built_fmus):
    """The scenario's standard couplings as an explicit list, the seat motion
    live and the seat force at the start of the step (no standard timing)."""
    from orchestrator.apps.scenario import standard_links
    from orchestrator.engine.fmuhost import read_variables

    links = standard_links(sc, {n: read_variables(built_fmus[e.fmu])[1] for n, e in sc.fmus.items()})
    timing = {"road": "start", "vehicle": "live", "occupant": "start"}
    return [
        {"from": f"{ln.src}.{ln.src_var}", "to": f"{ln.dst}.{ln.dst_var}", "timing": timing[ln.src]} for ln in links
    ]


@pytest.mark.parametrize(
    "experiment",
    [{}, {"scheme": "jacobi", "step": 0.002, "record_interval": 0.004, "link_timing": "start"}, "explicit"],
    ids=["gauss-seidel-live-1ms", "jacobi-start-2ms", "explicit-connections"],
)
def test_an_exported_ssp_runs_back_to_its_toml_scenario(built_fmus, tmp_path, experiment):
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import evaluate_iso, simulate
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    sc, doc = _shipped("harmonic_5hz", stop=1.5, discard=0.25, **(experiment if isinstance(experiment, dict) else {}))
    if experiment == "explicit":
        doc["connections"] = _explicit(sc, built_fmus)
        sc = scn.parse(doc, sc.path)
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    ssp = export_ssp(sc, paths, tmp_path / "harmonic.ssp")
    want = simulate(sc, paths, echo=False)
    with open_ssp(ssp) as back:
        assert (back.step, back.scheme, back.order, back.link_timing) == (sc.step, sc.scheme, sc.order, sc.link_timing)
        assert back.record == sc.record and back.record_every == sc.record_every
        assert back.connections == sc.connections
        got = simulate(back, echo=False)
    assert got.complete and want.complete and len(got.time) == len(want.time)
    np.testing.assert_allclose(got.time, want.time, rtol=0, atol=1e-12)
    worst = 0.0
    for col in [f"occupant.{s}" for s in SIGNALS] + ["vehicle.seat_az"]:
        assert np.max(np.abs(want.columns[col])) > 0.1  # [m/s2] the harmonic road moves everything
        worst = max(worst, _rel(got.columns[col], want.columns[col]))
    print(f"exported SSP vs TOML ({experiment or 'defaults'}): max relative difference {worst:.3g}")
    assert worst <= 1e-9
    a, b = evaluate_iso(back, got), evaluate_iso(sc, want)
    assert set(a["signals"]) == set(b["signals"]) and len(b["signals"]) >= 3
    for k, r in b["signals"].items():
        np.testing.assert_allclose(a["signals"][k]["aw"], r["aw"], rtol=1e-9, atol=0)


def test_run_and_validate_of_an_exported_ssp_match_the_toml_run(built_fmus, tmp_path, capsys):
    """The commands: ``export-ssp``, then ``validate`` and ``run`` of the
    archive give the results and ISO 2631-1 values ``run`` of the TOML file gives."""
    from orchestrator.apps import shipped
    from orchestrator.cli.main import main

    text = shipped.scenario("harmonic_5hz").read_text()
    assert "stop = 10.0" in text and "discard_initial = 4.0" in text
    toml = tmp_path / "short.toml"
    toml.write_text(
        text.replace("stop = 10.0", "stop = 1.5").replace("discard_initial = 4.0", "discard_initial = 0.25")
    )
    ssp = tmp_path / "short.ssp"
    assert main(["export-ssp", str(toml), str(ssp)]) == 0
    assert main(["validate", str(ssp)]) == 0
    assert "OK" in capsys.readouterr().out
    assert main(["run", str(toml), "--out", str(tmp_path / "toml"), "--quiet"]) == 0
    assert main(["run", str(ssp), "--out", str(tmp_path / "ssp"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "head" in out and "a_w" in out  # the ISO 2631-1 table is printed for the archive too
    a = np.genfromtxt(tmp_path / "toml" / "results.csv", delimiter=",", names=True, deletechars="")
    b = np.genfromtxt(tmp_path / "ssp" / "results.csv", delimiter=",", names=True, deletechars="")
    assert a.dtype.names == b.dtype.names
    for col in [f"occupant.{s}" for s in SIGNALS] + ["vehicle.seat_az"]:
        assert _rel(b[col], a[col]) <= 1e-9
    sa = json.loads((tmp_path / "toml" / "summary.json").read_text())["iso2631"]["signals"]
    sb = json.loads((tmp_path / "ssp" / "summary.json").read_text())["iso2631"]["signals"]
    assert sa.keys() == sb.keys() and {"head.z", "pelvis.z", "seat.z"} <= set(sa)
    for k in sa:
        np.testing.assert_allclose(sb[k]["aw"], sa[k]["aw"], rtol=1e-9, atol=0)
        np.testing.assert_allclose(sb[k]["vdv"], sa[k]["vdv"], rtol=1e-9, atol=0)


# --- a hand-written archive in another tool's conventions ------------------------------------------------------

NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
BACKREST_RAD = math.radians(24.0)  # the occupant's backrest angle given in rad; the FMU's unit is deg

# component names of the tool's own, the road's values in a separate .ssv file (amplitude in mm, a unit that
# file defines), the occupant's inline in rad, a connector in a unit of another name defined the same as the
# FMU's, graphical elements and another tool's annotation (ignored)
HAND_SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="seat rig">
  <ssd:System name="rig">
    <ssd:Elements>
      <ssd:Component name="Road1" source="resources/road.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="zr_fl" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="vr_fl" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="parameters/road.ssv"/>
        </ssd:ParameterBindings>
        <ssd:ElementGeometry x1="0" y1="0" x2="10" y2="10"/>
      </ssd:Component>
      <ssd:Component name="Passenger" source="resources/occupant.fmu">
        <ssd:Connectors>
          <ssd:Connector name="seat_z" kind="input"><ssc:Real unit="metre"/></ssd:Connector>
          <ssd:Connector name="seat_vz" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="head_az" kind="output"><ssc:Real unit="m/s2"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="Default">
                <ssv:Parameters>
                  <ssv:Parameter name="backrest_angle"><ssv:Real value="{BACKREST_RAD!r}" unit="rad"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="Road1" startConnector="zr_fl" endElement="Passenger" endConnector="seat_z"/>
      <ssd:Connection startElement="Road1" startConnector="vr_fl" endElement="Passenger" endConnector="seat_vz"/>
    </ssd:Connections>
    <ssd:Annotations>
      <ssc:Annotation type="com.example.othertool"><layout xmlns="urn:example" zoom="2"/></ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="metre"><ssc:BaseUnit m="1"/></ssc:Unit>
    <ssc:Unit name="rad"><ssc:BaseUnit rad="1"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.5"/>
</ssd:SystemStructureDescription>
"""

ROAD_SSV = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {NS} version="1.0" name="Default">
  <ssv:Parameters>
    <ssv:Parameter name="mode"><ssv:String value="harmonic"/></ssv:Parameter>
    <ssv:Parameter name="amplitude"><ssv:Real value="2" unit="mm"/></ssv:Parameter>
    <ssv:Parameter name="frequency"><ssv:Real value="4"/></ssv:Parameter>
  </ssv:Parameters>
  <ssv:Units>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
  </ssv:Units>
</ssv:ParameterSet>
"""


def _archive(tmp_path, built_fmus, ssd=HAND_SSD, ssv=ROAD_SSV, name="rig.ssp", fmus=None, extra=None):
    path = tmp_path / name
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        if ssv is not None:
            z.writestr("parameters/road.ssv", ssv)
        for arc, src in (fmus or {"resources/road.fmu": "road", "resources/occupant.fmu": "occupant"}).items():
            z.write(built_fmus[src], arc)
        for arc, data in (extra or {}).items():
            z.writestr(arc, data)
    return path


def test_a_hand_written_ssp_runs_like_the_toml_scenario_of_the_same_system(built_fmus, tmp_path):
    """Values from a separate .ssv file and inline, converted from mm and rad;
    roles from the FMUs; the TOML oracle states the same system in SI units."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import evaluate_iso, simulate
    from orchestrator.apps.ssp_import import DEFAULT_STEP, open_ssp

    ssp = _archive(tmp_path, built_fmus)
    with open_ssp(ssp, iso2631={"discard_initial": 0.25}) as sc:
        assert sc.role("road") == ["Road1"] and sc.role("occupant") == ["Passenger"]
        assert sc.step == DEFAULT_STEP and sc.scheme == "gauss-seidel" and (sc.start, sc.stop) == (0.0, 1.5)
        road, occ = sc.fmus["Road1"].parameters, sc.fmus["Passenger"].parameters
        assert road["mode"] == "harmonic" and road["frequency"] == 4.0
        np.testing.assert_allclose(road["amplitude"], 0.002, rtol=1e-15, atol=0)  # 2 mm
        np.testing.assert_allclose(occ["backrest_angle"], 24.0, rtol=1e-14, atol=0)  # rad -> deg
        assert {"Passenger.head_az", "Passenger.pelvis_az", "Road1.zr_fl"} <= set(sc.record)
        got = simulate(sc, echo=False)
        got_iso = evaluate_iso(sc, got)
    oracle = scn.parse(
        {
            "title": "the same rig in TOML",
            "experiment": {"start": 0.0, "stop": 1.5, "step": 0.001},
            "fmus": {
                "Road1": {
                    "fmu": str(built_fmus["road"]),
                    "role": "road",
                    "parameters": {"mode": "harmonic", "amplitude": 0.002, "frequency": 4.0},
                },
                "Passenger": {
                    "fmu": str(built_fmus["occupant"]),
                    "role": "occupant",
                    "parameters": {"backrest_angle": 24.0},
                },
            },
            "connections": [
                {"from": "Road1.zr_fl", "to": "Passenger.seat_z"},
                {"from": "Road1.vr_fl", "to": "Passenger.seat_vz"},
            ],
            "outputs": {"record": list(sc.record)},
            "iso2631": {"discard_initial": 0.25},
        }
    )
    want = simulate(oracle, echo=False)
    for col in [f"Passenger.{s}" for s in SIGNALS] + ["Road1.zr_fl"]:
        assert np.max(np.abs(want.columns[col])) > 1e-3
        assert _rel(got.columns[col], want.columns[col]) <= 1e-9, col
    want_iso = evaluate_iso(oracle, want)
    assert {"head.z", "pelvis.z"} <= set(want_iso["signals"])
    for k, r in want_iso["signals"].items():
        np.testing.assert_allclose(got_iso["signals"][k]["aw"], r["aw"], rtol=1e-9, atol=0)


ROUGH = """<ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="Rough">
                <ssv:Parameters><ssv:Parameter name="amplitude"><ssv:Real value="0.005"/></ssv:Parameter></ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
          <ssd:ParameterBinding source="parameters/road.ssv"/>"""


def test_several_parameter_sets_are_picked_by_name_and_ambiguity_is_refused(built_fmus, tmp_path):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    ssp = _archive(
        tmp_path, built_fmus, HAND_SSD.replace('<ssd:ParameterBinding source="parameters/road.ssv"/>', ROUGH)
    )
    with pytest.raises(SSPError) as exc:
        read_ssp(ssp, tmp_path / "a")
    msg = str(exc.value)
    assert "'Road1' has parameter sets 'Rough', 'Default'" in msg and "--parameter-set NAME" in msg
    sc = read_ssp(ssp, tmp_path / "b", parameter_set="Rough")
    assert sc.fmus["Road1"].parameters == {"amplitude": 0.005}
    np.testing.assert_allclose(sc.fmus["Passenger"].parameters["backrest_angle"], 24.0, rtol=1e-14)  # its only set
    sc = read_ssp(ssp, tmp_path / "c", parameter_set="Default")
    assert sc.fmus["Road1"].parameters["mode"] == "harmonic"
    with pytest.raises(SSPError, match=r"--parameter-set 'Smooth': no component has .* sets: 'Default', 'Rough'"):
        read_ssp(ssp, tmp_path / "d", parameter_set="Smooth")


def test_a_role_the_fmu_does_not_say_is_given_by_an_option(built_fmus, tmp_path):
    """Another tool's occupant-like FMU (here ours without its build
    information) is 'other' until named the occupant."""
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    bare = tmp_path / "bare_occupant.fmu"
    with zipfile.ZipFile(built_fmus["occupant"]) as zin, zipfile.ZipFile(bare, "w") as zout:
        for item in zin.infolist():
            if item.filename != "resources/build_info.json":
                zout.writestr(item, zin.read(item.filename))
    ssp = tmp_path / "bare.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", HAND_SSD)
        z.writestr("parameters/road.ssv", ROAD_SSV)
        z.write(built_fmus["road"], "resources/road.fmu")
        z.write(bare, "resources/occupant.fmu")
    assert read_ssp(ssp, tmp_path / "a").role("occupant") == []
    assert read_ssp(ssp, tmp_path / "b", roles={"Passenger": "occupant"}).role("occupant") == ["Passenger"]
    with pytest.raises(
        SSPError, match=r"role Pasenger=occupant: no component 'Pasenger'; components: Road1, Passenger"
    ):
        read_ssp(ssp, tmp_path / "c", roles={"Pasenger": "occupant"})
    with pytest.raises(SSPError, match=rf"'passenger' is not a role; roles: {', '.join(ROLES)}"):
        read_ssp(ssp, tmp_path / "d", roles={"Passenger": "passenger"})


# --- what is refused, naming the element and what would be accepted -------------------------------------------

_ROAD_BINDING = '<ssd:ParameterBinding source="parameters/road.ssv"/>'
_ELEMENTS_END = "    </ssd:Elements>"
_SEAT_Z = '<ssd:Connector name="seat_z" kind="input"><ssc:Real unit="metre"/></ssd:Connector>'

REFUSED = {
    "parameter-mapping": (
        _ROAD_BINDING,
        '<ssd:ParameterBinding source="parameters/road.ssv"><ssd:ParameterMapping source="map.ssm"/>'
        "</ssd:ParameterBinding>",
        ["ssd:ParameterMapping is not supported", "name the FMU's variables", "accepted here: ssd:ParameterValues"],
    ),
    "signal-dictionary": (
        "    <ssd:Connections>",
        '    <ssd:SignalDictionaries><ssd:SignalDictionary name="bus"/></ssd:SignalDictionaries>\n    <ssd:Connections>',
        ["ssd:SignalDictionaries is not supported", "connect the components' connectors directly"],
    ),
    "nested-system": (
        _ELEMENTS_END,
        '      <ssd:System name="inner"><ssd:Elements/></ssd:System>\n' + _ELEMENTS_END,
        ["ssd:System is not supported (a nested system", "accepted here: ssd:Component (an FMU)"],
    ),
    "signal-dictionary-reference": (
        _ELEMENTS_END,
        '      <ssd:SignalDictionaryReference name="bus" dictionary="bus"/>\n' + _ELEMENTS_END,
        ["ssd:SignalDictionaryReference is not supported"],
    ),
    "missing-fmu": (
        'source="resources/occupant.fmu"',
        'source="resources/passenger.fmu"',
        [
            "ssd:Component 'Passenger' source = 'resources/passenger.fmu': the archive has no such file",
            "resources/road.fmu",
        ],
    ),
    "unknown-connector": (
        'endConnector="seat_vz"',
        'endConnector="seat_velocity"',
        ["'Passenger' has no connector 'seat_velocity'; its connectors: seat_z, seat_vz, head_az"],
    ),
    "undeclared-connector": (
        'endConnector="seat_vz"',
        'endConnector="seat_vx"',
        ["'Passenger' has no connector 'seat_vx' (the FMU has such a variable: declare it in the component's"],
    ),
    "connector-not-a-variable": (
        _SEAT_Z,
        '<ssd:Connector name="SeatZ" kind="input"><ssc:Real unit="m"/></ssd:Connector>' + _SEAT_Z,
        ["connector 'SeatZ': the FMU has no variable of this name (connector names are the FMU's variable names)"],
    ),
    "connector-wrong-kind": (
        '<ssd:Connector name="head_az" kind="output">',
        '<ssd:Connector name="head_az" kind="input">',
        ["connector 'head_az': kind 'input', but the FMU's variable has causality 'output'"],
    ),
    "connector-unit-conversion": (
        '<ssd:Connector name="seat_vz" kind="input"><ssc:Real unit="m/s"/>',
        '<ssd:Connector name="seat_vz" kind="input"><ssc:Real unit="km/h"/>',
        ["connector 'seat_vz': unit 'km/h', but the FMU's variable is in 'm/s'", "conversions on connections"],
    ),
    "value-unit-of-another-dimension": (
        f'value="{BACKREST_RAD!r}" unit="rad"',
        'value="1.0" unit="metre"',
        ["'backrest_angle': unit 'metre' (m1) cannot be converted to the FMU's 'deg' (rad1)"],
    ),
    "value-unit-undefined": (
        f'value="{BACKREST_RAD!r}" unit="rad"',
        'value="24" unit="grad"',
        ["'backrest_angle': unit 'grad' has no definition; define it in ssd:Units"],
    ),
    "value-of-another-type": (
        f'<ssv:Real value="{BACKREST_RAD!r}" unit="rad"/>',
        '<ssv:Integer value="24"/>',
        ["ssv:Integer given, but the FMU's variable is a Real; write ssv:Real"],
    ),
    "transformation": (
        'endElement="Passenger" endConnector="seat_z"/>',
        'endElement="Passenger" endConnector="seat_z"><ssc:LinearTransformation factor="0.001"/></ssd:Connection>',
        ["ssc:LinearTransformation is not supported (connection transformations"],
    ),
    "system-connector": (
        'startElement="Road1" startConnector="vr_fl"',
        'startConnector="vr_fl"',
        ["no startElement: connections to the system's own connectors are not supported"],
    ),
    "sub-archive-component": (
        '<ssd:Component name="Road1" source="resources/road.fmu"',
        '<ssd:Component name="Road1" source="resources/road.fmu" type="application/x-ssp-package"',
        ["'Road1': type 'application/x-ssp-package' is not supported; accepted: 'application/x-fmu-sharedlibrary'"],
    ),
    "model-exchange": (
        'implementation="CoSimulation"',
        'implementation="ModelExchange"',
        ["implementation 'ModelExchange' is not supported; accepted: 'CoSimulation' or 'any'"],
    ),
    "no-stop-time": (
        '<ssd:DefaultExperiment startTime="0.0" stopTime="1.5"/>',
        "",
        ["no stop time: the archive has no ssd:DefaultExperiment stopTime; give one, or --stop SECONDS"],
    ),
    "another-ssp-version": (
        'version="1.0" name="seat rig"',
        'version="2.0" name="seat rig"',
        ["this reader takes SSP 1.0"],
    ),
    "escaping-source": (
        'source="resources/road.fmu"',
        'source="resources/../../road.fmu"',
        ["source = 'resources/../../road.fmu' leaves the archive"],
    ),
    "absolute-source": (
        'source="resources/road.fmu"',
        f'source="file://{"/tmp/road.fmu"}"',
        ["only a path relative to the archive's root is accepted"],
    ),
}


@pytest.mark.parametrize("case", REFUSED)
def test_what_cannot_be_run_is_refused_naming_the_element(built_fmus, tmp_path, case):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    old, new, expected = REFUSED[case]
    assert old in HAND_SSD
    ssp = _archive(tmp_path, built_fmus, HAND_SSD.replace(old, new, 1))
    with pytest.raises(SSPError) as exc:
        read_ssp(ssp, tmp_path / "fmus")
    for text in expected:
        assert text in str(exc.value), str(exc.value)
    assert len(exc.value.problems) == 1, exc.value.problems  # one fault, one message: no follow-on reports


def test_every_problem_is_listed_at_once_and_the_commands_print_no_traceback(built_fmus, tmp_path, capsys):
    from orchestrator.cli.main import main

    bad = HAND_SSD.replace('endConnector="seat_vz"', 'endConnector="seat_velocity"').replace(
        _ROAD_BINDING, '<ssd:ParameterBinding source="parameters/missing.ssv"/>'
    )
    ssp = _archive(tmp_path, built_fmus, bad)
    assert main(["validate", str(ssp)]) == 1
    err = capsys.readouterr().err
    assert "2 problem(s)" in err and "seat_velocity" in err and "parameters/missing.ssv" in err
    assert "Traceback" not in err
    assert main(["run", str(ssp), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "seat_velocity" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()  # refused before anything was written
    # an option for archives given with a TOML scenario, an option value the scenario refuses
    assert main(["run", "harmonic_5hz", "--parameter-set", "Rough"]) == 2
    assert "--parameter-set: for SSP archives" in capsys.readouterr().err
    assert main(["validate", str(_archive(tmp_path, built_fmus, name="ok.ssp")), "--scheme", "explicit"]) == 1
    assert "experiment.scheme must be one of gauss-seidel, jacobi, got 'explicit'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"PK\x03\x04 not really a zip", "not a readable SSP archive (a zip file)"),
        ({"Model.ssd": HAND_SSD}, "the archive has no SystemStructure.ssd at its root (it has Model.ssd)"),
        ({"SystemStructure.ssd": "<ssd:System"}, "SystemStructure.ssd: not well-formed XML"),
        (
            {"SystemStructure.ssd": '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "aaaa">]><x>&a;</x>'},
            "a document type declaration (<!DOCTYPE/<!ENTITY) is not accepted",
        ),
        ({"SystemStructure.ssd": "<root/>"}, "the root element is root, expected ssd:SystemStructureDescription"),
    ],
    ids=["not-a-zip", "no-ssd", "broken-xml", "doctype", "not-an-ssd"],
)
def test_an_archive_that_is_not_an_ssp_is_refused(tmp_path, content, expected):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    path = tmp_path / "x.ssp"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        with zipfile.ZipFile(path, "w") as z:
            for k, v in content.items():
                z.writestr(k, v)
    with pytest.raises(SSPError) as exc:
        read_ssp(path, tmp_path / "fmus")
    assert expected in str(exc.value)


def test_fmus_are_unpacked_under_names_of_our_own_never_the_archives_paths(built_fmus, tmp_path):
    """Zip slip: a member named to leave the folder is never written there or
    anywhere; the FMUs the system uses land in the folder under our names."""
    from orchestrator.apps.ssp_import import read_ssp

    outside = tmp_path / "evil.fmu"
    ssp = _archive(tmp_path, built_fmus, extra={"../evil.fmu": b"x", "resources/../../evil.fmu": b"x"})
    folder = tmp_path / "deep" / "fmus"
    sc = read_ssp(ssp, folder)
    assert not outside.exists() and not (tmp_path / "deep" / "evil.fmu").exists()
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["00_road.fmu", "01_occupant.fmu"]
    assert {str(e.fmu) for e in sc.fmus.values()} == {str(folder / f) for f in files}


# --- the checks of the built-in FMUs' initialisation apply to an archive's copies -----------------------------


def test_validate_refuses_a_step_the_archives_road_outruns(built_fmus, tmp_path, capsys):
    """The road (recognised by its build information) excites 4 Hz: a 0.25 s
    step resolves 2 Hz at most (Nyquist), refused before the run as for a TOML scenario."""
    from orchestrator.cli.main import main

    ssp = _archive(tmp_path, built_fmus)
    assert main(["validate", str(ssp), "--step", "0.25"]) == 1
    err = capsys.readouterr().err
    assert "fmus.Road1: the road excites up to 4 Hz" in err and "communication step of 0.25 s" in err
    assert main(["validate", str(ssp), "--step", "0.002"]) == 0


def test_an_exported_measured_road_is_read_from_inside_its_fmu(built_fmus, tmp_path):
    """The export carries the profile inside the road FMU and names it
    relative to its resources: the archive runs back to the TOML results, and
    validate checks the carried profile's extent against the drive."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.run import simulate
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    x = np.arange(0.0, 60.0, 0.05)  # [m] 60 m of profile: 3 s at 72 km/h
    csv = tmp_path / "profile.csv"
    csv.write_text("distance,left,right\n" + "".join(f"{a:.17g},{0.004 * math.sin(a):.17g},0.0\n" for a in x))
    sc, doc = _shipped("class_c_72kmh", stop=1.0, discard=0.0)
    doc["road"] = {"mode": "csv", "profile_file": str(csv), "speed_kmh": 72.0}
    sc = scn.parse(doc, sc.path)
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    ssp = export_ssp(sc, paths, tmp_path / "measured.ssp")
    csv.unlink()  # the archive's copy is the only one left
    with open_ssp(ssp) as back:
        assert back.fmus["road"].parameters["profile_file"] == "ssp_files/profile.csv"
        assert scn.validate(back, {n: e.fmu for n, e in back.fmus.items()}) == []
        got = simulate(back, echo=False)
    with open_ssp(ssp, stop=5.0) as long:
        problems = scn.validate(long, {n: e.fmu for n, e in long.fmus.items()})
    assert any("profile_file 'ssp_files/profile.csv' covers road distance 0 to 59.95 m" in p for p in problems), (
        problems
    )
    csv.write_text("distance,left,right\n" + "".join(f"{a:.17g},{0.004 * math.sin(a):.17g},0.0\n" for a in x))
    want = simulate(sc, paths, echo=False)
    for col in ("occupant.head_az", "occupant.pelvis_az", "vehicle.seat_az"):
        assert np.max(np.abs(want.columns[col])) > 1e-3
        assert _rel(got.columns[col], want.columns[col]) <= 1e-9


def _settings_annotation(text: str) -> str:
    from orchestrator.apps.ssp import SETTINGS_ANNOTATION, SETTINGS_NAMESPACE

    return HAND_SSD.replace(
        "</ssd:SystemStructureDescription>",
        f'  <ssd:Annotations><ssc:Annotation type="{SETTINGS_ANNOTATION}"><rc:Settings xmlns:rc="{SETTINGS_NAMESPACE}">'
        f"{text}</rc:Settings></ssc:Annotation></ssd:Annotations>\n</ssd:SystemStructureDescription>",
    )


@pytest.mark.parametrize(
    "settings, expected",
    [
        ("{not json", "its rc:Settings is not JSON"),
        ("[1, 2]", "expected an rc:Settings element holding a JSON object"),
        ("[" * 100000 + "]" * 100000, "its rc:Settings is not JSON"),
        ('{"experiment": {"step": "fast"}}', "experiment.step must be a positive number of seconds, got 'fast'"),
        ('{"experiment": {"step": NaN}}', "experiment.step must be a positive number of seconds, got nan"),
        ('{"experiment": {"stepsize": 0.001}}', "experiment: unknown key 'stepsize'"),
        ('{"iso2631": {"segments": ["neck"]}}', "iso2631.segments: unknown segment 'neck'"),
        ('{"roles": {"Passenger": "driver"}}', f"fmus.Passenger.role must be one of {', '.join(ROLES)}"),
        ('{"outputs": {"record": ["Passenger.no_such_output"]}}', None),  # refused by validate, below
    ],
    ids=["broken", "not-an-object", "deep", "step-text", "step-nan", "unknown-key", "segment", "role", "record"],
)
def test_a_damaged_settings_annotation_is_refused_like_a_toml_scenario(built_fmus, tmp_path, settings, expected):
    from orchestrator.apps import scenario as scn
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    ssp = _archive(tmp_path, built_fmus, _settings_annotation(settings))
    if expected is None:
        sc = read_ssp(ssp, tmp_path / "fmus")
        problems = scn.validate(sc, {n: e.fmu for n, e in sc.fmus.items()})
        assert any("outputs.record: Passenger has no variable 'no_such_output'" in p for p in problems), problems
        return
    with pytest.raises(SSPError) as exc:
        read_ssp(ssp, tmp_path / "fmus")
    assert expected in str(exc.value)


def test_a_damaged_member_or_a_file_that_is_no_fmu_is_refused(built_fmus, tmp_path):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    ssp = _archive(tmp_path, built_fmus, fmus={"resources/road.fmu": "road"}, extra={"resources/occupant.fmu": b"MZ"})
    with pytest.raises(SSPError, match=r"'Passenger': source 'resources/occupant.fmu' is not a readable FMI 2.0 FMU"):
        read_ssp(ssp, tmp_path / "a")
    data = bytearray(_archive(tmp_path, built_fmus, name="ok.ssp").read_bytes())
    with zipfile.ZipFile(tmp_path / "ok.ssp") as z:
        info = z.getinfo("parameters/road.ssv")
    at = info.header_offset + 30 + len(info.filename) + len(info.extra)  # the member's compressed bytes
    data[at : at + 8] = b"\x00" * 8
    (tmp_path / "damaged.ssp").write_bytes(bytes(data))
    with pytest.raises(SSPError, match=r"parameters/road.ssv: cannot be read from the archive"):
        read_ssp(tmp_path / "damaged.ssp", tmp_path / "b")


OSP_EXPERIMENT = """<ssd:DefaultExperiment startTime="0.0" stopTime="1.5">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">
          <osp:FixedStepAlgorithm baseStepSize="{step}"/>
        </osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>"""


def test_the_step_of_an_osp_annotation_is_the_archives_step(built_fmus, tmp_path):
    """libcosim's convention for the base step, read when our settings
    annotation is absent; ``step`` overrides it; a value that is no number is refused."""
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    plain = '<ssd:DefaultExperiment startTime="0.0" stopTime="1.5"/>'
    ssp = _archive(tmp_path, built_fmus, HAND_SSD.replace(plain, OSP_EXPERIMENT.format(step="2.5e-3")))
    sc = read_ssp(ssp, tmp_path / "a")
    assert (sc.step, sc.record_every) == (2.5e-3, 1)
    assert read_ssp(ssp, tmp_path / "b", step=5e-4).step == 5e-4
    bad = _archive(tmp_path, built_fmus, HAND_SSD.replace(plain, OSP_EXPERIMENT.format(step="1 ms")), name="bad.ssp")
    with pytest.raises(SSPError, match=r"osp:FixedStepAlgorithm baseStepSize = '1 ms' is not a number of seconds"):
        read_ssp(bad, tmp_path / "c")


def test_libcosim_runs_the_hand_written_archive_as_run_reads_it(built_fmus, tmp_path):
    """An independent reader of the same archive: OSP libcosim applies the
    .ssv file and the inline set itself (values in the FMUs' units, which it
    does not convert) and hands every FMU the last communication point's
    outputs, so it matches the archive read here and run with Jacobi."""
    from orchestrator.apps import libcosim
    from orchestrator.apps.run import simulate
    from orchestrator.apps.ssp_import import open_ssp

    if not libcosim.available():
        pytest.skip("libcosimpy is not installed (pip install libcosimpy)")
    ssd = HAND_SSD.replace(f'value="{BACKREST_RAD!r}" unit="rad"', 'value="24.0"')
    ssp = _archive(tmp_path, built_fmus, ssd, ROAD_SSV.replace('value="2" unit="mm"', 'value="0.002"'))
    record = ["Passenger.head_az", "Passenger.pelvis_az", "Road1.zr_fl"]
    with open_ssp(ssp, scheme="jacobi", record=record) as sc:
        ours = simulate(sc, echo=False)
    t, theirs, _ = libcosim.run_ssp(ssp, sc.stop, sc.step, record)
    np.testing.assert_allclose(t, ours.time, rtol=0, atol=1e-9)
    for col in record:
        assert np.max(np.abs(ours.columns[col])) > 1e-3
        # libcosim's integer-nanosecond clock: step matrices equal up to rounding (measured 8e-12)
        assert _rel(theirs[col], ours.columns[col]) <= 1e-9, col


def test_the_archive_options_become_read_ssp_keywords():
    from orchestrator.cli.commands import _ssp
    from orchestrator.cli.main import build_parser

    argv = ["run", "x.ssp", "--step", "0.002", "--role", "Seat=vehicle", "--role", "P = occupant"]
    argv += ["--segments", "head, pelvis,", "--discard-initial", "0.5", "--parameter-set", "Rough"]
    assert _ssp.options(build_parser().parse_args(argv), "x.ssp") == {
        "step": 0.002,
        "parameter_set": "Rough",
        "roles": {"Seat": "vehicle", "P": "occupant"},
        "iso2631": {"segments": ["head", "pelvis"], "discard_initial": 0.5},
    }
    assert _ssp.options(build_parser().parse_args(["validate", "x.SSP"]), "x.SSP") == {}
    with pytest.raises(ValueError, match=r"--step, --role: for SSP archives"):
        _ssp.options(build_parser().parse_args(["run", "a.toml", "--step", "1", "--role", "a=b"]), "a.toml")


def test_an_export_without_its_settings_runs_with_the_toml_defaults(built_fmus, tmp_path):
    """Another tool's copy of our system (the export with its settings
    annotation removed): roles from the FMUs, the standard couplings
    recognised (live seat links under Gauss-Seidel), the default step: the
    TOML scenario's run, which uses the same defaults."""
    import re

    from orchestrator.apps.run import simulate
    from orchestrator.apps.ssp import SSD_FILE, export_ssp
    from orchestrator.apps.ssp_import import DEFAULT_STEP, open_ssp

    sc, _ = _shipped("harmonic_5hz", stop=1.0, discard=0.0)
    assert (sc.step, sc.scheme, sc.link_timing, sc.connections) == (DEFAULT_STEP, "gauss-seidel", "live", "standard")
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    full = export_ssp(sc, paths, tmp_path / "full.ssp")
    bare = tmp_path / "bare.ssp"
    with zipfile.ZipFile(full) as zin, zipfile.ZipFile(bare, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == SSD_FILE:
                data, n = re.subn(rb"\s*<ssd:Annotations>.*?</ssd:Annotations>", b"", data, flags=re.DOTALL)
                assert n == 1
            zout.writestr(item, data)
    with open_ssp(bare) as back:
        assert back.raw["ssp"]["settings_annotation"] is False
        assert back.connections == "standard" and back.order == ["road", "vehicle", "occupant"]
        assert {"occupant.head_az", "occupant.pelvis_az", "vehicle.seat_az"} <= set(back.record)
        got = simulate(back, echo=False)
    want = simulate(sc, paths, echo=False)
    for col in [f"occupant.{s}" for s in SIGNALS] + ["vehicle.seat_az"]:
        assert _rel(got.columns[col], want.columns[col]) <= 1e-9


def test_a_unit_conversion_applies_factor_and_offset():
    """SI value = factor x value + offset on both sides (SSP's ssc:BaseUnit):
    212 degF is 100 degC, 0 degC is 32 degF (closed forms)."""
    from orchestrator.apps.ssp_import import _convert

    kelvin = {"K": 1}
    tables = [
        {
            "degF": {**kelvin, "factor": 5.0 / 9.0, "offset": 273.15 - 32.0 * 5.0 / 9.0},
            "degC": {**kelvin, "offset": 273.15},
            "km/h": {"m": 1, "s": -1, "factor": 1 / 3.6},
        }
    ]
    problems = []
    np.testing.assert_allclose(_convert(212.0, "degF", "degC", tables, None, "t", problems), 100.0, rtol=1e-13)
    np.testing.assert_allclose(_convert(0.0, "degC", "degF", tables, None, "t", problems), 32.0, rtol=1e-13)
    np.testing.assert_allclose(
        _convert(72.0, "km/h", "m/s", tables + [{"m/s": {"m": 1, "s": -1}}], None, "t", problems), 20.0, rtol=1e-15
    )
    assert problems == []
    assert _convert(1.0, "degC", "km/h", tables, None, "v", problems) is None
    assert problems == [
        "v: unit 'degC' (K1) cannot be converted to the FMU's 'km/h' (m1.s-1); give the value in 'km/h' or a unit of the same dimension"
    ]


def test_a_binding_prefix_is_taken_off_the_parameter_names(built_fmus, tmp_path):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    ssv = ROAD_SSV.replace('name="mode"', 'name="Road1.mode"').replace('name="amplitude"', 'name="Road1.amplitude"')
    ssv = ssv.replace('name="frequency"', 'name="Road1.frequency"')
    ssd = HAND_SSD.replace(_ROAD_BINDING, '<ssd:ParameterBinding source="parameters/road.ssv" prefix="Road1."/>')
    sc = read_ssp(_archive(tmp_path, built_fmus, ssd, ssv), tmp_path / "a")
    assert sorted(sc.fmus["Road1"].parameters) == ["amplitude", "frequency", "mode"]
    with pytest.raises(SSPError, match=r"parameter 'frequency' does not start with the binding's prefix 'Road1.'"):
        read_ssp(
            _archive(tmp_path, built_fmus, ssd, ROAD_SSV.replace('name="mode"', 'name="Road1.mode"'), "b.ssp"),
            tmp_path / "b",
        )


MORE_REFUSED = {
    "source-and-inline": (
        _ROAD_BINDING,
        '<ssd:ParameterBinding source="parameters/road.ssv"><ssd:ParameterValues>'
        '<ssv:ParameterSet version="1.0" name="x"><ssv:Parameters/></ssv:ParameterSet>'
        "</ssd:ParameterValues></ssd:ParameterBinding>",
        "both a source and inline ssd:ParameterValues; give one",
    ),
    "two-components-of-one-name": (
        'name="Passenger" source="resources/occupant.fmu"',
        'name="Road1" source="resources/occupant.fmu"',
        "ssd:Component 'Road1': two components of this name; names must be unique",
    ),
    "system-parameter-bindings": (
        "    <ssd:Connections>",
        f"    <ssd:ParameterBindings>{_ROAD_BINDING}</ssd:ParameterBindings>\n    <ssd:Connections>",
        "ssd:ParameterBindings on the system is not supported; bind each component's values in its own",
    ),
    "system-connectors": (
        "    <ssd:Elements>",
        '    <ssd:Connectors><ssd:Connector name="out" kind="output"/></ssd:Connectors>\n    <ssd:Elements>',
        "system connector 'out' (ssd:System/ssd:Connectors) is not supported",
    ),
    "another-binding-type": (
        _ROAD_BINDING,
        '<ssd:ParameterBinding source="parameters/road.ssv" type="application/x-fmu-params"/>',
        "type 'application/x-fmu-params' is not supported; accepted: 'application/x-ssp-parameter-set'",
    ),
    "binding-relative-to-the-component": (
        _ROAD_BINDING,
        '<ssd:ParameterBinding source="parameters/road.ssv" sourceBase="component"/>',
        "sourceBase 'component' is not supported; accepted: 'SSD'",
    ),
}


@pytest.mark.parametrize("case", MORE_REFUSED)
def test_more_that_is_refused_naming_the_element(built_fmus, tmp_path, case):
    from orchestrator.apps.ssp_import import SSPError, read_ssp

    old, new, expected = MORE_REFUSED[case]
    assert old in HAND_SSD
    with pytest.raises(SSPError) as exc:
        read_ssp(_archive(tmp_path, built_fmus, HAND_SSD.replace(old, new, 1)), tmp_path / "fmus")
    assert expected in str(exc.value), exc.value.problems
