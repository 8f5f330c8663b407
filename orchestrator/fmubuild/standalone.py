"""Standalone FMUs: the linear models and the road as self-contained C FMUs
that need no Python at run time.

    python build_fmus.py --standalone [NAME ...] [--scenario SCENARIO] [--set NAME.PARAMETER=VALUE ...]
    python -m orchestrator run SCENARIO --standalone

For the parameter values given (the FMU's own start values overlaid with the
scenario's or ``--set`` values) the physics core assembles the model exactly
as the pythonfmu FMU would: the FMU script's own engine is built (a
:class:`ridecomfort_fmi.LinearEngine` with its state space, output rows and
:class:`ridecomfort_core.stepping.InputExtension`, or the road's
:class:`ridecomfort_core.road.RoadInput`). This module writes those numbers
as C (``rc_model.h``, ``rc_model.c``) beside a generic runtime
(``fmus/standalone/rc_runtime.c``, no physics: Van Loan matrix exponential
per step size, the step and end-of-step maps, the road evaluation), compiles
a Linux binary with the system C compiler (``binaries/linux64``; glibc
2.17 or newer) and, where MinGW-w64 is installed, a Windows DLL
(``binaries/win64``), and packs an FMI 2.0 co-simulation FMU that carries
its ``sources/`` (``fmpy compile`` builds it for another platform).

The input extension's maps :meth:`InputExtension.maps` depend on the
previous step ``h_prev``; Hermite polynomials scale so that every entry of
``W_j(h_prev)`` is its value at ``h_prev = 1`` times an integer power of
``h_prev``. The generator writes the maps at ``h_prev = 1``, the Taylor maps
(no history) and those powers, and checks the scaling against the core at
other ``h_prev`` (and the end-of-step map ``E`` against the core's) before it
writes anything; the runtime only multiplies. A vehicle with unilateral tyres
(:class:`ridecomfort_core.tyre.UnilateralTyreStepper`) also gets its
regimes' matrices and the tyre loads' rows (:func:`tyre_model`): the runtime
steps it with event location as the core does.

The model description is the pythonfmu FMU's (names, value references,
units, descriptions, model structure), with every parameter declared a
local constant (``causality="local" variability="constant"``) whose start is
the exported value, ``needsExecutionTool="false"`` and the C sources listed.
Fixed at export: the FMU accepts its exported value (a no-op) and refuses
any other with ``fmi2Error`` and a message saying how to export it for that
value; after any error every Real output reads NaN.

Where FMUs go: ``build_fmus.py --standalone`` writes
``<FMU folder>/standalone/<name>.fmu``; :func:`fmu_path` (``run
--standalone``) keeps one FMU per model and parameter values under
``<FMU folder>/standalone/cache/<name>-<key>.fmu``, where the key hashes the
FMU's sources, this generator, the runtime, the values and the content of
any file a value names (a parameter set, a road profile).

What is compiled once: ``rc_model.h`` holds only the model's structure
(sizes, flags, names: the same for every export of one FMU, whatever its
values) and ``rc_model.c`` the values (matrices, the road's settings, the
GUID, the table's size and hash). The runtime compiled against a header is
kept in ``<FMU folder>/standalone/objects/`` (:func:`runtime_object_key`:
every file it reads, the flags, the platform and the compiler), so an
export for new values (a road seed, an occupant of an ensemble) compiles
``rc_model.c`` and links (about 0.1 s, not 0.6 s).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import functools
import hashlib
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from orchestrator.engine.files import (
    cache_lock,
    cached_entry_ok,
    make_private_folder,
    package_folder,
    record_digest,
    sha256_file,
    sha256_tree,
)
from orchestrator.engine.native_loop import STANDALONE_GENERATION_TOOL
from orchestrator.fmubuild import builder, native_loader
from orchestrator.fmubuild.builder import BuildError
from orchestrator.fmubuild.buildinfo import archive_member, hash_sources
from ridecomfort_analysis.atomic import refuse_shipped

__all__ = [
    "GENERATION_TOOL",
    "build",
    "export",
    "export_key",
    "fmu_path",
    "is_standalone",
    "main",
    "model_settings",
]

#: the generic runtime, shipped with the FMU sources (``fmus/standalone/`` in a checkout)
RUNTIME_DIR = package_folder("ridecomfort_fmus") / "standalone"
RUNTIME_FILES = ("rc_runtime.c", "rc_runtime.h", "rc_evaluator.h")
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
GENERATION_TOOL = STANDALONE_GENERATION_TOOL
#: RC_GLIBC_2_17: bind libm calls to symbol versions glibc 2.17 has (rc_runtime.c, "portable Linux binaries")
CFLAGS = ("-shared", "-fPIC", "-O3", "-ffp-contract=off", "-fvisibility=hidden", "-Wl,-Bsymbolic", "-DRC_GLIBC_2_17")
#: the MinGW-w64 cross compiler for binaries/win64 (Debian: gcc-mingw-w64-x86-64); ``$RC_MINGW_CC`` overrides
#: (``0``: no win64 binaries)
MINGW_CC = "x86_64-w64-mingw32-gcc"
MINGW_ENV = "RC_MINGW_CC"
#: C99 printf/scanf from MinGW's static runtime (msvcrt's own differ), libgcc linked in: the DLL imports only
#: KERNEL32.dll and msvcrt.dll
WIN64_CFLAGS = ("-shared", "-O3", "-ffp-contract=off", "-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc", "-s")
#: the oldest glibc the linux64 binaries load on (manylinux2014); checked on every export (:func:`glibc_floor`)
GLIBC_FLOOR = (2, 17)
SUBFOLDER = "standalone"
STATE_FORMAT = "ridecomfort-standalone-state/1"


def default_out_dir() -> Path:
    """``<the builder's FMU folder>/standalone``."""
    return builder.default_out_dir() / SUBFOLDER


def is_standalone(path) -> bool:
    """Whether the FMU at ``path`` is a standalone FMU of this module."""
    return bool(builder.read_build_info(path).get("standalone"))


# --- parameter values -------------------------------------------------------------------------------


def _md_variables(xml_bytes: bytes) -> list:
    """``[(name, type, causality, start text or None, unit)]`` in value-reference order."""
    root = ET.fromstring(xml_bytes)
    out = []
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        typ = next(iter(sv))
        out.append((sv.get("name"), typ.tag, sv.get("causality"), typ.get("start"), typ.get("unit") or ""))
    return out


def _typed(type_: str, value, name: str):
    """``value`` (a Python value, or a string from ``--set``) as the Python
    value of an FMI variable of ``type_``."""
    try:
        if type_ == "Real":
            v = float(value)
            if not math.isfinite(v):
                raise ValueError("not finite")
            return v
        if type_ == "Integer":
            if isinstance(value, float) and not value.is_integer():
                raise ValueError("not an integer")
            return int(value)
        if type_ == "Boolean":
            if isinstance(value, str):
                if value.strip().lower() not in ("true", "false", "1", "0"):
                    raise ValueError("not true or false")
                return value.strip().lower() in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError) as exc:
        raise BuildError(f"parameter {name} = {value!r}: not a valid {type_} value ({exc})") from None


