"""The FMU builder: every ridecomfort FMU, built, completed and checked.

    python build_fmus.py [NAME ...] [--out DIR] [--force]     (in a checkout)
    python -m orchestrator.fmubuild.builder [NAME ...] [--out DIR] [--force]

Each FMU script ``<kind>/<name>_fmu.py`` of the shipped FMU sources (the
checkout's ``fmus/``, installed as the package ``ridecomfort_fmus``) is built
with pythonfmu together with its project files: the physics core
``ridecomfort_core``, the shared FMI glue ``ridecomfort_fmi.py`` and the data
files it needs (the occupant carries the shipped parameter sets
``ridecomfort_analysis/data/params``). The model description pythonfmu 0.7 writes is
then completed from the script's ``PORTS``: a unit on every Real and the
``UnitDefinitions`` they use, ``min``/``max`` of bounded parameters, every
description, ``ModelStructure`` (``Outputs`` with their direct-feedthrough
dependencies and ``InitialUnknowns``), author, licence and a version stamped
with the core version, a hash of the core sources and the git commit; the FMU
folder's README goes into the FMU's ``documentation/``. The core, the glue
and the script are renamed inside the FMU to private module names
(:func:`bundle_modules`), pythonfmu's Python runtime too, so that FMUs in one
host process never share code, whichever pythonfmu built the others.
Each FMU is then validated with ``fmpy.validate_fmu`` and our own checks; the
command exits non-zero on any problem and prints its time.

Where FMUs go (:func:`default_out_dir`): the folder named by
``RIDECOMFORT_FMU_DIR``; else ``build/fmus/`` of a source checkout; else the
per-user cache (``$XDG_CACHE_HOME/ridecomfort/fmus``, by default
``~/.cache/ridecomfort/fmus``). Never into the installed package.

Library use (the orchestrator and the tests)::

    from orchestrator.fmubuild import builder
    paths = builder.build()              # {name: Path}, rebuilt only when stale
    path = builder.fmu_path("occupant")  # builds it if missing or stale

An FMU is stale when the hash of its sources (script, glue, core, data files,
this module, pythonfmu version) differs from the one stored in its
``resources/build_info.json``; an FMU of that name that ridecomfort did not
build (no such file) is stale too and is replaced.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import hashlib
import importlib
import importlib.metadata
import importlib.resources
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from orchestrator.engine import files
from orchestrator.engine.files import package_folder
from orchestrator.fmubuild import buildinfo, native_loader
from orchestrator.fmubuild.buildinfo import archive_member, hash_sources
from ridecomfort_analysis.atomic import refuse_shipped

__all__ = [
    "BuildError",
    "build",
    "core_hash",
    "core_stamp",
    "default_out_dir",
    "fmu_path",
    "is_stale",
    "main",
    "names",
    "read_build_info",
    "scripts",
    "source_checkout",
]


#: the FMU scripts and the FMI glue (``fmus/`` in a checkout)
FMU_SOURCES = package_folder("ridecomfort_fmus")
#: the physics core every FMU carries
CORE = package_folder("ridecomfort_core")
GLUE = FMU_SOURCES / "ridecomfort_fmi.py"
#: data folders of the analysis package each FMU carries as project files
DATA_FILES = {
    "occupant": (package_folder("ridecomfort_analysis") / "data" / "params",),
    "occupant_supports": (package_folder("ridecomfort_analysis") / "data" / "params",),
    # the seat computes the occupant's contact impedance from its parameter set
    "seat": (package_folder("ridecomfort_analysis") / "data" / "params",),
    # the evaluator reads the ISO 2631-1 axis factors and the Annex C comfort ranges
    "iso2631": (
        package_folder("ridecomfort_analysis") / "data" / "iso2631_1_axis_factors.csv",
        package_folder("ridecomfort_analysis") / "data" / "iso2631_1_annexC_comfort.csv",
    ),
}
ENV_OUT = files.ENV_OUT

LICENSE = "MIT"
#: file mode of a built FMU: readable by everyone, like any build artefact
FMU_MODE = 0o644
BUILD_INFO = "resources/build_info.json"


def source_checkout() -> Path | None:
    """The root of the source checkout these FMU sources are in (it has
    ``pyproject.toml`` and ``build_fmus.py`` beside ``fmus/``), or ``None``
    for an installed package."""
    return files.source_checkout_at(FMU_SOURCES.parent) if FMU_SOURCES.name == "fmus" else None


def default_out_dir() -> Path:
    """Where FMUs are built when no folder is named (see the module docstring)."""
    return files.build_folder(source_checkout())


#: FMI unit name -> SI base-unit exponents (and factor) for UnitDefinitions
UNITS = {
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "s": {"s": 1},
    "Hz": {"s": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "deg": {"rad": 1, "factor": math.pi / 180.0},
    "m3": {"m": 3},
    "1/m": {"m": -1},
    "h": {"s": 1, "factor": 3600.0},
    # vibration dose values: a fractional power of the second, which FMI's integer BaseUnit exponents cannot
    # state, so these units are declared by name only (no BaseUnit)
    "m/s1.75": None,
    "rad/s1.75": None,
}


class BuildError(RuntimeError):
    """An FMU could not be built or failed its checks; the message lists
    every problem."""


# --- discovery ------------------------------------------------------------------------


def scripts() -> dict:
    """``{name: script path}`` for every ``fmus/<kind>/<name>_fmu.py``."""
    out = {}
    for p in sorted(FMU_SOURCES.glob("*/*_fmu.py")):
        name = p.stem[: -len("_fmu")]
        if name in out:
            raise BuildError(f"two FMU scripts named {p.name}: {out[name]} and {p}; module names must be unique")
        out[name] = p
    return out


def names() -> list:
    return list(scripts())


def _check_names(selected):
    known = scripts()
    if selected is None:
        return list(known)
    selected = [selected] if isinstance(selected, str) else list(selected)
    unknown = [n for n in selected if n not in known]
    if unknown:
        raise ValueError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(known) or 'none'}")
    return selected


def project_files(name: str) -> list:
    return [CORE, GLUE, *DATA_FILES.get(name, ())]


# --- stamps -----------------------------------------------------------------------------


def _hash_paths(paths) -> str:
    return hash_sources(paths)


def source_hash(name: str) -> str:
    """Hash of everything that goes into FMU ``name`` (stale check)."""
    script = scripts()[name]
    pf = _installed_version("pythonfmu")
    docs = [p for p in [script.parent / "README.md"] if p.exists()]
    return hashlib.sha256(
        (_hash_paths([script, *project_files(name), *docs, *_builder_sources(), *_native_sources()]) + pf).encode()
    ).hexdigest()


@functools.cache
def _installed_version(distribution: str) -> str:
    """``importlib.metadata.version`` once per process (it searches every
    ``sys.path`` entry's metadata; a sweep's worker looks up an export per
    case): the version of the package this process imported."""
    return importlib.metadata.version(distribution)


def _builder_sources() -> list:
    """The modules that write an FMU's archive: this one, the native loader's
    installer and the archive members' modes (``buildinfo.archive_member``)."""
    from orchestrator.fmubuild import buildinfo

    return [Path(m.__file__).resolve() for m in (sys.modules[__name__], native_loader, buildinfo)]


