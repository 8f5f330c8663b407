"""Uncertainty you can carry: samples of the identification's linearised
posterior in normalised coordinates (``linearised_ensemble``), written by
``fit --ensemble N`` with a manifest, and run by ``run --ensemble`` and by a
study's ``[study.ensemble]`` as median and 5/95 % band of every metric."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.ensembles import EnsembleError, load_ensemble, summarise
from ridecomfort_analysis.identification import (
    Objective,
    Parametrisation,
    _jacobian,
    check_constraints,
    linearised_ensemble,
)
from ridecomfort_analysis.params import load_parameters, resolve
from ridecomfort_analysis.targets import load_target
from ridecomfort_core.batch import BatchOccupant
from ridecomfort_core.occupant import DAMPING_BOUNDS, STIFFNESS_BOUNDS, OccupantParameters
from ridecomfort_core.textfiles import read_toml_file


@pytest.fixture(scope="module")
def posterior():
    """The shipped set against its target, in the target's posture; one Jacobian for every ensemble drawn."""
    p, t = load_parameters("identified"), load_target()
    obj = Objective(t)
    par = Parametrisation(load_parameters("initial"), models=[obj.model])
    x = par.encode(p)
    r0, J, _ = _jacobian(obj, par, x)
    return obj, par, x, (r0, J)


def test_decoded_intervals_stay_inside_the_bounds(posterior):
    """Intervals are computed in normalised coordinates and decoded, so no
    stiffness or damping interval leaves the Eq. (9) bounds (a linear interval
    in parameter units about log-parametrised values would), and every member
    is an admissible set."""
    obj, par, x, jac = posterior
    e = linearised_ensemble(obj, par, x, 40, seed=3, jacobian=jac)
    assert len(e["intervals"]) == 112 and e["vectors"].shape == (40, 112)
    for r in e["intervals"]:
        lo, hi = r["interval90_linearised"]
        assert lo <= r["value"] * (1 + 1e-12) and r["value"] <= hi * (1 + 1e-12), r
        if r["label"][:3] in ("kxx", "kzz"):
            assert STIFFNESS_BOUNDS[0] <= lo <= hi <= STIFFNESS_BOUNDS[1], r
        elif r["label"][:3] in ("cxx", "czz"):
            assert DAMPING_BOUNDS[0] <= lo <= hi <= DAMPING_BOUNDS[1], r
        elif r["label"].startswith("m"):
            assert 0 < lo <= hi, r
    assert {r["status"] for r in e["intervals"] if r["label"] in ("kzz11", "czz25")} == {
        "not identified: the prior alone"
    }
    for v in e["vectors"]:
        assert check_constraints(OccupantParameters.from_vector(v)) == []  # bounds, PSD, 77.3 kg
    assert "misfit" in e["method"] and "linearised" in e["method"]


def test_members_follow_the_stated_spread(posterior):
    """Independent check of the sampling: the members' own spread in a
    coordinate far from its bounds is the posterior standard deviation the
    interval states (600 members: the sample standard deviation is within
    about 6 % of the true one)."""
    obj, par, x, jac = posterior
    e = linearised_ensemble(obj, par, x, 600, seed=5, jacobian=jac)
    rows = {r["label"]: r for r in e["intervals"]}
    U = np.array([par.encode(OccupantParameters.from_vector(v)) for v in e["vectors"]])
    checked = 0
    for j, lab in enumerate(par.labels):
        sd = rows[lab]["sd_normalised"]
        if lab.startswith(("kxx", "kzz", "cxx", "czz")) and 4 * sd < x[j] < 1 - 4 * sd:  # never clipped
            assert_allclose(U[:, j].std(ddof=1), sd, rtol=0.15, atol=0)
            checked += 1
    assert checked >= 10