def model_settings(name: str, values=None, xml_bytes: bytes | None = None) -> dict:
    """Every parameter of FMU ``name`` by name: the pythonfmu FMU's start
    values overlaid with ``values``; an unknown name, a non-parameter, a value
    of the wrong type, outside the declared bounds or not among a String
    parameter's choices raises :class:`BuildError` naming it and what is
    valid."""
    if xml_bytes is None:
        path = builder.fmu_path(name)
        with zipfile.ZipFile(path) as zf:
            xml_bytes = zf.read("modelDescription.xml")
        choices = builder.read_build_info(path).get("string_choices", {})
    else:
        choices = {}
    variables = _md_variables(xml_bytes)
    kinds = {v[0]: v for v in variables}
    params = {}
    for vname, type_, causality, start, _unit in variables:
        if causality != "parameter":
            continue
        if type_ == "Boolean":
            params[vname] = start in ("true", "1")
        else:
            params[vname] = _typed(type_, start if start is not None else "", vname)
    problems = []
    root = ET.fromstring(xml_bytes)
    bounds = {}
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        typ = next(iter(sv))
        bounds[sv.get("name")] = (typ.get("min"), typ.get("max"))
    for key, value in (values or {}).items():
        if key not in kinds:
            problems.append(f"{name}: unknown parameter {key!r}; valid: {', '.join(params)}")
            continue
        if kinds[key][2] != "parameter":
            problems.append(f"{name}: {key} is an {kinds[key][2]}, not a parameter")
            continue
        try:
            v = _typed(kinds[key][1], value, key)
        except BuildError as exc:
            problems.append(f"{name}: {exc}")
            continue
        lo, hi = bounds[key]
        if lo is not None and v < float(lo) or hi is not None and v > float(hi):
            problems.append(f"{name}: parameter {key} = {v!r} is outside [{lo}, {hi}]")
            continue
        if key in choices and v not in choices[key]:
            problems.append(f"{name}: parameter {key} = {v!r} is not valid; valid: {', '.join(choices[key])}")
            continue
        params[key] = v
    if problems:
        raise BuildError("\n".join(problems))
    return params


def _file_hashes(values) -> dict:
    """SHA-256 of every file a String value names (a parameter set, a road
    profile): the export depends on its content."""
    out = {}
    for key, value in sorted((values or {}).items()):
        if isinstance(value, str) and value.strip():
            p = Path(value.strip()).expanduser()
            if p.is_file():
                out[key] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def generator_hash() -> str:
    """Hash of this generator and the runtime (a change re-exports)."""
    return hash_sources([Path(__file__).resolve(), *(RUNTIME_DIR / f for f in RUNTIME_FILES)])