def core_version() -> str:
    try:
        mod = importlib.import_module("ridecomfort_core")
        v = getattr(mod, "__version__", None)
    except ImportError:  # pragma: no cover
        v = None
    if v:
        return str(v)
    try:
        return importlib.metadata.version("ridecomfort")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        return "0+unknown"


def core_hash() -> str:
    """First 12 hex digits of the hash of the core's sources."""
    return _hash_paths([CORE])[:12]


def _native_sources() -> list:
    """The native loader's sources (:mod:`orchestrator.fmubuild.native_loader`): a
    change to them makes every FMU stale."""
    return list(native_loader.SOURCES)


def _git(*args):
    root = source_checkout()
    if root is None:  # an installed package: no commit to name
        return None
    try:
        r = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def git_stamp() -> str:
    """Short commit hash, with ``.dirty`` when FMU sources differ from it."""
    commit = _git("rev-parse", "--short=10", "HEAD")
    if not commit:
        return "nogit"
    root = source_checkout()
    paths = [CORE, FMU_SOURCES, Path(__file__).resolve()] + [p for v in DATA_FILES.values() for p in v]
    rels = [str(p.relative_to(root)) for p in paths]
    dirty = _git("status", "--porcelain", "--", *rels)
    return commit + (".dirty" if dirty else "")


