"""An SSP 1.0 archive as a scenario: the inverse of :mod:`orchestrator.apps.ssp`.

:func:`read_ssp` reads ``SystemStructure.ssd`` (and the ``.ssv`` files its
parameter bindings name) into the same :class:`~orchestrator.apps.scenario.Scenario`
a TOML file gives, with the archive's FMUs unpacked into a folder of the
caller's, so that :func:`orchestrator.apps.scenario.validate` and
:func:`orchestrator.apps.run.run` run it unchanged. :func:`open_ssp` does the same
in a temporary folder removed afterwards.

What is read (everything else in the SSP namespaces is refused, naming the
element and what would be accepted; annotations of other tools and
graphical elements are ignored):

* components of type ``application/x-fmu-sharedlibrary`` (the default),
  each FMU taken from the archive and written under a name of our own, never
  a path of the archive (no zip slip);
* their connectors, named as the FMU's variables, with kind, type and unit
  checked against the FMU (a unit of another name is accepted when its
  definition is the same);
* connections between connectors of two components (the timing of the
  standard couplings when they are exactly those, else ``start``);
* parameter bindings: inline ``ssv:ParameterSet`` or a ``.ssv`` file of the
  archive (``source``), with an optional ``prefix``; a Real value in another
  unit than the FMU's is converted by the units' SI factors and offsets
  (``ssd:Units``, the ``.ssv``'s ``ssv:Units``, the FMU's
  ``UnitDefinitions``); a component with parameter sets of several names
  takes the one named by ``parameter_set``;
* ``ssd:DefaultExperiment`` (start and stop time);
* the ridecomfort settings annotation (:data:`orchestrator.apps.ssp.SETTINGS_ANNOTATION`)
  that :func:`orchestrator.apps.ssp.export_ssp` writes (in the system's
  annotations; older exports have it at the top level): step, scheme,
  order, link timing, records, ISO 2631-1 settings and roles, so that an
  exported scenario runs back to the same results;
* an occupant parameter file the export carried into an occupant or seat
  FMU's ``resources/params/`` (a ``parameter_set`` naming a set no FMU
  ships): unpacked beside the FMUs and named by its path, so that the
  host's own readings of the set (the run's STHT estimate, the reference)
  read the same file as the FMU; the scenario's title is the structure's
  ``description`` (else its ``name``).

Without that annotation: the step is OSP's ``osp:FixedStepAlgorithm
baseStepSize`` in ``ssd:DefaultExperiment`` (:data:`OSP_ANNOTATION`), else
:data:`DEFAULT_STEP`; the scheme
Gauss-Seidel, roles come from the FMUs' build information (the ridecomfort
FMUs name their kind) or ``roles``, records are every output connector plus
:func:`orchestrator.apps.scenario.default_record`'s signals the FMUs have, and
ISO 2631-1 evaluates the occupant's head, thorax, abdomen and pelvis and
the vehicle's seat (the TOML defaults). Options override the annotation.
"""

from __future__ import annotations

import contextlib
import json
import math
import posixpath
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from types import SimpleNamespace
from xml.parsers import expat

from orchestrator.apps.scenario import (
    BUILTIN_FMUS,
    ROLES,
    SET_PARAMETERS,
    FMUEntry,
    Scenario,
    ScenarioError,
    control_defaults,
    default_record,
    parse,
    standard_links,
)
from orchestrator.apps.ssp import FMU_TYPE, NAMESPACES, SETTINGS_ANNOTATION, SETTINGS_NAMESPACE, SI_BASE_UNITS, SSD_FILE
from orchestrator.engine.files import ZIP_READ_ERRORS
from orchestrator.fmubuild.buildinfo import read_build_info
from ridecomfort_core.vehicle import BUILTIN_VEHICLES

__all__ = ["DEFAULT_STEP", "MAX_MEMBER_BYTES", "SSPError", "builtin_kind", "open_ssp", "read_ssp"]

#: the communication step [s] of an archive that names none (no ridecomfort settings annotation, no option)
DEFAULT_STEP = 1e-3
#: the largest archive member read or unpacked [bytes]
MAX_MEMBER_BYTES = 2**30
#: the largest XML file (system structure, parameter values) parsed [bytes]
MAX_XML_BYTES = 64 * 2**20
#: the most an archive may unpack in all [bytes]: its members (as their zip entries declare them,
#: which bounds what zipfile will decompress) and every FMU's own unpacked content together
MAX_UNPACKED_BYTES = 4 * 2**30
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
#: the annotation in which OSP tools (libcosim) give the base step of ``ssd:DefaultExperiment``
OSP_ANNOTATION = "com.opensimulationplatform"
OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_SSD, _SSC, _SSV = (f"{{{NAMESPACES[k]}}}" for k in ("ssd", "ssc", "ssv"))

#: the connector kinds read; each is the causality of the FMU variable of the connector's name
_KINDS = ("input", "output", "parameter", "calculatedParameter")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")
#: graphical and tool-specific elements: no effect on the simulation, ignored
_IGNORED = {f"{_SSD}{n}" for n in ("ElementGeometry", "ConnectorGeometry", "ConnectionGeometry", "SystemGeometry")}
_IGNORED |= {f"{_SSD}GraphicalElements", f"{_SSD}Annotations", f"{_SSC}Annotations", f"{_SSD}Enumerations"}
_IGNORED |= {f"{_SSV}Enumerations", f"{_SSV}Annotations"}


class SSPError(ScenarioError):
    """An SSP archive cannot be run as a scenario; ``problems`` lists every fault found."""


def _qname(tag: str) -> str:
    """``ssd:Component`` for a tag of the SSP namespaces, else the full tag."""
    for prefix, uri in NAMESPACES.items():
        if tag.startswith(f"{{{uri}}}"):
            return f"{prefix}:{tag[len(uri) + 2 :]}"
    return tag


