"""The ISO 2631-1 evaluator FMU (``fmus/iso2631``): against the offline
evaluation on the same samples, against the ISO 8041-1 Annex B weighting
factors for sines, its health and comfort outputs against
``ridecomfort_analysis.iso2631.evaluate_axes``, its refusals, and in a scenario,
an SSP export, libcosim and Ecos."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from ridecomfort_analysis import iso2631 as iso
from ridecomfort_core import iso2631 as core
from ridecomfort_core import iso2631_meter as meter
from ridecomfort_core.errors import ParameterError

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "ridecomfort_analysis" / "data"
AXES = ("x", "y", "z", "rx", "ry", "rz")


@pytest.fixture(scope="module")
def evaluator(built_fmus):
    return built_fmus["iso2631"]


def _signal(t, columns: dict):
    names = list(columns)
    out = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    out["time"] = t
    for n in names:
        out[n] = columns[n]
    return out


def _run(fmu, stop, step, inputs: dict, outputs, **start):
    t = np.arange(int(round(stop / step)) + 1) * step
    return simulate_fmu(
        str(fmu),
        stop_time=stop,
        step_size=step,
        output_interval=step,
        input=_signal(t, {k: v(t) for k, v in inputs.items()}),
        start_values=start,
        output=list(outputs),
    )


def _noise(seed):
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.5, 40.0, 12)
    a = rng.uniform(0.05, 0.5, 12)
    p = rng.uniform(0, 2 * np.pi, 12)
    return lambda t: np.sum(a[:, None] * np.sin(2 * np.pi * f[:, None] * np.atleast_1d(t)[None, :] + p[:, None]), 0)


@pytest.mark.parametrize("step", [1e-3, 5e-3])
def test_final_values_equal_the_offline_evaluation_of_the_samples_it_was_given(evaluator, step):
    """At the communication rate the FMU weights exactly the samples the host
    set (t_0 .. t_N-1) with the offline design: a_w, VDV, MTVV and crest
    factor equal ``ridecomfort_analysis.iso2631.evaluate`` of them to rounding."""
    stop, discard = 12.0, 2.0
    sig = {"a_x": _noise(1), "a_y": _noise(2), "a_z": _noise(3)}
    outs = [f"{q}_{ax}" for ax in "xyz" for q in ("aw", "vdv", "mtvv", "crest_factor")] + ["evaluated_time"]
    r = _run(evaluator, stop, step, sig, outs, discard_time=discard)
    n = int(round(stop / step))
    t = np.arange(n) * step
    for ax in "xyz":
        off = iso.evaluate(sig[f"a_{ax}"](t), 1 / step, axis=ax, discard_s=discard)
        for q in ("aw", "vdv", "mtvv", "crest_factor"):
            assert r[f"{q}_{ax}"][-1] == pytest.approx(off[q], rel=1e-9), (ax, q)
    assert r["evaluated_time"][-1] == pytest.approx(stop - discard, abs=1e-12)


def _annex_b():
    rows = [ln for ln in (DATA / "iso8041_1_annexB_weighting_factors.csv").read_text().splitlines() if ln[:1] != "#"]
    head = rows[0].split(",")
    table = [dict(zip(head, r.split(","))) for r in rows[1:]]
    return {
        float(r["f_exact_Hz"]): (float(r["Wk_mag"]), float(r["Wk_phase_deg"]))
        for r in table
        if r["Wk_mag"] and 0.49 <= float(r["f_exact_Hz"]) <= 81.0
    }


@pytest.mark.slow
@pytest.mark.parametrize("step", [1e-3, 5e-3])
def test_sines_at_one_third_octave_centres_match_iso8041_annex_b(evaluator, step):
    """Unit sines at the one-third-octave centres 0.5-80 Hz, one per input
    (Wk on all six), steady after the discard: a_w = |W| / sqrt(2) corrected
    for the exact window, against the ISO 8041-1 Annex B Wk factors within
    the digital filter's own deviation at that rate
    (``core.digital_error``) plus the table's 4-figure rounding."""
    table = _annex_b()
    freqs = sorted(table)
    assert len(freqs) == 23  # 0.5 .. 80 Hz
    stop, discard = 20.0, 10.0
    fs = 1 / step
    tol = core.digital_error("Wk", fs)["max_magnitude_error"] + 1.5e-3
    n = int(round(stop / step))
    tk = np.arange(n) * step
    tk = tk[int(round(discard * fs)) :]
    worst = 0.0
    for group in [freqs[i : i + 6] for i in range(0, len(freqs), 6)]:
        start = {f"weighting_{ax}": "Wk" for ax in AXES} | {f"k_{ax}": 1.0 for ax in AXES}
        start["discard_time"] = discard
        inputs = {f"a_{ax}": (lambda t, f=f: np.sin(2 * np.pi * f * t)) for ax, f in zip(AXES, group)}
        r = _run(evaluator, stop, step, inputs, [f"aw_{ax}" for ax in AXES[: len(group)]], **start)
        for ax, f in zip(AXES, group):
            mag, ph = table[f]
            # mean square of |W| sin(w t + phi) over the evaluated samples (the window is not whole periods)
            ms = mag**2 / 2 * (1 - np.mean(np.cos(2 * (2 * np.pi * f * tk + np.radians(ph)))))
            got = r[f"aw_{ax}"][-1]
            assert got > 0
            worst = max(worst, abs(got / math.sqrt(ms) - 1))
    assert worst < tol


