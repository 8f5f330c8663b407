"""Third-party FMI hosts running an exported scenario, compared with the
orchestrator: the host matrix (``benchmarks/host_matrix.py``).

Each ``run_*`` function runs one scenario's SSP archive (or, for FMPy, the
scenario itself) in one host and returns a :class:`HostRun` with the
recorded samples and the command that started the host:

* ``fmpy`` -- the orchestrator's own master on FMPy, in this process, with
  the scenario's scheme or ``jacobi``;
* ``libcosim`` -- OSP libcosim (PyPI ``libcosimpy``), in this process;
* ``ecos`` -- the Ecos command-line simulator shipped in the ``ecospy``
  wheel, a native executable started with an empty environment (``env -i``:
  no ``LD_PRELOAD``, no ``PYTHONPATH``; the FMUs' native loader finds
  Python), applying the archive's parameter set with ``--parameterSet``;
* ``fmu-container`` -- FMU Manipulation Toolbox's container (PyPI
  ``fmu-manipulation-toolbox``): its native container binary hosts the
  scenario's FMUs inside one FMU, which FMPy then runs. The toolbox's SSP
  import reads no parameter values, so the container is described in its
  own JSON format from the archive, start values included
  (:func:`container_description`).

libcosim, Ecos and the container hand every FMU the outputs of the last
communication point, so they match the orchestrator's ``jacobi`` scheme.
:func:`weighted_accelerations` evaluates every run with the function that
``python -m orchestrator run`` reports (:func:`orchestrator.apps.run.evaluate_iso`).

A host that is not installed here raises :class:`HostUnavailable` naming
what to install.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
import time as _time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.apps.scenario import Scenario
from orchestrator.apps.ssp import NAMESPACES, SSD_FILE

__all__ = [
    "HOSTS",
    "HostRun",
    "HostUnavailable",
    "container_description",
    "ecos_executable",
    "host_record",
    "run_container",
    "run_ecos",
    "run_fmpy",
    "run_libcosim",
    "weighted_accelerations",
]

HOSTS = ("fmpy", "libcosim", "ecos", "fmu-container")
_SSD = f"{{{NAMESPACES['ssd']}}}"
_SSV = f"{{{NAMESPACES['ssv']}}}"


class HostUnavailable(RuntimeError):
    """A host cannot run here; the message says what is missing and how to
    install it."""


@dataclass
class HostRun:
    """Samples of one run in one host.

    ``started``: how the host was started (a command line, or the Python
    call for an in-process host); ``scheme``: the coupling it applies
    (``"jacobi"``: every FMU fed the last communication point's outputs)."""

    host: str
    started: str
    scheme: str
    time: np.ndarray
    columns: dict
    wall_time: float
    notes: list = field(default_factory=list)
    log: str = ""  # what the host wrote to stderr (an external host's)


def host_record(sc: Scenario) -> list:
    """The variables every host records for the comparison: the occupant's
    head and pelvis vertical accelerations and the road elevation at the
    front-left wheel (which shows the road the host actually ran)."""
    occ, road = sc.role("occupant"), sc.role("road")
    if not occ:
        raise ValueError(f"scenario {sc.title!r} has no FMU with role 'occupant'; roles: {sorted(sc.fmus)}")
    out = [f"{occ[0]}.head_az", f"{occ[0]}.pelvis_az"]
    return out + ([f"{road[0]}.zr_fl"] if road else [])


# --- FMPy: the orchestrator --------------------------------------------------------------------------------


def run_fmpy(sc: Scenario, fmu_paths: dict, scheme=None) -> HostRun:
    """The orchestrator's master on FMPy, with ``scheme`` (default: the scenario's)."""
    from orchestrator.apps.run import simulate

    scheme = scheme or sc.scheme
    res = simulate(sc, fmu_paths, echo=False, scheme=scheme)
    if not res.complete:
        raise RuntimeError(f"the orchestrator's run of {sc.title!r} failed: {res.error}")
    started = f"orchestrator.apps.run.simulate(scheme={scheme!r})"
    return HostRun("fmpy", started, scheme, res.time, dict(res.columns), res.wall_time)


# --- libcosim ----------------------------------------------------------------------------------------------


def run_libcosim(ssp, sc: Scenario, record=None) -> HostRun:
    """OSP libcosim on the archive ``ssp``, fixed step ``sc.step`` to ``sc.stop``."""
    from orchestrator.apps import libcosim

    if not libcosim.available():
        raise HostUnavailable("libcosim: libcosimpy is not installed (pip install libcosimpy)")
    record = record or host_record(sc)
    t, out, wall = libcosim.run_ssp(ssp, sc.stop, sc.step, record)
    started = f"libcosimpy CosimExecution.from_ssp_file({Path(ssp).name!r}, step_size={sc.step!r} s)"
    return HostRun("libcosim", started, "jacobi", t, out, wall)


# --- Ecos --------------------------------------------------------------------------------------------------


def ecos_executable(folder) -> Path:
    """A runnable copy of the Ecos CLI from the ``ecospy`` wheel in
    ``folder`` (the wheel may drop the executable bit); checked with
    ``--version`` under an empty environment. The wheel is found without
    importing it: ``import ecospy`` loads its C library, which raises
    ``OSError`` (not ``ImportError``) where Debian's ``libtbb12`` is missing.
    :class:`HostUnavailable` names what is missing."""
    import importlib.util

    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        raise HostUnavailable("Ecos: ecospy is not installed (pip install ecospy)")
    src = Path(next(iter(spec.submodule_search_locations))) / "binaries" / "ecos"
    if not src.is_file():
        raise HostUnavailable(f"Ecos: ecospy ships no Linux ecos binary at {src}")
    exe = Path(folder) / "ecos"
    shutil.copy2(src, exe)
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, env={}, check=False)
    if r.returncode != 0:
        said = (r.stderr or r.stdout).strip()[-500:]
        if "libtbb" in said:
            raise HostUnavailable(
                f"Ecos: the ecos binary needs libtbb.so.12, Debian's package libtbb12 (apt-get install libtbb12): {said}"
            )
        raise HostUnavailable(f"Ecos: {exe} --version failed: {said}")
    return exe