def _tag(el) -> str:
    return _qname(el.tag)


def _children(el, allowed: dict, where: str, P: list) -> dict:
    """``{tag: [children]}`` of ``el`` for the tags in ``allowed`` (``{tag:
    what it is}``); a child in another tag is a problem naming it and the
    accepted ones, except :data:`_IGNORED` ones and other namespaces'."""
    out = {t: [] for t in allowed}
    for ch in el:
        if not isinstance(ch.tag, str):
            continue
        if ch.tag in out:
            out[ch.tag].append(ch)
        elif ch.tag in _IGNORED or not any(ch.tag.startswith(f"{{{u}}}") for u in NAMESPACES.values()):
            continue
        else:
            accepted = ", ".join(f"{_qname(t)} ({w})" for t, w in allowed.items())
            accepted = f"accepted here: {accepted}" if accepted else "only geometry and annotations are accepted here"
            P.append(f"{where}: {_tag(ch)} is not supported{_UNSUPPORTED.get(ch.tag, '')}; {accepted}")
    return out


_UNSUPPORTED = {
    f"{_SSD}System": " (a nested system: give its components and connections in the one top-level system)",
    f"{_SSD}SignalDictionary": " (signal dictionaries: connect the components' connectors directly)",
    f"{_SSD}SignalDictionaries": " (signal dictionaries: connect the components' connectors directly)",
    f"{_SSD}SignalDictionaryReference": " (signal dictionaries: connect the components' connectors directly)",
    f"{_SSD}ParameterMapping": " (parameter mappings: name the FMU's variables in the parameter set itself)",
    f"{_SSC}LinearTransformation": " (connection transformations: connect equal quantities in equal units)",
    f"{_SSC}BooleanMappingTransformation": " (connection transformations: connect equal quantities)",
    f"{_SSC}IntegerMappingTransformation": " (connection transformations: connect equal quantities)",
    f"{_SSC}EnumerationMappingTransformation": " (connection transformations: connect equal quantities)",
}


class DocumentTypeError(ValueError):
    """An XML document of an archive declares a document type or an entity."""


def parse_untrusted_xml(data: bytes):
    """The root element of ``data``, an XML document from an untrusted
    archive, parsed with no document type declaration allowed in any
    encoding: the parser itself reports one (expat's ``StartDoctypeDecl``
    and ``EntityDecl`` handlers, :class:`DocumentTypeError`), after it has
    decoded the bytes as the document says (UTF-8, UTF-16 with or without
    a byte-order mark, a declared single-byte encoding), so no encoding hides
    one from a search of the raw bytes. Not well-formed: ``ExpatError``."""

    def refuse(*_args):
        raise DocumentTypeError("a document type declaration")

    pre = expat.ParserCreate()
    pre.StartDoctypeDeclHandler = refuse
    pre.EntityDeclHandler = refuse
    pre.UnparsedEntityDeclHandler = refuse
    pre.ExternalEntityRefHandler = refuse
    pre.Parse(data, True)
    return ET.fromstring(data)


class _Archive:
    """The members of an SSP archive, read with size limits."""

    def __init__(self, path: Path, P: list):
        self.path = path
        try:
            self.zip = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError) as exc:
            raise SSPError([f"not a readable SSP archive (a zip file): {exc}"], str(path)) from None
        self.names = {i.filename: i for i in self.zip.infolist() if not i.is_dir()}
        self.total = sum(i.file_size for i in self.names.values())  # what it would unpack, FMU contents added below
        if self.total > MAX_UNPACKED_BYTES:
            raise SSPError(
                [
                    f"the archive's members unpack to {self.total} bytes, above the {MAX_UNPACKED_BYTES} "
                    "allowed in all (MAX_UNPACKED_BYTES)"
                ],
                str(path),
            )

    def add_fmu_content(self, fmu: Path, where: str, P: list) -> bool:
        """Count what the FMU ``fmu`` unpacks to into :attr:`total`; False
        with a problem above :data:`MAX_UNPACKED_BYTES` in all (a zip bomb
        inside an FMU is refused before it is unpacked)."""
        try:
            with zipfile.ZipFile(fmu) as z:
                size = sum(i.file_size for i in z.infolist())
        except ZIP_READ_ERRORS:
            return True  # not a zip: reported as an unreadable FMU next
        self.total += size
        if self.total > MAX_UNPACKED_BYTES:
            P.append(
                f"{where}: its FMU unpacks to {size} bytes, which takes the archive's total to {self.total}, "
                f"above the {MAX_UNPACKED_BYTES} allowed (MAX_UNPACKED_BYTES)"
            )
            return False
        return True

    def member(self, ref: str, what: str, P: list) -> str | None:
        """The archive member a relative reference of the SSD names, or
        ``None`` with a problem (absolute, a URI, leaving the archive, not in it)."""
        if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", ref) or ref.startswith(("/", "\\")) or "#" in ref:
            P.append(
                f"{what} = {ref!r}: only a path relative to the archive's root is accepted (no URI scheme, "
                "absolute path or fragment)"
            )
            return None
        name = posixpath.normpath(ref.replace("\\", "/"))
        if name.startswith("../") or name == "..":
            P.append(f"{what} = {ref!r} leaves the archive; name a file inside it, e.g. resources/model.fmu")
            return None
        if name not in self.names:
            kind = Path(name).suffix
            near = sorted(n for n in self.names if n.endswith(kind)) if kind else []
            P.append(
                f"{what} = {ref!r}: the archive has no such file"
                + (f"; its {kind} files: {', '.join(near)}" if near else "")
            )
            return None
        if self.names[name].file_size > MAX_MEMBER_BYTES:
            P.append(
                f"{what} = {ref!r}: {self.names[name].file_size} bytes, above {MAX_MEMBER_BYTES} (MAX_MEMBER_BYTES)"
            )
            return None
        return name

    def xml(self, name: str, P: list):
        """The parsed XML root of a member, or ``None`` with a problem."""
        if self.names[name].file_size > MAX_XML_BYTES:
            P.append(
                f"{name}: {self.names[name].file_size} bytes, above the {MAX_XML_BYTES} of an XML file (MAX_XML_BYTES)"
            )
            return None
        data = self.read(name, P)
        if data is None:
            return None
        try:
            return parse_untrusted_xml(data)
        except DocumentTypeError:
            P.append(f"{name}: a document type declaration (<!DOCTYPE/<!ENTITY) is not accepted in SSP files")
            return None
        except (ET.ParseError, expat.ExpatError, LookupError, ValueError) as exc:  # LookupError: an unknown encoding
            P.append(f"{name}: not well-formed XML: {exc}")
            return None

    def read(self, name: str, P: list) -> bytes | None:
        """A member's bytes, or ``None`` with a problem (damaged, encrypted, an unknown compression)."""
        try:
            return self.zip.read(name)
        except ZIP_READ_ERRORS as exc:
            P.append(f"{name}: cannot be read from the archive: {exc}")
            return None

    def unpack(self, name: str, dest: Path, P: list) -> Path | None:
        """The member copied to ``dest`` (a name of ours), or ``None`` with a problem."""
        try:
            with self.zip.open(name) as src, open(dest, "wb") as out:
                shutil.copyfileobj(src, out)
        except ZIP_READ_ERRORS as exc:
            P.append(f"{name}: cannot be read from the archive: {exc}")
            return None
        return dest


