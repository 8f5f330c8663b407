"""The co-simulation master, scenarios and `run`: coupling against closed
forms and the monolithic reference, convergence of both schemes, error
reporting, partial results, determinism, vehicle swap, SSP export."""

import copy
import json
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import import_or_skip

from orchestrator.apps import scenario as scn
from orchestrator.apps.reference import compare, simulate_reference
from orchestrator.apps.run import run as run_scenario
from orchestrator.apps.run import simulate
from orchestrator.cli.main import main

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"


def doc(name):
    with open(SCEN / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def short(name, stop, **experiment):
    d = copy.deepcopy(doc(name))
    d["experiment"]["stop"] = stop
    d["experiment"].update(experiment)
    d.setdefault("iso2631", {})["discard_initial"] = min(d.get("iso2631", {}).get("discard_initial", 0.0), stop / 2)
    return scn.parse(d, SCEN / f"{name}.toml")


@pytest.fixture(scope="module")
def fmus(built_fmus):
    return {"road": built_fmus["road"], "vehicle": built_fmus["full_car"], "occupant": built_fmus["occupant"]}


def test_quarter_car_closed_form(built_fmus):
    """Road -> quarter car (no occupant): steady seat amplitude equals the
    closed-form 2-DOF base-excitation response, written out by hand."""
    from ridecomfort_core.vehicle import SET_A, QuarterCarParameters

    p = QuarterCarParameters.from_full_car(SET_A, "front")
    f0, A = 2.0, 0.01
    d = {
        "experiment": {"start": 0.0, "stop": 12.0, "step": 0.001},
        "fmus": {
            "road": {"fmu": "road", "parameters": {"mode": "harmonic", "amplitude": A, "frequency": f0}},
            "car": {"fmu": "quarter_car", "role": "vehicle"},
        },
        "connections": [{"from": "road.zr_fl", "to": "car.zr_fl"}, {"from": "road.vr_fl", "to": "car.vr_fl"}],
        "outputs": {"record": ["car.seat_z"]},
    }
    sc = scn.parse(d)
    res = simulate(sc, {"road": built_fmus["road"], "car": built_fmus["quarter_car"]}, echo=False)
    assert res.complete, res.error
    z = res.columns["car.seat_z"][res.time > 8.0]
    amp = 0.5 * (z.max() - z.min())
    w = 2 * np.pi * f0
    ms, mu, ks, cs, kt, ct = (
        p.sprung_mass,
        p.unsprung_mass,
        p.suspension_stiffness,
        p.suspension_damping,
        p.tyre_stiffness,
        p.tyre_damping,
    )
    # [ks + j w cs - ms w^2, -(ks + j w cs); -(ks + j w cs), ks + kt + j w (cs + ct) - mu w^2] q = [0; kt + j w ct]
    a11 = ks + 1j * w * cs - ms * w**2
    a12 = -(ks + 1j * w * cs)
    a22 = ks + kt + 1j * w * (cs + ct) - mu * w**2
    zs = -a12 * (kt + 1j * w * ct) / (a11 * a22 - a12 * a12)
    assert amp == pytest.approx(A * abs(zs), rel=2e-3)


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_schemes_converge_to_monolithic_reference(fmus, scheme):
    sc = short("harmonic_5hz", 6.0)
    sc.iso2631["discard_initial"] = 3.0
    errs = []
    for h in (0.001, 0.005):
        res = simulate(sc, fmus, echo=False, step=h, scheme=scheme)
        assert res.complete, res.error
        t, ref, _ = simulate_reference(sc, fmus, h=h)
        c = compare(sc, res, t, ref)
        errs.append(max(abs(v["relative_error"]) for v in c.values()))
    assert errs[0] < 0.003  # the issue aims at 0.3 % at 1 ms (1 % required)
    assert errs[0] < errs[1]


#: the step pairs of the second-order check: the quarter car's one-pass coupling with the linear force is
#: unstable above 4.33 ms (test_validate_refuses_a_step_past_the_coupling_stability_limit)
SECOND_ORDER_STEPS = {"full_car": (0.005, 0.0025), "half_car": (0.005, 0.0025), "quarter_car": (0.004, 0.002)}


@pytest.mark.parametrize("vehicle", list(SECOND_ORDER_STEPS))
def test_linear_seat_force_makes_jacobi_second_order(built_fmus, vehicle):
    """The vehicle extending the occupant's force along the line through the
    last two steps (seat_force_extension = "linear") removes the first-order
    coupling error of the held force under Jacobi: at the larger step the
    error against the monolithic reference falls below the held force's,
    and halving the step cuts it by at least four (second order). Measured
    on the full car with the passenger identified in its target's posture
    (issue 22): hold 0.82 % / 0.22 % at 5 / 2.5 ms, linear 0.33 % / 0.052 %
    (0.41 x the held force's at 5 ms; with the earlier passenger it was
    below 0.3 x). The quarter car is checked at 4 and 2 ms: at 5 ms its
    one-pass coupling with the linear force is unstable (validate refuses
    it, below)."""
    fm = {"road": built_fmus["road"], "vehicle": built_fmus[vehicle], "occupant": built_fmus["occupant"]}
    d = copy.deepcopy(doc("harmonic_5hz"))
    d["experiment"]["stop"] = 6.0
    d["fmus"]["vehicle"]["fmu"] = vehicle
    d["iso2631"]["discard_initial"] = 3.0
    big, small = SECOND_ORDER_STEPS[vehicle]
    err = {}
    for force in ("hold", "linear"):
        d["fmus"]["vehicle"]["parameters"] = {"seat_force_extension": force}
        sc = scn.parse(d, SCEN / "harmonic_5hz.toml")
        for h in (big, small):
            res = simulate(sc, fm, echo=False, step=h, scheme="jacobi")
            assert res.complete, res.error
            t, ref, _ = simulate_reference(sc, fm, h=h)
            c = compare(sc, res, t, ref)
            err[force, h] = max(abs(v["relative_error"]) for v in c.values())
    assert err["linear", big] < 0.5 * err["hold", big], err
    assert err["linear", small] < 0.35 * err["linear", big], err  # at least second order (1/4)


def _quarter_car_doc(scheme, force, step, stop=2.0):
    d = copy.deepcopy(doc("harmonic_5hz"))
    d["fmus"]["vehicle"]["fmu"] = "quarter_car"
    d["fmus"]["vehicle"]["parameters"] = {"seat_force_extension": force, "tyre": "linear"}
    d["experiment"].update(scheme=scheme, step=step, record_interval=step, stop=stop)
    d["iso2631"]["discard_initial"] = 0.5
    return d


@pytest.mark.parametrize(
    "scheme, force, step, limit_ms",
    [("jacobi", "linear", 0.005, 4.33), ("gauss-seidel", "hold", 0.01, 6.92)],
)
def test_validate_refuses_a_step_past_the_coupling_stability_limit(built_fmus, scheme, force, step, limit_ms):
    """Quarter car and identified passenger in one pass per step: the
    coupled step's amplification matrix (orchestrator.apps.stability, from the
    FMUs' own steppers) has a spectral radius above 1, so validate refuses
    the run in one line naming the largest stable step, and a step below it
    is accepted (the second-order test above runs the quarter car at 4 ms)."""
    fm = {n: built_fmus[k] for n, k in (("road", "road"), ("vehicle", "quarter_car"), ("occupant", "occupant"))}
    problems = scn.validate(scn.parse(_quarter_car_doc(scheme, force, step)), fm)
    assert len(problems) == 1, problems
    assert f"experiment.step = {step:g} s, scheme = {scheme!r}: the one-pass coupling of vehicle" in problems[0]
    assert f"is stable up to {limit_ms:g} ms: use experiment.step <= " in problems[0], problems[0]
    assert "\n" not in problems[0]
    ok = 0.002 if step == 0.005 else 0.005
    assert scn.validate(scn.parse(_quarter_car_doc(scheme, force, ok)), fm) == []
    # simulate's own step override is checked too
    with pytest.raises(scn.ScenarioError, match="is unstable at this step"):
        simulate(scn.parse(_quarter_car_doc(scheme, force, ok)), fm, echo=False, step=step)


def test_validate_warns_when_adaptive_steps_may_reach_past_the_stability_limit(built_fmus):
    """Adaptive steps (one pass, links at the start of the step, the linear
    force): a max_step past the quarter car's 4.33 ms is warned about, not
    refused (the controller rejects the steps that grow: 5 s of class C at
    max_step 10 ms completed in 2280 steps with 321 rejections, pelvis a_w
    1.1 % off the reference; at 4 ms 2103 steps, 219 rejections, 0.77 %)."""
    fm = {n: built_fmus[k] for n, k in (("road", "road"), ("vehicle", "quarter_car"), ("occupant", "occupant"))}
    d = copy.deepcopy(doc("class_c_72kmh_quarter_car"))
    d["experiment"].update(step_control="adaptive", tolerance=0.03, min_step=1e-4, stop=5.0)
    d["iso2631"]["discard_initial"] = 1.0
    hits = {}
    for max_step in (0.01, 0.004):
        d["experiment"]["max_step"] = max_step
        W = []
        assert scn.validate(scn.parse(d), fm, warnings=W) == []
        hits[max_step] = [w for w in W if "is unstable at steps that long" in w]
    assert len(hits[0.01]) == 1 and "stable up to 4.33 ms" in hits[0.01][0], hits
    assert hits[0.004] == []


@pytest.mark.parametrize("scheme, force, step", [("jacobi", "linear", 0.005), ("gauss-seidel", "hold", 0.01)])
def test_coupled_step_radius_is_the_growth_of_the_run(built_fmus, monkeypatch, scheme, force, step):
    """The oracle of the stability check: the run it refuses, forced past
    validation (2 s, linear tyre so that no wheel leaves the road and the
    system stays the linear one analysed), grows at the rate the spectral
    radius gives, ln(rho) / h per second: the slope of the log of the
    largest |pelvis az| over 0.1 s windows from 1 to 2 s, fitted by least
    squares (measured 22.92 / s against 22.80 for Gauss-Seidel, whose
    dominant eigenvalue is real: a clean exponential; 8.59 against 8.48 for
    Jacobi, where a complex pair at 65 Hz beats with the modes near it, so
    the bound is looser)."""
    from orchestrator.apps import run as run_module
    from orchestrator.apps.stability import coupled_radius, coupling_parts
    from orchestrator.engine.fmuhost import read_variables

    fm = {n: built_fmus[k] for n, k in (("road", "road"), ("vehicle", "quarter_car"), ("occupant", "occupant"))}
    sc = scn.parse(_quarter_car_doc(scheme, force, step))
    variables = {n: read_variables(p)[1] for n, p in fm.items()}
    settings = {n: scn.fmu_settings(vs, sc.fmus[n].parameters) for n, vs in variables.items()}
    parts, links = coupling_parts(sc, variables, scn.links_for(sc, variables), settings)
    rate = np.log(coupled_radius(parts, links, step, scheme, sc.order)) / step
    monkeypatch.setattr(run_module, "validate", lambda *a, **k: [])
    res = simulate(sc, fm, echo=False)
    a, t = np.abs(res.columns["occupant.pelvis_az"]), res.time
    edges = np.arange(1.0, 2.0 - 1e-9, 0.1)
    peaks = [np.log(a[(t >= e) & (t < e + 0.1)].max()) for e in edges]
    slope = np.polyfit(edges, peaks, 1)[0]
    assert slope == pytest.approx(rate, rel=0.02 if scheme == "gauss-seidel" else 0.05), (slope, rate)


def test_class_c_road_coupling_error(fmus):
    sc = short("class_c_72kmh", 8.0)
    res = simulate(sc, fmus, echo=False)
    t, ref, _ = simulate_reference(sc, fmus)
    c = compare(sc, res, t, ref)
    for seg, v in c.items():
        assert abs(v["relative_error"]) < 0.01, (seg, v)


def test_scenario_errors_reported_at_once():
    d = copy.deepcopy(doc("class_c_72kmh"))
    d["experiment"]["step"] = -1
    d["experiment"]["scheme"] = "runge-kutta"
    d["fmus"]["vehicle"]["fmu"] = "tank"
    d["iso2631"]["segments"] = ["head", "tail"]
    d["colour"] = 1
    with pytest.raises(scn.ScenarioError) as e:
        scn.parse(d)
    text = str(e.value)
    for piece in ("experiment.step", "experiment.scheme", "fmus.vehicle.fmu", "'tail'", "'colour'"):
        assert piece in text
    assert len(e.value.problems) >= 5


def test_validate_checks_parameter_ranges_and_choices(fmus):
    """Declared min/max of Real and Integer parameters, and the valid values
    of String parameters the FMU lists, are checked before any FMU runs;
    values inside them pass."""
    d = copy.deepcopy(doc("harmonic_5hz"))
    d["fmus"]["occupant"]["parameters"].update(backrest_angle=75.0, parameter_set="identified")
    d["fmus"]["vehicle"]["parameters"] = {"seat_force_extension": "cubic", "input_extension": "hermite3"}
    d["fmus"]["road"]["parameters"] = {"seed": -1, "frequency": -2.0, "mode": "harmonic"}
    problems = scn.validate(scn.parse(d), fmus)
    text = "\n".join(problems)
    assert "backrest_angle = 75.0 deg is outside the FMU's range [-10, 60] deg" in text
    assert "seat_force_extension = 'cubic' is not valid; valid: hold, linear" in text
    assert "seed = -1 is outside" in text and "frequency = -2.0 Hz is outside" in text
    assert len(problems) == 4, problems  # nothing about the valid values
    d["fmus"]["occupant"]["parameters"]["backrest_angle"] = 60.0  # the bound itself is valid
    d["fmus"]["vehicle"]["parameters"]["seat_force_extension"] = "linear"
    d["fmus"]["road"]["parameters"] = {"seed": 3, "frequency": 0.5}
    assert scn.validate(scn.parse(d), fmus) == []
    # the FMU declares frequency >= 0, but its initialisation (the core) refuses 0: so does validate
    d["fmus"]["road"]["parameters"] = {"seed": 3, "frequency": 0.0}
    assert scn.validate(scn.parse(d), fmus) == ["fmus.road: frequency must be > 0.0, got 0.0"]


def test_validate_against_fmus(fmus):
    d = copy.deepcopy(doc("harmonic_5hz"))
    d["fmus"]["occupant"]["parameters"]["backrest_tilt"] = 3.0
    d["fmus"]["road"]["parameters"] = {"amplitude": "big"}
    d["outputs"] = {"record": ["occupant.nose_az", "vehicle.seat_az"]}
    sc = scn.parse(d)
    problems = scn.validate(sc, fmus)
    text = "\n".join(problems)
    assert "backrest_tilt" in text and "amplitude" in text and "nose_az" in text
    # wrong causality and units in explicit connections
    d2 = copy.deepcopy(doc("harmonic_5hz"))
    d2["connections"] = [
        {"from": "vehicle.seat_z", "to": "occupant.seat_vz"},  # unit m -> m/s
        {"from": "occupant.seat_x", "to": "vehicle.seat_force_x"},
    ]  # input as source
    warnings = []
    problems = scn.validate(scn.parse(d2), fmus, warnings=warnings)
    text = "\n".join(problems)
    assert "causality 'input', expected 'output'" in text
    assert "unit" not in text  # two different units: a warning (the value passes unconverted), not a refusal
    assert any("units m -> m/s differ; the value is passed on unconverted" in w for w in warnings)


def test_cli_validate_exit_codes(tmp_path, capsys):
    assert main(["validate", str(SCEN / "speed_bump.toml")]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text('[experiment]\nstop = 1.0\n[fmus.road]\nfmu = "road"\n[road]\nmode = "harmonic"\nfrequncy = 2\n')
    assert main(["validate", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "experiment.step is missing" in err and "frequncy" in err


def test_failure_mid_run_keeps_marked_partial_result(tmp_path):
    """A bump so high that the road rate overflows when the wheels reach it
    (t ~ 1.8 s): the run stops there, the partial result is kept and marked."""
    d = copy.deepcopy(doc("speed_bump"))
    d["experiment"]["stop"] = 4.0
    d["road"]["bump_height"] = 1e306
    sc = scn.parse(d, SCEN / "speed_bump.toml")
    res, _summary = run_scenario(sc, tmp_path, progress=False, echo=False)
    assert not res.complete
    assert "t = " in res.error and ("vehicle" in res.error or "road" in res.error)
    # the failing instance's own message (three FMUs in one process: each message reaches its instance)
    failed = "vehicle" if res.error.startswith("instance 'vehicle'") else "road"
    assert "FMU said: " in res.error and ("zr_fl" in res.error) == (failed == "vehicle"), res.error
    assert 1.0 < res.time[-1] < 3.0
    assert (tmp_path / "results.partial.csv").exists() and not (tmp_path / "results.csv").exists()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["complete"] is False and s["results_file"] == "results.partial.csv"


@pytest.mark.parametrize(
    ("name", "stop", "scheme", "abort_after", "change"),
    [
        ("class_c_72kmh", 0.3, "gauss-seidel", None, {}),
        ("class_c_72kmh", 0.3, "jacobi", None, {}),
        ("harmonic_5hz", 1.2, "gauss-seidel", 1100, {}),  # interrupted after a chunk boundary (1024 steps)
        ("speed_bump", 2.2, "gauss-seidel", None, {"bump_height": 1e306}),  # an FMU fails mid-run
    ],
)
def test_pythonfmu_fmus_run_the_native_loop_with_the_python_loops_results(
    monkeypatch, name, stop, scheme, abort_after, change
):
    """pythonfmu FMUs take the C loop (orchestrator/native_loop.c) by
    default; every recorded value, the time grid, the step count, the end
    and the error equal the Python loop's exactly (RIDECOMFORT_NATIVE_LOOP=0)."""
    d = copy.deepcopy(doc(name))
    d["experiment"]["stop"] = stop
    d["experiment"]["scheme"] = scheme
    d["road"].update(change)
    d.setdefault("iso2631", {})["discard_initial"] = 0.0
    sc = scn.parse(d, SCEN / f"{name}.toml")
    runs = {}
    for env in ("0", ""):
        monkeypatch.setenv("RIDECOMFORT_NATIVE_LOOP", env)
        runs[env] = simulate(sc, echo=False, abort_after=abort_after)
    py, c = runs["0"], runs[""]
    assert py.master_loop == "python" and c.master_loop == "native"
    assert (py.complete, py.interrupted, py.steps, py.error) == (c.complete, c.interrupted, c.steps, c.error)
    assert py.complete == (abort_after is None and not change), py.error
    np.testing.assert_array_equal(py.time, c.time)
    assert sorted(py.columns) == sorted(c.columns)
    for col in py.columns:
        np.testing.assert_array_equal(py[col], c[col], err_msg=col)


def test_interrupt_keeps_partial_and_exit_code(tmp_path, monkeypatch):
    sc = short("harmonic_5hz", 2.0)
    res, _summary = run_scenario(sc, tmp_path, progress=False, echo=False, abort_after=500)
    assert not res.complete and "interrupted" in res.error and res.steps == 500
    data = np.loadtxt(tmp_path / "results.partial.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 501  # t0 plus the 500 finished steps
    assert not (tmp_path / "results.csv").exists()


def test_run_outputs_and_determinism(tmp_path):
    sc = short("class_c_72kmh", 3.0)
    res1, _summary = run_scenario(sc, tmp_path / "a", progress=False, echo=False)
    res2, _ = run_scenario(sc, tmp_path / "b", progress=False, echo=False)
    assert res1.complete and res2.complete
    for k in res1.columns:
        np.testing.assert_array_equal(res1.columns[k], res2.columns[k])
    header = (tmp_path / "a" / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "occupant.head_az" in header
    units = json.loads((tmp_path / "a" / "units.json").read_text())
    assert units["occupant.head_az"] == "m/s2" and units["time"] == "s"
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["complete"] and s["steps"] == 3000 and "aw" in json.dumps(s["iso2631"])
    assert s["build_warnings"] == []  # FMUs built from this tree
    assert not [p for p in sys.path if "ridecomfort-" in p and "/resources" in p]  # unpacked FMUs forgotten
    assert (tmp_path / "a" / "plots.png").stat().st_size > 10000
    d = copy.deepcopy(doc("class_c_72kmh"))
    d["experiment"]["stop"] = 3.0
    d["road"]["seed"] = 2
    res3 = simulate(scn.parse(d, SCEN / "class_c_72kmh.toml"), echo=False)
    assert not np.allclose(res3.columns["occupant.head_az"], res1.columns["occupant.head_az"])


def test_quarter_car_swapped_in():
    sc = short("class_c_72kmh_quarter_car", 2.0)
    res = simulate(sc, echo=False)
    assert res.complete, res.error
    assert np.std(res.columns["occupant.head_az"]) > 0.01


def test_export_ssp(tmp_path, fmus):
    out = tmp_path / "ride.ssp"
    assert main(["export-ssp", str(SCEN / "harmonic_5hz.toml"), str(out)]) == 0
    with zipfile.ZipFile(out) as z:
        names = z.namelist()
        ssd = z.read("SystemStructure.ssd").decode()
    assert "SystemStructure.ssd" in names and "resources/occupant.fmu" in names
    assert 'endConnector="seat_force_z"' in ssd and 'name="amplitude"' in ssd and 'unit="m/s2"' in ssd


def test_ssp_runs_in_libcosim_and_matches(tmp_path, fmus):
    """A third-party master (OSP libcosim) loads the exported SSP and its
    head and pelvis Wk-weighted r.m.s. match the orchestrator within 1 %."""
    from orchestrator.apps.libcosim import run_ssp
    from orchestrator.apps.reference import weighted_rms
    from orchestrator.apps.ssp import export_ssp

    import_or_skip("libcosimpy.CosimExecution", "pip install libcosimpy; it is in the test extra")
    sc = short("harmonic_5hz", 5.0)
    ssp = export_ssp(sc, fmus, tmp_path / "h.ssp")
    t, out, _ = run_ssp(ssp, sc.stop, sc.step, ["occupant.head_az", "occupant.pelvis_az"])
    res = simulate(sc, fmus, echo=False)
    assert len(t) >= 0.99 * res.steps
    for seg in ("head", "pelvis"):
        a = weighted_rms(t, out[f"occupant.{seg}_az"], 2.5)
        b = weighted_rms(res.time, res.columns[f"occupant.{seg}_az"], 2.5)
        assert a == pytest.approx(b, rel=0.01)


def test_external_vehicle_fmu_by_path_and_contract(fmus, built_fmus, tmp_path):
    """A vehicle given as an FMU path runs; an FMU that does not satisfy the
    vehicle contract is refused at load time, naming the missing variables."""
    d = copy.deepcopy(doc("harmonic_5hz"))
    d["experiment"]["stop"] = 1.0
    d["iso2631"]["discard_initial"] = 0.0
    d["fmus"]["vehicle"] = {"fmu": str(built_fmus["quarter_car"]), "role": "vehicle"}
    sc = scn.parse(d)
    res = simulate(sc, echo=False)
    assert res.complete, res.error
    d["fmus"]["vehicle"] = {"fmu": str(built_fmus["road"]), "role": "vehicle"}
    sc = scn.parse(d)
    with pytest.raises(scn.ScenarioError) as e:
        simulate(sc, echo=False)
    text = str(e.value)
    assert "vehicle contract" in text and "seat_force_z" in text and "zr_fl" in text


def test_cli_run_failure_exit_code(tmp_path, capsys):
    """`run` exits non-zero on a failure mid-run and names where it stopped."""
    d = (SCEN / "speed_bump.toml").read_text().replace("bump_height = 0.07", "bump_height = 1e306")
    d = d.replace("stop = 8.0", "stop = 3.0")
    path = tmp_path / "bad_bump.toml"
    path.write_text(d)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "finite" in err and "t = " in err and "results.partial.csv" in err
    assert (tmp_path / "out" / "results.partial.csv").exists()


def test_build_warnings_name_fmus_of_another_core(built_fmus):
    from fmpy import read_model_description

    from orchestrator.apps.run import build_warnings, host_core_hash

    version = read_model_description(str(built_fmus["occupant"])).version
    assert f".core{host_core_hash()}" in version  # the built FMUs carry this process's core
    same = {"occupant": {"version": version}, "road": {"version": version}, "foreign": {"version": "2.1"}}
    assert build_warnings(same) == []
    other = dict(same, road={"version": version.replace(host_core_hash(), "0123456789ab")})
    (w,) = build_warnings(other)
    assert "road (core0123456789ab)" in w and "occupant" not in w and "build_fmus.py" in w


def test_unwritable_output_folder_fails_before_the_work(tmp_path, capsys):
    """run, report and ride-study check their output folder first: a clear
    error, exit code 2, no simulation started, nothing written."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for argv in (
        ["run", "harmonic_5hz", "--quiet", "--out", str(blocker / "out")],
        ["report", "--fast", "--out", str(blocker / "report")],
        ["ride-study", "--out", str(blocker / "ride")],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"{blocker / argv[-1].split('/')[-1]} cannot be created or written" in err, err
        assert "Not a directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_run_prints_results_without_a_value(capsys):
    # the quarter car's seat.x is identically zero: its crest factor is undefined (None in the summary);
    # run printed a TypeError traceback for it after the whole co-simulation
    from orchestrator.cli.commands.run import print_iso

    print_iso({"signals": {"seat.x": {"aw": 0.0, "vdv": 0.0, "mtvv": 0.0, "crest_factor": None, "comfort": []}}})
    line = capsys.readouterr().out.splitlines()[-1]
    assert line.split()[:5] == ["seat.x", "0.0000", "0.0000", "0.0000", "n/a"]


def test_the_scenarios_built_in_fmus_are_the_builders():
    # a new FMU script (docs/architecture.md, "Adding a vehicle FMU") is known to scenarios by name
    from orchestrator.fmubuild import builder

    assert sorted(scn.BUILTIN_FMUS) == sorted(builder.names())


def test_half_car_scenario_couples_and_matches_its_monolithic_reference(built_fmus):
    d = copy.deepcopy(doc("class_c_72kmh"))
    d["experiment"]["stop"] = 6.0
    d["fmus"]["vehicle"] = {"fmu": "half_car"}  # role from the name, as for the other built-in vehicles
    sc = scn.parse(d, SCEN / "class_c_72kmh.toml")
    assert sc.fmus["vehicle"].role == "vehicle"
    fm = {"road": built_fmus["road"], "vehicle": built_fmus["half_car"], "occupant": built_fmus["occupant"]}
    res = simulate(sc, fm, echo=False)
    assert res.complete, res.error
    t, ref, _ = simulate_reference(sc, fm)
    for seg, v in compare(sc, res, t, ref).items():
        assert abs(v["relative_error"]) < 0.01, (seg, v)


@pytest.mark.parametrize("loader", [True, False], ids=["native loader", "pythonfmu's binary"])
@pytest.mark.parametrize(
    "refused, value, said",
    [
        ("occupant", ("backrest_angle", 7500.0), "backrest_angle = 7500.0 deg is outside [-10.0, 60.0] deg"),
        ("road", ("frequency", -2.0), "frequency = -2.0 Hz is outside"),
    ],
    ids=["set at instantiation", "refused when initialisation ends"],
)
def test_a_value_refused_in_initialisation_stops_the_run_there_naming_it(
    built_fmus, tmp_path, loader, refused, value, said
):
    """Before the first step an FMU refuses a value with fmi2OK (pythonfmu's
    binary always; the native loader until then, for libcosim) and its
    outputs read NaN. The master stops at initialisation with the refusing
    instance and its reason, not later at another instance's NaN input; the
    upstream road and the downstream occupant both."""
    from orchestrator.engine.master import Link, Master
    from orchestrator.fmubuild.native_loader import remove_from

    paths = {"road": built_fmus["road"], "occupant": built_fmus["occupant"]}
    if not loader:
        paths = {n: remove_from(p, tmp_path / f"{n}_plain.fmu") for n, p in paths.items()}
    links = [Link("road", "zr_fl", "occupant", "seat_z"), Link("road", "vr_fl", "occupant", "seat_vz")]
    m = Master(
        {n: str(p) for n, p in paths.items()},
        links,
        stop=0.01,
        step=1e-3,
        parameters={refused: dict([value])},
        record=["occupant.head_az"],
        echo=False,
    )
    res = m.run()
    named = f"instance {refused!r} ({paths[refused].name}): initialisation refused a value"  # the FMU file too
    assert not res.complete and res.error.startswith(named), res.error
    assert said in res.error and "t = 0 s" in res.error, res.error
    ok = Master({n: str(p) for n, p in paths.items()}, links, stop=0.01, step=1e-3, echo=False).run()
    assert ok.complete, ok.error  # the same system without the bad value runs
