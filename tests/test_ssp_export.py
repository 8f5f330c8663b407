"""SSP 1.0 archives that other masters read as they are (orchestrator.apps.ssp).

Oracles: the SSP 1.0 schema FMPy ships (``fmpy/ssp/schema``, validated with
lxml, a dependency of FMPy); what OMSimulator's SSD reader accepts (read
from its sources: identifiers for every name, nothing at the top level but
the system, units and default experiment, the master in the system's first
annotation); the TOML scenario an archive was exported from, run by the
same master, and run again on the default parameter set (so that a test
that should see a carried file cannot pass without it)."""

from __future__ import annotations

import re
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.fmu

_SSD_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@pytest.fixture(scope="module")
def schema():
    import fmpy
    from lxml import etree

    return etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"))


def _ssd(ssp: Path):
    from lxml import etree

    with zipfile.ZipFile(ssp) as z:
        return etree.fromstring(z.read("SystemStructure.ssd"))


def _short(name, stop, tmp_path):
    """A shipped scenario cut to ``stop`` [s], as a TOML file of its own (its name is the archive's)."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    with open(shipped.scenario(name), "rb") as fh:
        doc = tomllib.load(fh)
    doc["experiment"]["stop"] = stop
    doc["iso2631"]["discard_initial"] = 0.0
    return scn.parse(doc, tmp_path / f"{name}.toml")


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@pytest.mark.parametrize(
    "name", ["class_c_72kmh", "harmonic_5hz", "cushion_seat", "suspension_seat", "driver_and_rear_passenger"]
)
def test_every_exported_ssd_validates_against_the_ssp_1_0_schema(built_fmus, tmp_path, schema, name):
    """Shipped scenarios with one and two occupants and with a seat; the
    structure as OMSimulator reads it; every parameter value as it was."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.ssp import OMS_ANNOTATION, SETTINGS_ANNOTATION, export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    sc = scn.load(shipped.scenario(name))
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    ssp = export_ssp(sc, paths, tmp_path / "out.ssp")
    root = _ssd(ssp)
    assert schema.validate(root), [str(e) for e in schema.error_log]
    # names: identifiers; the title is the description
    assert root.get("name") == name and root.get("description") == sc.title
    system = root.find("ssd:System", _SSD_NS)
    names = [system.get("name")] + [c.get("name") for c in system.iterfind("ssd:Elements/ssd:Component", _SSD_NS)]
    assert all(IDENT.match(n) for n in names) and len(names) == len(sc.fmus) + 1, names
    # the top level holds the SSP 1.0 elements only; the system's first annotation is OMSimulator's master
    assert [el.tag.split("}")[1] for el in root] == ["System", "Units", "DefaultExperiment"]
    annotations = system.findall("ssd:Annotations/ssc:Annotation", _SSD_NS)
    assert [a.get("type") for a in annotations] == [OMS_ANNOTATION, SETTINGS_ANNOTATION]
    master = annotations[0].find(".//{*}FixedStepMaster")
    assert master.tag.endswith("}FixedStepMaster") and float(master.get("stepSize")) == sc.step
    # every value back as the scenario gives it, of every type the FMUs have
    kinds = {v.tag.split("}")[1] for v in root.iterfind(".//ssv:Parameter/*", _SSD_NS)}
    assert {"Real", "String"} <= kinds
    with open_ssp(ssp) as back:
        assert back.title == sc.title
        for n, e in sc.fmus.items():
            # (input_timing = "end" and an iterated seat loop's Hermite extension come back from the settings
            # annotation's master_parameters; the parameter sets hold another host's one-pass values)
            assert back.fmus[n].parameters == e.parameters