def _units(el, P: list, where: str) -> dict:
    """``{name: spec}`` of an ``ssd:Units``/``ssv:Units`` element, ``spec``
    as :func:`orchestrator.apps.ssp.unit_definitions` gives it."""
    out = {}
    for u in el.iter(f"{_SSC}Unit"):
        name, base = u.get("name"), u.find(f"{_SSC}BaseUnit")
        if not name or base is None:
            P.append(f"{where}: ssc:Unit needs a name and an ssc:BaseUnit")
            continue
        spec = {}
        try:
            for k in SI_BASE_UNITS:
                if int(base.get(k, 0)):
                    spec[k] = int(base.get(k))
            for k, default in (("factor", 1.0), ("offset", 0.0)):
                v = float(base.get(k, default))
                if not math.isfinite(v) or (k == "factor" and v == 0):
                    raise ValueError(f"{k} = {v!r}")
                if v != default:
                    spec[k] = v
        except ValueError as exc:
            P.append(f"{where}: unit {name!r}: {exc}; exponents are integers, factor a non-zero number")
            continue
        out[name] = spec
    return out


def _same_dimension(a: dict, b: dict) -> bool:
    return all(int(a.get(k, 0)) == int(b.get(k, 0)) for k in SI_BASE_UNITS)


def _unit_spec(unit: str, tables: list, fmu_path) -> dict | None:
    """The definition of ``unit``: from the first of ``tables`` that has it,
    else the FMU's or the builder's (:func:`orchestrator.apps.ssp.unit_definitions`)."""
    from orchestrator.apps.ssp import unit_definitions

    for t in tables:
        if unit in t:
            return t[unit]
    try:
        return unit_definitions({"fmu": fmu_path}, {unit})[unit]
    except ValueError:
        return None


def _convert(value: float, unit: str, target: str, tables: list, fmu_path, where: str, P: list):
    """``value`` in ``unit`` as a value in ``target`` (SI value = factor x value + offset)."""
    a, b = _unit_spec(unit, tables, fmu_path), _unit_spec(target, tables, fmu_path)
    for name, spec in ((unit, a), (target, b)):
        if spec is None:
            P.append(f"{where}: unit {name!r} has no definition; define it in ssd:Units (ssc:Unit with ssc:BaseUnit)")
    if a is None or b is None:
        return None
    if not _same_dimension(a, b):
        P.append(
            f"{where}: unit {unit!r} ({_dim(a)}) cannot be converted to the FMU's {target!r} ({_dim(b)}); "
            f"give the value in {target!r} or a unit of the same dimension"
        )
        return None
    si = a.get("factor", 1.0) * value + a.get("offset", 0.0)
    return (si - b.get("offset", 0.0)) / b.get("factor", 1.0)


def _dim(spec: dict) -> str:
    return ".".join(f"{k}{spec[k]}" for k in SI_BASE_UNITS if spec.get(k)) or "dimensionless"


def _value(el, var, tables: list, fmu_path, where: str, P: list):
    """The value of an ``ssv:Real``/``Integer``/``Boolean``/``String`` in the FMU variable's type and unit."""
    kind = el.tag[len(_SSV) :] if el.tag.startswith(_SSV) else _tag(el)
    raw = el.get("value")
    if kind not in ("Real", "Integer", "Boolean", "String"):
        P.append(
            f"{where}: {_tag(el)} values are not supported; accepted: ssv:Real, ssv:Integer, ssv:Boolean, ssv:String"
        )
        return None
    if raw is None:
        P.append(f"{where}: ssv:{kind} has no value attribute")
        return None
    want = "Integer" if var.type == "Enumeration" else var.type
    if kind != want:
        P.append(f"{where}: ssv:{kind} given, but the FMU's variable is a {var.type}; write ssv:{want}")
        return None
    try:
        if kind == "Real":
            v = float(raw)
            unit = el.get("unit")
            if unit and unit != (var.unit or ""):
                if not var.unit:
                    P.append(f"{where}: unit {unit!r} given, but the FMU's variable has no unit; give a plain number")
                    return None
                return _convert(v, unit, var.unit, tables, fmu_path, where, P)
            return v
        if kind == "Integer":
            return int(raw)
        if kind == "Boolean":
            if raw not in ("true", "false", "1", "0"):
                raise ValueError(raw)
            return raw in ("true", "1")
        return raw
    except ValueError:
        P.append(f"{where}: value {raw!r} is not an xs:{kind.lower()}")
        return None