def test_fixing_a_parameter_narrows_the_band_of_a_metric_it_drives(posterior):
    """czz4 (pelvis-seat damping) shapes the STHT resonance: holding it at its
    fitted value (the conditional posterior) narrows the 5-95 % band of the
    STHT peak over the ensemble (measured: 0.21-0.22 -> 0.18 over three seeds
    of 600 members); the same seeds, so the difference is the fixing."""
    obj, par, x, jac = posterior
    f = np.linspace(3.5, 6.0, 101)
    model = BatchOccupant(posture=obj.posture)

    def band(fixed):
        e = linearised_ensemble(obj, par, x, 600, seed=1, fixed=fixed, jacobian=jac)
        peak = np.abs(model.response(e["vectors"], f)["stht"]).max(axis=1)
        lo, hi = np.percentile(peak, [5, 95])
        return hi - lo

    free, fixed = band(()), band(["czz4"])
    assert fixed < 0.92 * free, (free, fixed)


def test_summarise_is_median_and_band():
    rows = [{"status": "ok", "a": str(v), "g": "x"} for v in (1.0, 2.0, 3.0, 4.0, 10.0)]
    rows.append({"status": "failed", "a": "100", "g": "x"})  # a failed case counts for nothing
    (g,) = summarise(["a", "g"], rows, group_by=["g"])
    m = g["metrics"]["a"]
    # linear interpolation between order statistics: p5 = 1 + 0.2 (2 - 1), p95 = 4 + 0.8 (10 - 4)
    assert g["members"] == 5 and m["median"] == 3.0
    assert_allclose([m["p5"], m["p95"]], [1.2, 8.8], rtol=1e-12)


def test_a_folder_without_a_manifest_is_refused(tmp_path):
    msg = r"no manifest.json there; name a shipped ensemble \(identified\) or write one with 'fit --ensemble N'"
    with pytest.raises(EnsembleError, match=msg):
        load_ensemble(tmp_path)