def core_stamp() -> str:
    """The version string written into every FMU: ``<core version>+g<git>.core<hash>``.

    ``run`` compares the core hash of a scenario's FMUs with the core it
    uses itself and warns on a difference (``orchestrator.apps.run.build_warnings``;
    ``summary.json`` keeps the warnings)."""
    return f"{core_version()}+g{git_stamp()}.core{core_hash()}"


read_build_info = buildinfo.read_build_info


# --- private module names inside an FMU --------------------------------------------------


_IMPORT = re.compile(
    r"^(?P<indent>[ \t]*)(?P<kw>from|import)[ \t]+(?P<mod>ridecomfort_core|ridecomfort_fmi|pythonfmu)\b", re.MULTILINE
)
#: the plain names :func:`bundle_modules` replaces, in the order of its result
BUNDLED = ("ridecomfort_core", "ridecomfort_fmi", "script", "pythonfmu")


def bundle_modules(name: str) -> tuple:
    """``(core package, glue module, script module, pythonfmu package)``: the
    names the physics core, the FMI glue, the FMU script and pythonfmu's
    Python runtime carry inside FMU ``name``, unique to this FMU and to its
    sources (:data:`BUNDLED` lists the plain names).

    A host loads an FMU's Python code into its own interpreter, where a
    module name is loaded once per process. Under the plain names every FMU
    in a process would run whichever copy was imported first (from another
    FMU, another build, another pythonfmu version, or the host's own
    installation) and could need files from a folder the host has already
    deleted. Under private names each FMU runs the code it was built with.
    pythonfmu's binary imports only ``sys`` and the module named in
    ``resources/slavemodule.txt`` and finds the slave class by the name
    ``Fmi2Slave`` in its method resolution order, so its runtime package can
    move too: a pythonfmu 0.6 FMU in the same process then imports its own
    ``pythonfmu``, not ours (their ``setup_experiment`` differ)."""
    h = source_hash(name)[:10]
    return (
        f"ridecomfort_core_{name}_{h}",
        f"ridecomfort_fmi_{name}_{h}",
        f"{scripts()[name].stem}_{h}",
        f"pythonfmu_{name}_{h}",
    )


def rewrite_imports(text: str, modules: tuple, where: str, problems: list) -> str:
    """Point the imports of ``ridecomfort_core``, ``ridecomfort_fmi`` and
    ``pythonfmu`` in one bundled file at the private names ``modules`` (of
    :func:`bundle_modules`); a form that cannot be rewritten safely (a bare
    ``import x`` binds the name the code then uses) is a problem."""
    core_pkg, glue_mod, _, pf_pkg = modules
    private = {"ridecomfort_core": core_pkg, "ridecomfort_fmi": glue_mod, "pythonfmu": pf_pkg}

    def sub(m):
        return f"{m.group('indent')}{m.group('kw')} {private[m.group('mod')]}"

    for m in _IMPORT.finditer(text):
        if m.group("kw") == "import":
            line = text[m.start() : text.find("\n", m.start())]
            if " as " not in line:
                problems.append(f"{where}: {line.strip()!r}: use 'from ... import' or 'import ... as' in FMU code")
    return _IMPORT.sub(sub, text)


def _bundle_member(filename: str, data: bytes, modules: tuple, problems: list):
    """``(new name, new data)`` of one file of pythonfmu's FMU, or ``None``
    for a file that stays as it is."""
    core_pkg, glue_mod, script_mod, pf_pkg = modules
    old_core, old_pf = "resources/ridecomfort_core/", "resources/pythonfmu/"
    if filename.startswith(old_core):  # relative imports inside the package: only the folder moves
        return f"resources/{core_pkg}/" + filename[len(old_core) :], data
    if filename.startswith(old_pf):  # pythonfmu's own: relative imports, and absolute ones in its tools
        if filename.endswith(".py"):
            data = rewrite_imports(data.decode("utf-8"), modules, filename, problems).encode("utf-8")
        return f"resources/{pf_pkg}/" + filename[len(old_pf) :], data
    if filename == "resources/slavemodule.txt":  # the module pythonfmu's binary imports
        return filename, script_mod.encode()
    if filename.startswith("resources/") and filename.count("/") == 1 and filename.endswith(".py"):
        text = rewrite_imports(data.decode("utf-8"), modules, filename, problems).encode("utf-8")
        if filename == "resources/ridecomfort_fmi.py":
            return f"resources/{glue_mod}.py", text
        return f"resources/{script_mod}.py", text
    return None


