"""The native loader: pythonfmu FMUs that load in native (non-Python) FMI hosts.

A pythonfmu 0.7 binary runs the FMU's Python code in the host process's
interpreter and does not link libpython, so a host without Python of its own
(the Ecos CLI, a C master) cannot load it unless libpython was preloaded.
The loader (``fmus/native/fmi2_python_loader.c``, libc and libdl only) is
installed under the FMU's binary name ``binaries/linux64/<id>.so`` and
pythonfmu's binary beside it as ``<id>_pythonfmu.so``; it forwards every FMI
call and

* in a process with no Python, loads a shared libpython (``RIDECOMFORT_LIBPYTHON``,
  else the building interpreter's, recorded in ``resources/python_hint.txt``,
  else well-known sonames) and sets the home (the building interpreter's, never
  the ``python3`` on PATH) and the Python path (``RIDECOMFORT_PYTHONPATH``, else
  the building interpreter's site-packages) for the interpreter's start;
* decodes the resource location fully (pythonfmu decodes only ``%20``);
* returns ``fmi2Error`` for calls the FMI glue refused (the status channel of
  ``fmus/ridecomfort_fmi.py``) from the first ``fmi2DoStep`` on, which
  pythonfmu cannot; a failed read gives NaN;
* reports every failure through the host's logger (a failure to start on
  stderr too) instead of crashing.

``docs/native_hosts.md`` has the details. Entry points: :func:`compile_loader`,
:func:`python_hint`, :func:`install_into` (what ``orchestrator.fmubuild.builder.build_one``
calls) and :func:`remove_from` (the FMU as pythonfmu made it, for
comparisons).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from pathlib import Path

from orchestrator.engine.files import COMPILERS, find_compiler, package_folder
from orchestrator.fmubuild.buildinfo import archive_member

#: the loader's C source, shipped with the FMU sources (``fmus/native/`` in a checkout)
SOURCE = package_folder("ridecomfort_fmus") / "native" / "fmi2_python_loader.c"
#: what the FMU build stamp (:func:`orchestrator.fmubuild.builder.source_hash`) must cover for the loader
SOURCES = (SOURCE, Path(__file__).resolve())

HINT_FILE = "resources/python_hint.txt"
REAL_SUFFIX = "_pythonfmu"
BUILD_INFO = "resources/build_info.json"
CFLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wl,-Bsymbolic")


class CompilerNotFoundError(RuntimeError):
    """No C compiler to build the loader with."""


class LoaderBuildError(RuntimeError):
    """The compiler failed on the loader."""


def compile_loader(dest_so: Path, source: Path = SOURCE, compiler: str | None = None) -> Path:
    """Compile the loader into ``dest_so`` (a shared library; needs only libc
    and libdl at run time).

    Raises :class:`CompilerNotFoundError` naming the compilers looked for when
    there is none; the builder then ships the FMU without the loader and
    warns (Python hosts such as FMPy and libcosimpy still run it; native ones
    need libpython preloaded). Raises :class:`LoaderBuildError` with the
    compiler's output if compiling fails."""
    cc = compiler or find_compiler()
    if not cc:
        raise CompilerNotFoundError(
            "no C compiler for the native loader: set CC or install one of "
            f"{', '.join(COMPILERS)} (Debian: apt-get install gcc)"
        )
    dest_so = Path(dest_so)
    dest_so.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, *CFLAGS, "-o", str(dest_so), str(source), "-ldl"]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    except OSError as exc:
        raise CompilerNotFoundError(f"the C compiler {cc!r} cannot be run: {exc}") from exc
    if r.returncode != 0 or not dest_so.is_file():
        raise LoaderBuildError(f"{' '.join(cmd)} failed (exit {r.returncode}):\n{r.stderr.strip()}")
    return dest_so


@functools.lru_cache(maxsize=4)
def _compiled(source_digest: str, source: str) -> bytes:
    """The loader compiled once per process and source."""
    with tempfile.TemporaryDirectory(prefix="rc_loader_") as tmp:
        return compile_loader(Path(tmp) / "loader.so", Path(source)).read_bytes()


def loader_binary(source: Path = SOURCE) -> bytes:
    """The compiled loader's bytes (cached per process); raises as
    :func:`compile_loader`."""
    source = Path(source)
    return _compiled(hashlib.sha256(source.read_bytes()).hexdigest(), str(source))


