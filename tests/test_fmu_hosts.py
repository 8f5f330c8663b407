"""Third-party FMI hosts run the occupant and road FMUs and match FMPy:

* OSP libcosim through ``libcosimpy`` (C++ master, in this process);
* the Ecos command-line simulator from ``ecospy`` (a native executable with
  no Python of its own: libpython preloaded, site-packages on PYTHONPATH, see
  ``orchestrator.fmubuild.compliance.native_host_environment``), on an SSP archive
  wiring the road to the occupant;
* one FMPy process holding our FMUs and an FMU built by pythonfmu 0.6
  (installed from PyPI into a virtual environment of its own): each runs its
  own pythonfmu runtime.

Skipped, with the reason, only when a host cannot be installed here.
"""

from __future__ import annotations

import io
import json
import math
import os
import shutil
import stat
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import import_or_skip

from orchestrator.engine.fmuhost import FmuInstance
from orchestrator.fmubuild.compliance import native_host_environment

pytestmark = pytest.mark.fmu

H = 1e-3  # [s]
N = 300
F_SEAT = 5.0  # [Hz] seat sine driving the occupant
A_SEAT = 1e-3  # [m]


def _seat(t):
    w = 2 * math.pi * F_SEAT
    s, c = math.sin(w * t), math.cos(w * t)
    return A_SEAT * s, A_SEAT * w * c, -A_SEAT * w * w * s


# --- libcosim ----------------------------------------------------------------------------------------------


def test_libcosim_runs_road_and_occupant_like_fmpy(built_fmus):
    import_or_skip("libcosimpy.CosimExecution", "pip install libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(round(H * 1e9))  # [ns]
    road = ex.add_local_slave(CosimLocalSlave(fmu_path=str(built_fmus["road"]), instance_name="road"))
    occ = ex.add_local_slave(CosimLocalSlave(fmu_path=str(built_fmus["occupant"]), instance_name="occupant"))
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(road)}
    vo = {v.name.decode(): v.reference for v in ex.slave_variables(occ)}
    ex.real_initial_value(road, vr["frequency"], 3.0)  # non-default parameters reach the FMU
    ex.real_initial_value(road, vr["amplitude"], 0.01)
    ex.boolean_initial_value(road, vr["rear_delayed"], True)
    ex.real_initial_value(occ, vo["backrest_angle"], 18.0)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    road_out = ["zr_fl", "zr_rl", "vr_fl"]
    occ_out = ["head_az", "pelvis_z", "force_total_z"]
    seat = [vo[n] for n in ("seat_z", "seat_vz", "seat_az")]
    got = []
    for k in range(N):
        man.slave_real_values(occ, seat, list(_seat(k * H)))  # applied at the start of this step
        assert ex.step()
        got.append(
            obs.last_real_values(road, [vr[n] for n in road_out]) + obs.last_real_values(occ, [vo[n] for n in occ_out])
        )
    assert ex.status().current_time == N * round(H * 1e9)
    want = []
    with FmuInstance(built_fmus["road"], "road") as r, FmuInstance(built_fmus["occupant"], "occupant") as o:
        r.initialize(frequency=3.0, amplitude=0.01, rear_delayed=True)
        o.initialize(backrest_angle=18.0)
        for k in range(N):
            z, v, a = _seat(k * H)
            o.set(seat_z=z, seat_vz=v, seat_az=a)
            r.slave.doStep(k * H, H)
            o.slave.doStep(k * H, H)
            want.append(r.get(*road_out) + o.get(*occ_out))
    got, want = np.array(got), np.array(want)
    assert np.max(np.abs(want[:, 1] - want[:, 0])) > 1e-3  # the rear delay is in effect
    scale = np.max(np.abs(want), axis=0)
    assert np.all(scale > 0)
    # same FMUs, same inputs: equal up to rounding (libcosim's integer-nanosecond clock gives h and t that may
    # differ from FMPy's in the last bit, hence a step matrix differing at the 1e-16 level)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * float(scale.min()))


# --- Ecos (native executable) ------------------------------------------------------------------------------


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="road_occupant">
  <ssd:System name="road_occupant">
    <ssd:Elements>
      <ssd:Component name="road" source="resources/road.fmu">
        <ssd:Connectors>
          <ssd:Connector name="zr_fl" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="vr_fl" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="initialValues">
                <ssv:Parameters>
                  <ssv:Parameter name="frequency"><ssv:Real value="{frequency}"/></ssv:Parameter>
                  <ssv:Parameter name="amplitude"><ssv:Real value="{amplitude}"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="occupant" source="resources/occupant.fmu">
        <ssd:Connectors>
          <ssd:Connector name="seat_z" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="seat_vz" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="road" startConnector="zr_fl" endElement="occupant" endConnector="seat_z"/>
      <ssd:Connection startElement="road" startConnector="vr_fl" endElement="occupant" endConnector="seat_vz"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
