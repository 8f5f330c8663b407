"""Posture-matched identification: a target states the posture it was
measured in, the model is built in exactly that posture (a missing backrest
is a missing contact, not a soft one), a target without a posture or with
one the model cannot build is refused, and a joint fit shares one parameter
set between targets, each in its own posture."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ridecomfort_analysis.identification import (
    FireflySettings,
    Objective,
    Parametrisation,
    effective_indices,
    fit,
    goodness_of_fit,
)
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import TargetError, load_target
from ridecomfort_core.batch import BatchOccupant
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import ContactParameters, OccupantModel, Posture, parse_posture

TINY = FireflySettings(swarm=4, iterations=1)
START = load_parameters("initial")
BACKREST = ("thorax_backrest", "lumbar_backrest", "pelvis_backrest")


def _write_target(path, posture_line, target=None):
    """A copy of the shipped br1998 rows with another header."""
    t = target or load_target()
    rows = ["# test target"] + ([posture_line] if posture_line else [])
    rows.append("frequency_hz,stht_magnitude,stht_phase_deg,apparent_mass_kg,apparent_mass_phase_deg")
    for k in range(len(t.frequency_hz)):
        vals = (
            t.frequency_hz[k],
            t.magnitude["stht"][k],
            t.phase_deg["stht"][k],
            t.magnitude["apparent_mass"][k],
            t.phase_deg["apparent_mass"][k],
        )
        rows.append(",".join(repr(float(v)) for v in vals))
    path.write_text("\n".join(rows) + "\n")
    return path


# --- the posture itself --------------------------------------------------------------


def test_parse_posture_forms_and_refusals():
    assert parse_posture("backrest = none; feet = supported; hands = lap") == Posture(None, "supported", "lap")
    assert parse_posture("Backrest: 21 deg, Feet: free, Hands: free") == Posture(21.0, "free", "free")
    assert Posture(None).text() == "backrest = none; feet = supported; hands = lap"
    assert parse_posture(Posture(18.0, "free", "lap").text()) == Posture(18.0, "free", "lap")
    with pytest.raises(ParameterError, match="'hands' is missing"):
        parse_posture("backrest = none; feet = supported")
    with pytest.raises(ParameterError, match="cannot be built, the model has no hand-to-steering-wheel contact"):
        parse_posture("backrest = none; feet = supported; hands = steering wheel")
    with pytest.raises(ParameterError, match="neither 'none' nor an angle"):
        parse_posture("backrest = reclined; feet = supported; hands = lap")
    with pytest.raises(ParameterError, match="within -10..60 deg"):
        parse_posture("backrest = 75 deg; feet = supported; hands = lap")
    with pytest.raises(ParameterError, match="feet must be one of supported, free"):
        Posture(None, feet="dangling")


def _zeroed(params, groups):
    zero = ContactParameters(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return params.with_updates(contacts={**params.contacts, **{g: zero for g in groups}})


@pytest.mark.parametrize(
    "posture, groups",
    [
        (Posture(None), BACKREST),
        (Posture(24.0, feet="free"), ("foot_floor",)),
        (Posture(24.0, hands="free"), ("hand_thigh",)),
    ],
)
def test_a_missing_contact_is_the_contact_at_zero(posture, groups):
    """Independent oracle: leaving the connections out must equal keeping them
    with zero stiffness and damping (another code path: the assembly adds
    zeros). Checked for the single model and the batched one."""
    p = load_parameters("identified")
    f = np.linspace(0.5, 20.0, 40)
    ref = OccupantModel(_zeroed(p, groups), backrest_angle=24.0).response(f)
    m = OccupantModel(p, posture=posture)
    assert not any(c.group in groups for c in m.connections)
    got = m.response(f)
    for key in ("stht", "apparent_mass", "apparent_mass_floor", "apparent_mass_backrest"):
        assert_allclose(got[key], ref[key], rtol=1e-10, atol=1e-12 * np.abs(ref[key]).max())
    b = BatchOccupant(posture=posture).response(p.to_vector(), f)
    assert_allclose(b["stht"][0], ref["stht"], rtol=1e-9, atol=0)
    assert_allclose(b["apparent_mass"][0], ref["apparent_mass"], rtol=1e-9, atol=0)


def test_posture_and_angle_must_agree():
    assert OccupantModel(START, 18.0).posture == Posture(18.0)
    assert OccupantModel(START, 18.0, posture=Posture(18.0)).backrest_angle == 18.0
    with pytest.raises(ParameterError, match="does not match the posture"):
        OccupantModel(START, 24.0, posture=Posture(None))


# --- targets state their posture; fit refuses what it cannot build -----------------------


@pytest.mark.parametrize("name", ["br1998", "iso5982"])
def test_fit_on_each_shipped_target_builds_a_model_without_backrest_contacts(name):
    t = load_target(name)
    assert t.posture == Posture(None, "supported", "lap")
    obj = Objective(t)
    assert obj.posture == t.posture and obj.model.posture == t.posture
    assert not any(c.on_backrest for c in obj.model.connections)
    res = fit(t, START, settings=TINY)
    assert res.per_target[0]["posture"] == t.posture.text()
    # the backrest entries are neither free nor moved: held at the start set, reported as not identified
    assert not {"kzz11", "kxx12", "czz25"} & {r["label"] for r in res.identifiability["parameters"]}
    assert len(res.not_identified["labels"]) == 18 and set(res.not_identified["groups"]) == set(BACKREST)
    for g in BACKREST:
        assert res.params.contacts[g] == START.contacts[g]


def test_a_target_without_a_posture_is_refused(tmp_path, capsys):
    from orchestrator.cli.main import main

    path = _write_target(tmp_path / "bare.csv", None)
    t = load_target(path)  # it loads (to be plotted or compared) ...
    assert t.posture is None
    with pytest.raises(ParameterError, match="states no posture; add a header line '# Posture: backrest = none"):
        fit(t, START, settings=TINY)  # ... but is not fitted
    assert main(["fit", "--target", str(path), "--swarm", "4", "--iterations", "1"]) == 2
    err = capsys.readouterr().err
    assert "bare.csv states no posture" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_posture_the_model_cannot_build_is_refused(tmp_path):
    path = _write_target(tmp_path / "wheel.csv", "# Posture: backrest = none; feet = supported; hands = steering wheel")
    with pytest.raises(TargetError, match="hands = steering wheel: cannot be built"):
        load_target(path)


def test_an_angle_the_target_was_not_measured_at_is_refused(capsys):
    from orchestrator.cli.main import main

    with pytest.raises(ParameterError, match="measured with no backrest, feet supported, hands in lap; a fit at"):
        fit(load_target(), START, backrest_angle=24.0, settings=TINY)
    assert main(["fit", "--backrest-angle", "24", "--swarm", "4", "--iterations", "1"]) == 2
    assert "would not be in its posture" in capsys.readouterr().err


# --- joint fit -----------------------------------------------------------------------------


def test_joint_fit_shares_one_set_each_target_in_its_own_posture(tmp_path, capsys):
    """Two targets, one with a backrest at 24 deg: the joint objective is the
    sum of each target's own objective (evaluated here separately, each in
    its posture), the backrest entries become free because one posture has
    them, and every target's GOF is reported with its posture."""
    with_back = load_target(
        _write_target(tmp_path / "back.csv", "# Posture: backrest = 24 deg; feet = supported; hands = lap")
    )
    iso = load_target("iso5982")
    res = fit([with_back, iso], START, settings=FireflySettings(swarm=6, iterations=2), seed=1)
    assert [r["posture"] for r in res.per_target] == [with_back.posture.text(), iso.posture.text()]
    v = res.params.to_vector()
    parts = [Objective(with_back), Objective(iso)]
    assert_allclose(res.objective, sum(sum(o.terms(v).values())[0] for o in parts), rtol=1e-12, atol=0)
    for o, row in zip(parts, res.per_target):
        r = o.model.response(v, o.target.frequency_hz)
        assert_allclose(
            row["gof"]["overall"],
            goodness_of_fit(o.target, r["stht"][0], r["apparent_mass"][0])["overall"],
            rtol=1e-12,
            atol=0,
        )
    assert_allclose(res.gof["overall"], np.mean([r["gof"]["overall"] for r in res.per_target]), rtol=1e-15)
    assert res.not_identified["labels"] == []
    assert Parametrisation(START, models=[o.model for o in parts]).dimension == 112
    assert len(effective_indices([Objective(iso).model])) == 112 - 18
    assert res.evaluations == 6 * 3  # one parameter set is one evaluation, in however many postures

    from orchestrator.cli.main import main

    out = tmp_path / "joint.toml"
    args = ["fit", "--target", "br1998", "--target", "iso5982", "--swarm", "4", "--iterations", "1"]
    assert main(args + ["--json", "--out", str(out), "--name", "joint"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [r["target"] for r in d["per_target"]] == ["target_stht_am_br1998.csv", "target_stht_iso5982.csv"]
    rec = load_parameters(str(out)).notes["fit"]
    assert rec["target_2_posture"] == iso.posture.text()
    assert_allclose(rec["target_1_gof_overall"], d["per_target"][0]["gof"]["overall"], rtol=1e-12)
    assert rec["command"].startswith("python -m orchestrator fit --target br1998 --target iso5982")
    assert "# Reproduce: python -m orchestrator fit --target br1998" in out.read_text()


def test_response_cli_builds_the_posture_it_is_given(capsys):
    """``response --posture``: the target's posture from the command line; its
    STHT is the batched model's in that posture (the fit's own path)."""
    from orchestrator.cli.main import main

    text = "backrest = none; feet = supported; hands = lap"
    assert main(["response", "--posture", text, "--points", "1", "--fmin", "4.5", "--fmax", "4.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"]["posture"] == text and d["model"]["backrest_angle_deg"] is None
    ref = BatchOccupant(posture=parse_posture(text)).response(load_parameters("identified").to_vector(), [4.5])
    assert_allclose(d["stht"]["magnitude"][0], abs(ref["stht"][0, 0]), rtol=1e-10)
    assert main(["response", "--posture", text, "--backrest-angle", "24"]) == 2
    assert "does not match the posture" in capsys.readouterr().err