def python_hint() -> dict:
    """What the loader needs to start this (the building) interpreter in a
    native host: ``libpython`` (path of the shared libpython, ``""`` for a
    statically linked Python), ``version`` (``"3.11"``), ``home`` and
    ``exec_home`` (``sys.base_prefix`` and ``sys.base_exec_prefix``: the
    interpreter's home, which the loader gives it for its start instead of
    the one it would find from the ``python3`` on PATH), ``pythonpath`` (its
    site-packages folders, where numpy is) and ``executable``."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    lib = ""
    for key in ("INSTSONAME", "LDLIBRARY"):
        name = sysconfig.get_config_var(key) or ""
        if ".so" in name and (Path(libdir) / name).is_file():
            lib = str(Path(libdir) / name)
            break
    paths = sysconfig.get_paths()
    return {
        "libpython": lib,
        "version": f"{sys.version_info.major}.{sys.version_info.minor}",
        "home": sys.base_prefix,
        "exec_home": sys.base_exec_prefix,
        "pythonpath": list(dict.fromkeys([paths["purelib"], paths["platlib"]])),
        "executable": sys.executable,
    }


def hint_text(hint: dict) -> str:
    """``resources/python_hint.txt``: one ``key=value`` a line."""
    lines = [
        "# written at build time by orchestrator/fmubuild/native_loader.py; read by the FMU's native loader",
        f"libpython={hint['libpython']}",
        f"version={hint['version']}",
        f"home={hint.get('home', '')}",
        f"exec_home={hint.get('exec_home', '')}",
        f"pythonpath={os.pathsep.join(hint['pythonpath'])}",
        f"executable={hint['executable']}",
    ]
    return "\n".join(lines) + "\n"


def install_into(fmu, model_identifier: str, hint: dict | None = None) -> dict:
    """Put the loader into the FMU file ``fmu`` (rewritten in place):
    pythonfmu's ``binaries/linux64/<id>.so`` becomes ``<id>_pythonfmu.so``,
    the compiled loader takes its name, ``resources/python_hint.txt`` gets
    :func:`python_hint` and ``resources/build_info.json`` (if present) a
    ``native_loader`` entry. Returns that entry: ``{"installed": bool, ...}``.

    Without a C compiler (or if compiling fails) the FMU stays as pythonfmu
    made it and a warning says so: Python hosts still run it, native hosts
    need libpython preloaded (``docs/native_hosts.md``)."""
    fmu = Path(fmu)
    binary = f"binaries/linux64/{model_identifier}.so"
    real = f"binaries/linux64/{model_identifier}{REAL_SUFFIX}.so"
    try:
        loader = loader_binary()
    except (CompilerNotFoundError, LoaderBuildError) as exc:
        entry = {"installed": False, "reason": str(exc)}
        warnings.warn(
            f"{fmu.name}: built without the native loader ({exc}); Python hosts run it as it is, native FMI "
            "hosts need libpython preloaded (docs/native_hosts.md)",
            stacklevel=2,
        )
        _rewrite(fmu, lambda name, data: (name, data), {}, entry)
        return entry
    hint = python_hint() if hint is None else hint
    entry = {
        "installed": True,
        "binary": binary,
        "pythonfmu_binary": real,
        "libpython": hint["libpython"],
        "python": hint["version"],
    }

    def rename(name, data):
        return (real, data) if name == binary else (name, data)

    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
    if binary not in names:
        raise ValueError(f"{fmu}: no {binary} to put the loader in front of")
    if real in names:
        raise ValueError(f"{fmu}: already has {real} (the loader is installed)")
    _rewrite(fmu, rename, {binary: loader, HINT_FILE: hint_text(hint).encode()}, entry)
    return entry


def _rewrite(fmu: Path, rename, extra: dict, entry: dict):
    """Copy ``fmu`` member by member through ``rename(name, data)``, add
    ``extra`` ({name: bytes}) and record ``entry`` in build_info.json."""
    fd, tmp = tempfile.mkstemp(dir=fmu.parent, prefix=f".{fmu.stem}.", suffix=".fmu.tmp")
    os.close(fd)
    try:
        with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = zin.read(item.filename)
                if item.filename == BUILD_INFO:
                    info = json.loads(data)
                    info["native_loader"] = entry
                    data = (json.dumps(info, indent=2) + "\n").encode()
                name, data = rename(item.filename, data)
                zout.writestr(archive_member(name, item.date_time), data)
            for name, data in extra.items():
                zout.writestr(archive_member(name, (2020, 1, 1, 0, 0, 0)), data)
        os.chmod(tmp, os.stat(fmu).st_mode & 0o777)  # mkstemp makes it 0600: the FMU keeps its own mode
        os.replace(tmp, fmu)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def remove_from(fmu, dest) -> Path:
    """A copy of the FMU ``fmu`` at ``dest`` without the loader: pythonfmu's
    binary under its own name again, no hint (for comparisons, e.g.
    ``benchmarks/bench_fmu_step.py``)."""
    fmu, dest = Path(fmu), Path(dest)
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        names = zin.namelist()
        reals = [n for n in names if n.startswith("binaries/linux64/") and n.endswith(f"{REAL_SUFFIX}.so")]
        if not reals:
            raise ValueError(f"{fmu}: has no native loader")
        loaders = {r[: -len(f"{REAL_SUFFIX}.so")] + ".so" for r in reals}
        for item in zin.infolist():
            if item.filename in loaders or item.filename == HINT_FILE:
                continue
            name = item.filename
            if name in reals:
                name = name[: -len(f"{REAL_SUFFIX}.so")] + ".so"
            zout.writestr(archive_member(name, item.date_time), zin.read(item.filename))
    return dest