def test_health_and_comfort_outputs_match_evaluate_axes(evaluator):
    """At the seat surface: a_v, the Annex C class, the Annex B zone and the
    Directive's A(8) and flags equal the offline evaluation of the same
    samples (x, y, z, standard weightings and factors, 4 h exposure)."""
    stop, step = 12.0, 1e-3
    sig = {
        "a_x": lambda t: 0.9 * _noise(4)(t),
        "a_y": lambda t: 0.4 * _noise(5)(t),
        "a_z": lambda t: 1.5 * _noise(6)(t),
    }
    outs = [
        "a_v",
        "comfort_class",
        "a_v_health",
        "health_zone",
        "health_zone_vdv",
        "A8",
        "daily_vdv",
        "A8_action_exceeded",
        "A8_limit_exceeded",
        "vdv_action_exceeded",
        "health_applicable",
    ]
    r = _run(evaluator, stop, step, sig, outs, exposure_duration=4.0)
    t = np.arange(int(round(stop / step))) * step
    off = iso.evaluate_axes({ax: sig[f"a_{ax}"](t) for ax in "xyz"}, 1 / step, "seat", exposure_hours=4.0)
    last = r[-1]
    h = off["health"]
    assert last["a_v"] == pytest.approx(off["a_v_comfort"], rel=1e-9)
    assert last["a_v_health"] == pytest.approx(h["a_v_health"], rel=1e-9)
    d = h["directive_2002_44_ec"]
    assert last["A8"] == pytest.approx(d["A8"], rel=1e-9)
    assert last["daily_vdv"] == pytest.approx(d["VDV"], rel=1e-9)
    assert bool(last["A8_action_exceeded"]) == (d["A8_status"] != "below the exposure action value")
    assert bool(last["A8_limit_exceeded"]) == (d["A8_status"] == "above the exposure limit value")
    assert bool(last["vdv_action_exceeded"]) == (d["VDV_status"] != "below the exposure action value")
    codes = {"below": 0, "in": 1, "above": 2}
    assert last["health_zone"] == codes[h["eq_B1"]["zone_code"]]
    assert last["health_zone_vdv"] == codes[h["vdv"]["zone_code"]]
    labels = [lab for _, _, lab in iso.comfort_table()]
    assert labels[last["comfort_class"]] == off["comfort"][-1]  # the most severe reaction whose range holds a_v
    assert bool(last["health_applicable"])


def test_a_body_segment_has_no_health_outputs(evaluator):
    r = _run(
        evaluator,
        3.0,
        1e-3,
        {"a_z": _noise(7)},
        ["aw_z", "health_applicable", "health_zone", "A8", "A8_action_exceeded"],
        location="segment",
    )
    last = r[-1]
    assert last["aw_z"] > 0
    assert not bool(last["health_applicable"])
    assert last["health_zone"] == -1 and last["A8"] == 0.0 and not bool(last["A8_action_exceeded"])


