"""Parameter files: every fault gets a clear error naming it."""

import tomllib

import pytest

from ridecomfort_analysis.params import PARAMS_DIR, load_parameters, save_parameters
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import OccupantParameters, parameters_from_mapping


@pytest.fixture()
def doc():
    with open(PARAMS_DIR / "initial.toml", "rb") as fh:
        return tomllib.load(fh)


def test_round_trip(tmp_path):
    p = load_parameters("initial")
    path = save_parameters(p, tmp_path / "x.toml")
    q = load_parameters(str(path))
    assert q.to_vector().tolist() == p.to_vector().tolist()
    assert q.total_mass == pytest.approx(77.3)


def test_vector_round_trip():
    p = load_parameters("initial")
    q = OccupantParameters.from_vector(p.to_vector())
    assert q.to_vector().tolist() == p.to_vector().tolist()


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(colour="red"), "unknown top-level key"),
        (lambda d: d["masses"].pop("pelvis"), "masses.pelvis is missing"),
        (lambda d: d["masses"].update(pelvis=-3.0), "masses.pelvis must be a positive number"),
        (lambda d: d["masses"].update(tail=1.0), "unknown mass group"),
        (lambda d: d["connections"].pop("neck"), "connections.neck"),
        (lambda d: d["connections"]["hip"].pop("kzz"), r"connections.hip .*kzz is missing"),
        (lambda d: d["connections"]["hip"].update(kyy=1.0), "unknown key"),
        (lambda d: d["connections"]["neck"].update(kxz=1e9), r"connections.neck .*not positive semidefinite"),
        (lambda d: d["connections"]["neck"].update(czz=float("nan")), "finite number"),
        (lambda d: d["units"].update(stiffness="kN/m"), "units.stiffness must be 'N/m'"),
        (lambda d: d.update(total_mass_kg=80.0), "add up to"),
    ],
)
def test_bad_documents(doc, mutate, message):
    mutate(doc)
    with pytest.raises(ParameterError, match=message):
        parameters_from_mapping(doc)


def test_all_problems_reported_at_once(doc):
    doc["masses"]["head"] = 0
    doc["connections"]["wrist"]["kxx"] = -5.0
    with pytest.raises(ParameterError) as e:
        parameters_from_mapping(doc)
    text = str(e.value)
    assert "2 problem(s)" in text and "masses.head" in text and "connections.wrist" in text


def test_bounds_are_warnings(doc, tmp_path):
    doc["connections"]["hand_thigh"]["kzz"] = 50.0  # below the 100 N/m of Eq. (9)
    params, warns = parameters_from_mapping(doc)
    assert any("hand_thigh" in w and "kzz" in w and "Eq. (9)" in w for w in warns)
    path = save_parameters(params, tmp_path / "low.toml")
    with pytest.warns(UserWarning, match="hand_thigh"):
        load_parameters(str(path))
    with pytest.raises(ParameterError, match="hand_thigh"):
        load_parameters(str(path), strict_bounds=True)


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="neither a shipped set"):
        load_parameters("no-such-set")
    bad = tmp_path / "bad.toml"
    bad.write_text("masses = [1, 2\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_parameters(str(bad))


def test_saved_file_is_readable_by_others(tmp_path):
    import stat

    path = save_parameters(load_parameters("initial"), tmp_path / "p.toml")
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