def _parameter_set(el, name_of: str, P: list) -> tuple:
    """``(set name, [(name, value element)], its units)`` of an ``ssv:ParameterSet``."""
    if el.tag != f"{_SSV}ParameterSet":
        P.append(f"{name_of}: the root element is {_tag(el)}, expected ssv:ParameterSet")
        return None, [], {}
    if el.get("version") not in (None, "1.0"):
        P.append(f"{name_of}: ssv:ParameterSet version {el.get('version')!r}; this reader takes SSP 1.0 ('1.0')")
    kids = _children(el, {f"{_SSV}Parameters": "the values", f"{_SSV}Units": "unit definitions"}, name_of, P)
    units = {}
    for u in kids[f"{_SSV}Units"]:
        units.update(_units(u, P, name_of))
    out = []
    seen = set()
    for ps in kids[f"{_SSV}Parameters"]:
        for p in _children(ps, {f"{_SSV}Parameter": "one value"}, name_of, P)[f"{_SSV}Parameter"]:
            pname = p.get("name")
            vals = [c for c in p if isinstance(c.tag, str) and c.tag not in _IGNORED]
            if not pname or len(vals) != 1:
                P.append(f"{name_of}: ssv:Parameter {pname!r} needs a name and exactly one value element")
                continue
            if pname in seen:  # the last one silently won
                P.append(f"{name_of}: ssv:Parameter {pname!r} is given twice in one parameter set; give it once")
                continue
            seen.add(pname)
            out.append((pname, vals[0]))
    return el.get("name") or "", out, units


def builtin_kind(fmu_path) -> str | None:
    """The built-in FMU a file is (:data:`orchestrator.apps.scenario.BUILTIN_FMUS`),
    by the name its ``resources/build_info.json`` gives; ``None`` for another FMU."""
    name = read_build_info(fmu_path).get("name")
    return name if isinstance(name, str) and name in BUILTIN_FMUS else None


def _role_of(kind) -> str:
    """The role of a built-in FMU kind: ``road``, ``vehicle``, ``occupant``; ``other`` for any other FMU."""
    if kind in BUILTIN_VEHICLES:
        return "vehicle"
    return kind if kind in ("road", "occupant") else "other"


def _table(settings: dict, key: str) -> dict:
    """A table of the settings annotation (a copy; ``{}`` when absent or not a table)."""
    got = settings.get(key)
    return dict(got) if isinstance(got, dict) else {}


def _settings(root, P: list) -> dict:
    """The ridecomfort settings annotation of the SSD (``{}`` without one)."""
    found = {}
    for ann in root.iter(f"{_SSC}Annotation"):
        if ann.get("type") != SETTINGS_ANNOTATION:
            continue
        el = ann.find(f"{{{SETTINGS_NAMESPACE}}}Settings")
        try:
            found = json.loads(el.text or "") if el is not None else None
        except (ValueError, RecursionError) as exc:
            found = {}
            P.append(f"ssc:Annotation type={SETTINGS_ANNOTATION!r}: its rc:Settings is not JSON ({exc})")
            continue
        if not isinstance(found, dict):
            P.append(
                f"ssc:Annotation type={SETTINGS_ANNOTATION!r}: expected an rc:Settings element holding a JSON object"
            )
            found = {}
    return found


