"""SSP 1.0 export of a scenario: ``SystemStructure.ssd`` with components,
connectors (with units), inline parameter bindings and connections, plus the
FMUs under ``resources/``, zipped into one ``.ssp`` archive that third-party
masters (libcosim, Ecos, OMSimulator) load.

The export writes exactly the system :mod:`orchestrator.apps.run` simulates: the
same instances, parameter values and links (standard couplings resolved to
explicit connections). Timing flags of links have no SSP equivalent; a
third-party master applies its own scheme (libcosim and Ecos: fixed-step,
every FMU fed the outputs of the last communication point, as the
orchestrator's ``jacobi``). They, the communication step, the scheme, the
records and the ISO 2631-1 settings travel in one annotation of the
system (:data:`SETTINGS_ANNOTATION`, JSON inside ``<rc:Settings>``, in
``ssd:System/ssd:Annotations``), which other hosts ignore and ``run
ARCHIVE.ssp`` reads back (:mod:`orchestrator.apps.ssp_import`), so an export
runs back to its scenario.

So that other masters read the archive as it is (each ``.ssd`` validates
against the SSP 1.0 schema; ``tests/test_ssp_export.py``):

* the system structure and the system are named by identifiers (letters,
  digits and ``_``, from the scenario file's name), the scenario's title is
  the structure's ``description``, and a component name that is not an
  identifier is refused (OMSimulator takes every name as an identifier);
* nothing but the SSP 1.0 elements is at the top level (OMSimulator refuses
  a top-level ``ssd:Annotations``); the system's annotations start with
  OMSimulator's (:data:`OMS_ANNOTATION`: its fixed-step master at the
  scenario's step; OMSimulator reads no system without a solver and looks
  at the first annotation only), then ours;

So that a host applies the values however it reads them:

* every component's values are inline in its ``ParameterBinding``, in a
  parameter set of one shared name, :data:`PARAMETER_SET` (Ecos applies
  exactly one named set per run, ``--parameterSet initialValues``, to every
  component that has it; libcosim applies the inline sets as they are);
* every unit a connector or value names is defined in ``ssd:Units`` with
  its SI base-unit exponents (``rad`` included) and factor, taken from the
  FMUs' own ``UnitDefinitions``;
* a file a parameter names (the road's ``profile_file``) is carried inside
  the archive, in that FMU's ``resources/`` (the road FMU reads a relative
  ``profile_file`` from there), never as a path of the exporting machine;
  so is an occupant parameter file (``parameter_set``, a seat's
  ``occupant_parameter_set``): into the FMU's own sets,
  ``resources/params/``, under a set name of its own, which the FMU looks
  up there as it does its shipped sets;
* every member of the archive is stored readable by all (0644).
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from orchestrator.apps.scenario import (
    FILE_PARAMETERS,
    SET_PARAMETERS,
    Scenario,
    applies,
    links_for,
    other_host_parameters,
)
from orchestrator.fmubuild.buildinfo import archive_member
from ridecomfort_analysis.atomic import atomic_path

#: the SSP 1.0 namespaces by the prefixes the standard's examples use
NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
NS = " ".join(f'xmlns:{k}="{v}"' for k, v in NAMESPACES.items())

__all__ = [
    "FILE_PARAMETERS",
    "IDENTIFIER",
    "NAMESPACES",
    "PARAMETER_SET",
    "SETTINGS_ANNOTATION",
    "SSD_FILE",
    "build_ssd",
    "carried_files",
    "export_ssp",
    "scenario_settings",
    "ssp_identifier",
    "standalone_refusals",
    "unit_definitions",
]

#: the system structure file at the root of the archive
SSD_FILE = "SystemStructure.ssd"
#: the component type of an FMU (the SSP default)
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: the ``type`` of the annotation carrying what SSP 1.0 has no element for (step, scheme, link timing,
#: records, ISO 2631-1 settings, roles): other hosts ignore it, ``run ARCHIVE.ssp`` reads it back
SETTINGS_ANNOTATION = "org.ridecomfort.scenario"
#: the namespace of the element inside that annotation, ``<rc:Settings>`` holding the settings as JSON
SETTINGS_NAMESPACE = "urn:ridecomfort:ssp-settings:1"

#: the ``type`` of OMSimulator's annotation and the namespace of its elements: OMSimulator reads a system's
#: master from its first annotation (``oms:SimulationInformation``) and refuses a system without one
OMS_ANNOTATION = "org.openmodelica"
OMS_NAMESPACE = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
#: the names the export gives (system structure, system) and takes (components): what OMSimulator reads as
#: an identifier, which every other master reads too
IDENTIFIER = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: the name of the system in the archive
SYSTEM_NAME = "ridecomfort"

#: the name of every component's parameter set: one name a host applies for all of them
PARAMETER_SET = "initialValues"
#: where in an FMU's ``resources/`` a carried file goes
CARRIED_FOLDER = "ssp_files"
#: where a carried occupant parameter file goes: the folder in which the occupant and seat FMUs look up a set
#: by name (the shipped sets, ``ridecomfort_analysis/data/params``, copied there by the builder)
SETS_FOLDER = "params"
#: the base units of ssc:BaseUnit, in its attribute order
SI_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _type_element(var, value=None):
    t = "Integer" if var.type == "Enumeration" else var.type
    attrs = ""
    if value is not None:
        if t == "Boolean":
            attrs = f' value="{"true" if value else "false"}"'
        elif t == "String":
            attrs = f" value={quoteattr(str(value))}"
        elif t == "Integer":
            attrs = f' value="{int(value)}"'
        else:
            attrs = f' value="{float(value)!r}"'
    if t == "Real" and var.unit:
        attrs += f" unit={quoteattr(var.unit)}"
    return t, attrs


def unit_definitions(fmu_paths: dict, used) -> dict:
    """``{unit: {base unit or "factor"/"offset": value}}`` for every unit
    name in ``used``: from the FMUs' own ``UnitDefinitions``, else from the
    builder's table (:data:`orchestrator.fmubuild.builder.UNITS`). A unit defined in
    neither, or defined differently by two FMUs, raises ``ValueError``
    naming it."""
    from fmpy import read_model_description

    from orchestrator.fmubuild.builder import UNITS

    found, where = {}, {}
    for name, path in fmu_paths.items():
        for u in read_model_description(str(path)).unitDefinitions:
            b = u.baseUnit
            spec = {}
            if b is not None:
                spec = {k: getattr(b, k) for k in SI_BASE_UNITS if getattr(b, k)}
                if b.factor != 1.0:
                    spec["factor"] = b.factor
                if b.offset != 0.0:
                    spec["offset"] = b.offset
            if u.name in found and found[u.name] != spec:
                raise ValueError(
                    f"unit {u.name!r} is defined as {found[u.name]} by FMU {where[u.name]!r} and as {spec} by "
                    f"FMU {name!r}: one unit name must have one definition"
                )
            found.setdefault(u.name, spec)
            where.setdefault(u.name, name)
    out = {}
    for unit in sorted(used):
        if unit in found:
            out[unit] = found[unit]
        elif unit in UNITS:
            out[unit] = dict(UNITS[unit])
        else:
            raise ValueError(
                f"unit {unit!r} has no definition in the FMUs' UnitDefinitions nor in orchestrator.fmubuild.builder.UNITS "
                f"({', '.join(UNITS)}): define it in the FMU's modelDescription.xml"
            )
    return out


def _base_unit(spec: dict) -> str:
    attrs = "".join(f' {k}="{int(spec[k])}"' for k in SI_BASE_UNITS if spec.get(k))
    for k in ("factor", "offset"):
        if k in spec:
            attrs += f' {k}="{float(spec[k])!r}"'
    return f"<ssc:BaseUnit{attrs}/>"


def ssp_identifier(text: str, fallback: str = SYSTEM_NAME) -> str:
    """``text`` as an :data:`IDENTIFIER`: every run of other characters one
    ``_``; ``fallback`` for a text with no letter or digit, and in front of
    one that does not start with a letter."""
    s = re.sub(r"[^A-Za-z0-9_]+", "_", str(text)).strip("_")
    if not s:
        return fallback
    return s if IDENTIFIER.match(s) else f"{fallback}_{s}"


def _shipped_set(value: str) -> bool:
    """Whether an occupant ``parameter_set`` value is empty (the default set)
    or the name of a set every occupant and seat FMU ships."""
    from ridecomfort_analysis.params import PARAMS_DIR
    from ridecomfort_core.naming import shipped_names

    return not value or value in shipped_names(PARAMS_DIR)


def carried_files(sc: Scenario, base=None) -> dict:
    """``{(instance, parameter): (local file, value in the archive, member
    under the FMU's resources/)}`` for every file the scenario's parameters
    name: each non-empty :data:`FILE_PARAMETERS` value (the file goes into
    ``resources/ssp_files/`` and the parameter names it relative to the
    FMU's resources folder), and each occupant parameter file a built-in
    occupant or seat FMU's :data:`~orchestrator.apps.scenario.SET_PARAMETERS`
    names (not a shipped set: the file goes into ``resources/params/`` as a
    set ``ssp_<instance>_<file stem>``, and the parameter names that set). A
    relative path is taken as the orchestrator's run hands it to the FMU:
    relative to ``base`` (default: the working directory). A missing file
    raises ``FileNotFoundError`` naming the instance, parameter and path."""
    out = {}
    for name, e in sc.fmus.items():
        sets = SET_PARAMETERS if e.builtin() in ("occupant", "occupant_supports", "seat") else ()
        for pname in (*FILE_PARAMETERS, *sets):
            value = e.parameters.get(pname)
            if not isinstance(value, str) or not value.strip() or (pname in sets and _shipped_set(value.strip())):
                continue
            local = Path(value.strip()).expanduser()
            if not local.is_absolute():
                local = Path(base or Path.cwd()) / local
            if not local.is_file():
                raise FileNotFoundError(
                    f"fmus.{name}.parameters.{pname} = {value!r}: no such file {local}; the SSP archive must carry "
                    "the file, so it must exist when exporting"
                )
            if pname in sets:
                set_name = ssp_identifier(f"ssp_{name}_{local.stem}")
                out[(name, pname)] = (local, set_name, f"{SETS_FOLDER}/{set_name}.toml")
            else:
                out[(name, pname)] = (local, f"{CARRIED_FOLDER}/{local.name}", f"{CARRIED_FOLDER}/{local.name}")
    return out


def _resource_names(fmu_paths: dict, files: dict) -> dict:
    """``{instance: name of its FMU in the archive}``: ``resources/<file>``,
    shared by instances of one FMU, or ``resources/<stem>_<instance>.fmu``
    for an instance whose FMU carries a file."""
    own = {inst for inst, _ in files}
    return {
        name: f"resources/{Path(path).stem}_{name}.fmu" if name in own else f"resources/{Path(path).name}"
        for name, path in fmu_paths.items()
    }


def scenario_settings(sc: Scenario) -> dict:
    """What of the scenario SSP 1.0 has no element for, as TOML scenario
    tables (``experiment`` without start and stop, ``outputs``, ``iso2631``)
    plus ``roles`` (instance -> role), ``seat_points`` (occupant -> seat
    point, where the scenario names them) and ``connections`` (``"standard"``,
    or ``[from, to, timing]`` of each connection): written into the
    :data:`SETTINGS_ANNOTATION`, so that ``run ARCHIVE.ssp`` runs an export
    as its scenario (:mod:`orchestrator.apps.ssp_import`)."""
    experiment = {
        "step": sc.step,
        "scheme": sc.scheme,
        "order": list(sc.order),
        "record_interval": sc.step * sc.record_every,
        "link_timing": sc.link_timing,
        # only the settings that apply (scenario.applies): the others would be warned about when read back
        **{
            k: v
            for k, v in sc.control().items()
            if v is not None and applies(k, sc.step_control, sc.coupling_iterations)
        },
    }
    if sc.connections == "standard":
        connections = "standard"
    else:
        connections = [[frm, to, timing, bool(it)] for frm, to, timing, it in sc.connections]
    out = {
        "experiment": experiment,
        "outputs": {"record": list(sc.record)},
        "iso2631": dict(sc.iso2631),
        "roles": {name: e.role for name, e in sc.fmus.items()},
        "connections": connections,
    }
    points = {name: e.seat_point for name, e in sc.fmus.items() if e.seat_point is not None}
    if points:  # occupants on the numbered seat points of a vehicle with several
        out["seat_points"] = points
    own = {name: other_host_parameters(sc, name)[1] for name in sc.fmus}
    own = {name: p for name, p in own.items() if p}
    if own:  # parameter values only this orchestrator's iterating master uses (left out of the parameter sets)
        out["master_parameters"] = own
    return out


def build_ssd(sc: Scenario, fmu_paths: dict, files=None) -> tuple:
    """``(ssd_xml_text, {resource name: fmu path})``. ``files``:
    :func:`carried_files` (default: none); their archive names replace the
    parameters' local paths, and an FMU that carries a file gets a resource
    of its own, ``resources/<fmu stem>_<instance>.fmu``."""
    from orchestrator.engine.fmuhost import read_variables

    files = files or {}
    arcs = _resource_names(fmu_paths, files)
    variables, resources = {}, {}
    for name, path in fmu_paths.items():
        variables[name] = read_variables(path)[1]
        resources[name] = (arcs[name], path)
    links = links_for(sc, variables)
    used = {}
    for ln in links:
        used.setdefault(ln.src, set()).add(ln.src_var)
        used.setdefault(ln.dst, set()).add(ln.dst_var)
    for r in sc.record:
        i, v = r.split(".", 1)
        used.setdefault(i, set()).add(v)
    units = set()
    for name in sc.order:
        vs = variables[name]
        units |= {vs[v].unit for v in used.get(name, ()) if vs[v].type == "Real" and vs[v].unit}
        units |= {vs[p].unit for p in _settable(sc, name, vs) if vs[p].type == "Real" and vs[p].unit}
    bad = [n for n in sc.order if not IDENTIFIER.match(n)]
    if bad:
        raise ValueError(
            f"fmus.{bad[0]}: the SSP component name {bad[0]!r} is not an identifier (a letter, then letters, digits "
            f"or _), which other masters (OMSimulator) require; rename the instance, e.g. {ssp_identifier(bad[0])!r}"
            + (f" (also: {', '.join(repr(b) for b in bad[1:])})" if bad[1:] else "")
        )
    name = ssp_identifier(Path(sc.path).stem if sc.path else sc.title)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {NS} version="1.0" name="{name}" description={quoteattr(sc.title)}>',
        f'  <ssd:System name="{SYSTEM_NAME}">',
        "    <ssd:Elements>",
    ]
    for name in sc.order:
        src, _ = resources[name]
        vs = variables[name]
        out.append(
            f"      <ssd:Component name={quoteattr(name)} source={quoteattr(src)} "
            f'type="application/x-fmu-sharedlibrary">'
        )
        out.append("        <ssd:Connectors>")
        for vname in sorted(used.get(name, ())):
            v = vs[vname]
            t, attrs = _type_element(v)
            out.append(
                f'          <ssd:Connector name={quoteattr(vname)} kind="{v.causality}"><ssc:{t}{attrs}/></ssd:Connector>'
            )
        out.append("        </ssd:Connectors>")
        # input_timing = "end" is for our iterating master only: another host hands inputs at the start of the
        # step (FMI's reading), so the archive leaves it out (and gives a compliant seat loop the Taylor
        # extension of one pass); run back here, the annotation's master_parameters set them again; a
        # standalone FMU's constants are not set at all
        values, _own = other_host_parameters(sc, name)
        settable = _settable(sc, name, vs)
        pars = {p: files[(name, p)][1] if (name, p) in files else x for p, x in values.items() if p in settable}
        if pars:
            out += [
                "        <ssd:ParameterBindings>",
                "          <ssd:ParameterBinding>",
                "            <ssd:ParameterValues>",
                f'              <ssv:ParameterSet version="1.0" name={quoteattr(PARAMETER_SET)}>',
                "                <ssv:Parameters>",
            ]
            for pname, value in pars.items():
                t, attrs = _type_element(vs[pname], value)
                out.append(
                    f"                  <ssv:Parameter name={quoteattr(pname)}><ssv:{t}{attrs}/></ssv:Parameter>"
                )
            out += [
                "                </ssv:Parameters>",
                "              </ssv:ParameterSet>",
                "            </ssd:ParameterValues>",
                "          </ssd:ParameterBinding>",
                "        </ssd:ParameterBindings>",
            ]
        out.append("      </ssd:Component>")
    out.append("    </ssd:Elements>")
    out.append("    <ssd:Connections>")
    for ln in links:
        out.append(
            f"      <ssd:Connection startElement={quoteattr(ln.src)} startConnector={quoteattr(ln.src_var)} "
            f"endElement={quoteattr(ln.dst)} endConnector={quoteattr(ln.dst_var)}/>"
        )
    out.append("    </ssd:Connections>")
    settings = json.dumps(scenario_settings(sc), sort_keys=True)
    tolerance = 1e-4  # OMSimulator's default; its fixed-step master does not use it
    out += [
        "    <ssd:Annotations>",
        f'      <ssc:Annotation type="{OMS_ANNOTATION}">',
        f'        <oms:Annotations xmlns:oms="{OMS_NAMESPACE}">',
        "          <oms:SimulationInformation>",
        f'            <oms:FixedStepMaster description="oms-ma" stepSize="{sc.step!r}" '
        f'absoluteTolerance="{tolerance!r}" relativeTolerance="{tolerance!r}"/>',
        "          </oms:SimulationInformation>",
        "        </oms:Annotations>",
        "      </ssc:Annotation>",
        f'      <ssc:Annotation type="{SETTINGS_ANNOTATION}">',
        f'        <rc:Settings xmlns:rc="{SETTINGS_NAMESPACE}">{escape(settings)}</rc:Settings>',
        "      </ssc:Annotation>",
        "    </ssd:Annotations>",
        "  </ssd:System>",
    ]
    if units:
        out.append("  <ssd:Units>")
        for u, spec in unit_definitions(fmu_paths, units).items():
            out.append(f"    <ssc:Unit name={quoteattr(u)}>{_base_unit(spec)}</ssc:Unit>")
        out.append("  </ssd:Units>")
    out.append(f'  <ssd:DefaultExperiment startTime="{sc.start!r}" stopTime="{sc.stop!r}"/>')
    out.append("</ssd:SystemStructureDescription>")
    return "\n".join(out) + "\n", {arc: path for (arc, path) in resources.values()}


def standalone_refusals(sc: Scenario) -> list:
    """Why the scenario's archive cannot be all standalone C FMUs (``export-ssp
    --standalone``), one line per component that would still need Python: a
    built-in FMU with no standalone export (the seat,
    :data:`orchestrator.fmubuild.standalone.NOT_EXPORTED`) or a pythonfmu FMU given
    by path. An FMU given by path that is not a pythonfmu one is taken as it is."""
    from fmpy import read_model_description

    from orchestrator.fmubuild.standalone import NOT_EXPORTED

    out = []
    for name, e in sc.fmus.items():
        kind = e.builtin()
        if kind in NOT_EXPORTED:
            out.append(
                f"fmus.{name}: {NOT_EXPORTED[kind]}; export without --standalone (the archive's hosts then need "
                "Python 3.11 with numpy for it)"
            )
        elif kind is None and Path(e.fmu).is_file():
            try:
                tool = read_model_description(str(e.fmu)).generationTool or ""
            except Exception:  # noqa: BLE001 - an unreadable FMU is reported by validate
                tool = ""
            if tool.startswith("PythonFMU"):
                out.append(
                    f"fmus.{name}: {e.fmu} is a pythonfmu FMU ({tool}), which needs Python on the host and has no "
                    "standalone export here; give a C FMU or export without --standalone"
                )
    return out


def _settable(sc: Scenario, name: str, variables: dict) -> dict:
    """The instance's parameter values a host sets: not the constants (a
    standalone FMU's values fixed at export, which a host must not set)."""
    return {p: x for p, x in sc.fmus[name].parameters.items() if not variables[p].constant}


def _fmu_with_files(fmu_path, carried) -> bytes:
    """The bytes of the FMU at ``fmu_path`` with ``[(local file, name under
    its resources/)]`` added (replacing members of those names); every
    member stored readable by all (:func:`orchestrator.fmubuild.buildinfo.archive_member`)."""
    buf = io.BytesIO()
    names = {f"resources/{arc}" for _, arc in carried}
    with zipfile.ZipFile(fmu_path) as zin, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename not in names:
                zout.writestr(archive_member(item.filename, item.date_time), zin.read(item.filename))
        for local, arc in carried:
            zout.writestr(archive_member(f"resources/{arc}"), Path(local).read_bytes())
    return buf.getvalue()


def export_ssp(sc: Scenario, fmu_paths: dict, out_path, base=None) -> Path:
    """Write the archive atomically; ``base``: the folder relative file
    parameters are taken from (:func:`carried_files`)."""
    out_path = Path(out_path)
    if out_path.suffix != ".ssp":
        raise ValueError(f"the SSP archive name must end in .ssp, got {out_path.name}")
    from orchestrator.fmubuild.compliance import fixed_at_export

    # a standalone FMU embedded its file when it was exported (and accepts only the exported value)
    files = {k: v for k, v in carried_files(sc, base).items() if not fixed_at_export(fmu_paths[k[0]])}
    ssd, resources = build_ssd(sc, fmu_paths, files)
    with atomic_path(out_path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(archive_member(SSD_FILE), ssd)
        arcs = _resource_names(fmu_paths, files)
        for arc, path in resources.items():
            carried = [(local, member) for (inst, _), (local, _, member) in files.items() if arcs[inst] == arc]
            data = _fmu_with_files(path, carried) if carried else Path(path).read_bytes()
            z.writestr(archive_member(arc), data)
    return out_path
