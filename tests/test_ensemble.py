"""Uncertainty you can carry: samples of the identification's linearised
posterior in normalised coordinates (``linearised_ensemble``), written by
``fit --ensemble N`` with a manifest, and run by ``run --ensemble`` and by a
study's ``[study.ensemble]`` as median and 5/95 % band of every metric."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort.ensembles import EnsembleError, load_ensemble, summarise
from ridecomfort.identification import (
    Objective,
    Parametrisation,
    _jacobian,
    check_constraints,
    linearised_ensemble,
)
from ridecomfort.params import load_parameters
from ridecomfort.targets import load_target
from ridecomfort_core.batch import BatchOccupant
from ridecomfort_core.occupant import DAMPING_BOUNDS, STIFFNESS_BOUNDS, OccupantParameters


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
    with pytest.raises(EnsembleError, match="no manifest.json there; write one with 'fit --ensemble N'"):
        load_ensemble(tmp_path)


@pytest.mark.fmu
def test_fit_writes_an_ensemble_that_run_and_sweep_carry(built_fmus, tmp_path, capsys):
    from orchestrator.cli import main

    ens = tmp_path / "ens"
    argv = ["fit", "--swarm", "4", "--iterations", "1", "--ensemble", "3", "--ensemble-dir", str(ens), "--json"]
    assert main(argv) == 0
    d = json.loads(capsys.readouterr().out)
    man, members = load_ensemble(ens)
    assert len(members) == 3 and d["ensemble"]["members"] == man["members"]
    assert man["fit"]["posture"] == "backrest = none; feet = supported; hands = lap"
    scen = tmp_path / "short.toml"
    from orchestrator import shipped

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