def read_ssp(
    path,
    folder,
    *,
    step: float | None = None,
    stop: float | None = None,
    scheme: str | None = None,
    parameter_set: str | None = None,
    roles: dict | None = None,
    iso2631: dict | None = None,
    record: list | None = None,
    coupling_iterations: int | None = None,
) -> Scenario:
    """The scenario of the SSP archive at ``path``, its FMUs unpacked into
    ``folder`` (which must stay while the scenario runs).

    ``step`` [s], ``stop`` [s], ``scheme``, ``record`` (``instance.variable``
    strings, any type), ``coupling_iterations`` and ``iso2631`` (keys of a
    TOML scenario's ``[iso2631]``) override the archive's settings; ``roles``: ``{instance: role}`` for
    components whose role the FMU does not say; ``parameter_set``: the set
    a component with sets of several names applies.

    Raises :class:`SSPError` listing every problem found (as a TOML scenario's
    :class:`~orchestrator.apps.scenario.ScenarioError` does)."""
    path, folder = Path(path), Path(folder)
    P: list = []
    ar = _Archive(path, P)
    if SSD_FILE not in ar.names:
        ssds = sorted(n for n in ar.names if n.endswith(".ssd"))
        raise SSPError(
            [f"the archive has no {SSD_FILE} at its root" + (f" (it has {', '.join(ssds)})" if ssds else "")], str(path)
        )
    root = ar.xml(SSD_FILE, P)
    if root is None:
        raise SSPError(P, str(path))
    if root.tag != f"{_SSD}SystemStructureDescription":
        raise SSPError(
            [f"{SSD_FILE}: the root element is {_tag(root)}, expected ssd:SystemStructureDescription"], str(path)
        )
    if root.get("version") != "1.0":
        P.append(f'{SSD_FILE}: version {root.get("version")!r}; this reader takes SSP 1.0 (version="1.0")')
    top = _children(
        root,
        {
            f"{_SSD}System": "the system",
            f"{_SSD}Units": "unit definitions",
            f"{_SSD}DefaultExperiment": "start and stop time",
        },
        "ssd:SystemStructureDescription",
        P,
    )
    settings = _settings(root, P)
    units = {}
    for u in top[f"{_SSD}Units"]:
        units.update(_units(u, P, "ssd:Units"))
    systems = top[f"{_SSD}System"]
    if len(systems) != 1:
        raise SSPError(P + [f"{SSD_FILE}: expected one ssd:System, found {len(systems)}"], str(path))
    system = systems[0]
    where_sys = f"ssd:System {system.get('name')!r}"
    sk = _children(
        system,
        {
            f"{_SSD}Elements": "the components",
            f"{_SSD}Connections": "the connections",
            f"{_SSD}Connectors": "empty",
            f"{_SSD}ParameterBindings": "empty",
        },
        where_sys,
        P,
    )
    for c in sk[f"{_SSD}Connectors"]:
        for con in c.iter(f"{_SSD}Connector"):
            P.append(
                f"{where_sys}: system connector {con.get('name')!r} (ssd:System/ssd:Connectors) is not supported; "
                "connect the components' own connectors"
            )
    for b in sk[f"{_SSD}ParameterBindings"]:
        if len(b):
            P.append(
                f"{where_sys}: ssd:ParameterBindings on the system is not supported; bind each component's values "
                "in its own ssd:ParameterBindings"
            )

    comps, named = _read_components(sk[f"{_SSD}Elements"], ar, folder, where_sys, P)
    if not comps and not P:
        P.append(f"{where_sys}: no ssd:Component in ssd:Elements; at least one FMU")

    for name, c in comps.items():
        _read_connectors(name, c, units, P)
        c.sets = _read_bindings(name, c, ar, units, P)

    parameters = _pick_sets(comps, parameter_set, P)
    for name, values in parameters.items():
        P += file_parameter_problems(name, values, comps[name].fmu)
    _unpack_carried_sets(comps, parameters, folder, P)
    links = _read_connections(sk[f"{_SSD}Connections"], comps, named, P)
    experiment = _table(settings, "experiment")
    start_stop = _default_experiment(top[f"{_SSD}DefaultExperiment"], stop, P)
    osp_step = _osp_step(top[f"{_SSD}DefaultExperiment"], P)
    if P:
        raise SSPError(P, str(path))

    role_of = {n: _role_of(c.kind) for n, c in comps.items()}
    saved = _table(settings, "roles")
    role_of.update({n: r for n, r in saved.items() if n in comps})
    for n, r in (roles or {}).items():
        if n not in comps:
            P.append(f"role {n}={r}: no component {n!r}; components: {', '.join(comps)}")
        elif r not in ROLES:
            P.append(f"role {n}={r}: {r!r} is not a role; roles: {', '.join(ROLES)}")
        else:
            role_of[n] = r
    experiment.update(start_stop)
    experiment.setdefault("step", DEFAULT_STEP if osp_step is None else osp_step)
    if step is not None:
        experiment["step"] = step
        experiment["record_interval"] = step
    if scheme is not None:
        experiment["scheme"] = scheme
    if coupling_iterations is not None:
        experiment["coupling_iterations"] = coupling_iterations
    experiment.setdefault("record_interval", experiment["step"])
    if isinstance(experiment.get("order"), list) and sorted(experiment["order"]) != sorted(comps):
        experiment.pop("order")  # the annotation's order is of another set of components: the role order
    points = {n: k for n, k in _table(settings, "seat_points").items() if n in comps}
    master = {n: p for n, p in _table(settings, "master_parameters").items() if n in comps and isinstance(p, dict)}
    # the values of our iterating master the export left out of the parameter sets
    doc_parameters = {n: {**parameters.get(n, {}), **master.get(n, {})} for n in comps}
    doc = {
        "title": root.get("description") or root.get("name") or path.stem,
        "experiment": experiment,
        "fmus": {
            n: {
                "fmu": str(c.fmu),
                "role": role_of[n],
                "parameters": doc_parameters[n],
                **({"seat_point": points[n]} if n in points else {}),
            }
            for n, c in comps.items()
        },
        "connections": _connections(
            links, comps, role_of, settings.get("connections"), experiment, points, doc_parameters
        ),
        "outputs": {"record": record or _record(settings, comps, role_of)},
        "iso2631": {**_table(settings, "iso2631"), **(iso2631 or {})},
    }
    if P:
        raise SSPError(P, str(path))
    try:
        sc = parse(doc, path)
    except ScenarioError as exc:
        raise SSPError(exc.problems, str(path)) from None
    for n, c in comps.items():
        sc.fmus[n].kind = c.kind  # the built-in checks of validate and run apply to the archive's own copies
    control_defaults(sc.fmus, sc.step_control, sc.coupling_iterations)  # now that the built-in ones are known
    sc.raw = {"ssp": {"archive": str(path), "settings_annotation": bool(settings)}, **doc}
    return sc


def _unpack_carried_sets(comps: dict, parameters: dict, folder: Path, P: list) -> None:
    """Each occupant parameter set a built-in occupant or seat FMU of the
    archive carries under a name the host does not ship
    (:func:`orchestrator.apps.ssp.carried_files`) unpacked into ``folder``, and
    the parameter set to its path (the FMU reads the same file by path)."""
    from orchestrator.apps.ssp import SETS_FOLDER
    from ridecomfort_analysis.params import PARAMS_DIR
    from ridecomfort_core.naming import shipped_names

    shipped = set(shipped_names(PARAMS_DIR))
    for n, c in comps.items():
        if c.kind not in ("occupant", "occupant_supports", "seat"):
            continue
        for p in SET_PARAMETERS:
            value = parameters.get(n, {}).get(p)
            if not isinstance(value, str) or not re.match(r"^[A-Za-z0-9_-]+$", value) or value in shipped:
                continue
            member = f"resources/{SETS_FOLDER}/{value}.toml"
            try:
                with zipfile.ZipFile(c.fmu) as z:
                    data = z.read(member) if member in z.namelist() else None
            except ZIP_READ_ERRORS as exc:
                P.append(f"ssd:Component {n!r}: its FMU's {member} cannot be read: {exc}")
                continue
            if data is None:
                continue  # not carried: validate names the unknown set
            dest = folder / f"{re.sub(r'[^A-Za-z0-9_-]', '_', n)}_{p}.toml"
            dest.write_bytes(data)
            parameters[n][p] = str(dest)


