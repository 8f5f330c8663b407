"""The project installs like any other package: a wheel built from this
checkout, installed into a fresh virtual environment, runs every command
from an empty folder, with the source tree nowhere on the path.

The fresh environment gets the wheel itself with ``pip install --no-deps``;
its dependencies (numpy, FMPy, pythonfmu, ...) are made visible through one
``.pth`` line naming this test environment's site-packages, so the test
needs no network and takes seconds. That folder holds no ridecomfort code
(the project is installed editable here: its finder is a ``.pth`` hook,
which a ``.pth`` *line* does not run), and the test checks that every
ridecomfort module is imported from the fresh environment.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.slow, pytest.mark.fmu]

#: what a command needs at run time, by path inside the wheel
REQUIRED_IN_WHEEL = (
    "orchestrator/fmubuild/builder.py",
    "orchestrator/scenarios/class_c_72kmh.toml",
    "orchestrator/scenarios/harmonic_5hz.toml",
    "orchestrator/studies/quick_speed_class.toml",
    "ridecomfort_fmus/ridecomfort_fmi.py",
    "ridecomfort_fmus/occupant/occupant_fmu.py",
    "ridecomfort_fmus/occupant/README.md",
    "ridecomfort_fmus/road/road_fmu.py",
    "ridecomfort_fmus/vehicle/full_car_fmu.py",
    "ridecomfort_fmus/vehicle/half_car_fmu.py",
    "ridecomfort_fmus/native/fmi2_python_loader.c",
    "ridecomfort_fmus/vehicle/quarter_car_fmu.py",
    "ridecomfort_analysis/data/params/identified.toml",
    "ridecomfort_analysis/data/ensembles/identified/manifest.json",
    "ridecomfort_analysis/data/ensembles/identified/member_000.toml",
    "ridecomfort_analysis/data/ensembles/identified/member_049.toml",
    "orchestrator/scenarios/class_c_72kmh_ensemble.toml",
    "ridecomfort_analysis/data/target_stht_am_br1998.csv",
    "ridecomfort_analysis/data/iso2631_1985_fdp_boundary_vertical.csv",
    "ridecomfort_core/occupant.py",
)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(python, env, workdir)`` of a fresh venv holding only the wheel."""
    base = tmp_path_factory.mktemp("wheel")
    dist = base / "dist"
    # built from a copy of the checkout: setuptools writes build/ and *.egg-info beside the sources
    src = base / "src"
    junk = shutil.ignore_patterns(".git", ".venv", ".ci-venv", "build", "dist", "out", "*.egg-info", "__pycache__")
    shutil.copytree(ROOT, src, ignore=junk)
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(src), "-w", str(dist)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    (wheel,) = dist.glob("ridecomfort-*.whl")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    # without PYTHONPATH: a checkout on it (with its ridecomfort.egg-info) would make pip
    # find the project "already satisfied" and install nothing
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        capture_output=True,
        text=True,
        check=False,
        env=clean,
    )
    assert r.returncode == 0, r.stderr
    fresh_site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    (Path(fresh_site) / "_ridecomfort_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = base / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "RIDECOMFORT_FMU_DIR")}
    env["XDG_CACHE_HOME"] = str(base / "user-cache")  # the per-user cache, inside the test's folder
    env["MPLBACKEND"] = "Agg"
    return {"python": py, "env": env, "work": work, "wheel": wheel, "site": Path(fresh_site), "base": base}


def _run(inst, *args, timeout=300):
    r = subprocess.run(
        [str(inst["python"]), *args],
        cwd=inst["work"],
        env=inst["env"],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    assert r.returncode == 0, (
        f"{' '.join(map(str, args))} exited {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    )
    return r


def test_wheel_holds_everything_the_commands_need(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    missing = [n for n in REQUIRED_IN_WHEEL if n not in names]
    assert not missing, f"not in the wheel: {missing}"
    assert not any(n.endswith(".fmu") for n in names), "built FMUs must not ship in the wheel"


def test_code_comes_from_the_fresh_environment_not_the_checkout(installed):
    code = (
        "import json, sys, orchestrator, orchestrator.fmubuild.builder as b, ridecomfort, ridecomfort_core, ridecomfort_fmus; "
        "print(json.dumps({'files': [m.__file__ for m in (orchestrator, ridecomfort, ridecomfort_core, "
        "ridecomfort_fmus)], 'path': sys.path, 'fmu_dir': str(b.default_out_dir()), "
        "'checkout': str(b.source_checkout())}))"
    )
    info = json.loads(_run(installed, "-c", code).stdout)
    for f in info["files"]:
        assert Path(f).is_relative_to(installed["site"]), f
    assert not any(Path(p).resolve() == ROOT for p in info["path"] if p), "the source tree is on sys.path"
    assert info["checkout"] == "None"
    assert Path(info["fmu_dir"]) == Path(installed["env"]["XDG_CACHE_HOME"]) / "ridecomfort" / "fmus"


def test_default_scenario_and_check_from_an_empty_folder(installed):
    r = _run(installed, "-m", "orchestrator", "run", "--quiet")
    assert "complete:" in r.stdout and "head.z" in r.stdout
    summary = json.loads((installed["work"] / "out" / "class_c_72kmh" / "summary.json").read_text())
    assert summary["complete"] and summary["iso2631"]["signals"]["head.z"]["aw"] > 0
    cache = Path(installed["env"]["XDG_CACHE_HOME"]) / "ridecomfort" / "fmus"
    assert {p.name for p in cache.glob("*.fmu")} >= {"road.fmu", "full_car.fmu", "occupant.fmu"}
    assert not list(installed["site"].rglob("*.fmu")), "FMUs were built into site-packages"
    r = _run(installed, "-m", "orchestrator", "check")
    scripts = [n for n in zipfile.ZipFile(installed["wheel"]).namelist() if n.endswith("_fmu.py")]
    assert f"OK: {len(scripts)} FMU(s)" in r.stdout, r.stdout[-2000:]  # every FMU the wheel can build


def test_foreign_or_stale_build_in_the_cache_is_rebuilt(installed):
    cache = Path(installed["env"]["XDG_CACHE_HOME"]) / "ridecomfort" / "fmus"
    cache.mkdir(parents=True, exist_ok=True)
    (cache / "road.fmu").write_bytes(b"not an FMU: something else left this here")
    _run(installed, "-m", "orchestrator", "run", "harmonic_5hz", "--quiet")
    with zipfile.ZipFile(cache / "road.fmu") as zf:
        info = json.loads(zf.read("resources/build_info.json"))
    assert info["name"] == "road" and info["git"] == "nogit"  # built from the installed package


def test_every_command_runs_from_the_wheel(installed):
    w = installed["work"]
    _run(installed, "-m", "orchestrator", "validate", "harmonic_5hz")
    _run(installed, "-m", "orchestrator", "validate", "quick_speed_class")
    r = _run(installed, "-m", "orchestrator", "sweep", "quick_speed_class", "--quiet", "--workers", "2")
    assert "9 ok, 0 failed" in r.stdout, r.stdout
    _run(installed, "-m", "orchestrator", "export-ssp", "class_c_72kmh", "class_c.ssp")
    assert zipfile.ZipFile(w / "class_c.ssp").namelist()
    _run(installed, "-m", "orchestrator", "fit", "--swarm", "8", "--iterations", "3", "--out", "fitted.toml")
    assert "[fit]" in (w / "fitted.toml").read_text()
    _run(installed, "-m", "orchestrator", "report", "--fast", "--out", "report")
    assert (w / "report" / "report.html").stat().st_size > 100_000
    if not (w / "out" / "harmonic_5hz" / "results.csv").exists():
        _run(installed, "-m", "orchestrator", "run", "harmonic_5hz", "--quiet")
    r = _run(installed, "-m", "orchestrator", "iso2631", "out/harmonic_5hz/results.csv", "--column", "occupant.head_az")
    assert "a_w" in r.stdout or "aw" in r.stdout
    _run(installed, "-m", "orchestrator", "response", "--points", "5")
    _run(installed, "-m", "orchestrator.fmubuild.builder", "road")  # the package's builder, as build_fmus.py runs it
    console = installed["python"].parent / "ridecomfort"
    r = subprocess.run(
        [str(console), "--help"], cwd=w, env=installed["env"], capture_output=True, text=True, check=False
    )
    assert r.returncode == 0 and "run" in r.stdout