def test_values_of_every_type_round_trip(built_fmus, tmp_path, schema):
    """Real (with its unit), Integer, Boolean and String values, each read
    back equal; the ssv element is the FMU variable's type."""
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    sc = _short("class_c_72kmh", 0.1, tmp_path)
    sc.fmus["road"].parameters.update(seed=7, rear_delayed=False, road_class="D", fade_in=12.5)
    sc.fmus["occupant"].parameters.update(lower_limbs=False, parameter_set="initial")
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    root = _ssd(export_ssp(sc, paths, tmp_path / "types.ssp"))
    assert schema.validate(root), [str(e) for e in schema.error_log]
    got = {
        (c.get("name"), p.get("name")): (p[0].tag.split("}")[1], p[0].get("value"), p[0].get("unit"))
        for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", _SSD_NS)
        for p in c.iterfind(".//ssv:Parameter", _SSD_NS)
    }
    assert got[("road", "seed")] == ("Integer", "7", None)
    assert got[("road", "rear_delayed")] == ("Boolean", "false", None)
    assert got[("road", "road_class")] == ("String", "D", None)
    assert got[("road", "fade_in")] == ("Real", "12.5", "m")
    assert got[("occupant", "lower_limbs")] == ("Boolean", "false", None)
    with open_ssp(tmp_path / "types.ssp") as back:
        for n, e in sc.fmus.items():
            assert back.fmus[n].parameters == e.parameters, n
            for k, v in e.parameters.items():
                assert type(back.fmus[n].parameters[k]) is type(v), (n, k)


def test_a_component_name_that_is_not_an_identifier_is_refused(built_fmus, tmp_path, capsys):
    from orchestrator.apps import shipped
    from orchestrator.cli.main import main

    text = shipped.scenario("harmonic_5hz").read_text()
    assert "[fmus.occupant]" in text
    toml = tmp_path / "dashed.toml"
    toml.write_text(
        text.replace("[fmus.occupant]", '[fmus."front-passenger"]').replace("occupant.", "front-passenger.")
    )
    assert main(["export-ssp", str(toml), str(tmp_path / "dashed.ssp")]) == 2
    err = capsys.readouterr().err
    assert "'front-passenger' is not an identifier" in err and "front_passenger" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "dashed.ssp").exists()


def test_export_standalone_refuses_the_seat_naming_it(tmp_path, capsys):
    """A standalone archive needs no Python on its hosts: the seat has no
    standalone export, so ``--standalone`` refuses it instead of putting its
    pythonfmu build in (before exporting anything)."""
    from orchestrator.cli.main import main

    out = tmp_path / "seat.ssp"
    assert main(["export-ssp", "cushion_seat", str(out), "--standalone"]) == 2
    err = capsys.readouterr().err
    assert "fmus.seat: the seat FMU has no standalone export" in err and "without --standalone" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def _custom_set(tmp_path) -> Path:
    """The ``initial`` set as a user's own file: not the default (``identified``) set."""
    from ridecomfort_analysis.params import load_parameters, save_parameters

    return save_parameters(load_parameters("initial"), tmp_path / "my passenger.toml")


def _initialises(fmu: Path, parameter_set: str) -> bool:
    """Whether the occupant FMU ``fmu`` initialises on the set ``parameter_set``."""
    from orchestrator.engine.fmuhost import FmuInstance

    try:
        with FmuInstance(fmu, "occupant", echo=False) as o:
            o.initialize(parameter_set=parameter_set)
            # a value refused in initialisation fails the first step (until then fmi2OK, for libcosim's
            # sake: docs/native_hosts.md), and its reason is logged
            o.slave.doStep(0.0, 1e-3)
            return not o.errors()
    except Exception:  # noqa: BLE001 - FMPy's FMICallException and ours alike: the set was not found
        return False