@pytest.mark.fmu
def test_fit_writes_an_ensemble_that_run_and_sweep_carry(built_fmus, tmp_path, capsys):
    from orchestrator.cli.main import main

    ens = tmp_path / "ens"
    argv = ["fit", "--swarm", "4", "--iterations", "1", "--ensemble", "3", "--ensemble-dir", str(ens), "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    man, members = load_ensemble(ens)
    assert len(members) == 3 and d["ensemble"]["members"] == man["members"]
    assert man["fit"]["posture"] == "backrest = none; feet = supported; hands = lap"
    scen = tmp_path / "short.toml"
    from orchestrator.apps import shipped

    text = shipped.scenario("class_c_72kmh").read_text()
    scen.write_text(text.replace("stop = 60.0", "stop = 3.0").replace("discard_initial = 2.0", "discard_initial = 1.0"))
    assert main(["run", str(scen), "--ensemble", str(ens), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "ensemble of 3 occupant parameter sets: median [5 % - 95 %]" in out and "head.z" in out and "seat.z" in out
    summary = json.loads((tmp_path / "run" / "ensemble_summary.json").read_text())
    (g,) = summary["groups"]
    for key in (
        "head.z.aw",
        "seat.z.aw",
        "head.z.vdv",
        "seat.z.health.directive_2002_44_ec.A8",
        "seat.z.hours_to_A8_action",
    ):
        m = g["metrics"][key]
        assert m["p5"] <= m["median"] <= m["p95"], key
    # a study with [study.ensemble]: every case crossed with every member, one band per case
    study = tmp_path / "study.toml"
    study.write_text(
        '[study]\nbase = "short.toml"\n[study.grid]\n"road.speed_kmh" = [54.0, 72.0]\n'
        '[study.ensemble]\nmanifest = "ens"\n'
    )
    assert main(["sweep", str(study), "--out", str(tmp_path / "sweep"), "--quiet", "--no-plots", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "(road.speed_kmh = 54.0)" in out and "(road.speed_kmh = 72.0)" in out
    groups = json.loads((tmp_path / "sweep" / "ensemble_summary.json").read_text())["groups"]
    assert [gr["members"] for gr in groups] == [3, 3]
    # the 72 km/h band of the sweep is the run's (the same members, the same scenario)
    at72 = next(gr for gr in groups if float(gr["group"]["road.speed_kmh"]) == 72.0)
    assert_allclose(at72["metrics"]["head.z.aw"]["median"], g["metrics"]["head.z.aw"]["median"], rtol=1e-12)
    assert main(["run", str(scen), "--ensemble", str(tmp_path / "nowhere")]) == 2
    assert "no manifest.json there" in capsys.readouterr().err


def test_the_shipped_ensemble_regenerates_from_the_shipped_set(posterior):
    """The shipped ensemble ``identified`` is what ``fit --swarm 100
    --iterations 50 --seed 0 --ensemble 50`` writes (the shipped set's own
    command, docs/identification.md): its members are samples about the
    shipped set's coordinates, so the set file alone regenerates them. Drawn
    again here from the shipped set with the manifest's seed, every member's
    112 values are the shipped ones."""
    obj, par, x, jac = posterior
    man, members = load_ensemble("identified")
    shipped_fit = read_toml_file(resolve("identified"), "parameter set")["fit"]
    assert man["of"] == "identified" and len(members) == 50 and man["fit"]["command"] == shipped_fit["command"]
    e = linearised_ensemble(obj, par, x, len(members), seed=man["seed"], prior_sd=man["prior_sd"], jacobian=jac)
    for k in (0, 1, 26, 49):
        assert_allclose(load_parameters(members[k]).to_vector(), e["vectors"][k], rtol=1e-12, atol=0)
    # and the members are not all one set: the band is there
    head = [load_parameters(m).to_vector()[0] for m in members]  # the head mass [kg]
    assert np.ptp(head) > 0.05 * load_parameters("identified").to_vector()[0]


def _short_scenario(folder, occupant_lines="", name="short.toml"):
    """The default ride cut to 3 s, with ``occupant_lines`` added to its occupant's table, as ``folder/name``."""
    from orchestrator.apps import shipped

    text = shipped.scenario("class_c_72kmh").read_text()
    text = text.replace("stop = 60.0", "stop = 3.0").replace("discard_initial = 2.0", "discard_initial = 1.0")
    text = text.replace('role = "occupant"\n', f'role = "occupant"\n{occupant_lines}', 1)
    path = folder / name
    path.write_text(text)
    return path


def _two_members(folder):
    """A manifest of the shipped ensemble's first two members, in ``folder``/two."""
    man, members = load_ensemble("identified")
    (folder / "two").mkdir()
    man = {**man, "members": [str(m) for m in members[:2]]}
    (folder / "two" / "manifest.json").write_text(json.dumps(man))
    return members[:2]


def test_a_scenario_names_an_ensemble_and_validate_says_what_is_wrong(tmp_path):
    """An occupant's ``ensemble = NAME|PATH``: a shipped name or a manifest
    folder relative to the scenario file (not the working folder); every
    misuse is one line naming the key, all reported at once."""
    from orchestrator.apps import scenario as scn

    _two_members(tmp_path)
    sc = scn.load(_short_scenario(tmp_path, 'ensemble = "two"\n'))
    assert scn.ensemble_of(sc) == ("occupant", str((tmp_path / "two" / "manifest.json").resolve()))
    sc = scn.load(_short_scenario(tmp_path, 'ensemble = "identified"\n'))
    assert scn.ensemble_of(sc)[1].endswith("ensembles/identified/manifest.json")
    assert scn.ensemble_of(scn.load(_short_scenario(tmp_path))) is None
    from orchestrator.apps.run import run

    with pytest.raises(scn.ScenarioError, match="fmus.occupant.ensemble names an ensemble: one run per member"):
        run(scn.load(_short_scenario(tmp_path, 'ensemble = "two"\n')), tmp_path / "never")
    assert not (tmp_path / "never").exists()
    bad = _short_scenario(tmp_path, 'ensemble = "nowhere"\n[fmus.occupant.parameters.x]\n')
    text = bad.read_text().replace("[fmus.occupant.parameters.x]\n", "")
    text = text.replace('role = "road"\n', 'role = "road"\nensemble = "identified"\n')
    text = text.replace("backrest_angle = 24.0", 'backrest_angle = 24.0\nparameter_set = "initial"')
    text = text.replace('ensemble = "nowhere"', 'ensemble = "two"')
    bad.write_text(text)
    with pytest.raises(scn.ScenarioError) as exc:
        scn.load(bad)
    problems = exc.value.problems
    assert any(p.startswith("fmus.road.ensemble is for a built-in occupant") for p in problems), problems
    assert any(
        p.startswith("fmus.occupant: ensemble = 'two' and parameters.parameter_set = 'initial' both") for p in problems
    ), problems
    bad.write_text(text.replace('parameter_set = "initial"', "").replace('ensemble = "two"', 'ensemble = "nowhere"'))
    with pytest.raises(scn.ScenarioError) as exc:
        scn.load(bad)
    assert any(
        p.startswith("fmus.occupant.ensemble: ensemble 'nowhere': no manifest.json there (relative to its file")
        for p in exc.value.problems
    ), exc.value.problems


def test_a_study_on_a_scenario_with_an_ensemble_runs_its_members(tmp_path):
    """A study whose base scenario names an ensemble crosses its cases with
    the members (as [study.ensemble] does): each case sets the member as the
    occupant's parameter_set and no case carries the ensemble; naming one in
    both places is refused."""
    from orchestrator.apps.study import StudyError, default_plots, parse

    members = _two_members(tmp_path)
    _short_scenario(tmp_path, 'ensemble = "two"\n')
    doc = {"study": {"base": "short.toml", "grid": {"road.speed_kmh": [54.0, 72.0]}}}
    st = parse(doc, tmp_path / "study.toml")
    assert st.ensemble["members"] == [str(m) for m in members] and st.ensemble["occupant"] == "occupant"
    assert [c.values["fmus.occupant.parameters.parameter_set"] for c in st.cases] == [str(m) for m in members] * 2
    assert all("ensemble" not in c.document["fmus"]["occupant"] for c in st.cases)
    # the default plots vary the speed only: the members' paths are no axis
    assert [p["x"] for p in default_plots(st, ["case_id", "status", "head.z.aw"])] == ["road.speed_kmh"]
    with pytest.raises(StudyError, match="the base scenario names an ensemble too"):
        parse({"study": {**doc["study"], "ensemble": {"manifest": "identified"}}}, tmp_path / "study.toml")


@pytest.mark.fmu
def test_run_of_a_scenario_with_an_ensemble_prints_the_band(built_fmus, tmp_path, capsys):
    """``run scenario.toml`` whose occupant names an ensemble runs every
    member and prints the median and band of head and seat a_w. Oracle: with
    two members a < b the 5/95 % values are a + 0.05 (b - a) and
    a + 0.95 (b - a), so the members' own values follow, and a plain run of
    the first member's set must give one of them."""
    from orchestrator.cli.main import main

    members = _two_members(tmp_path)
    scen = _short_scenario(tmp_path, 'ensemble = "two"\n')
    assert main(["run", str(scen), "--out", str(tmp_path / "ens"), "--quiet", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "ensemble of 2 occupant parameter sets: median [5 % - 95 %]" in out
    assert "(fmus.occupant.ensemble)" in out and "head.z" in out and "seat.z" in out
    for fig in ("ensemble_comfort.png", "ensemble_transmissibility.png"):  # the bands drawn
        assert (tmp_path / "ens" / fig).stat().st_size > 10_000 and f"ens/{fig}" in out
    m = json.loads((tmp_path / "ens" / "ensemble_summary.json").read_text())["groups"][0]["metrics"]["head.z.aw"]
    lo, hi = m["p5"], m["p95"]
    a, b = (0.95 * lo - 0.05 * hi) / 0.9, (0.95 * hi - 0.05 * lo) / 0.9
    assert_allclose(m["median"], 0.5 * (a + b), rtol=1e-12)
    one = _short_scenario(tmp_path, name="one.toml")
    one.write_text(
        one.read_text().replace("backrest_angle = 24.0", f"backrest_angle = 24.0\nparameter_set = {str(members[0])!r}")
    )
    assert main(["run", str(one), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    capsys.readouterr()
    one = json.loads((tmp_path / "one" / "summary.json").read_text())["iso2631"]["signals"]["head.z"]["aw"]
    assert min(abs(one - a), abs(one - b)) <= 1e-9 * one and b - a > 1e-4 * one, (one, a, b)
    # validate and run give the same one-line reason for an ensemble that is not there
    bad = _short_scenario(tmp_path, 'ensemble = "nowhere"\n', name="bad.toml")
    why = "fmus.occupant.ensemble: ensemble 'nowhere': no manifest.json there (relative to its file"
    assert main(["validate", str(bad)]) == 1 and why in capsys.readouterr().err
    assert main(["run", str(bad)]) == 2 and why in capsys.readouterr().err
    # the scenario's ensemble and --ensemble both: refused, in one line
    assert main(["run", str(scen), "--ensemble", "identified"]) == 2
    assert "the scenario names an ensemble itself (fmus.occupant.ensemble)" in capsys.readouterr().err


@pytest.mark.slow
def test_an_ensemble_run_with_standalone_fmus_gives_the_pythonfmu_band(built_fmus, tmp_path, capsys):
    """``run --standalone`` of a scenario whose occupant names an ensemble
    exports each member's occupant as a standalone C FMU and runs it through
    the same ensemble machinery: its median and band of every metric are the
    pythonfmu run's (standalone FMUs equal pythonfmu ones to about 1e-9 of a
    value, tests/test_standalone.py), and the two members differ by far more
    than that."""
    from orchestrator.cli.main import main

    _two_members(tmp_path)
    scen = _short_scenario(tmp_path, 'ensemble = "two"\n')
    bands = {}
    for label, extra in (("python", []), ("standalone", ["--standalone"])):
        out = tmp_path / label
        assert main(["run", str(scen), "--out", str(out), "--quiet", "--workers", "2", *extra]) == 0
        capsys.readouterr()
        (g,) = json.loads((out / "ensemble_summary.json").read_text())["groups"]
        bands[label] = g["metrics"]
    for key in ("head.z.aw", "pelvis.z.aw", "seat.z.aw", "head.z.vdv", "seat.z.hours_to_A8_action"):
        py, sa = bands["python"][key], bands["standalone"][key]
        for q in ("p5", "median", "p95"):
            assert_allclose(sa[q], py[q], rtol=1e-8, err_msg=f"{key} {q}")
        assert py["p95"] - py["p5"] > 1e-6 * py["median"], key  # the band is not a single value


def test_the_report_shows_every_metric_seat_and_exposure_as_median_and_band(capsys):
    """Section 6b of the report from ensemble summaries (the real
    :func:`summarise` on hand numbers): each value is ``median [p5 - p95]``,
    the percentiles by linear interpolation between order statistics, as in
    :func:`test_summarise_is_median_and_band`."""
    from orchestrator.apps.report import _ensemble_html
    from orchestrator.cli.main import main

    aw = (1.0, 2.0, 3.0, 4.0, 10.0)  # median 3, p5 1 + 0.2 (2 - 1) = 1.2, p95 4 + 0.8 (10 - 4) = 8.8
    cols = ["head.z.aw", "seat.z.aw", "seat.z.hours_to_A8_action", "seat.z.health.directive_2002_44_ec.A8"]
    rows = [{"status": "ok", **{c: str(v * (k + 1)) for k, c in enumerate(cols)}} for v in aw]
    seat = [{"status": "ok", "seats.seat.seat_rms_percent": str(90.0 + v)} for v in aw]
    note = {"ok": 5, "failed": 0, "of": "identified", "what_the_band_is": "what the data leave open", "method": "m"}
    d = {**note, "groups": summarise(cols, rows)}
    ds = {**note, "groups": summarise(["seats.seat.seat_rms_percent"], seat)}
    html, out = _ensemble_html(d, ds, "identified", 10.0)
    assert "<td>head.z</td><td>3 [1.2 - 8.8]</td>" in html  # a_w, the first metric column
    assert "<td>seat.z</td><td>6 [2.4 - 17.6]</td>" in html
    assert "<td>seat.z.hours_to_A8_action</td><td>9 [3.6 - 26.4]</td>" in html
    assert "<td>seat.z.health.directive_2002_44_ec.A8</td><td>12 [4.8 - 35.2]</td>" in html
    assert "<td>seats.seat.seat_rms_percent</td><td>93.00 [91.20 - 98.80]</td>" in html
    assert out["members"] == 5 and out["seat_metrics"]["seats.seat.seat_rms_percent"]["median"] == 93.0
    assert main(["report", "--workers", "2"]) == 2
    assert "--workers and --standalone apply to --ensemble only" in capsys.readouterr().err
    assert main(["report", "--ensemble", "nowhere", "--out", "unused"]) == 2
    assert "ensemble 'nowhere': no manifest.json there" in capsys.readouterr().err