def _ecos_csv_config(record) -> str:
    by = {}
    for full in record:
        inst, var = full.split(".", 1)
        by.setdefault(inst, []).append(var)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<ecos:CsvConfig xmlns:ecos="https://github.com/Ecos-platform/ecos">',
    ]
    lines.append("  <ecos:components>")
    for inst, vs in by.items():
        lines.append(f'    <ecos:component name="{inst}">')
        lines += [f'      <ecos:variable name="{v}"/>' for v in vs]
        lines.append("    </ecos:component>")
    lines += ["  </ecos:components>", "</ecos:CsvConfig>", ""]
    return "\n".join(lines)


def run_ecos(ssp, sc: Scenario, record=None, workdir=None, parameter_set=None, environment=None) -> HostRun:
    """The Ecos CLI on the archive ``ssp`` in ``workdir`` (default: a
    temporary folder), started with ``env -i`` and only the variables of
    ``environment`` (e.g. ``{"PATH": "/usr/bin:/bin"}``; default none);
    ``parameter_set``: the set to apply (default
    :data:`orchestrator.apps.ssp.PARAMETER_SET`)."""
    from orchestrator.apps.ssp import PARAMETER_SET

    record = record or host_record(sc)
    with tempfile.TemporaryDirectory(prefix="rc_ecos_") as tmp:
        work = Path(workdir or tmp).resolve()  # the command runs in it: a relative path would not resolve
        work.mkdir(parents=True, exist_ok=True)
        exe = ecos_executable(work)
        (work / "csv_config.xml").write_text(_ecos_csv_config(record))
        for old in work.glob("*.csv"):
            old.unlink()
        # Ecos adds up its time and steps while t < stopTime: half a step more reaches t = stop itself
        stop = sc.stop + 0.5 * sc.step
        args = ["simulate", "--path", str(Path(ssp).resolve()), "--stopTime", repr(stop), "--stepSize", repr(sc.step)]
        args += ["--noParallel", "--parameterSet", parameter_set or PARAMETER_SET, "--csvConfig", "csv_config.xml"]
        args += ["--logLevel", "warn"]
        assigned = [f"{k}={v}" for k, v in (environment or {}).items()]
        cmd = ["env", "-i", *assigned, str(exe), *args]
        t0 = _time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=work, timeout=3600, check=False)
        wall = _time.perf_counter() - t0
        csvs = sorted(work.glob("*.csv"))
        if r.returncode != 0 or not csvs:
            raise RuntimeError(f"Ecos failed (exit {r.returncode}) on {ssp}:\n{(r.stdout + r.stderr)[-3000:]}")
        data = np.genfromtxt(csvs[0], delimiter=",", names=True, autostrip=True, deletechars="")
    t = np.asarray(data["time"], float)
    keep = t <= sc.stop + 1e-6 * sc.step
    cols = {}
    for full in record:
        inst, var = full.split(".", 1)
        cols[full] = np.asarray(data[f"{inst}::{var}[REAL]"], float)[keep]
    # as docs/fmi_hosts.md writes it: $ECOS the ecospy wheel's ecos (env -i clears PATH, so it goes by its path)
    started = (
        " ".join(["env -i", *assigned, "$ECOS"])
        + " "
        + " ".join(a if a != str(Path(ssp).resolve()) else Path(ssp).name for a in args)
    )
    notes = ["Ecos writes its CSV with 6 decimals"]
    return HostRun("ecos", started, "jacobi", t[keep], cols, wall, notes, r.stderr)