@pytest.mark.parametrize("name", ["harmonic_5hz", "cushion_seat"])
def test_a_custom_parameter_file_travels_inside_the_archive(built_fmus, tmp_path, schema, name):
    """The file goes into the occupant FMU's (and the seat's) own sets; the
    archive names no path of this machine; ``run ARCHIVE.ssp`` runs it back
    to the TOML results after the file is gone, which differ from the
    default set's."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.run import simulate
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    custom = _custom_set(tmp_path)
    with open(shipped.scenario(name), "rb") as fh:
        doc = tomllib.load(fh)
    doc["experiment"]["stop"] = 0.6
    doc["iso2631"]["discard_initial"] = 0.0
    doc["fmus"]["occupant"].setdefault("parameters", {})["parameter_set"] = str(custom)
    sc = scn.parse(doc, tmp_path / f"{name}.toml")
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    seat = [n for n, e in sc.fmus.items() if e.fmu == "seat"]
    if seat:
        assert sc.fmus[seat[0]].parameters["occupant_parameter_set"] == str(custom)
    want = simulate(sc, paths, echo=False)
    ssp = export_ssp(sc, paths, tmp_path / "custom.ssp")
    text = zipfile.ZipFile(ssp).read("SystemStructure.ssd").decode()
    assert str(tmp_path) not in text and "my passenger" not in text
    assert schema.validate(_ssd(ssp))
    carrying = {"occupant": "parameter_set", **dict.fromkeys(seat, "occupant_parameter_set")}
    with zipfile.ZipFile(ssp) as z:
        for inst in carrying:
            inner = zipfile.ZipFile(z.open(f"resources/{sc.fmus[inst].fmu}_{inst}.fmu"))
            assert inner.read(f"resources/params/ssp_{inst}_my_passenger.toml") == custom.read_bytes(), inst
    data = custom.read_bytes()
    custom.unlink()  # the archive's copies are the only ones left
    # the FMU in the archive finds the set by the name the archive gives, as any host hands it; not another
    copy = tmp_path / "carried_occupant.fmu"
    with zipfile.ZipFile(ssp) as z:
        copy.write_bytes(z.read(f"resources/{sc.fmus['occupant'].fmu}_occupant.fmu"))
    assert _initialises(copy, "ssp_occupant_my_passenger") and not _initialises(copy, "ssp_occupant_other")
    with open_ssp(ssp) as back:
        for inst, p in carrying.items():
            assert Path(back.fmus[inst].parameters[p]).read_bytes() == data
        assert scn.validate(back, {n: e.fmu for n, e in back.fmus.items()}) == []
        got = simulate(back, echo=False)
    doc["fmus"]["occupant"]["parameters"].pop("parameter_set")
    on_default = simulate(scn.parse(doc, tmp_path / f"{name}.toml"), paths, echo=False)
    for col in ("occupant.head_az", "occupant.pelvis_az"):
        assert np.max(np.abs(want.columns[col])) > 0.1  # [m/s2]
        assert _rel(got.columns[col], want.columns[col]) <= 1e-9
        assert _rel(on_default.columns[col], want.columns[col]) > 1e-3  # the set matters


@pytest.mark.parametrize("name", ["cushion_seat", "driver_and_rear_passenger"])
def test_an_export_with_a_seat_or_two_occupants_runs_back_to_its_scenario(built_fmus, tmp_path, name):
    """The standard couplings of a seat FMU's loop and of two occupants on
    their seat points are read back as the standard couplings (with their
    timing), not as a list of start-of-step connections: the same results."""
    from orchestrator.apps.run import simulate
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    sc = _short(name, 0.5, tmp_path)
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    want = simulate(sc, paths, echo=False)
    with open_ssp(export_ssp(sc, paths, tmp_path / "back.ssp")) as back:
        assert back.connections == sc.connections == "standard"
        got = simulate(back, echo=False)
    occupants = [n for n, e in sc.fmus.items() if e.role == "occupant"]
    assert len(occupants) == (2 if name == "driver_and_rear_passenger" else 1)
    for col in [f"{o}.{s}" for o in occupants for s in ("head_az", "pelvis_az")]:
        assert np.max(np.abs(want.columns[col])) > 0.01  # [m/s2]
        assert _rel(got.columns[col], want.columns[col]) <= 1e-9, col