def export_key(name: str, values=None) -> str:
    """The cache key of FMU ``name`` exported with ``values``: its sources,
    this generator and runtime, the values and the files they name."""
    doc = {
        "name": name,
        "source_hash": builder.source_hash(name),
        "generator": generator_hash(),
        "values": {k: values[k] for k in sorted(values or {})},
        "files": _file_hashes(values),
        "platforms": platforms(),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


# --- the model from the core ---------------------------------------------------------------------------


def _scaled_maps(ext, rows_of, label):
    """``(unit, powers, taylor)`` of the maps ``rows_of(ext.maps(h, h_prev))``:
    at ``h_prev = 1``, the integer power of ``h_prev`` of every entry, and
    without history; checked against the core at other ``h_prev``."""
    taylor = np.array(rows_of(ext.maps(1.0, None)))
    if not ext.hermite:
        return np.zeros_like(taylor), np.zeros(taylor.shape, dtype=np.int8), taylor
    unit = np.array(rows_of(ext.maps(1.0, 1.0)))
    two = np.array(rows_of(ext.maps(1.0, 2.0)))
    powers = np.zeros(unit.shape, dtype=np.int8)
    nz = unit != 0
    p = np.log2(np.abs(two[nz] / unit[nz]))
    if not np.allclose(p, np.round(p), rtol=0, atol=1e-9):
        raise BuildError(f"{label}: the input extension's maps do not scale by integer powers of h_prev")
    powers[nz] = np.round(p).astype(np.int8)
    for hp in (0.37, 3e-3, 1.7e-4):
        want = np.array(rows_of(ext.maps(1.0, hp)))
        got = np.where(nz, unit * float(hp) ** powers.astype(float), 0.0)
        scale = np.abs(want).max(axis=-1, keepdims=True) + 1e-300
        if not np.all(np.abs(got - want) <= 1e-9 * scale):
            raise BuildError(f"{label}: the input extension's maps at h_prev = {hp} do not follow the scaling")
    return unit, powers, taylor


def linear_model(stepper) -> dict:
    """The numbers of an :class:`~ridecomfort_core.stepping.ExactLinearStepper`
    the runtime needs, with the extension maps checked (module docstring)."""
    from ridecomfort_core.stepping import InputExtension

    if getattr(stepper, "end_timing", False):
        raise BuildError(
            "input_timing = 'end' has no standalone export: it is for iterative coupling, which needs FMU states "
            "(the standalone FMUs do not save them); export with input_timing = 'start'"
        )
    ss, ext = stepper.ss, stepper.ext
    k = ext.n_raw
    place = {idx: (c, q) for c, ch in enumerate(ext.channels) for q, idx in enumerate(ch)}
    raw = InputExtension(k, ext.channels, [place.get(i, ("held", i)) for i in range(k)], ext.hermite)
    if raw.degree != ext.degree:
        raise BuildError("the raw-input extension has another degree than the stepper's")
    W = _scaled_maps(ext, lambda maps: maps[0], "stepper inputs")
    R = _scaled_maps(raw, lambda maps: maps[0], "raw inputs")
    # the end-of-step map the runtime forms, E = sum_j R_j(h_prev) h^j / j!, against the core's
    for h, hp in ((1e-3, 1e-3), (2e-3, 7e-4), (5e-3, None), (1e-4, 3e-3)):
        unit, powers, taylor = R
        Rj = taylor if hp is None or not ext.hermite else np.where(unit != 0, unit * hp ** powers.astype(float), 0.0)
        E = sum(Rj[j] * h**j / math.factorial(j) for j in range(ext.degree + 1))
        want = ext.maps(h, hp)[1]
        if not np.allclose(E, want, rtol=1e-9, atol=1e-12 * (np.abs(want).max() + 1.0)):
            raise BuildError(f"the end-of-step input map at h = {h}, h_prev = {hp} does not match the core's")
    return {
        "n": ss.n_states,
        "k": k,
        "m": len(ext.stepper_inputs),
        "degree": ext.degree,
        "hermite": ext.hermite,
        "A": np.asarray(ss.A, dtype=float),
        "B": np.asarray(ss.B, dtype=float),
        "C": np.asarray(stepper.C, dtype=float),
        "W": W,
        "R": R,
    }


def output_extras(engine, n_out: int) -> tuple:
    """``(y0, indicators)``: what a linear engine adds to its state space's
    outputs (``ridecomfort_fmi.VehicleEngine``: the static wheel load on each
    ``tyre_load_<w>``; with the linear tyre the ``lift_off_<w>`` flags set
    from it with a warning the first time), as a constant per output and
    ``(flag output, source output, what, quantity, rest of the warning)``. The unilateral tyre's flags and times in the air are its
    contact state (:func:`tyre_model`), not indicators."""
    stepper = engine.stepper
    zeros = np.zeros(stepper.k)
    flags = tuple(getattr(engine, "_flags", ()))
    y0 = np.array(engine.outputs(0.0, zeros), dtype=float) - np.array(stepper.outputs(zeros), dtype=float)
    indicators = []
    unilateral = getattr(engine, "tyre", "linear") == "unilateral"
    for i, j, wheel, static in flags:
        y0[i] = 0.0
        if not unilateral:
            rest = (
                f" N (static {static:.6g} N): the linear tyre pulls on the road, results from here on are not physical"
            )
            indicators.append((i, j, f"tyre lift-off: wheel {wheel}", "total tyre load", rest))
    if hasattr(engine, "_lifted"):
        engine._lifted.clear()
    if y0.shape != (n_out,):
        raise BuildError(f"the engine's output offsets have shape {y0.shape}, expected ({n_out},)")
    if not np.all(np.isfinite(y0)):
        raise BuildError(
            "the engine's static outputs are not finite (overflow): a parameter is far outside the model's range"
        )
    return y0, indicators


def tyre_model(engine) -> dict | None:
    """The numbers of a vehicle engine's unilateral tyres
    (:class:`ridecomfort_core.tyre.UnilateralTyreStepper`) the runtime
    steps with event location, or ``None`` (no unilateral tyre): the
    sampling and tolerances, each regime's ``A`` and ``B`` (inputs the
    stepper's and the preload, ``TyreRegimes.regime``: bit ``c`` of the
    regime's index set for wheel ``c`` in the air), the loads' rows over the
    state, the stepper inputs and the raw inputs, the static loads, each
    output's share of an upward force on each wheel and the output slots of
    ``lift_off_<w>`` and ``airborne_time_<w>``."""
    from ridecomfort_core.tyre import DIP_GUARD, DIP_SCREEN, MAX_EVENTS_PER_STEP, UnilateralTyreStepper

    stepper = engine.stepper
    if not isinstance(stepper, UnilateralTyreStepper):
        return None
    reg = stepper.regimes
    con = reg.contacts
    nc = reg.nc
    if not 1 <= nc <= 4:
        raise BuildError(f"{nc} unilateral tyres: the standalone runtime steps 1 to 4 (2^nc regimes)")
    regimes = [reg.regime([bool(mask >> c & 1) for c in range(nc)]) for mask in range(1 << nc)]
    fy = np.zeros((len(stepper._rows), nc))
    for r, j in enumerate(stepper._rows):
        if j >= 0:
            fy[r] = con.force_y[j]
    flag, air = [-1] * nc, [-1] * nc
    for i, j, c in engine._airborne:
        air[c], flag[c] = i, j
    return {
        "nc": nc,
        "checks": reg.checks,
        "time_tol": reg.time_tol,
        "load_tol": reg.load_tol,
        "max_events": MAX_EVENTS_PER_STEP,
        "dip_guard": DIP_GUARD,
        "dip_screen": DIP_SCREEN,
        "A": np.array([r.A for r in regimes]),
        "B": np.array([r.B for r in regimes]),
        "W": reg.W,
        "LX": con.load_x,
        "LW": con.load_w,
        "LU": con.load_w @ stepper._S,
        "FY": fy,
        "flag": flag,
        "air": air,
    }


def _tyre_c(tm: dict) -> tuple:
    """``(header lines, body parts)`` of :func:`tyre_model`'s numbers."""
    head = [
        "#define RC_TYRES 1",
        f"#define RC_NC {tm['nc']}",
        f"#define RC_CHECKS {tm['checks']}",
        f"#define RC_TIME_TOL {float(tm['time_tol']).hex()}",
        f"#define RC_LOAD_TOL {float(tm['load_tol']).hex()}",
        f"#define RC_MAX_EVENTS {tm['max_events']}",
        f"#define RC_DIP_GUARD {float(tm['dip_guard']).hex()}",
        f"#define RC_DIP_SCREEN {float(tm['dip_screen']).hex()}",
        "extern const double RC_REG_A[], RC_REG_B[], RC_TYRE_W[], RC_TYRE_LX[], RC_TYRE_LW[], RC_TYRE_LU[];",
        "extern const double RC_TYRE_FY[];",
        "extern const int RC_TYRE_FLAG[], RC_TYRE_AIR[];",
    ]

    ints = _c_ints
    body = [
        "/* the unilateral tyres: per regime (bit c: wheel c in the air) x' = A x + B [w, 1] (row-major) */",
        _c_doubles("RC_REG_A", tm["A"]),
        _c_doubles("RC_REG_B", tm["B"]),
        "/* static loads; dynamic loads over the state, the stepper inputs and the raw inputs (row-major) */",
        _c_doubles("RC_TYRE_W", tm["W"]),
        _c_doubles("RC_TYRE_LX", tm["LX"]),
        _c_doubles("RC_TYRE_LW", tm["LW"]),
        _c_doubles("RC_TYRE_LU", tm["LU"]),
        "/* each output per newton of an upward force on each wheel (row-major) */",
        _c_doubles("RC_TYRE_FY", tm["FY"]),
        "/* the output slots of lift_off_<w> and airborne_time_<w> (-1: none) */",
        ints("RC_TYRE_FLAG", tm["flag"]),
        ints("RC_TYRE_AIR", tm["air"]),
    ]
    return head, body


# --- C source ----------------------------------------------------------------------------------------------


def _c_string(s: str) -> str:
    out = []
    for b in str(s).encode("utf-8"):
        c = chr(b)
        out.append(c if 32 <= b < 127 and c not in '"\\?' else f"\\{b:03o}")
    return '"' + "".join(out) + '"'


def _c_doubles(name: str, values, per_line: int = 4) -> str:
    flat = [float(v) for v in np.asarray(values, dtype=float).ravel()] or [0.0]
    lines = [", ".join(v.hex() for v in flat[i : i + per_line]) for i in range(0, len(flat), per_line)]
    return f"const double {name}[{len(flat)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def _c_chars(name: str, values) -> str:
    flat = [int(v) for v in np.asarray(values).ravel()] or [0]
    lines = [", ".join(str(v) for v in flat[i : i + 24]) for i in range(0, len(flat), 24)]
    return f"const signed char {name}[{len(flat)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"


def _c_ints(name: str, values) -> str:
    return f"const int {name}[{len(values)}] = {{" + ", ".join(str(int(v)) for v in values) + "};\n"


def _value_text(type_: str, value) -> str:
    if type_ == "Real":
        return repr(float(value))
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _variables_c(variables, settings) -> str:
    types = {"Real": "RC_REAL", "Integer": "RC_INTEGER", "Boolean": "RC_BOOLEAN", "String": "RC_STRING"}
    causes = {"parameter": "RC_PARAMETER", "input": "RC_INPUT", "output": "RC_OUTPUT"}
    rows = []
    n_in = n_out = 0
    for vname, type_, causality, start, unit in variables:
        real, integer, string, text, slot = 0.0, 0, "", "", -1
        if causality == "input":
            slot, n_in = n_in, n_in + 1
            real = float(start or 0.0)
            text = repr(real)
        elif causality == "output":
            slot, n_out = n_out, n_out + 1
        else:
            value = settings[vname]
            text = _value_text(type_, value)
            if type_ == "Real":
                real = float(value)
            elif type_ in ("Integer", "Boolean"):
                integer = int(value)
            else:
                string = str(value)
        rows.append(
            f"    {{{_c_string(vname)}, {types[type_]}, {causes[causality]}, {slot}, {_c_string(unit)}, "
            f"{real.hex()}, {integer}, {_c_string(string)}, {_c_string(text)}}}"
        )
    return "const rc_variable RC_VARIABLES[RC_N_VARIABLES] = {\n" + ",\n".join(rows) + "\n};\n", n_in, n_out


def _profile_c(profile, table: list) -> str:
    """The initialiser of one ``rc_profile``; a table's arrays are appended
    to ``table`` (a list of arrays, in the order of the table file)."""
    from ridecomfort_core.road import BumpProfile, TabulatedProfile

    z = "0x0p+0"
    if isinstance(profile, BumpProfile):
        return (
            f"{{0, {float(profile.height).hex()}, {float(profile.length).hex()}, {float(profile.position).hex()}, "
            f"{float(profile._k).hex()}, 0, 0, 0, 0, {z}, {z}, {z}, {z}, -1, -1, -1, 0, 0, 0}}"
        )
    if not isinstance(profile, TabulatedProfile):
        raise BuildError(f"road profile {type(profile).__name__} has no standalone form")
    at = []
    cubic = profile.kind != "linear"
    for arr in (profile.x, profile.z, profile.slope if cubic else None):
        if arr is None:
            at.append(-1)
            continue
        at.append(sum(len(a) for a in table))
        table.append(np.ascontiguousarray(arr, dtype="<f8"))
    dx = profile.dx if profile.dx is not None else 0.0
    return (
        f"{{1, {z}, {z}, {z}, {z}, {int(cubic)}, {int(profile.periodic)}, {int(profile.uniform)}, "
        f"{profile.n_intervals}, {float(profile.x0).hex()}, {float(profile.x1).hex()}, {float(dx).hex()}, "
        f"{float(profile.period).hex()}, {at[0]}, {at[1]}, {at[2]}, 0, 0, 0}}"
    )


def _fnv1a(data: bytes) -> int:
    """FNV-1a over the table's 64-bit words (the runtime's check that the
    table file is the export's)."""
    h = 1469598103934665603
    for w in np.frombuffer(data, dtype="<u8").tolist():
        h = ((h ^ w) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


def road_c(road) -> tuple:
    """``(initialiser of RC_ROAD_MODEL, table bytes)`` of a core road object;
    the table (ISO 8608 and measured profiles: knots, elevation, slope as
    little-endian doubles) goes to ``resources/rc_road_table.bin``."""
    from ridecomfort_core.road import HarmonicRoad, ProfileRoad, SweepRoad

    z = "0x0p+0"
    flat = "{0, " + ", ".join([z] * 4) + ", 0, 0, 0, 0, " + ", ".join([z] * 4) + ", -1, -1, -1, 0, 0, 0}"
    if isinstance(road, HarmonicRoad):
        body = (
            f"RC_HARMONIC, {float(road.rear_delay).hex()}, {float(road.amplitude).hex()}, {float(road._w).hex()}, "
            f"{float(road._pr).hex()}, 0, {z}, {z}, {z}, {z}, {z}, {z}, {z}, {z}, {z}, 0"
        )
        return f"{body}, {flat}, {flat}", b""
    if isinstance(road, SweepRoad):
        r = getattr(road, "_r", 0.0)
        body = (
            f"RC_SWEEP, {float(road.rear_delay).hex()}, {float(road.amplitude).hex()}, {z}, {z}, "
            f"{int(road.law == 'log')}, {float(road.f0).hex()}, {float(road.f1).hex()}, {float(road.duration).hex()}, "
            f"{float(r).hex()}, {float(road._phi_end).hex()}, {z}, {z}, {z}, {z}, 0"
        )
        return f"{body}, {flat}, {flat}", b""
    if isinstance(road, ProfileRoad):
        table = []
        left = _profile_c(road.left, table)
        right = left if road.right is road.left else _profile_c(road.right, table)
        body = (
            f"RC_PROFILE, {z}, {z}, {z}, {z}, 0, {z}, {z}, {z}, {z}, {z}, {float(road.speed).hex()}, "
            f"{float(road.wheelbase).hex()}, {float(road.start_position).hex()}, {float(road.fade_in).hex()}, "
            f"{int(road._fused is not None)}, {left}, {right}"
        )
        return body, b"".join(a.tobytes() for a in table)
    raise BuildError(f"road {type(road).__name__} has no standalone form")


def evaluator_c(engine, n_out: int) -> tuple:
    """``(header lines, body parts)`` of an ISO 2631-1 evaluator (the
    ``iso2631`` FMU's engine, ``fmus/standalone/rc_evaluator.h``): each
    channel's second-order sections designed at the exported sample rate
    (the offline evaluation's filter at that rate), its input, axis and
    factors, and the Annex B, Annex C and Directive 2002/44/EC numbers."""
    from ridecomfort_core import iso2631 as w8
    from ridecomfort_core import iso2631_meter as meter

    fs = float(engine.fs_setting)
    if not fs > 0:
        raise BuildError(
            "iso2631: the standalone evaluator's filters are designed at export, so it needs sample_rate > 0 "
            "(e.g. --set iso2631.sample_rate=1000 for a 1 ms communication step; run --standalone sets 1 / step)"
        )
    if n_out != 6 * len(meter.AXES) + 13:
        raise BuildError(f"iso2631: {n_out} outputs in the model description, the runtime knows 49")
    sos = [np.asarray(w8.design_sos(c[2], fs), dtype=float) for c in engine.channels]
    sections = max(len(x) for x in sos)
    table = np.zeros((len(sos), sections, 5))
    for j, x in enumerate(sos):
        x = x / x[:, 3:4]
        table[j, : len(x)] = x[:, [0, 1, 2, 4, 5]]
    window = max(1, int(round(engine.tau * fs)))
    limits = [
        *meter.B1_ANCHOR,
        *meter.VDV_ZONE,
        meter.DIRECTIVE["A8_action"],
        meter.DIRECTIVE["A8_limit"],
        meter.DIRECTIVE["VDV_action"],
        meter.DIRECTIVE["VDV_limit"],
    ]
    head = [
        "#define RC_EVALUATOR 1",
        f"#define RC_EV_CHANNELS {len(sos)}",
        f"#define RC_EV_SECTIONS {sections}",
        f"#define RC_EV_WINDOW {window}",
        f"#define RC_EV_DISCARD {int(round(engine.discard_time * fs))}LL",
        f"#define RC_EV_FS {fs.hex()}",
        f"#define RC_EV_HEALTH {int(engine.health)}",
        f"#define RC_EV_EXPOSURE_H {float(engine.exposure).hex()}",
        "extern const double RC_EV_SOS[], RC_EV_K[], RC_EV_KH[], RC_EV_COMFORT_LOWER[], RC_EV_LIMITS[];",
        "extern const int RC_EV_NSEC[], RC_EV_INPUT[], RC_EV_AXIS[];",
    ]

    ints = _c_ints
    body = [
        "/* the weighting filters: channel x section x {b0, b1, b2, a1, a2} (a0 = 1) */",
        _c_doubles("RC_EV_SOS", table, per_line=5),
        ints("RC_EV_NSEC", [len(x) for x in sos]),
        ints("RC_EV_INPUT", [c[0] for c in engine.channels]),
        ints("RC_EV_AXIS", [meter.AXES.index(c[1]) for c in engine.channels]),
        "/* comfort and health factors (health < 0: none) */",
        _c_doubles("RC_EV_K", [c[3] for c in engine.channels]),
        _c_doubles("RC_EV_KH", [-1.0 if c[4] is None else c[4] for c in engine.channels]),
        "/* Annex C lower bounds; Annex B (B.1 lower, upper, hours; VDV zone) and Directive 2002/44/EC limits */",
        _c_doubles("RC_EV_COMFORT_LOWER", engine.comfort_lower),
        _c_doubles("RC_EV_LIMITS", limits),
    ]
    return head, body


def generate_sources(name: str, xml_bytes: bytes, settings: dict, engine, guid: str) -> tuple:
    """``({file name: text}, {resource name: bytes})``: ``rc_model.h`` and
    ``rc_model.c`` for one export, and the road table if it has one."""
    root = ET.fromstring(xml_bytes)
    model_name = root.get("modelName")
    variables = _md_variables(xml_bytes)
    table, n_in, n_out = _variables_c(variables, settings)
    how = (
        f"python build_fmus.py --standalone {name} --set {name}.<parameter>=<value> (in a checkout; "
        "python -m orchestrator.cli.export_standalone the same), or python -m orchestrator run SCENARIO --standalone, "
        "which exports for the scenario's values"
    )
    head = [
        "/* generated by orchestrator/fmubuild/standalone.py: the model data of one standalone FMU (do not edit) */",
        "#ifndef RC_MODEL_H",
        "#define RC_MODEL_H",
        '#include "rc_runtime.h"',
        f"#define RC_MODEL_NAME {_c_string(model_name)}",
        "extern const char RC_GUID[];  /* in rc_model.c: the header holds only what every export of a structure shares */",
        f"#define RC_REEXPORT {_c_string(how)}",
        f"#define RC_N_VARIABLES {len(variables)}",
        f"#define RC_N_INPUTS {n_in}",
        f"#define RC_N_OUTPUTS {n_out}",
        "extern const rc_variable RC_VARIABLES[RC_N_VARIABLES];",
    ]
    body = [
        "/* generated by orchestrator/fmubuild/standalone.py (do not edit) */",
        '#include "rc_model.h"',
        "",
        f"const char RC_GUID[] = {_c_string(guid)};\n",
        table,
    ]
    resources = {}
    stepper = getattr(engine, "stepper", None)
    if stepper is not None:
        lm = linear_model(stepper)
        if lm["k"] != n_in or lm["C"].shape[0] != n_out:
            raise BuildError(
                f"{name}: the engine has {lm['k']} inputs and {lm['C'].shape[0]} outputs, "
                f"the model description {n_in} and {n_out}"
            )
        y0, indicators = output_extras(engine, n_out)
        head += [
            "#define RC_LINEAR 1",
            f"#define RC_N_INDICATORS {len(indicators)}",
            "extern const double RC_Y0[];",
            "extern const rc_indicator RC_INDICATORS[];",
            f"#define RC_N {lm['n']}",
            f"#define RC_K {lm['k']}",
            f"#define RC_M {lm['m']}",
            f"#define RC_DEG {lm['degree']}",
            f"#define RC_HERMITE {int(lm['hermite'])}",
            "#define RC_NZ (RC_N + 2 * RC_K)",
            "extern const double RC_A[], RC_B[], RC_CY[], RC_W_UNIT[], RC_W_TAYLOR[], RC_R_UNIT[], RC_R_TAYLOR[];",
            "extern const signed char RC_W_POW[], RC_R_POW[];",
        ]
        body += [
            "/* x' = A x + B w (row-major) */",
            _c_doubles("RC_A", lm["A"]),
            _c_doubles("RC_B", lm["B"]),
            "/* y = C [x, u] + y0 (row-major) */",
            _c_doubles("RC_CY", lm["C"]),
            _c_doubles("RC_Y0", y0),
            "/* outputs that flag another going negative */",
            "const rc_indicator RC_INDICATORS[] = {\n"
            + ",\n".join(
                f"    {{{i}, {j}, {_c_string(what)}, {_c_string(qty)}, {_c_string(rest)}}}"
                for i, j, what, qty, rest in indicators
            )
            + ("\n};\n" if indicators else "    {-1, -1, 0, 0, 0}\n};\n"),
            "/* InputExtension.maps: W_j at h_prev = 1, powers of h_prev, without history (row-major) */",
            _c_doubles("RC_W_UNIT", lm["W"][0]),
            _c_chars("RC_W_POW", lm["W"][1]),
            _c_doubles("RC_W_TAYLOR", lm["W"][2]),
            "/* the same for every raw input's derivatives: E = sum_j R_j h^j / j! */",
            _c_doubles("RC_R_UNIT", lm["R"][0]),
            _c_chars("RC_R_POW", lm["R"][1]),
            _c_doubles("RC_R_TAYLOR", lm["R"][2]),
        ]
        tm = tyre_model(engine)
        if tm is not None:
            tyre_head, tyre_body = _tyre_c(tm)
            head += tyre_head
            body += tyre_body
    elif getattr(engine, "road", None) is not None:
        init, data = road_c(engine.road)
        head += [
            "#define RC_ROAD 1",
            "extern const long RC_TABLE_DOUBLES;",
            "extern const unsigned long long RC_TABLE_FNV;",
            "extern const rc_road RC_ROAD_MODEL;",
        ]
        body += [
            "/* the profile table in resources/rc_road_table.bin: its doubles and their FNV-1a hash */",
            f"const long RC_TABLE_DOUBLES = {len(data) // 8};",
            f"const unsigned long long RC_TABLE_FNV = {_fnv1a(data) if data else 0}ULL;",
            f"const rc_road RC_ROAD_MODEL = {{{init}}};\n",
        ]
        if data:
            resources["rc_road_table.bin"] = data
    elif getattr(engine, "channels", None) is not None and hasattr(engine, "comfort_lower"):
        ev_head, ev_body = evaluator_c(engine, n_out)
        head += ev_head
        body += ev_body
    else:
        raise BuildError(f"{name}: its engine ({type(engine).__name__}) is neither linear, a road nor an evaluator")
    head.append("#endif")
    return {"rc_model.h": "\n".join(head) + "\n", "rc_model.c": "\n".join(body)}, resources


def fmi_headers() -> dict:
    """The FMI 2.0 headers (from FMPy's package) by file name."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    return {f: (folder / f).read_text(encoding="utf-8") for f in FMI_HEADERS}


#: where the compiled runtimes are kept (under :func:`default_out_dir`): ``rc_runtime.c`` compiled once per
#: model structure (``rc_model.h``: sizes and flags, the same for every export of one FMU whatever its
#: values), runtime, headers, flags and compiler; an export then compiles only its data (``rc_model.c``)
#: and links, so a sweep over road seeds or occupants compiles the runtime once
OBJECTS = "objects"


@functools.cache
def _compiler_identity(cc: str) -> str:
    """The compiler's resolved path, size, modification time and ``--version``
    text (once per process): a runtime object compiled by another compiler is
    never linked."""
    path = shutil.which(cc) or cc
    real = Path(path).resolve()
    st = real.stat()
    r = subprocess.run([path, "--version"], capture_output=True, text=True, check=False)
    return f"{real}\0{st.st_size}\0{st.st_mtime_ns}\0{r.stdout.strip()}"


def runtime_object_key(sources: Path, cc: str, flags, platform: str) -> str:
    """The cache key of ``rc_runtime.c`` compiled from ``sources``: every file
    it reads (every source but ``rc_model.c``, which holds the values), the
    flags, the platform and the compiler (:func:`_compiler_identity`)."""
    h = hashlib.sha256()
    for part in (platform, _compiler_identity(cc), *flags):
        h.update(part.encode() + b"\0")
    for f in sorted(p for p in Path(sources).iterdir() if p.is_file() and p.name != "rc_model.c"):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _objects_folder() -> Path | None:
    """:data:`OBJECTS` under :func:`default_out_dir`, or ``None`` where it
    cannot be a private folder of ours (nothing cached: every export compiles
    its runtime)."""
    folder = default_out_dir() / OBJECTS
    if _shipped(folder) or not make_private_folder(folder):
        return None
    return folder


def _run_compiler(cmd: list, what: str) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise BuildError(f"{what} failed ({' '.join(cmd)}):\n{r.stderr.strip()[-2000:]}")


def _runtime_object(sources: Path, cc: str, flags, platform: str, objects: Path | None, tmp: Path, what: str) -> Path:
    """``rc_runtime.c`` of ``sources`` compiled (``-c``) for ``platform``: the
    cached object in ``objects`` when one with this :func:`runtime_object_key`
    has the content recorded when it was made (``_common.cached_entry_ok``),
    else compiled (and cached when ``objects`` is a folder)."""
    out = tmp / f"rc_runtime.{platform}.o"
    cmd = [cc, *flags, "-c", f"-I{sources}", "-o", str(out), str(sources / "rc_runtime.c")]
    if objects is None:
        _run_compiler(cmd, what)
        return out
    entry = objects / f"{platform}-{runtime_object_key(sources, cc, flags, platform)[:32]}.o"
    with cache_lock(objects / f".{entry.name}.lock"):  # parallel exports of one structure compile it once
        if cached_entry_ok(entry):
            return entry
        _run_compiler(cmd, what)
        fd, part = tempfile.mkstemp(dir=objects, prefix=f".{entry.stem}.", suffix=".o.tmp")
        os.close(fd)
        shutil.copyfile(out, part)
        os.replace(part, entry)
        record_digest(entry, sha256_file(entry))
    return entry


def _compile_and_link(sources: Path, dest: Path, cc: str, flags, link: list, platform: str, objects, what: str):
    """``dest`` from the runtime object (:func:`_runtime_object`) and
    ``rc_model.c`` compiled here; returns the link command."""
    with tempfile.TemporaryDirectory(prefix="rc_cc_") as tmp:
        tmp = Path(tmp)
        runtime = _runtime_object(sources, cc, flags, platform, objects, tmp, what)
        model = tmp / "rc_model.o"
        _run_compiler([cc, *flags, "-c", f"-I{sources}", "-o", str(model), str(sources / "rc_model.c")], what)
        cmd = [cc, *flags, "-o", str(dest), str(runtime), str(model), *link]
        _run_compiler(cmd, what)
    if not dest.is_file():
        raise BuildError(f"{what} failed ({' '.join(cmd)}): no {dest.name} written")
    return cmd


def compile_binary(sources: Path, dest: Path, compiler: str | None = None, objects: Path | None = None) -> list:
    """Compile ``sources`` (a ``sources/`` folder) into the shared library
    ``dest``; returns the link command. With ``objects`` (a private folder)
    the compiled runtime is kept there for every later export of the same
    model structure (:func:`_runtime_object`). :class:`BuildError` without a
    compiler or when it fails."""
    cc = compiler or native_loader.find_compiler()
    if cc is None:
        raise BuildError("no C compiler for the standalone FMU (looked for $CC, cc, gcc, clang); install one or set CC")
    return _compile_and_link(sources, dest, cc, CFLAGS, ["-lm"], "linux64", objects, "compiling the standalone FMU")


def mingw_compiler() -> str | None:
    """The MinGW-w64 cross compiler for win64 binaries (``$RC_MINGW_CC``, else
    :data:`MINGW_CC` on PATH), or ``None`` (``RC_MINGW_CC=0``: none wanted)."""
    cc = os.environ.get(MINGW_ENV, "").strip()
    if cc == "0":
        return None
    if cc:
        return shutil.which(cc) or (cc if Path(cc).is_file() else None)
    return shutil.which(MINGW_CC)


def _no_mingw() -> str:
    """Why :func:`mingw_compiler` found none."""
    cc = os.environ.get(MINGW_ENV, "").strip()
    if cc == "0":
        return f"{MINGW_ENV}=0"
    if cc:
        return f"{MINGW_ENV}={cc} is not a compiler found here"
    return f"no MinGW-w64 cross compiler ({MINGW_CC} on PATH; Debian: apt-get install gcc-mingw-w64-x86-64)"


def platforms() -> list:
    """The binaries an export here carries: ``linux64`` always, ``win64``
    when the MinGW-w64 cross compiler is found."""
    return ["linux64", *(["win64"] if mingw_compiler() else [])]


def compile_win64(sources: Path, dest: Path, compiler: str, objects: Path | None = None) -> list:
    """Cross-compile ``sources`` into the Windows DLL ``dest`` with MinGW-w64
    (its runtime object cached in ``objects`` as :func:`compile_binary`
    does); returns the link command. :class:`BuildError` when it fails."""
    what = "cross-compiling the standalone FMU for win64"
    return _compile_and_link(sources, dest, compiler, WIN64_CFLAGS, [], "win64", objects, what)


def glibc_versions(binary) -> list:
    """Every ``GLIBC_x.y[.z]`` symbol version an ELF binary names (its
    version-needs strings), as sorted tuples; ``[]`` for none."""
    found = re.findall(rb"GLIBC_(\d+)\.(\d+)(?:\.(\d+))?\x00", Path(binary).read_bytes())
    return sorted({tuple(int(x) for x in v if x) for v in found})


def glibc_floor(binary) -> str:
    """The oldest glibc the ELF ``binary`` loads on: its highest symbol
    version (``"2.17"``)."""
    versions = glibc_versions(binary)
    return ".".join(str(x) for x in max(versions)) if versions else "none"


# --- the FMU ---------------------------------------------------------------------------------------------


def _model_description(xml_bytes: bytes, settings: dict, guid: str) -> bytes:
    root = ET.fromstring(xml_bytes)
    root.set("generationTool", GENERATION_TOOL)
    root.set("guid", guid)
    root.set("generationDateAndTime", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")
    cs.set("canBeInstantiatedOnlyOncePerProcess", "false")
    for old in cs.findall("SourceFiles"):
        cs.remove(old)
    files = ET.SubElement(cs, "SourceFiles")
    for f in ("rc_runtime.c", "rc_model.c"):
        ET.SubElement(files, "File", name=f)
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        if sv.get("causality") != "parameter":
            continue
        # fixed at export, declared so (FMI 2.0 2.2.7): a local constant, initial exact, whose start is the
        # exported value; hosts do not offer to set it, and fmi2Set* on a constant is not allowed
        sv.set("causality", "local")
        sv.set("variability", "constant")
        sv.attrib.pop("initial", None)
        typ = next(iter(sv))
        typ.set("start", _value_text(typ.tag, settings[sv.get("name")]))
        for bound in ("min", "max"):  # one value, not a range to choose from
            typ.attrib.pop(bound, None)
        text = sv.get("description") or ""
        if "fixed at export" not in text:
            sv.set("description", text + " (fixed at export: export the FMU again for another value)")
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def export(name: str, values=None, dest=None) -> Path:
    """Export FMU ``name`` (a builder name with a linear or road engine) as a
    standalone FMU for its start values overlaid with ``values``, into
    ``dest`` (a file; default :func:`default_out_dir` ``/<name>.fmu``);
    compiled, validated and written atomically. In this process: the
    library entry :func:`build` runs it in a child process."""
    values = dict(values or {})
    built = builder.fmu_path(name)
    with zipfile.ZipFile(built) as zf:
        xml_bytes = zf.read("modelDescription.xml")
    info_py = builder.read_build_info(built)
    settings = model_settings(name, values)
    key = export_key(name, values)
    guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"ridecomfort-standalone:{key}"))
    engine, warnings = builder.script_engine(name, settings)
    generated, resources = generate_sources(name, xml_bytes, settings, engine, guid)
    md = _model_description(xml_bytes, settings, guid)
    ident = ET.fromstring(md).find("CoSimulation").get("modelIdentifier")
    dest = Path(dest) if dest else default_out_dir() / f"{name}.fmu"
    refuse_shipped(dest, f"standalone FMU (--out or ${builder.ENV_OUT})")  # never into the package's folders
    with tempfile.TemporaryDirectory(prefix=f"rc_sa_{name}_") as tmp:
        tmp = Path(tmp)
        src = tmp / "sources"
        src.mkdir()
        files = {**{f: (RUNTIME_DIR / f).read_text(encoding="utf-8") for f in RUNTIME_FILES}, **generated}
        files.update(fmi_headers())
        for f, text in files.items():
            (src / f).write_text(text, encoding="utf-8")
        so, dll = tmp / f"{ident}.so", tmp / f"{ident}.dll"
        mingw = mingw_compiler()
        with concurrent.futures.ThreadPoolExecutor(1) as pool:  # both compilers at once: an export's wall time
            objects = _objects_folder()
            win = pool.submit(compile_win64, src, dll, mingw, objects) if mingw is not None else None
            cmd = compile_binary(src, so, objects=objects)
            wcmd = win.result() if win is not None else None
        floor = glibc_floor(so)
        binaries = {f"binaries/linux64/{ident}.so": so}
        compiled = {"linux64": [Path(cmd[0]).name, *CFLAGS, "-lm"]}
        if wcmd is not None:
            binaries[f"binaries/win64/{ident}.dll"] = dll
            compiled["win64"] = [Path(wcmd[0]).name, *WIN64_CFLAGS]
        info = {
            "name": name,
            "standalone": True,
            "model_identifier": ident,
            "version": ET.fromstring(md).get("version"),
            "export_key": key,
            "values": values,
            "settings": settings,
            "warnings": warnings,
            "source_hash": info_py.get("source_hash"),
            "core_hash": info_py.get("core_hash"),
            "string_choices": info_py.get("string_choices", {}),
            "platforms": sorted(compiled),
            "glibc_floor": floor,
            "compile": compiled["linux64"],
            "compile_win64": compiled.get("win64"),
            "state_format": STATE_FORMAT,
            "built_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        if mingw is None:
            info["not_built"] = {"win64": _no_mingw()}
        staged = tmp / f"{name}.fmu"
        with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as zout:
            _member(zout, "modelDescription.xml", md)
            for arc, path in binaries.items():
                _member(zout, arc, path.read_bytes())
            for f in sorted(files):
                _member(zout, f"sources/{f}", (src / f).read_bytes())
            _member(zout, builder.BUILD_INFO, json.dumps(info, indent=2) + "\n")
            for res_name, data in resources.items():  # doubles hardly compress
                _member(zout, f"resources/{res_name}", data, compress=zipfile.ZIP_STORED)
            readme = RUNTIME_DIR / "README.md"
            if readme.exists():
                text = readme.read_text(encoding="utf-8")
                _member(zout, "documentation/README.md", text)
                _member(zout, "documentation/index.html", builder._html_page(f"{name} standalone FMU", text))
        problems = builder.check_fmu(staged)
        if problems:
            raise BuildError(f"standalone FMU {name!r} failed its checks:\n  " + "\n  ".join(problems))
        make_private_folder(dest.parent)
        fd, part = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.stem}.", suffix=".fmu.tmp")
        os.close(fd)
        shutil.copyfile(staged, part)
        os.chmod(part, builder.FMU_MODE)  # mkstemp makes it 0600; an FMU is for others to read
        os.replace(part, dest)
        record_digest(dest, sha256_file(dest))  # what is_stale checks before the FMU is handed out again
    return dest


def _member(zout, arc: str, data, compress: int = zipfile.ZIP_DEFLATED) -> None:
    """Write one FMU member readable by all (``buildinfo.archive_member``:
    0644, 0755 under ``binaries/``)."""
    info = archive_member(arc)
    info.compress_type = compress
    zout.writestr(info, data)


# --- library entry: cached exports in a child process -------------------------------------------------


def cache_path(name: str, values=None, out_dir=None, key: str | None = None) -> Path:
    """Where :func:`fmu_path` keeps FMU ``name`` exported with ``values``
    (``key``: their :func:`export_key`, when the caller has it)."""
    key = key or export_key(name, values)
    return Path(out_dir or default_out_dir()) / "cache" / f"{name}-{key[:16]}.fmu"


def is_stale(path: Path, name: str, values=None, key: str | None = None) -> bool:
    """True unless ``path`` is the export of ``name`` for ``values`` (its
    ``export_key``, or ``key`` when the caller has it) with the content
    recorded when it was exported (:func:`orchestrator.engine.files.cached_entry_ok`:
    a binary changed or replaced since, or a folder others can write, makes
    it stale)."""
    if not path.is_file():
        return True
    try:
        got = builder.read_build_info(path).get("export_key")
    except (OSError, ValueError, zipfile.BadZipFile, AttributeError):
        return True
    if got != (key or export_key(name, values)):
        return True
    if not cached_entry_ok(path):
        print(
            f"note: {path} is not the file exported there (its content differs from the SHA-256 recorded "
            "when it was made, or its folder is writable by others): exported again",
            file=sys.stderr,
        )
        return True
    return False


#: FMUs with no standalone export, and why (the default export leaves them out; asking for one is refused)
NOT_EXPORTED = {
    "seat": (
        "the seat FMU has no standalone export: its engines are not one linear model the C runtime steps "
        "(the surfaces' accelerations are their mean over the step, the suspension preset switches between "
        "end-stop regimes within a step); use seat.fmu"
    ),
}


def scenario_problem(sc) -> str | None:
    """Why scenario ``sc`` cannot run on standalone FMUs (``run --standalone``,
    a sweep's ``--standalone``), or ``None``: iterated coupling and adaptive
    steps repeat steps from saved FMU states, which the standalone FMUs do
    not save (the export refused the ``input_timing = 'end'`` that iterating
    sets, naming neither the option nor the setting the user gave)."""
    if sc.coupling_iterations > 1 or sc.step_control == "adaptive":
        given = (
            f"coupling_iterations = {sc.coupling_iterations}"
            if sc.coupling_iterations > 1
            else "step_control = 'adaptive'"
        )
        return (
            f"--standalone: experiment.{given} repeats steps from saved FMU states, which the standalone FMUs do "
            "not save (canGetAndSetFMUstate = false); run without --standalone, or with coupling_iterations = 1 "
            "and step_control = 'fixed'"
        )
    return None


def export_values(fmu: str, parameters: dict, step: float) -> dict:
    """The values a scenario's instance of built-in FMU ``fmu`` is exported
    with: its parameters, and for the ISO 2631-1 evaluator without a
    ``sample_rate`` the rate its pythonfmu build would choose at the
    scenario's communication step ``step`` (1 / step, times the smallest
    whole number reaching the weightings' minimum): a standalone evaluator
    designs its filters at export."""
    values = dict(parameters)
    if fmu == "iso2631" and not values.get("sample_rate"):
        from ridecomfort_analysis.iso2631 import axis_factor_table
        from ridecomfort_core.iso2631_meter import evaluation_plan, sample_rate_for_step

        fs_min = evaluation_plan(values, axis_factor_table())["min_sample_rate"]
        values["sample_rate"] = sample_rate_for_step(fs_min, step)
    return values


def _names(names):
    known = [n for n in builder.names()]
    if names is None:
        return [n for n in known if n not in NOT_EXPORTED]
    names = [names] if isinstance(names, str) else list(names)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(known)}")
    refused = [n for n in names if n in NOT_EXPORTED]
    if refused:
        raise ValueError("; ".join(NOT_EXPORTED[n] for n in refused))
    return names


def build(jobs, force: bool = False, verbose: bool = False, in_process: bool = False, keys=None) -> dict:
    """Export the standalone FMUs ``jobs`` (``{dest path: (name, values)}``)
    that are missing, stale or ``force``, in one child process (``python -m
    orchestrator.fmubuild.standalone``, as :func:`orchestrator.fmubuild.builder.build` does;
    ``in_process``: in this one, as a sweep's worker does to save the
    interpreter's start); returns ``{dest path: Path}``. ``keys``: the
    :func:`export_key` of jobs whose caller has it (``{dest path: key}``).
    Raises :class:`BuildError`."""
    jobs = {Path(p): (n, dict(v or {})) for p, (n, v) in jobs.items()}
    keys = {Path(p): k for p, k in (keys or {}).items()}
    for p, (n, _v) in jobs.items():
        _names([n])
        refuse_shipped(p, f"standalone FMU (under ${builder.ENV_OUT})")  # before any lock or build
    todo = {str(p): [n, v] for p, (n, v) in jobs.items() if force or is_stale(p, n, v, keys.get(p))}
    for folder in sorted({Path(p).parent for p in todo}):  # a cache hit in a read-only folder is used as it is
        builder.writable_fmu_folder(folder, "standalone FMUs must be exported")
    if todo:  # the pythonfmu FMUs the exports read (a cache hit reads none)
        builder.build(sorted({n for n, _ in todo.values()}))
    if todo and in_process:
        _export_jobs({Path(p): (n, v) for p, (n, v) in todo.items()}, force, verbose)
    elif todo:
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
        cmd = [sys.executable, "-m", "orchestrator.fmubuild.standalone", "--jobs", json.dumps(todo, default=str)]
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        if verbose and r.stdout:
            print(r.stdout, end="")
        if r.returncode != 0:
            text = (r.stderr or r.stdout).strip()
            errors = [line[len("error: ") :] for line in text.splitlines() if line.startswith("error: ")]
            raise BuildError("; ".join(errors) or text or f"the standalone exporter exited with {r.returncode}")
    return {p: p for p in jobs}


def fmu_path(name: str, values=None, out_dir=None, in_process: bool = False) -> Path:
    """The standalone FMU ``name`` for ``values`` (exported if missing or
    stale), cached by :func:`export_key` (``run --standalone``)."""
    key = export_key(name, values)  # once: the path and the stale check both need it
    path = cache_path(name, values, out_dir, key)
    build({path: (name, values)}, in_process=in_process, keys={path: key})
    return path


def _shipped(path) -> bool:
    try:
        refuse_shipped(path)
    except ValueError:
        return True
    return False


def unpacked(path, out_dir=None) -> Path | None:
    """A folder with the standalone FMU at ``path`` unpacked, made once per
    version of the file and shared by every instance and process after
    (``<out_dir>/unpacked/<hash of the path, size and modification time>``;
    default :func:`default_out_dir`): a standalone FMU only reads its
    folder, so the master need not unpack and delete it per run (a sweep:
    per case). ``None`` when the folder cannot be made (the caller unpacks
    as usual)."""
    path = Path(path).resolve()
    try:
        key = sha256_file(path)[:20]  # the file's content, not its name, size and time
        dest = Path(out_dir or default_out_dir()) / "unpacked" / f"{path.stem}-{key}"
        if _shipped(dest.parent) or not make_private_folder(dest.parent):
            return None  # a folder others can write: nothing in it is run
        if (dest / "modelDescription.xml").is_file():
            if cached_entry_ok(dest, sha256_tree):
                return dest
            bad = Path(tempfile.mkdtemp(prefix=f".{dest.name}.changed.", dir=dest.parent))
            with contextlib.suppress(OSError):  # changed since it was unpacked: moved aside, unpacked again
                os.rename(dest, bad / "old")
            shutil.rmtree(bad, ignore_errors=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
        made = False
        try:
            tmp.chmod(0o755)  # mkdtemp makes it 0700; its files are readable by all, as the archive's members
            with zipfile.ZipFile(path) as zf:
                zf.extractall(tmp)
            for so in (tmp / "binaries").rglob("*.so"):
                so.chmod(so.stat().st_mode | 0o111)
            digest = sha256_tree(tmp)
            os.rename(tmp, dest)  # atomic; another process that got there first wins
            record_digest(dest, digest)
            made = True
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
        # the folder this call unpacked and hashed is taken as it is; one another process made is checked
        ok = (dest / "modelDescription.xml").is_file() and (made or cached_entry_ok(dest, sha256_tree))
        return dest if ok else None
    except (OSError, zipfile.BadZipFile):
        return None


def _file_lock(dest: Path):
    """Serialise exports to one file (parallel workers, test sessions);
    exports to other files go on meanwhile."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    return cache_lock(dest.parent / f".{dest.name}.lock")


def _export_jobs(jobs: dict, force: bool, verbose: bool) -> dict:
    out = {}
    errors = []
    for dest, (name, values) in jobs.items():
        dest = Path(dest)
        with _file_lock(dest):
            if not force and not is_stale(dest, name, values):
                if verbose:
                    print(f"up to date: {dest}")
                out[dest] = dest
                continue
            t0 = time.perf_counter()
            try:
                out[dest] = export(name, values, dest)
            except BuildError as exc:
                errors.append(str(exc))
                continue
            if verbose:
                info = builder.read_build_info(dest)
                built = ", ".join(info.get("platforms", []))
                print(
                    f"exported {dest} ({built}; glibc >= {info.get('glibc_floor')}) in {time.perf_counter() - t0:.2f} s"
                )
                for platform, why in info.get("not_built", {}).items():
                    print(f"  {platform} not built: {why}")
    if errors:
        raise BuildError("\n".join(errors))
    return out


def main(argv=None) -> int:
    """The export's child process (``--jobs``, :func:`build` with ``in_process=False``);
    the user's command is :mod:`orchestrator.cli.export_standalone`."""
    ap = argparse.ArgumentParser(description="Export standalone C FMUs: the library's child process")
    ap.add_argument("--jobs", required=True, help=argparse.SUPPRESS)
    ap.add_argument("--force", action="store_true", help="export even if up to date")
    args = ap.parse_args(argv)
    try:
        jobs = {Path(p): (n, v) for p, (n, v) in json.loads(args.jobs).items()}
        _export_jobs(jobs, args.force, verbose=True)
    except (BuildError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
