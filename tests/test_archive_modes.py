"""Every member of every archive the project writes is readable by all users.

An FMU unpacked by one user and run by another (a shared build folder, a
CI cache, a container) fails when a member is stored 0600: the host cannot
read ``slavemodule.txt`` or the Python sources and, for pythonfmu, crashes.
Oracle: the Unix mode in each member's ``external_attr`` (what unzip and the
FMI hosts' unpackers restore), read straight from the zip directory."""

from __future__ import annotations

import io
import os
import stat
import zipfile

import pytest

pytestmark = pytest.mark.fmu


def _bad_members(data, where: str) -> list:
    """Members of the zip ``data`` (bytes or path) whose stored mode is not a
    regular file's 0644 (0755 under ``binaries/``), and the same for every
    FMU inside it."""
    bad = []
    src = io.BytesIO(data) if isinstance(data, bytes) else data
    with zipfile.ZipFile(src) as z:
        for info in z.infolist():
            mode = info.external_attr >> 16
            want = 0o755 if info.filename.startswith("binaries/") else 0o644
            if info.create_system != 3 or not stat.S_ISREG(mode) or stat.S_IMODE(mode) != want:
                bad.append(f"{where}:{info.filename} {oct(mode)} (system {info.create_system}), want {oct(want)}")
            if info.filename.endswith(".fmu"):
                bad += _bad_members(z.read(info.filename), f"{where}:{info.filename}")
    return bad


def test_every_member_of_every_built_fmu_is_readable_by_all(built_fmus):
    bad = []
    for name, path in built_fmus.items():
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, name
        bad += _bad_members(path, name)
        with zipfile.ZipFile(path) as z:  # the members pythonfmu itself stored 0600
            assert "resources/slavemodule.txt" in z.namelist(), name
    assert bad == []


@pytest.mark.parametrize("name", ["class_c_72kmh", "cushion_seat"])
def test_every_member_of_an_exported_ssp_is_readable_by_all(built_fmus, tmp_path, name):
    """Also the FMUs the export rewrites to carry a file (a measured profile,
    an occupant parameter file), and the archive itself under a private umask."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.ssp import export_ssp
    from ridecomfort_analysis.params import load_parameters, save_parameters

    sc = scn.load(shipped.scenario(name))
    profile = tmp_path / "profile.csv"
    profile.write_text("distance,left,right\n0,0,0\n100,0.01,0.01\n")
    os.chmod(profile, 0o600)  # the user's own file: the archive's copy is still readable by all
    custom = save_parameters(load_parameters("initial"), tmp_path / "passenger.toml")
    sc.fmus["road"].parameters.update(mode="csv", profile_file=str(profile))
    sc.fmus["occupant"].parameters["parameter_set"] = str(custom)
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    old = os.umask(0o077)
    try:
        ssp = export_ssp(sc, paths, tmp_path / f"{name}.ssp")
    finally:
        os.umask(old)
    assert stat.S_IMODE(ssp.stat().st_mode) == 0o644
    with zipfile.ZipFile(ssp) as z:
        fmus = z.namelist()
        assert {"resources/road_road.fmu", f"resources/{sc.fmus['occupant'].fmu}_occupant.fmu"} <= set(fmus), fmus
    assert _bad_members(ssp, ssp.name) == []