# --- FMU Manipulation Toolbox container --------------------------------------------------------------------


def container_description(ssp, step: float, record) -> dict:
    """The toolbox's JSON container description of the archive ``ssp``: its
    FMUs, connections, the ``record`` variables as container outputs (named
    ``instance__variable``) and every inline parameter value as a start value."""
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read(SSD_FILE))
    fmus = {}
    start = []
    for comp in root.iter(f"{_SSD}Component"):
        fmus[comp.get("name")] = Path(comp.get("source")).name
    if len(set(fmus.values())) != len(fmus):
        raise ValueError(f"{ssp}: several components share one FMU ({fmus}); the container needs one file each")
    for comp in root.iter(f"{_SSD}Component"):
        for p in comp.iter(f"{_SSV}Parameter"):
            value = next(iter(p)).get("value")
            start.append([fmus[comp.get("name")], p.get("name"), value])
    links = [
        [fmus[c.get("startElement")], c.get("startConnector"), fmus[c.get("endElement")], c.get("endConnector")]
        for c in root.iter(f"{_SSD}Connection")
    ]
    outputs = [[fmus[full.split(".", 1)[0]], full.split(".", 1)[1], _container_output(full)] for full in record]
    return {
        "name": "container.fmu",
        "step_size": step,
        "auto_link": False,
        "auto_input": False,
        "auto_output": False,
        "auto_parameter": False,
        "fmu": sorted(fmus.values()),
        "link": links,
        "output": outputs,
        "start": start,
    }


def _container_output(full: str) -> str:
    """The container's output name for ``instance.variable``."""
    return full.replace(".", "__", 1)


def _fmucontainer() -> str:
    exe = Path(sys.executable).parent / "fmucontainer"
    if exe.is_file():
        return str(exe)
    found = shutil.which("fmucontainer")
    if found:
        return found
    raise HostUnavailable(
        "FMU container: fmu-manipulation-toolbox is not installed (pip install fmu-manipulation-toolbox)"
    )


def run_container(ssp, sc: Scenario, record=None, workdir=None) -> HostRun:
    """The scenario's FMUs inside an FMU Manipulation Toolbox container
    (``fmucontainer``, default parallel mode), the container run by FMPy."""
    from fmpy import simulate_fmu

    record = record or host_record(sc)
    exe = _fmucontainer()
    with tempfile.TemporaryDirectory(prefix="rc_container_") as tmp:
        work = Path(workdir or tmp).resolve()  # the command runs in it: a relative path would not resolve
        work.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(ssp) as zf:
            for n in zf.namelist():
                if n.startswith("resources/") and n.endswith(".fmu"):
                    (work / Path(n).name).write_bytes(zf.read(n))
        (work / "container.json").write_text(json.dumps(container_description(ssp, sc.step, record), indent=1))
        cmd = [exe, "-container", "container.json"]
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=work, timeout=600, check=False)
        if r.returncode != 0 or not (work / "container.fmu").is_file():
            raise RuntimeError(f"fmucontainer failed (exit {r.returncode}):\n{(r.stdout + r.stderr)[-3000:]}")
        t0 = _time.perf_counter()
        res = simulate_fmu(
            str(work / "container.fmu"),
            start_time=sc.start,
            stop_time=sc.stop,
            step_size=sc.step,
            output_interval=sc.step,
            output=[_container_output(full) for full in record],
        )
        wall = _time.perf_counter() - t0
    started = "fmucontainer -container container.json; fmpy.simulate_fmu('container.fmu')"
    cols = {full: np.asarray(res[_container_output(full)], float) for full in record}
    return HostRun("fmu-container", started, "jacobi", np.asarray(res["time"], float), cols, wall)