# --- building ------------------------------------------------------------------------------


def _lock(out_dir: Path):
    """Serialise builds into one folder (parallel test sessions)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return files.cache_lock(out_dir / ".build.lock")


def _load_script(name: str):
    """Import an FMU script under its own module name (to read PORTS and the
    class); fmus/ goes on sys.path for the shared glue."""
    script = scripts()[name]
    for p in (str(FMU_SOURCES), str(script.parent)):
        if p not in sys.path:
            sys.path.insert(0, p)
    for mod in (script.stem, GLUE.stem):
        sys.modules.pop(mod, None)  # never a stale copy from an earlier build in this process
    return importlib.import_module(script.stem)


def script_engine(name: str, settings: dict):
    """The FMU script's engine for ``settings`` (the pythonfmu FMU's own
    class), with the warnings it gave."""
    module = _load_script(name)
    classes = [
        c
        for c in vars(module).values()
        if isinstance(c, type) and c.__module__ == module.__name__ and getattr(c, "ENGINE", None) is not None
    ]
    if len(classes) != 1:
        raise BuildError(f"FMU script {name}: expected one FMU class with an ENGINE, found {len(classes)}")
    warnings = []
    with tempfile.TemporaryDirectory(prefix=f"rc_sa_res_{name}_") as res:
        for item in DATA_FILES.get(name, ()):  # the resources the pythonfmu FMU carries
            if Path(item).is_dir():
                shutil.copytree(item, Path(res) / Path(item).name)
            else:
                shutil.copy2(item, Path(res) / Path(item).name)
        try:
            engine = classes[0].ENGINE(dict(settings), res, warnings.append)
        except (ValueError, OSError) as exc:
            raise BuildError(f"{name}: the model cannot be built for these parameter values: {exc}") from None
    return engine, warnings


def _pythonfmu_build(name: str, dest: Path) -> Path:
    from pythonfmu import FmuBuilder

    script = scripts()[name]
    module = _load_script(name)
    with contextlib.redirect_stdout(io.StringIO()):
        path = FmuBuilder.build_FMU(
            script,
            dest=dest,
            project_files=[str(p) for p in project_files(name)],
            # the glue implements fmi2Get/SetFMUstate and their serialisation (ridecomfort_fmi.SlaveAdapter)
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        )
    return Path(path), module


def _fmt(v: float) -> str:
    return repr(float(v))


def postprocess(xml_bytes: bytes, ports, version: str, problems: list) -> bytes:
    """Complete pythonfmu's model description from ``ports`` (see module
    docstring); problems found are appended to ``problems``."""
    root = ET.fromstring(xml_bytes)
    by_name = {p.name: p for p in ports}
    root.set("author", root.get("author") or "ridecomfort contributors")
    root.set("version", version)
    root.set("license", LICENSE)
    if not root.get("description"):
        problems.append("the FMU class has no description")

    mv = root.find("ModelVariables")
    svs = list(mv.findall("ScalarVariable"))
    names_xml = [sv.get("name") for sv in svs]
    if names_xml != [p.name for p in ports]:
        problems.append(f"ModelVariables {names_xml} do not match PORTS {[p.name for p in ports]}")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    used_units = []
    for sv in svs:
        p = by_name.get(sv.get("name"))
        if p is None:
            continue
        if p.description:
            sv.set("description", p.description)
        else:
            problems.append(f"variable {p.name} has no description")
        typ = sv.find(p.type)
        if typ is None:
            problems.append(f"variable {p.name}: expected a <{p.type}> element")
            continue
        if p.type == "Real":
            if not p.unit:
                problems.append(f"Real variable {p.name} has no unit")
            elif p.unit not in UNITS:
                problems.append(
                    f"variable {p.name}: unit {p.unit!r} is not in orchestrator.fmubuild.builder.UNITS ({', '.join(UNITS)})"
                )
            else:
                typ.set("unit", p.unit)
                if p.unit not in used_units:
                    used_units.append(p.unit)
        if p.type in ("Real", "Integer"):
            fmt = _fmt if p.type == "Real" else (lambda v: str(int(v)))
            if p.minimum is not None:
                typ.set("min", fmt(p.minimum))
            if p.maximum is not None:
                typ.set("max", fmt(p.maximum))
        if p.causality == "output" and typ.get("start") is not None:
            problems.append(f"output {p.name} must not have a start value")

    # UnitDefinitions after CoSimulation (FMI 2.0 schema order)
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if used_units:
        ud = ET.Element("UnitDefinitions")
        for u in sorted(used_units):
            el = ET.SubElement(ud, "Unit", name=u)
            if UNITS[u] is None:
                continue
            spec = dict(UNITS[u])
            factor = spec.pop("factor", None)
            attrs = {k: str(v) for k, v in spec.items()}
            if factor is not None:
                attrs["factor"] = repr(factor)
            ET.SubElement(el, "BaseUnit", attrs)
        pos = list(root).index(root.find("CoSimulation")) + 1
        root.insert(pos, ud)

    if root.find("DefaultExperiment") is None:
        problems.append("no DefaultExperiment: set default_experiment on the FMU class")

    # ModelStructure
    ms = root.find("ModelStructure")
    if ms is not None:
        root.remove(ms)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [p for p in ports if p.causality == "output"]
    if outputs:
        node = ET.SubElement(ms, "Outputs")
        for p in outputs:
            attrs = {"index": str(index[p.name])}
            if p.depends is not None:
                bad = [d for d in p.depends if d not in by_name or by_name[d].causality != "input"]
                if bad:
                    problems.append(f"output {p.name} depends on {bad}, which are not inputs")
                attrs["dependencies"] = " ".join(str(index[d]) for d in p.depends if d in index)
            ET.SubElement(node, "Unknown", attrs)
        node = ET.SubElement(ms, "InitialUnknowns")
        for p in outputs:  # initial="calculated": depend on all knowns (attribute omitted)
            ET.SubElement(node, "Unknown", {"index": str(index[p.name])})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def check_fmu(path) -> list:
    """The compliance suite's model-description checks (FMPy's validation, a
    defined unit on every Real, descriptions, DefaultExperiment) plus what a
    build must add: the binaries and the core stamp. A list of problems,
    empty if none."""
    from fmpy import read_model_description

    from orchestrator.fmubuild.compliance import check_model_description

    problems = check_model_description(path)
    try:
        md = read_model_description(str(path))
    except Exception:  # noqa: BLE001 - already reported by check_model_description
        return problems
    ident = md.coSimulation.modelIdentifier if md.coSimulation is not None else "?"
    with zipfile.ZipFile(path) as zf:
        if f"binaries/linux64/{ident}.so" not in zf.namelist():
            problems.append(f"binaries/linux64/{ident}.so is missing (pythonfmu without its binaries?)")
    if not (md.version and "+g" in md.version and ".core" in md.version):
        problems.append(f"version {md.version!r} does not carry the core stamp")
    return problems


def _html_page(title: str, markdown: str) -> str:
    from html import escape

    return (
        f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{escape(title)}</title></head>\n'
        f'<body><pre style="white-space: pre-wrap">{escape(markdown)}</pre></body></html>\n'
    )


def bytecode_members(sources: dict) -> dict:
    """``{archive name: bytes}`` of the ``__pycache__`` entries of Python
    sources ``{archive name: source bytes}``, compiled by this interpreter
    as *checked-hash* pycs (PEP 552): valid whatever time stamps unpacking
    gives the sources, checked against each source's hash at import, and
    ignored by another Python version (another cache tag), which compiles
    the sources as before. An FMU is unpacked into a new folder for every
    instance of a run and every sweep worker, so without them each import
    compiled every module of the FMU again (about 0.1 s of CPU per FMU). An
    interpreter without bytecode caching (no cache tag): none."""
    import py_compile

    tag = sys.implementation.cache_tag
    if not tag:  # pragma: no cover - every CPython has one
        return {}
    out = {}
    with tempfile.TemporaryDirectory(prefix="rc_pyc_") as tmp:
        for arcname, data in sources.items():
            folder, _, filename = arcname.rpartition("/")
            source = Path(tmp) / "src" / arcname
            source.parent.mkdir(parents=True, exist_ok=True)
            source.write_bytes(data)
            member = f"{folder}/__pycache__/{filename[:-3]}.{tag}.pyc"
            cfile = Path(tmp) / "pyc" / member
            py_compile.compile(
                str(source),
                cfile=str(cfile),
                dfile=arcname,
                doraise=True,
                invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH,
            )
            out[member] = cfile.read_bytes()
    return out


def build_one(name: str, out_dir: Path) -> Path:
    """Build, post-process and check one FMU; write it atomically."""
    version = core_stamp()
    with tempfile.TemporaryDirectory(prefix=f"rc_build_{name}_") as tmp:
        tmp = Path(tmp)
        raw, module = _pythonfmu_build(name, tmp / f"{name}.fmu")
        ports = module.PORTS
        problems = []
        with zipfile.ZipFile(raw) as zin:
            xml = postprocess(zin.read("modelDescription.xml"), ports, version, problems)
            info = {
                "name": name,
                "model_identifier": ET.fromstring(xml).find("CoSimulation").get("modelIdentifier"),
                "version": version,
                "core_version": core_version(),
                "core_hash": core_hash(),
                "git": git_stamp(),
                "source_hash": source_hash(name),
                "pythonfmu": importlib.metadata.version("pythonfmu"),
                # String parameters' valid values (FMI 2.0 cannot declare them; `validate` reads them here)
                "string_choices": {p.name: list(p.choices) for p in ports if p.choices},
                "built_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            }
            modules = bundle_modules(name)
            info["python_modules"] = dict(zip(BUNDLED, modules))
            staged = tmp / f"{name}.staged.fmu"
            python = {}  # the Python modules as written: their bytecode goes in too
            with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as zout:
                for item in zin.infolist():
                    if item.filename in ("modelDescription.xml", BUILD_INFO):
                        continue
                    data = zin.read(item.filename)
                    arcname, data = _bundle_member(item.filename, data, modules, problems) or (item.filename, data)
                    # deflated, binaries too (pythonfmu stores them), and readable by all (pythonfmu stores some
                    # members 0600, slavemodule.txt among them)
                    zout.writestr(archive_member(arcname, item.date_time), data)
                    if arcname.startswith("resources/") and arcname.endswith(".py"):
                        python[arcname] = data
                for arcname, data in bytecode_members(python).items():
                    zout.writestr(archive_member(arcname), data)
                zout.writestr(archive_member("modelDescription.xml"), xml)
                zout.writestr(archive_member(BUILD_INFO), json.dumps(info, indent=2) + "\n")
                readme = scripts()[name].parent / "README.md"
                if readme.exists():  # the FMU's documentation folder (FMI 2.0: documentation/index.html)
                    text = readme.read_text(encoding="utf-8")
                    zout.writestr(archive_member("documentation/README.md"), text)
                    zout.writestr(archive_member("documentation/index.html"), _html_page(f"{name} FMU", text))
        native_loader.install_into(staged, info["model_identifier"])  # native FMI hosts: docs/native_hosts.md
        problems += check_fmu(staged)
        if problems:
            raise BuildError(f"FMU {name!r} failed its checks:\n  " + "\n  ".join(problems))
        out_dir.mkdir(parents=True, exist_ok=True)
        final = out_dir / f"{name}.fmu"
        fd, tmp_final = tempfile.mkstemp(dir=out_dir, prefix=f".{name}.", suffix=".fmu.tmp")
        os.close(fd)
        Path(tmp_final).write_bytes(staged.read_bytes())
        os.chmod(tmp_final, FMU_MODE)  # mkstemp makes it private (0600); an FMU is an artefact to share
        os.replace(tmp_final, final)
    return final


def is_stale(name: str, out_dir=None) -> bool:
    path = Path(out_dir or default_out_dir()) / f"{name}.fmu"
    if not path.exists():
        return True
    return read_build_info(path).get("source_hash") != source_hash(name)


def _build_here(names, out_dir: Path, force: bool, verbose: bool) -> dict:
    """Build in this process (the command line); takes the folder lock."""
    result = {}
    errors = []
    with _lock(out_dir):
        for name in names:
            path = out_dir / f"{name}.fmu"
            if force or is_stale(name, out_dir):
                t0 = time.perf_counter()
                try:
                    path = build_one(name, out_dir)
                except BuildError as exc:
                    errors.append(str(exc))
                    continue
                if verbose:
                    print(f"built {path} in {time.perf_counter() - t0:.2f} s")
            elif verbose:
                print(f"up to date: {path}")
            result[name] = path
    if errors:
        raise BuildError("\n".join(errors))
    return result


def writable_fmu_folder(folder, what: str) -> Path:
    """``folder`` created if needed and checked writable before anything is
    built or exported into it (:func:`ridecomfort_analysis.outputs.writable_folder`);
    the :class:`~ridecomfort_analysis.outputs.OutputFolderError` says ``what`` must be
    made there and names ``$RIDECOMFORT_FMU_DIR`` when that chose the folder
    (a read-only or immutable one gave a traceback)."""
    from ridecomfort_analysis.outputs import writable_folder

    folder = Path(folder)
    env = os.environ.get(ENV_OUT, "").strip()
    named = bool(env) and folder.resolve().is_relative_to(default_out_dir())
    return writable_folder(folder, f"FMU folder ({f'${ENV_OUT}, ' if named else ''}where {what})")


def build(names=None, out_dir=None, force: bool = False, verbose: bool = False) -> dict:
    """Build the FMUs ``names`` (default: all) into ``out_dir`` when missing,
    stale or ``force``; returns ``{name: Path}``. Raises :class:`BuildError`
    (every problem listed) if one fails its checks.

    The building itself runs in a child process (``python -m
    orchestrator.fmubuild.builder``, importing this same package): pythonfmu imports
    the FMU scripts and the caller's process may hold the copy of pythonfmu
    embedded in an FMU, which cannot build."""
    selected = _check_names(names)
    out_dir = Path(out_dir or default_out_dir())
    if not out_dir.is_absolute():
        out_dir = Path.cwd() / out_dir
    refuse_shipped(out_dir, f"FMU folder (--out or ${ENV_OUT})")  # never into the package's own folders
    todo = [n for n in selected if force or is_stale(n, out_dir)]
    if todo:  # FMUs up to date in a folder that cannot be written are used as they are
        writable_fmu_folder(out_dir, f"{', '.join(todo)} must be built")
        cmd = [sys.executable, "-m", "orchestrator.fmubuild.builder", "--out", str(out_dir), *todo]
        if force:
            cmd.append("--force")
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parent.parent)  # the folder this orchestrator package is imported from
        env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=out_dir, env=env, check=False)
        if verbose and r.stdout:
            print(r.stdout, end="")
        if r.returncode != 0:
            raise BuildError((r.stderr or r.stdout).strip() or f"the FMU builder exited with {r.returncode}")
    return {n: out_dir / f"{n}.fmu" for n in selected}


def fmu_path(name: str, out_dir=None, ensure: bool = True) -> Path:
    """Path of FMU ``name``; with ``ensure`` it is (re)built first if missing
    or stale."""
    _check_names([name])
    if ensure:
        return build([name], out_dir)[name]
    return Path(out_dir or default_out_dir()) / f"{name}.fmu"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help=f"FMUs to build (default: all of {', '.join(names())})")
    ap.add_argument(
        "--out",
        default=None,
        help=f"output folder (default: ${ENV_OUT}, else build/fmus/ of a checkout, else the user cache; now "
        f"{default_out_dir()})",
    )
    ap.add_argument("--force", action="store_true", help="rebuild even if up to date")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        out_dir = Path(args.out) if args.out else default_out_dir()
        out_dir = out_dir if out_dir.is_absolute() else Path.cwd() / out_dir
        refuse_shipped(out_dir, f"FMU folder (--out or ${ENV_OUT})")
        paths = _build_here(_check_names(args.names or None), out_dir, args.force, verbose=True)
    except (BuildError, ValueError, OSError) as exc:  # an unwritable folder too: one line, no traceback
        print(f"error: {exc}", file=sys.stderr)
        print(f"FMU build: FAILED after {time.perf_counter() - t0:.2f} s", file=sys.stderr)
        return 1
    print(f"FMU build: {len(paths)} FMU(s) OK in {time.perf_counter() - t0:.2f} s ({core_stamp()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