def _read_components(groups: list, ar: _Archive, folder: Path, where_sys: str, P: list) -> tuple:
    """``({name: component}, names seen)``: each ``ssd:Component`` whose FMU
    could be read, with its FMU unpacked into ``folder`` under a name of
    ours; the names of refused components are seen too (their connections
    are not reported again)."""
    from orchestrator.engine.fmuhost import read_variables

    folder.mkdir(parents=True, exist_ok=True)
    comps, unpacked, named = {}, {}, set()
    for els in groups:
        for el in _children(els, {f"{_SSD}Component": "an FMU"}, f"{where_sys}/ssd:Elements", P)[f"{_SSD}Component"]:
            name = el.get("name")
            where = f"ssd:Component {name!r}"
            if not name or "." in name:
                P.append(f"{where}: a component needs a name without '.' (records name 'instance.variable')")
                continue
            if name in comps or name in named:
                P.append(f"{where}: two components of this name; names must be unique")
                continue
            named.add(name)  # a component refused below is reported once, not again by its connections
            ctype = el.get("type", FMU_TYPE)
            if ctype != FMU_TYPE:
                P.append(f"{where}: type {ctype!r} is not supported; accepted: {FMU_TYPE!r} (an FMU)")
                continue
            if el.get("implementation", "any") not in ("any", "CoSimulation"):
                P.append(
                    f"{where}: implementation {el.get('implementation')!r} is not supported; accepted: "
                    "'CoSimulation' or 'any'"
                )
            _children(
                el,
                {f"{_SSD}Connectors": "its connectors", f"{_SSD}ParameterBindings": "its parameter values"},
                where,
                P,
            )
            src = el.get("source")
            if not src:
                P.append(f"{where}: no source (the FMU's path in the archive, e.g. resources/model.fmu)")
                continue
            member = ar.member(src, f"{where} source", P)
            if member is None:
                continue
            if member not in unpacked:
                stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(member).stem)[:60] or "fmu"
                unpacked[member] = ar.unpack(member, folder / f"{len(unpacked):02d}_{stem}.fmu", P)
            fmu = unpacked[member]
            if fmu is None:
                continue
            if not ar.add_fmu_content(fmu, where, P):
                unpacked[member] = None
                continue
            try:
                md, variables = read_variables(fmu)
            except Exception as exc:  # noqa: BLE001 - any unreadable FMU is one listed problem
                P.append(f"{where}: source {src!r} is not a readable FMI 2.0 FMU: {exc}")
                continue
            if md.coSimulation is None:
                P.append(f"{where}: source {src!r} has no co-simulation interface; this master runs co-simulation FMUs")
                continue
            comps[name] = SimpleNamespace(
                el=el, fmu=fmu, variables=variables, connectors={}, declared=set(), kind=builtin_kind(fmu)
            )
    return comps, named


def _read_connectors(name: str, c, units: dict, P: list) -> None:
    where = f"ssd:Component {name!r}"
    for group in c.el.findall(f"{_SSD}Connectors"):
        for con in _children(group, {f"{_SSD}Connector": "one FMU variable"}, where, P)[f"{_SSD}Connector"]:
            cname, kind = con.get("name"), con.get("kind")
            c.declared.add(cname)  # a connector refused below is reported once, not again by its connections
            w = f"{where} connector {cname!r}"
            var = c.variables.get(cname)
            if var is None:
                near = sorted(k for k, v in c.variables.items() if v.causality in ("input", "output"))
                P.append(
                    f"{w}: the FMU has no variable of this name (connector names are the FMU's variable names); "
                    f"its inputs and outputs: {', '.join(near)}"
                )
                continue
            if kind not in _KINDS:
                P.append(f"{w}: kind {kind!r} is not supported; accepted: {', '.join(_KINDS)}")
                continue
            if kind != var.causality:
                P.append(f"{w}: kind {kind!r}, but the FMU's variable has causality {var.causality!r}")
                continue
            types = [
                t for t in con if isinstance(t.tag, str) and t.tag.startswith(_SSC) and t.tag[len(_SSC) :] in _TYPES
            ]
            unit = None
            if types:
                t = types[0].tag[len(_SSC) :]
                want = "Integer" if var.type == "Enumeration" and t == "Integer" else var.type
                if t != want:
                    P.append(f"{w}: ssc:{t}, but the FMU's variable is a {var.type}")
                    continue
                unit = types[0].get("unit")
                if t == "Real" and unit and unit != (var.unit or ""):
                    a, b = _unit_spec(unit, [units], c.fmu), _unit_spec(var.unit or "1", [units], c.fmu)
                    if a is None or b is None or a != b:
                        P.append(
                            f"{w}: unit {unit!r}, but the FMU's variable is in {var.unit or 'no unit'!r}; a connector "
                            "is in its variable's unit (or one defined the same): conversions on connections are "
                            "not supported"
                        )
                        continue
                    unit = var.unit
            c.connectors[cname] = SimpleNamespace(kind=kind, unit=unit if unit is not None else var.unit)