# --- comparison --------------------------------------------------------------------------------------------


def weighted_accelerations(sc: Scenario, run: HostRun, segments=("head", "pelvis")) -> dict:
    """``{segment: a_w}`` [m/s2]: the ISO 2631-1 frequency-weighted (Wk)
    r.m.s. vertical acceleration of ``run``, evaluated as ``python -m
    orchestrator run`` evaluates it (the scenario's discarded start-up
    included)."""
    from orchestrator.apps.run import evaluate_iso
    from orchestrator.engine.master import Result

    occ = sc.role("occupant")[0]
    cols = {f"{occ}.{s}_az": run.columns[f"{occ}.{s}_az"] for s in segments}
    res = Result(run.time, cols, {}, True, len(run.time), run.wall_time)
    sig = evaluate_iso(sc, res)["signals"]
    return {s: float(sig[f"{s}.z"]["aw"]) for s in segments}


def environment_note() -> str:
    """One line on this process's interpreter, for a report."""
    return f"Python {sys.version.split()[0]} ({os.path.realpath(sys.executable)})"


def with_host_record(sc: Scenario) -> Scenario:
    """``sc`` recording :func:`host_record` as well (for the FMPy runs and the export)."""
    import dataclasses

    return dataclasses.replace(sc, record=list(dict.fromkeys([*sc.record, *host_record(sc)])))


def host_matrix(sc: Scenario, fmu_paths: dict, workdir, hosts=HOSTS) -> list:
    """Run ``sc`` in every host of ``hosts`` and compare: one row per run,
    ``{"host", "started", "scheme", "a_w": {segment: value}, "vs_scenario":
    {segment: relative difference from the orchestrator with the scenario's
    scheme}, "vs_jacobi": {...from the orchestrator's jacobi run}, "road":
    largest |zr_fl| difference from the orchestrator's [m], "wall_time"}``,
    or ``{"host", "unavailable": reason}``. The SSP archive is exported into
    ``workdir``; the first two rows are the orchestrator's own runs."""
    from orchestrator.apps.ssp import export_ssp

    sc = with_host_record(sc)
    record = host_record(sc)
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    ssp = export_ssp(sc, fmu_paths, work / f"{Path(str(sc.path or 'scenario')).stem}.ssp")
    ref = run_fmpy(sc, fmu_paths)
    runs = [ref] + ([run_fmpy(sc, fmu_paths, "jacobi")] if sc.scheme != "jacobi" else [])
    jac = runs[-1]
    runners = {
        "libcosim": lambda: run_libcosim(ssp, sc, record),
        "ecos": lambda: run_ecos(ssp, sc, record, work / "ecos"),
        "fmu-container": lambda: run_container(ssp, sc, record, work / "container"),
    }
    rows = []
    for h in hosts:
        if h == "fmpy":
            continue
        try:
            runs.append(runners[h]())
        except HostUnavailable as exc:
            rows.append({"host": h, "unavailable": str(exc)})
    aw_ref, aw_jac = weighted_accelerations(sc, ref), weighted_accelerations(sc, jac)
    road = record[2] if len(record) > 2 else None
    out = []
    for run in runs:
        aw = weighted_accelerations(sc, run)
        row = {
            "host": run.host,
            "started": run.started,
            "scheme": run.scheme,
            "a_w": aw,
            "vs_scenario": {s: aw[s] / aw_ref[s] - 1.0 for s in aw},
            "vs_jacobi": {s: aw[s] / aw_jac[s] - 1.0 for s in aw},
            "wall_time": run.wall_time,
            "notes": run.notes,
        }
        if road:
            t = np.round(run.time / sc.step).astype(int)
            tr = np.round(ref.time / sc.step).astype(int)
            common, i, j = np.intersect1d(t, tr, return_indices=True)
            row["road"] = float(np.max(np.abs(run.columns[road][i] - ref.columns[road][j]))) if len(common) else None
        out.append(row)
    return out + rows