def test_comfort_class_is_the_most_severe_matching_annex_c_reaction():
    table = iso.comfort_table()
    lower = [lo for lo, _, _ in table]
    for a_v in np.linspace(0.0, 3.0, 301):
        labels = iso.comfort_reactions(float(a_v))
        assert table[meter.comfort_class(float(a_v), lower)][2] == labels[-1]
    assert meter.comfort_class(math.nan, lower) == -1


def test_sample_clock_interpolates_between_communication_points():
    clock = meter.SampleClock(1000.0, 0.0)
    got = []
    for k in range(4):  # communication points every 5 ms, values 10 t
        got += [float(v[0]) for v in clock.feed(0.005 * k, [10 * 0.005 * k])]
    assert got == pytest.approx([10 * 0.001 * i for i in range(16)], abs=1e-12)


def test_the_meter_state_round_trips():
    fs = 1000.0
    x = _noise(8)(np.arange(3000) / fs)
    a = meter.ChannelMeter("Wk", fs, 1.0, 100)
    for v in x[:1500]:
        a.push(v)
    b = meter.ChannelMeter("Wk", fs, 1.0, 100)
    b.set_state(json.loads(json.dumps(a.get_state())))
    for v in x[1500:]:
        a.push(v)
        b.push(v)
    assert (a.aw, a.vdv, a.mtvv, a.peak) == (b.aw, b.vdv, b.mtvv, b.peak)


@pytest.mark.parametrize(
    ("settings", "words"),
    [
        ({"location": "seat-back", "weighting_rx": "auto"}, "prescribes no weighting for axis rx at the seat-back"),
        ({"location": "segment", "k_health_z": 1.0}, "health guidance at the seat surface only"),
        ({"location": "feet", "weighting_rx": "We"}, "gives no comfort factor for axis rx at the feet"),
        ({"sample_rate": 100.0}, "too low for the weightings used"),
        ({"weighting_x": "off", "weighting_y": "off", "weighting_z": "off"}, "nothing to evaluate"),
        ({"integration_time": 0.0}, "integration_time"),
    ],
)
def test_settings_that_cannot_be_used_are_refused_naming_them(settings, words):
    factors = iso.axis_factor_table()
    with pytest.raises(ParameterError, match=words):
        meter.evaluation_plan(settings, factors)


# --- in a scenario -----------------------------------------------------------------------------------------