"""


def _ecos_binary(tmp: Path) -> Path:
    """The Ecos CLI (:func:`orchestrator.apps.hosts.ecos_executable`), or the test
    skipped naming what is missing (ecospy, or Debian's libtbb12)."""
    from orchestrator.apps.hosts import HostUnavailable, ecos_executable

    try:
        return ecos_executable(tmp)
    except HostUnavailable as exc:
        pytest.skip(str(exc))


def test_ecos_cli_runs_road_into_occupant_like_fmpy(built_fmus, tmp_path):
    exe = _ecos_binary(tmp_path)
    try:
        env = native_host_environment()
    except FileNotFoundError as exc:
        pytest.skip(str(exc))
    frequency, amplitude, stop = 4.0, 0.002, N * H
    ssp = tmp_path / "road_occupant.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", SSD.format(frequency=frequency, amplitude=amplitude, stop=stop))
        zf.write(built_fmus["road"], "resources/road.fmu")
        zf.write(built_fmus["occupant"], "resources/occupant.fmu")
    r = subprocess.run(
        [
            str(exe),
            "simulate",
            "--path",
            str(ssp),
            "--stopTime",
            repr(stop),
            "--stepSize",
            repr(H),
            "--noParallel",
            "--parameterSet",
            "initialValues",
            "--logLevel",
            "warn",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    csv = tmp_path / "road_occupant.csv"
    assert csv.is_file(), r.stdout + r.stderr
    data = np.genfromtxt(csv, delimiter=",", names=True, autostrip=True)
    cols = {n.replace("REAL", ""): n for n in data.dtype.names}
    names = ["head_az", "force_seat_pan_z", "thorax_ax"]
    got = np.column_stack([data[cols["roadzr_fl"]]] + [data[cols[f"occupant{n}"]] for n in names])
    np.testing.assert_allclose(data["time"], np.arange(len(data)) * H, atol=1e-9)
    # FMPy replica of Ecos's fixed-step loop: outputs of t_k transferred to inputs, recorded, then all step
    want = []
    with FmuInstance(built_fmus["road"], "road") as rd, FmuInstance(built_fmus["occupant"], "occupant") as oc:
        rd.initialize(frequency=frequency, amplitude=amplitude)
        oc.initialize()
        for k in range(len(data)):
            z, v = rd.get("zr_fl", "vr_fl")
            oc.set(seat_z=z, seat_vz=v)
            want.append([z] + oc.get(*names))
            rd.slave.doStep(k * H, H)
            oc.slave.doStep(k * H, H)
    want = np.array(want)
    assert np.max(np.abs(want[:, 1])) > 0.1  # the occupant moves [m/s2]
    # Ecos writes 6 decimals: agreement to the CSV's rounding (5e-7 absolute)
    np.testing.assert_allclose(got, want, rtol=0, atol=6e-7)


# --- what a built FMU carries ------------------------------------------------------------------------------


def test_built_fmus_carry_python_under_private_names_compressed_and_readable(built_fmus):
    from orchestrator.fmubuild.builder import BUNDLED, FMU_MODE

    for name, path in built_fmus.items():
        assert stat.S_IMODE(path.stat().st_mode) == FMU_MODE == 0o644, name
        with zipfile.ZipFile(path) as zf:
            info = json.loads(zf.read("resources/build_info.json"))
            mods = info["python_modules"]
            assert sorted(mods) == sorted(BUNDLED), name
            assert len(set(mods.values())) == 4 and all(m != plain for plain, m in mods.items()), mods
            tops = {n.split("/")[1].removesuffix(".py") for n in zf.namelist() if n.startswith("resources/")}
            python = {
                t for t in tops if any(n.startswith(f"resources/{t}") and n.endswith(".py") for n in zf.namelist())
            }
            assert python == {mods["ridecomfort_core"], mods["ridecomfort_fmi"], mods["script"], mods["pythonfmu"]}
            assert zf.read("resources/slavemodule.txt").decode() == mods["script"]
            for n in zf.namelist():
                if n.endswith(".py"):  # no import of a plain name is left in any bundled file
                    text = zf.read(n).decode()
                    for plain in ("ridecomfort_core", "ridecomfort_fmi", "pythonfmu"):
                        assert not any(
                            line.lstrip().startswith((f"from {plain} ", f"from {plain}.", f"import {plain}"))
                            for line in text.splitlines()
                        ), (name, n, plain)
            stored = [i.filename for i in zf.infolist() if i.compress_type != zipfile.ZIP_DEFLATED]
            assert stored == [], (name, stored)


_GAIN06 = textwrap.dedent(
    """
    from pythonfmu import Fmi2Causality, Fmi2Slave, Real


    class Gain06(Fmi2Slave):
        author = "ridecomfort tests"
        description = "y = gain * u; t = the time at the end of the last step"

        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.gain = 3.0
            self.u = 0.0
            self.y = 0.0
            self.t = 0.0
            self.register_variable(Real("gain", causality=Fmi2Causality.parameter, variability="tunable"))
            self.register_variable(Real("u", causality=Fmi2Causality.input))
            self.register_variable(Real("y", causality=Fmi2Causality.output))
            self.register_variable(Real("t", causality=Fmi2Causality.output))

        def do_step(self, current_time, step_size):
            self.y = self.gain * self.u
            self.t = current_time + step_size
            return True
    """
)

_MIXED_HOST = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from fmpy import simulate_fmu

    order, ours, other = sys.argv[1], sys.argv[2], sys.argv[3]
    out = {}
    for who in order:
        if who == "x":
            u = np.array([(0.0, 2.0), (1.0, 2.0)], dtype=[("time", float), ("u", float)])
            r = simulate_fmu(other, stop_time=0.01, step_size=1e-3, output_interval=1e-3, input=u,
                             start_values={"gain": 4.0}, output=["y", "t"])
            out["other"] = [r["time"].tolist(), r["y"].tolist(), r["t"].tolist()]
        else:
            r = simulate_fmu(ours, stop_time=0.05, output_interval=1e-3,
                             start_values={"mode": "harmonic", "amplitude": 0.01, "frequency": 5.0},
                             output=["zr_fl"])
            out["ours"] = [r["time"].tolist(), r["zr_fl"].tolist()]
    pf = sys.modules.get("pythonfmu")
    out["pythonfmu"] = [getattr(pf, "__version__", None), getattr(pf, "__file__", None)]
    out["private"] = sorted(m for m in sys.modules if m.startswith("pythonfmu_"))
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def pythonfmu06_fmu(tmp_path_factory):
    """An FMU built by pythonfmu 0.6.5 from PyPI, in a virtual environment of its own."""
    root = tmp_path_factory.mktemp("pythonfmu06")
    venv = root / "venv"
    r = subprocess.run([sys.executable, "-m", "venv", str(venv)], capture_output=True, text=True, check=False)
    if r.returncode != 0:
        pytest.skip(f"cannot make a virtual environment for pythonfmu 0.6: {r.stderr.strip()[-500:]}")
    py = venv / "bin" / "python"
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", "pythonfmu==0.6.5"],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    if r.returncode != 0:
        pytest.skip(f"pip cannot install pythonfmu 0.6.5 here: {r.stderr.strip()[-500:]}")
    (root / "gain06_fmu.py").write_text(_GAIN06)
    r = subprocess.run(
        [str(py), "-m", "pythonfmu", "build", "-f", "gain06_fmu.py", "-d", str(root / "out")],
        capture_output=True,
        text=True,
        cwd=root,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return root / "out" / "Gain06.fmu"


@pytest.mark.slow
@pytest.mark.parametrize("order", ["ox", "xo"], ids=["ours-first", "pythonfmu06-first"])
def test_an_fmu_of_pythonfmu_06_and_ours_run_side_by_side(built_fmus, pythonfmu06_fmu, order, tmp_path):
    """A pythonfmu 0.6 FMU imports the plain ``pythonfmu`` package from its
    resources; 0.7's ``setup_experiment`` takes other arguments, so an FMU
    that left 0.7's runtime under that name made the other one die in
    ``fmi2SetupExperiment``. In one FMPy process, in either order, each
    gives its own result, and the only plain ``pythonfmu`` loaded is the
    0.6 FMU's."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # FMPy and numpy only, not this project
    r = subprocess.run(
        [sys.executable, "-c", _MIXED_HOST, order, str(built_fmus["road"]), str(pythonfmu06_fmu)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    t, y, t_end = (np.array(v) for v in out["other"])
    np.testing.assert_allclose(y[1:], 4.0 * 2.0, rtol=0, atol=0)  # gain 4 (set) times u 2: exact
    np.testing.assert_allclose(t_end[1:], t[1:], rtol=0, atol=1e-12)  # its do_step saw the right times
    t, z = (np.array(v) for v in out["ours"])
    assert np.max(np.abs(z)) > 5e-3
    np.testing.assert_allclose(z, 0.01 * np.sin(2 * np.pi * 5.0 * t), rtol=0, atol=1e-12)  # harmonic road
    version, where = out["pythonfmu"]
    assert version == "0.6.5", out["pythonfmu"]
    assert "resources" in Path(where).parts, where  # the 0.6 FMU's own copy, not an installed one
    assert len(out["private"]) >= 1 and all(m.startswith("pythonfmu_road_") for m in out["private"])


# --- SSP export that third-party masters apply, and the host matrix ----------------------------------------

_SSD_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
STOP = 6.0  # [s] of the class C and harmonic scenarios in the host tests (2 s start-up discarded)


def _scenario(name, stop=STOP, **road):
    import tomllib

    from orchestrator.apps import hosts, shipped
    from orchestrator.apps import scenario as scn

    path = shipped.scenario(name)
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    doc["experiment"]["stop"] = stop
    doc.setdefault("iso2631", {})["discard_initial"] = min(doc.get("iso2631", {}).get("discard_initial", 0.0), stop / 2)
    doc.setdefault("road", {}).update(road)
    return hosts.with_host_record(scn.parse(doc, path))


def _fmus_for(sc, built_fmus):
    return {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}


def _profile(tmp: Path) -> Path:
    """A measured-profile CSV: two tracks of a 0.3 m-wavelength ... 8 m-wavelength mix, 400 m."""
    x = np.arange(0.0, 400.0, 0.05)
    left = 0.004 * np.sin(2 * np.pi * x / 8.0) + 0.001 * np.sin(2 * np.pi * x / 1.3)
    right = 0.003 * np.sin(2 * np.pi * x / 6.0 + 1.0)
    path = tmp / "measured road.csv"
    path.write_text(
        "# synthetic test profile\ndistance,left,right\n"
        + "".join(f"{a:.17g},{b:.17g},{c:.17g}\n" for a, b, c in zip(x, left, right))
    )
    return path


def test_ssp_export_one_parameter_set_every_unit_defined_and_the_profile_carried(built_fmus, tmp_path):
    import xml.etree.ElementTree as ET

    from orchestrator.apps.ssp import PARAMETER_SET, export_ssp

    csv = _profile(tmp_path)
    sc = _scenario("class_c_72kmh", mode="csv", profile_file=str(csv))
    for k in ("road_class", "seed"):
        sc.fmus["road"].parameters.pop(k, None)
    sc.record += ["vehicle.pitch", "vehicle.pitch_acc"]  # rad and rad/s2 on connectors
    sc.fmus["vehicle"].parameters["antiroll_stiffness_front"] = 1.0e4  # N.m/rad on a value
    ssp = export_ssp(sc, _fmus_for(sc, built_fmus), tmp_path / "out" / "csv_road.ssp")
    with zipfile.ZipFile(ssp) as zf:
        text = zf.read("SystemStructure.ssd").decode()
        root = ET.fromstring(text)
        sources = {c.get("name"): c.get("source") for c in root.iter(f"{{{_SSD_NS['ssd']}}}Component")}
        road_fmu = zipfile.ZipFile(io.BytesIO(zf.read(sources["road"])))
        names = set(zf.namelist())
    # one parameter-set name for every component that has values
    sets = [s.get("name") for s in root.iter(f"{{{_SSD_NS['ssv']}}}ParameterSet")]
    assert sets == [PARAMETER_SET] * 3, sets
    # every unit named is defined, with its SI exponents
    units = {u.get("name"): u.find("ssc:BaseUnit", _SSD_NS).attrib for u in root.iter(f"{{{_SSD_NS['ssc']}}}Unit")}
    named = {e.get("unit") for e in root.iter() if e.get("unit")}
    assert named <= set(units) and {"rad", "rad/s2", "N.m/rad", "deg", "m/s2"} <= named
    assert units["rad"] == {"rad": "1"}
    assert units["rad/s2"] == {"s": "-2", "rad": "1"}
    assert units["N.m/rad"] == {"kg": "1", "m": "2", "s": "-2", "rad": "-1"}
    assert units["deg"] == {"rad": "1", "factor": repr(math.pi / 180)}
    # the profile travels inside the road FMU; no path of this machine in the archive
    assert str(tmp_path) not in text and "measured road.csv" in text
    value = next(
        p.find("ssv:String", _SSD_NS).get("value")
        for p in root.iter(f"{{{_SSD_NS['ssv']}}}Parameter")
        if p.get("name") == "profile_file"
    )
    assert value == "ssp_files/measured road.csv"
    assert road_fmu.read(f"resources/{value}") == csv.read_bytes()
    assert sources["road"] == "resources/road_road.fmu" and sources["vehicle"] == "resources/full_car.fmu"
    assert set(sources.values()) <= names


@pytest.fixture(scope="module")
def ecos_dir(tmp_path_factory):
    from orchestrator.apps.hosts import HostUnavailable, ecos_executable

    folder = tmp_path_factory.mktemp("ecos")
    try:
        ecos_executable(folder)
    except HostUnavailable as exc:
        pytest.skip(str(exc))
    return folder


def test_ecos_env_i_runs_the_exported_class_c_ssp_like_the_orchestrator(built_fmus, ecos_dir, tmp_path):
    """``env -i $ECOS`` (no LD_PRELOAD, no PYTHONPATH) on the exported class C
    archive: the road is the scenario's ISO 8608 profile (not the FMU's
    default 2 Hz sine, which applies when the parameter set is not), head
    a_w within 1 % of the orchestrator's run and 1e-6 of its Jacobi run."""
    from orchestrator.apps import hosts
    from orchestrator.apps.ssp import export_ssp

    sc = _scenario("class_c_72kmh")
    fmus = _fmus_for(sc, built_fmus)
    ssp = export_ssp(sc, fmus, tmp_path / "class_c.ssp")
    ecos = hosts.run_ecos(ssp, sc, workdir=ecos_dir / "run")
    assert ecos.started.startswith("env -i $ECOS simulate")
    gs, jac = hosts.run_fmpy(sc, fmus), hosts.run_fmpy(sc, fmus, "jacobi")
    np.testing.assert_allclose(ecos.time, gs.time, rtol=0, atol=1e-9)
    zr = gs.columns["road.zr_fl"]
    assert np.std(zr) > 1e-3  # [m] a class C road moves the wheel by millimetres
    np.testing.assert_allclose(ecos.columns["road.zr_fl"], zr, rtol=0, atol=6e-7)  # CSV: 6 decimals
    aw, aw_gs, aw_jac = (hosts.weighted_accelerations(sc, r) for r in (ecos, gs, jac))
    assert aw["head"] == pytest.approx(aw_gs["head"], rel=0.01)
    assert aw["head"] == pytest.approx(aw_jac["head"], rel=1e-6)
    assert aw["pelvis"] == pytest.approx(aw_jac["pelvis"], rel=5e-3)  # sampled after new inputs: measured 0.04 %
    # the check can fail: a set name the archive does not have applies nothing, and the road is the default
    bare = hosts.run_ecos(ssp, sc, workdir=ecos_dir / "bare", parameter_set="no-such-set")
    assert np.max(np.abs(bare.columns["road.zr_fl"] - zr)) > 1e-3


def test_libcosim_applies_the_exported_parameters(built_fmus, tmp_path):
    """libcosim applies the inline parameter set: the harmonic road of the
    scenario (25 mm at 5 Hz) reaches the wheels; head and pelvis a_w as the
    orchestrator's Jacobi run (libcosim feeds last-step values)."""
    from orchestrator.apps import hosts
    from orchestrator.apps.ssp import export_ssp

    import_or_skip("libcosimpy.CosimExecution", "pip install libcosimpy")
    sc = _scenario("harmonic_5hz")
    fmus = _fmus_for(sc, built_fmus)
    ssp = export_ssp(sc, fmus, tmp_path / "harmonic.ssp")
    lc = hosts.run_libcosim(ssp, sc)
    jac = hosts.run_fmpy(sc, fmus, "jacobi")
    np.testing.assert_allclose(lc.time, jac.time, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lc.columns["road.zr_fl"], 0.025 * np.sin(2 * np.pi * 5.0 * lc.time), rtol=0, atol=1e-12)
    aw, aw_jac = hosts.weighted_accelerations(sc, lc), hosts.weighted_accelerations(sc, jac)
    # same FMUs, same scheme: equal up to libcosim's integer-nanosecond clock (1e-11 m/s2 per sample)
    assert aw["head"] == pytest.approx(aw_jac["head"], rel=1e-6)
    assert aw["pelvis"] == pytest.approx(aw_jac["pelvis"], rel=1e-6)


def test_ecos_reads_the_profile_carried_in_the_archive(built_fmus, ecos_dir, tmp_path):
    """A csv road exported with a file of this machine: Ecos runs the archive
    from another folder, with the file gone, and the road is the profile."""
    from orchestrator.apps import hosts
    from orchestrator.apps.ssp import export_ssp

    csv = _profile(tmp_path)
    sc = _scenario("class_c_72kmh", stop=3.0, mode="csv", profile_file=str(csv))
    for k in ("road_class", "seed"):
        sc.fmus["road"].parameters.pop(k, None)
    fmus = _fmus_for(sc, built_fmus)
    ref = hosts.run_fmpy(sc, fmus, "jacobi")
    ssp = export_ssp(sc, fmus, tmp_path / "csv_road.ssp")
    csv.unlink()
    run = hosts.run_ecos(ssp, sc, workdir=ecos_dir / "csv")
    zr = ref.columns["road.zr_fl"]
    assert np.max(np.abs(zr)) > 1e-3
    np.testing.assert_allclose(run.columns["road.zr_fl"], zr, rtol=0, atol=6e-7)


def test_ecos_reads_the_occupant_parameter_file_carried_in_the_archive(built_fmus, ecos_dir, tmp_path):
    """An occupant on a parameter file of this machine (the ``initial`` set,
    not the default): Ecos runs the archive from another folder with the file
    gone, and head a_w is the orchestrator's Jacobi run on that file, not the
    default set's (which Ecos got, or zeros, when the archive named the path)."""
    from orchestrator.apps import hosts
    from orchestrator.apps.ssp import export_ssp
    from ridecomfort_analysis.params import load_parameters, save_parameters

    custom = save_parameters(load_parameters("initial"), tmp_path / "passenger.toml")
    sc = _scenario("harmonic_5hz", stop=3.0)
    fmus = _fmus_for(sc, built_fmus)
    default = hosts.run_fmpy(sc, fmus, "jacobi")
    sc.fmus["occupant"].parameters["parameter_set"] = str(custom)
    ref = hosts.run_fmpy(sc, fmus, "jacobi")
    ssp = export_ssp(sc, fmus, tmp_path / "custom_set.ssp")
    custom.unlink()
    run = hosts.run_ecos(ssp, sc, workdir=ecos_dir / "custom_set")
    aw, aw_ref, aw_default = (hosts.weighted_accelerations(sc, r) for r in (run, ref, default))
    assert aw["head"] == pytest.approx(aw_ref["head"], rel=1e-6)
    assert abs(aw_default["head"] / aw_ref["head"] - 1) > 1e-3  # the file matters


@pytest.mark.slow
@pytest.mark.parametrize("name", ["class_c_72kmh", "class_c_72kmh_quarter_car", "harmonic_5hz"])
def test_host_matrix_rows_agree_with_the_orchestrator(built_fmus, name, tmp_path):
    """Every available host runs the exported scenario: head and pelvis a_w
    within 1 % of the orchestrator's run; hosts that feed last-step values
    (all of them) within 1e-6 of its Jacobi run (Ecos's pelvis: 0.5 %, see
    below); the road each ran is the scenario's."""
    from orchestrator.apps import hosts

    sc = _scenario(name)
    rows = hosts.host_matrix(sc, _fmus_for(sc, built_fmus), tmp_path)
    ran = [r for r in rows if "unavailable" not in r]
    assert [r["host"] for r in ran[:2]] == ["fmpy", "fmpy"]
    assert {r["host"] for r in ran} >= {"fmpy", "libcosim"}, rows
    for r in ran:
        for seg in ("head", "pelvis"):
            assert abs(r["vs_scenario"][seg]) < 0.01, r
        assert r["road"] < 6e-7, r  # the scenario's road, to the CSV rounding of Ecos
        if r["scheme"] == "jacobi":
            assert abs(r["vs_jacobi"]["head"]) < 1e-6, r
            # Ecos samples an output after it has set the inputs of the same time, the orchestrator before; the
            # pelvis, on the stiff seat contact, feels that most (measured up to 0.18 %); the others sample alike
            assert abs(r["vs_jacobi"]["pelvis"]) < (5e-3 if r["host"] == "ecos" else 1e-6), r
    assert abs(ran[0]["vs_jacobi"]["head"]) > 1e-4  # Gauss-Seidel and Jacobi differ: the comparison can tell


ORDINARY_PATH = "/usr/bin:/bin"


def _patched(ssp: Path, dest: Path, ssd=None, hint=None) -> Path:
    """A copy of the archive ``ssp``: its SSD through ``ssd(text) -> text``,
    and each FMU's ``resources/python_hint.txt`` lines ``key=value``
    replaced by those of ``hint`` (a dict)."""
    with zipfile.ZipFile(ssp) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "SystemStructure.ssd" and ssd:
                data = ssd(data.decode()).encode()
            elif item.filename.endswith(".fmu") and hint:
                buf = io.BytesIO()
                with zipfile.ZipFile(io.BytesIO(data)) as fin, zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as fout:
                    for member in fin.infolist():
                        body = fin.read(member.filename)
                        if member.filename == "resources/python_hint.txt":
                            lines = body.decode().splitlines()
                            keys = {ln.partition("=")[0] for ln in lines}
                            lines = [
                                f"{k}={hint[k]}" if k in hint else ln for ln in lines for k in [ln.partition("=")[0]]
                            ]
                            lines += [f"{k}={v}" for k, v in hint.items() if k not in keys]
                            body = ("\n".join(lines) + "\n").encode()
                        fout.writestr(member, body)
                data = buf.getvalue()
            zout.writestr(item, data)
    return dest


def _another_python3(path: str) -> str:
    """The ``python3`` on ``path`` if it is another installation than the
    one this test runs on (the FMUs' build), else a skip saying so."""
    exe = shutil.which("python3", path=path)
    if exe is None:
        pytest.skip(f"no python3 on PATH={path}: nothing that could mislead the FMUs' interpreter")
    r = subprocess.run([exe, "-c", "import sys; print(sys.base_prefix)"], capture_output=True, text=True, check=False)
    if r.returncode == 0 and os.path.realpath(r.stdout.strip()) == os.path.realpath(sys.base_prefix):
        pytest.skip(f"{exe} is the building interpreter's own installation; the test needs another one")
    return exe


def test_ecos_with_an_ordinary_path_runs_the_class_c_ssp_like_the_orchestrator(built_fmus, ecos_dir, tmp_path):
    """The archive as a user exports it (``python -m orchestrator
    export-ssp``), run by the Ecos CLI with PATH=/usr/bin:/bin, whose python3
    (Debian's here) is another installation than the one the FMUs were built
    with (pyenv's): the embedded interpreter took its home from that python3
    and every FMU failed to start ("No module named 'math'"). The loader gives
    it the build's home: head a_w within 1 % of the orchestrator's run and
    1e-6 of its Jacobi run, nothing logged."""
    from orchestrator.apps import hosts

    _another_python3(ORDINARY_PATH)
    ssp = tmp_path / "class_c.ssp"
    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", "export-ssp", "class_c_72kmh", str(ssp)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    sc = _scenario("class_c_72kmh", stop=2.0)
    ecos = hosts.run_ecos(ssp, sc, workdir=ecos_dir / "path", environment={"PATH": ORDINARY_PATH})
    assert ecos.started.startswith(f"env -i PATH={ORDINARY_PATH} $ECOS simulate")
    assert "logStatusError" not in ecos.log, ecos.log[-3000:]
    fmus = _fmus_for(sc, built_fmus)
    gs, jac = hosts.run_fmpy(sc, fmus), hosts.run_fmpy(sc, fmus, "jacobi")
    np.testing.assert_allclose(ecos.columns["road.zr_fl"], gs.columns["road.zr_fl"], rtol=0, atol=6e-7)  # 6 decimals
    aw, aw_gs, aw_jac = (hosts.weighted_accelerations(sc, run) for run in (ecos, gs, jac))
    assert aw["head"] > 0.05  # [m/s2] the class C road shakes the head
    assert aw["head"] == pytest.approx(aw_gs["head"], rel=0.01)
    assert aw["head"] == pytest.approx(aw_jac["head"], rel=1e-6)


def _libpython_without_numpy(path: str):
    """(libpython, home) of the python3 on ``path`` if it has a shared
    libpython of this Python's version and no numpy, else a skip."""
    exe = _another_python3(path)
    code = (
        "import importlib.util as u, sys, sysconfig as s; "
        "print(s.get_config_var('LIBDIR') + '/' + (s.get_config_var('INSTSONAME') or '')); "
        "print(sys.base_prefix); print('%d.%d' % sys.version_info[:2]); print(u.find_spec('numpy') is None)"
    )
    r = subprocess.run([exe, "-c", code], capture_output=True, text=True, check=False)
    lib, home, version, no_numpy = (r.stdout.splitlines() + ["", "", "", ""])[:4]
    if version != f"{sys.version_info.major}.{sys.version_info.minor}" or not Path(lib).is_file():
        pytest.skip(f"{exe} is no Python {sys.version_info.major}.{sys.version_info.minor} with a shared libpython")
    if no_numpy != "True":
        pytest.skip(f"{exe} has numpy: it would run the FMUs")
    return lib, home


@pytest.mark.parametrize("case", ["no libpython", "site-packages moved away"])
def test_ecos_on_fmus_that_cannot_start_records_nan_and_says_why(built_fmus, ecos_dir, tmp_path, case):
    """FMUs that cannot start in Ecos: RIDECOMFORT_LIBPYTHON names no file,
    or (another machine) the hint's Python is one without numpy and the
    hint's site-packages is gone. Ecos had crashed (exit 139: it calls
    fmi2GetString on the NULL instance it wraps and reads the strings) and
    showed the reason only at --logLevel debug. Now it ends normally, the
    reason is on stderr at its default log level, and every value it
    records from the FMUs is NaN."""
    from orchestrator.apps import hosts
    from orchestrator.apps.ssp import export_ssp

    sc = _scenario("class_c_72kmh", stop=0.05)  # 50 steps (Ecos 0.7 dies of SIGFPE below 10, FMUs or not)
    ssp = export_ssp(sc, _fmus_for(sc, built_fmus), tmp_path / "class_c.ssp")
    env = {"PATH": ORDINARY_PATH}
    if case == "no libpython":
        missing = tmp_path / "nowhere" / "libpython3.11.so.1.0"
        env["RIDECOMFORT_LIBPYTHON"] = str(missing)
        reasons = [f"{missing}: cannot open shared object file", "RIDECOMFORT_LIBPYTHON"]
    else:
        lib, home = _libpython_without_numpy(ORDINARY_PATH)
        gone = tmp_path / "moved away" / "site-packages"
        ssp = _patched(ssp, tmp_path / "elsewhere.ssp", hint={"libpython": lib, "home": home, "pythonpath": gone})
        reasons = ["No module named 'numpy'", f"The site-packages recorded at build time, {gone}, does not exist"]
    run = hosts.run_ecos(ssp, sc, workdir=ecos_dir / case.replace(" ", "_"), environment=env)
    for reason in reasons:  # once per FMU that failed, the first of which started the interpreter
        assert reason in run.log, run.log[-3000:]
    assert "RidecomfortOccupant" in run.log and "RidecomfortRoad" in run.log
    for name, values in run.columns.items():
        assert len(values) == 51 and np.all(np.isnan(values)), (name, values[:5])


@pytest.mark.parametrize(
    "value, said",
    [
        (
            '<ssv:Parameter name="backrest_angle"><ssv:Real value="7500.0"/></ssv:Parameter>',
            "backrest_angle = 7500.0 deg is outside [-10.0, 60.0] deg",
        ),
        (
            '<ssv:Parameter name="seat_az"><ssv:Real value="NaN"/></ssv:Parameter>',
            "input seat_az = nan is not a finite number",
        ),
    ],
    ids=["parameter out of range", "nan input"],
)
def test_a_value_the_fmu_refuses_shows_in_ecos_as_nan_and_one_line(built_fmus, ecos_dir, tmp_path, value, said):
    """The Ecos CLI (0.7) discards every FMI status its FMUs return (its
    fixed-step algorithm ignores the result of each step, and its slaves
    turn statuses into booleans nobody reads), so no status can stop it. It
    also instantiates with loggingOn = false, under which pythonfmu reports
    nothing. The exported harmonic archive with the occupant's backrest angle
    at 7500 deg (range -10..60 deg), or a NaN on its seat acceleration input,
    set through the parameter set: Ecos runs to the end, but the refusal is
    on stderr once, naming the value, and every occupant output it records
    is NaN (it had recorded zeros, which look like a ride on a still seat).
    The unpatched archive logs nothing and records finite numbers."""
    import re

    from orchestrator.apps import hosts
    from orchestrator.apps.ssp import export_ssp

    sc = _scenario("harmonic_5hz", stop=0.05)
    ssp = export_ssp(sc, _fmus_for(sc, built_fmus), tmp_path / "harmonic.ssp")
    angle = r'<ssv:Parameter name="backrest_angle"><ssv:Real value="[^"]+"[^>]*/></ssv:Parameter>'

    def patch(text):
        text, n = re.subn(angle, lambda m: value if "backrest_angle" in value else m.group(0) + value, text)
        assert n == 1, "the archive sets the backrest angle once"
        return text

    bad = _patched(ssp, tmp_path / "harmonic_refused.ssp", ssd=patch)
    env = {"PATH": ORDINARY_PATH}
    good = hosts.run_ecos(ssp, sc, workdir=ecos_dir / "quiet_ok", environment=env)
    refused = hosts.run_ecos(bad, sc, workdir=ecos_dir / "quiet_refused", environment=env)
    assert "logStatusError" not in good.log, good.log[-2000:]
    assert all(np.all(np.isfinite(v)) for v in good.columns.values())
    assert np.max(np.abs(good.columns["occupant.head_az"])) > 0.1  # [m/s2] the check below can fail
    assert refused.log.count(said) == 1, refused.log[-2000:]  # the reason, once (not once per step)
    for name in ("occupant.head_az", "occupant.pelvis_az"):
        assert np.all(np.isnan(refused.columns[name])), refused.columns[name][:5]
    np.testing.assert_allclose(refused.columns["road.zr_fl"], good.columns["road.zr_fl"], rtol=0, atol=0)


@pytest.mark.parametrize("angle", [18.0, 7500.0], ids=["accepted", "refused"])
def test_libcosim_survives_a_refused_initial_value(built_fmus, tmp_path, angle):
    """libcosim makes every call of initialisation in worker threads that
    catch nothing: an fmi2Error there (the loader's truthful status) threw a
    cosim::error past its C API and aborted the Python process (SIGABRT,
    exit 134). The loader answers as pythonfmu's own binary does until the
    first step, which libcosim does catch: the process lives, the step
    reports the failure and the reason is in libcosim's log. Run in a
    subprocess, where an abort cannot take the test run with it."""
    pytest.importorskip("libcosimpy", reason="libcosimpy (OSP libcosim) is not installed: pip install libcosimpy")
    from conftest import libcosim_initial_value

    code, out, log = libcosim_initial_value(built_fmus["occupant"], "backrest_angle", angle, tmp_path)
    assert code == 0, f"exit {code}\n{log[-3000:]}"
    if angle == 18.0:
        assert out["steps"] == [True, True, True] and "logStatusError" not in log, log[-2000:]
        assert math.isfinite(out["head_az"][0])
    else:
        assert out["steps"] == [False, False, False], out  # the run fails, every step
        assert "backrest_angle = 7500.0 deg is outside [-10.0, 60.0] deg" in log, log[-2000:]
        assert math.isnan(out["head_az"][0])  # what the observer holds: the NaN of initialisation