def _read_bindings(name: str, c, ar: _Archive, units: dict, P: list) -> dict:
    """``{set name: {parameter: value}}`` of a component's parameter bindings."""
    where = f"ssd:Component {name!r}"
    sets: dict = {}
    for group in c.el.findall(f"{_SSD}ParameterBindings"):
        for b in _children(group, {f"{_SSD}ParameterBinding": "one parameter set"}, where, P)[
            f"{_SSD}ParameterBinding"
        ]:
            w = f"{where} ssd:ParameterBinding"
            btype = b.get("type", PARAMETER_SET_TYPE)
            if btype != PARAMETER_SET_TYPE:
                P.append(f"{w}: type {btype!r} is not supported; accepted: {PARAMETER_SET_TYPE!r} (an SSV file)")
                continue
            if b.get("sourceBase", "SSD") != "SSD":
                P.append(
                    f"{w}: sourceBase {b.get('sourceBase')!r} is not supported; accepted: 'SSD' (a source relative to "
                    "the archive's root)"
                )
                continue
            kids = _children(b, {f"{_SSD}ParameterValues": "an inline ssv:ParameterSet"}, w, P)
            inline = kids[f"{_SSD}ParameterValues"]
            src = b.get("source")
            if src and inline:
                P.append(f"{w}: both a source and inline ssd:ParameterValues; give one")
                continue
            if src:
                member = ar.member(src, f"{w} source", P)
                root = ar.xml(member, P) if member else None
                if root is None:
                    continue
                label = f"{w} source {src!r}"
                pset = _parameter_set(root, label, P)
            elif inline:
                roots = [e for e in inline[0] if isinstance(e.tag, str)]
                if len(roots) != 1:
                    P.append(f"{w}: ssd:ParameterValues must hold one ssv:ParameterSet")
                    continue
                label = w
                pset = _parameter_set(roots[0], w, P)
            else:
                continue
            set_name, values, set_units = pset
            prefix = b.get("prefix", "")
            got = sets.setdefault(set_name, {})
            for pname, vel in values:
                if prefix:
                    if not pname.startswith(prefix):
                        P.append(f"{label}: parameter {pname!r} does not start with the binding's prefix {prefix!r}")
                        continue
                    pname = pname[len(prefix) :]
                var = c.variables.get(pname)
                pw = f"{label} parameter {pname!r}"
                if var is None:
                    params = sorted(k for k, v in c.variables.items() if v.causality == "parameter")
                    P.append(f"{pw}: the FMU has no variable of this name; its parameters: {', '.join(params)}")
                    continue
                v = _value(vel, var, [set_units, units], c.fmu, pw, P)
                if v is not None:
                    got[pname] = v
    return sets


#: String parameters that name a file an FMU reads, with how a bare name is
#: looked up among the FMU's own files (its folder in resources/ and suffix)
ARCHIVE_FILE_PARAMETERS = {
    "profile_file": None,
    "parameter_set": ("params", ".toml"),
    "occupant_parameter_set": ("params", ".toml"),
}


def file_parameter_problems(name: str, values: dict, fmu) -> list:
    """An archive's values of file parameters (:data:`ARCHIVE_FILE_PARAMETERS`)
    for component ``name`` whose FMU is ``fmu``: each must name a file the
    FMU itself carries, ``resources/<value>`` (or, for a bare parameter-set
    name, ``resources/params/<value>.toml``). An absolute path, a URI, a
    ``..`` that leaves resources/ or a file the FMU does not carry would be
    read from the host (the FMU falls back to the working folder): refused
    here without opening it, so that an untrusted archive cannot make
    ``validate`` or ``run`` read a host file."""
    import zipfile

    P = []
    try:
        with zipfile.ZipFile(fmu) as z:
            members = set(z.namelist())
    except ZIP_READ_ERRORS:
        members = set()  # an unreadable FMU is reported on its own
    for pname, lookup in ARCHIVE_FILE_PARAMETERS.items():
        value = values.get(pname)
        if not isinstance(value, str) or not value.strip():
            continue
        v = value.strip()
        where = f"ssd:Component {name!r}: parameter {pname} = {value!r}"
        norm = posixpath.normpath(v.replace("\\", "/"))
        if v.startswith(("/", "\\", "~")) or re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", v) or "\0" in v:
            P.append(f"{where}: an absolute path or URI; a file parameter in an archive names a file its FMU carries")
            continue
        if norm == ".." or norm.startswith("../"):
            P.append(
                f"{where}: leaves the FMU's resources/ ('..'); a file parameter in an archive names a file its FMU carries"
            )
            continue
        candidates = [f"resources/{norm}"]
        if lookup is not None and "/" not in norm and not norm.endswith(lookup[1]):
            candidates.insert(0, f"resources/{lookup[0]}/{norm}{lookup[1]}")
        if not any(c in members for c in candidates):
            P.append(
                f"{where}: the FMU carries no such file ({' or '.join(candidates)}); a file parameter in an "
                "archive names a file its FMU carries, never one of the host"
            )
    return P


def _pick_sets(comps: dict, parameter_set, P: list) -> dict:
    """``{instance: {parameter: value}}``: each component's only set, or the
    one named ``parameter_set`` of a component that has several."""
    names = sorted({s for c in comps.values() for s in c.sets})
    if parameter_set is not None and parameter_set not in names:
        P.append(
            f"--parameter-set {parameter_set!r}: no component has a parameter set of this name; sets: "
            f"{', '.join(repr(n) for n in names) or 'none'}"
        )
        return {}
    out = {}
    for name, c in comps.items():
        if len(c.sets) <= 1:
            out[name] = next(iter(c.sets.values()), {})
        elif parameter_set in c.sets:
            out[name] = c.sets[parameter_set]
        else:
            listed = ", ".join(repr(s) for s in c.sets)
            P.append(
                f"ssd:Component {name!r} has parameter sets {listed}: choose one with --parameter-set NAME"
                + (f" (it has no set {parameter_set!r})" if parameter_set else "")
            )
    return out