def _scenario(tmp_path, step=0.001, stop=6.0, scheme="gauss-seidel"):
    path = tmp_path / "evaluated.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            title = "class C with two evaluators"
            [experiment]
            stop = {stop}
            step = {step}
            scheme = "{scheme}"
            [fmus.road]
            fmu = "road"
            [fmus.vehicle]
            fmu = "full_car"
            [fmus.occupant]
            fmu = "occupant"
            [fmus.occupant.parameters]
            backrest_angle = 24.0
            [fmus.seat_comfort]
            fmu = "iso2631"
            signal = "vehicle.seat"
            [fmus.head_comfort]
            fmu = "iso2631"
            signal = "occupant.head"
            [fmus.head_comfort.parameters]
            location = "segment"
            [road]
            mode = "iso8608"
            road_class = "C"
            speed_kmh = 72.0
            seed = 1
            fade_in = 10.0
            """
        )
    )
    return path


def _cli(*args, cwd=None):
    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", *args], capture_output=True, text=True, cwd=cwd, check=False
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


@pytest.mark.slow
@pytest.mark.parametrize("step", [0.001, 0.005])
def test_a_scenario_evaluator_matches_the_iso2631_command_on_the_record(evaluator, tmp_path, step):
    """``run`` with evaluators on the seat and the head: summary.json puts each
    one's final a_w, VDV and MTVV beside the offline evaluation of the samples
    it was given (equal to rounding), and ``python -m orchestrator iso2631``
    on the whole record (one sample more) agrees within 0.1 %."""
    sc = _scenario(tmp_path, step=step)
    out = tmp_path / "out"
    _cli("run", str(sc), "--out", str(out))
    summary = json.loads((out / "summary.json").read_text())
    ev = summary["evaluators"]
    assert set(ev) == {"seat_comfort", "head_comfort"}
    for name, column in (("seat_comfort", "vehicle.seat_az"), ("head_comfort", "occupant.head_az")):
        z = ev[name]["axes"]["z"]
        for q in ("aw", "vdv", "mtvv"):
            assert abs(z["relative_difference"][q]) < 1e-9, (name, q)
        cli = json.loads(_cli("iso2631", str(out / "results.csv"), "--column", column, "--json"))
        for q in ("aw", "vdv", "mtvv"):
            assert z["fmu"][q] == pytest.approx(cli[q], rel=1e-3), (name, q)
    assert ev["head_comfort"]["location"] == "segment"
    assert ev["seat_comfort"]["A8"] > 0 and ev["head_comfort"]["A8"] == 0.0


def test_validate_runs_the_evaluators_own_checks(evaluator, tmp_path):
    sc = _scenario(tmp_path)
    text = sc.read_text().replace('location = "segment"', 'location = "segment"\nk_health_z = 1.0')
    text = text.replace('signal = "vehicle.seat"', 'signal = "vehicle.nothing"')
    sc.write_text(text)
    r = subprocess.run(
        [sys.executable, "-m", "orchestrator", "validate", str(sc)], capture_output=True, text=True, check=False
    )
    assert r.returncode != 0
    assert "health guidance at the seat surface only" in r.stdout + r.stderr
    assert "vehicle has none of the outputs nothing_ax" in r.stdout + r.stderr


_LIBCOSIM = """
import json, sys
from orchestrator.apps import hosts, scenario
sc = scenario.load(sys.argv[1])
run = hosts.run_libcosim(sys.argv[2], sc, record=sys.argv[3].split(","))
print(json.dumps({k: float(v[-1]) for k, v in run.columns.items()}))
"""


@pytest.mark.slow
def test_an_exported_ssp_gives_the_evaluators_result_in_libcosim_and_ecos(evaluator, tmp_path):
    """The exported archive carries the evaluators and their links: libcosim
    (run in a subprocess: it can abort its process) and the Ecos CLI end with
    the orchestrator's Jacobi values (libcosim to 1e-9; Ecos to the 6
    decimals it writes)."""
    pytest.importorskip("libcosimpy")
    from orchestrator.apps import hosts, scenario
    from orchestrator.apps.run import resolve_fmus, simulate

    path = _scenario(tmp_path, stop=3.0, scheme="jacobi")
    sc = scenario.load(path)
    res = simulate(sc, resolve_fmus(sc), echo=False)
    record = ["seat_comfort.aw_z", "seat_comfort.vdv_z", "head_comfort.aw_z", "head_comfort.mtvv_x"]
    ssp = tmp_path / "evaluated.ssp"
    _cli("export-ssp", str(path), str(ssp))
    r = subprocess.run(
        [sys.executable, "-c", _LIBCOSIM, str(path), str(ssp), ",".join(record)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    lc = json.loads(r.stdout.strip().splitlines()[-1])
    for name in record:
        assert lc[name] == pytest.approx(float(res.columns[name][-1]), rel=1e-9), name
    try:
        ecos = hosts.run_ecos(ssp, sc, record=record, workdir=tmp_path / "ecos")
    except hosts.HostUnavailable as exc:
        pytest.skip(str(exc))
    for name in record:
        assert abs(ecos.columns[name][-1] - float(res.columns[name][-1])) <= 5.1e-7, name


def test_a_scenario_evaluator_takes_its_place_from_its_signal():
    """Without a location, an evaluator on a body segment is a segment (no
    health verdict by default), on the vehicle's seat point the seat
    surface; a signal whose place its name does not tell is refused."""
    from orchestrator.apps import scenario

    def doc(**evaluators):
        fmus = {"road": {"fmu": "road"}, "vehicle": {"fmu": "full_car"}, "occupant": {"fmu": "occupant"}}
        fmus.update({n: {"fmu": "iso2631", "signal": s} for n, s in evaluators.items()})
        return {"experiment": {"stop": 1.0, "step": 0.001}, "fmus": fmus}

    sc = scenario.parse(doc(head="occupant.head", seat="vehicle.seat", rear="vehicle.seat_a{axis}_4"))
    assert [sc.fmus[n].parameters["location"] for n in ("head", "seat", "rear")] == ["segment", "seat", "seat"]
    given = doc(head="occupant.head")
    given["fmus"]["head"]["parameters"] = {"location": "seat"}  # the user's word counts
    assert scenario.parse(given).fmus["head"].parameters["location"] == "seat"
    with pytest.raises(scenario.ScenarioError, match="not known from its name"):
        scenario.parse(doc(odd="occupant.sensor"))


# --- the standalone evaluator ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def standalone_evaluator(evaluator):
    from orchestrator.fmubuild import native_loader, standalone

    if native_loader.find_compiler() is None:
        pytest.skip("no C compiler (cc, gcc, clang): the standalone evaluator cannot be exported")
    values = {"sample_rate": 1000.0, "discard_time": 2.0, "weighting_rx": "We", "exposure_duration": 4.0}
    path = standalone.default_out_dir() / "test_iso2631.fmu"
    standalone.build({path: ("iso2631", values)})
    return path, values


def test_the_standalone_evaluator_equals_the_pythonfmu_one(evaluator, standalone_evaluator):
    """Every output, Integer and Boolean included, at every step of a 12 s
    noise record on four axes: the C runtime performs the Python meter's
    operations in its order (measured: equal to the last bit)."""
    path, values = standalone_evaluator
    from fmpy import read_model_description

    outs = [v.name for v in read_model_description(str(path)).modelVariables if v.causality == "output"]
    sig = {"a_x": _noise(11), "a_y": _noise(12), "a_z": _noise(13), "a_rx": _noise(14)}
    py = _run(evaluator, 12.0, 1e-3, sig, outs, **values)
    c = _run(path, 12.0, 1e-3, sig, outs)
    for name in outs:
        a, b = py[name].astype(float), c[name].astype(float)
        assert np.max(np.abs(a - b)) <= 1e-12 * max(float(np.max(np.abs(a))), 1e-300), name
    assert c["aw_rx"][-1] > 0 and c["health_zone"][-1] >= 0


def test_the_standalone_evaluator_needs_no_python_and_validates(standalone_evaluator, tmp_path):
    import shutil
    import zipfile

    from fmpy.validation import validate_fmu

    path, _ = standalone_evaluator
    assert validate_fmu(str(path)) == []
    if shutil.which("nm") is None or shutil.which("readelf") is None:
        pytest.skip("binutils (nm, readelf) not installed")
    with zipfile.ZipFile(path) as zf:
        so = [n for n in zf.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        target = tmp_path / "iso2631.so"
        target.write_bytes(zf.read(so[0]))
    syms = subprocess.run(["nm", "-D", str(target)], capture_output=True, text=True, check=True).stdout
    assert not [line for line in syms.splitlines() if line.split()[-1].startswith("Py")]
    needed = subprocess.run(["readelf", "-d", str(target)], capture_output=True, text=True, check=True).stdout
    libs = sorted(line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line)
    assert libs == ["libc.so.6", "libm.so.6"], libs


def test_a_standalone_export_without_a_sample_rate_is_refused_saying_why():
    from orchestrator.fmubuild import builder, standalone

    with pytest.raises(builder.BuildError, match="needs sample_rate > 0"):
        standalone.export("iso2631", {}, dest=Path("/nonexistent/never_written.fmu"))
    assert standalone.export_values("iso2631", {}, 0.005)["sample_rate"] == pytest.approx(200.0)
    assert standalone.export_values("iso2631", {}, 0.001)["sample_rate"] == pytest.approx(1000.0)
    assert standalone.export_values("iso2631", {}, 0.01)["sample_rate"] == pytest.approx(200.0)