def _read_connections(groups: list, comps: dict, named: set, P: list) -> list:
    """``[(start element, connector, end element, connector)]``; an end at a
    component or connector refused already (``named``, ``declared``) is not
    reported again."""
    out = []
    for g in groups:
        for con in _children(g, {f"{_SSD}Connection": "one connection"}, "ssd:Connections", P)[f"{_SSD}Connection"]:
            ends = [con.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector")]
            w = f"ssd:Connection {ends[0] or '(system)'}.{ends[1]} -> {ends[2] or '(system)'}.{ends[3]}"
            _children(con, {}, w, P)  # a transformation or another child is refused, naming it
            ok = True
            for el, cname, side in ((ends[0], ends[1], "start"), (ends[2], ends[3], "end")):
                if not el:
                    P.append(
                        f"{w}: no {side}Element: connections to the system's own connectors are not supported; "
                        "connect two components"
                    )
                    ok = False
                elif (
                    el in named
                    and el not in comps
                    or el in comps
                    and cname in comps[el].declared - set(comps[el].connectors)
                ):
                    ok = False
                elif el not in comps:
                    P.append(f"{w}: {side}Element {el!r} is not a component; components: {', '.join(comps)}")
                    ok = False
                elif cname not in comps[el].connectors:
                    declared = ", ".join(comps[el].connectors) or "none"
                    has = " (the FMU has such a variable: declare it in the component's ssd:Connectors)"
                    P.append(
                        f"{w}: {el!r} has no connector {cname!r}"
                        + (has if cname in comps[el].variables else "")
                        + f"; its connectors: {declared}"
                    )
                    ok = False
            if ok:
                out.append(tuple(ends))
    return out


def _default_experiment(els: list, stop, P: list) -> dict:
    """``{"start", "stop"}`` from ``ssd:DefaultExperiment`` (``stop`` overrides)."""
    el = els[0] if els else None
    out = {"start": 0.0}
    try:
        if el is not None:
            out["start"] = float(el.get("startTime", 0.0))
            if el.get("stopTime") is not None:
                out["stop"] = float(el.get("stopTime"))
    except ValueError:
        P.append(
            f"ssd:DefaultExperiment: startTime {el.get('startTime')!r} / stopTime {el.get('stopTime')!r} must be numbers of seconds"
        )
    if stop is not None:
        out["stop"] = stop
    if "stop" not in out:
        P.append("no stop time: the archive has no ssd:DefaultExperiment stopTime; give one, or --stop SECONDS")
    return out


def _osp_step(els: list, P: list) -> float | None:
    """The base step [s] of OSP's annotation of ``ssd:DefaultExperiment``
    (``<ssc:Annotation type="com.opensimulationplatform">`` with
    ``<osp:FixedStepAlgorithm baseStepSize=...>``, what libcosim reads), or ``None``."""
    for el in els:
        for ann in el.iter(f"{_SSC}Annotation"):
            if ann.get("type") != OSP_ANNOTATION:
                continue
            for algo in ann.iter(f"{{{OSP_NAMESPACE}}}FixedStepAlgorithm"):
                raw = algo.get("baseStepSize")
                try:
                    return float(raw)
                except (TypeError, ValueError):
                    P.append(
                        f"ssd:DefaultExperiment: osp:FixedStepAlgorithm baseStepSize = {raw!r} is not a number of "
                        "seconds"
                    )
    return None


def _connections(links: list, comps: dict, role_of: dict, saved, experiment: dict, points=None, parameters=None):
    """``"standard"`` when the connections are exactly the standard
    couplings of the roles (their timing then follows ``link_timing``) and
    the settings annotation does not list them, else the list, each
    connection's timing from the settings annotation or ``start``."""
    have = set(links)
    occ = [n for n, r in role_of.items() if r == "occupant"]
    veh = [n for n, r in role_of.items() if r == "vehicle"]
    if not isinstance(saved, list) and occ and len(veh) == 1:  # an explicit list exported stays one
        stand_in = SimpleNamespace(
            role=lambda r: [n for n, x in role_of.items() if x == r],
            link_timing=experiment.get("link_timing", "live"),
            fmus={  # what the standard couplings read of an entry (a seat's kind and preset among them)
                n: SimpleNamespace(
                    name=n,
                    role=role_of[n],
                    seat_point=(points or {}).get(n),
                    fmu=c.kind or str(c.fmu),
                    parameters=(parameters or {}).get(n, {}),
                )
                for n, c in comps.items()
            },
        )
        std = {
            (ln.src, ln.src_var, ln.dst, ln.dst_var)
            for ln in standard_links(stand_in, {n: c.variables for n, c in comps.items()})
        }
        if have == std:
            return "standard"
    timing, iterate = {}, {}
    if isinstance(saved, list):  # [from, to, timing] or [from, to, timing, iterate]
        timing = {(x[0], x[1]): x[2] for x in saved if isinstance(x, list) and len(x) in (3, 4)}
        iterate = {(x[0], x[1]): x[3] for x in saved if isinstance(x, list) and len(x) == 4}
    out = []
    for a, av, b, bv in links:
        key = (f"{a}.{av}", f"{b}.{bv}")
        entry = {"from": key[0], "to": key[1], "timing": timing.get(key, "start")}
        if key in iterate:  # else the default: iterated on a loop when coupling_iterations > 1
            entry["iterate"] = iterate[key]
        out.append(entry)
    return out


def _record(settings: dict, comps: dict, role_of: dict) -> list:
    """The settings' records, else every output connector and the default
    record's signals (:func:`orchestrator.apps.scenario.default_record`) the FMUs have."""
    saved = _table(settings, "outputs").get("record")
    if isinstance(saved, list):
        return saved
    out = [f"{n}.{k}" for n, c in comps.items() for k, con in c.connectors.items() if con.kind == "output"]
    entries = {n: FMUEntry(n, str(c.fmu), role_of[n], {}, c.kind) for n, c in comps.items()}
    for r in default_record(entries):
        inst, var = r.split(".", 1)
        v = comps[inst].variables.get(var)
        if v is not None and v.causality == "output" and r not in out:
            out.append(r)
    return out


@contextlib.contextmanager
def open_ssp(path, **options):
    """:func:`read_ssp` with the FMUs in a temporary folder removed on exit."""
    with tempfile.TemporaryDirectory(prefix="rc_ssp_") as tmp:
        yield read_ssp(path, tmp, **options)
