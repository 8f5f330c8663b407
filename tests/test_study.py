"""Parameter studies: expansion (grid, list, random incl. Latin hypercube),
every problem listed, resume, failure isolation, and local vs Dask
executors giving identical tables.

The executor tests use fake case runners (defined here, importable by the
spawned worker processes) whose "ISO 2631-1 result" is a closed form of
the case's values, so the expected table is known without any FMU. The
last tests run the real FMUs (marked ``fmu``/``slow``)."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest

from orchestrator.apps import study as S
from orchestrator.apps.executors import DaskExecutor, LocalExecutor, load_records, make_executor, run_study

BASE = {
    "experiment": {"start": 0.0, "stop": 1.0, "step": 0.001},
    "fmus": {"road": {"fmu": "road"}, "vehicle": {"fmu": "full_car"}, "occupant": {"fmu": "occupant"}},
    "road": {"mode": "iso8608", "road_class": "C", "speed_kmh": 72},
}
CLASS_FACTOR = {"A": 1.0, "B": 2.0, "C": 4.0, "D": 8.0}


def _study(spec, base=None):
    return S.parse({"base": copy.deepcopy(base or BASE), "study": spec})


# --- fake case runners (must be module-level: they run in spawned processes) ---------------------


def _closed_form(values):
    """The fake runner's 'head a_w': 0.01 m/s2 per km/h times a class factor."""
    return 0.01 * values["road.speed_kmh"] * CLASS_FACTOR[values.get("road.road_class", "C")]


def _mark(spec):
    folder = os.environ.get("RC_TEST_MARKS")
    if folder:
        Path(folder, f"{spec['case_id']}.{os.getpid()}.{os.urandom(3).hex()}").write_text("")


def fake_runner(spec, fmu_files):
    _mark(spec)
    v = spec["values"]
    if v.get("road.road_class") == "D" and v["road.speed_kmh"] == 90:
        raise RuntimeError("synthetic failure for D at 90 km/h")
    if v.get("road.road_class") == "A" and v["road.speed_kmh"] == 36 and os.environ.get("RC_TEST_CRASH"):
        os._exit(3)  # a hard crash of the worker process (as a segfault in an FMU would be)
    if v.get("road.road_class") == "B" and os.environ.get("RC_TEST_INTERRUPT"):
        raise KeyboardInterrupt
    aw = _closed_form(v)
    return {
        "case_id": spec["case_id"],
        "index": spec["index"],
        "values": v,
        "fingerprint": spec["fingerprint"],
        "status": "ok",
        "error": None,
        "iso2631": {"signals": {"head.z": {"aw": aw, "comfort": ["a", "b"]}, "seat.z": {"aw": aw / 2}}},
    }


def _marks(folder):
    return sorted(p.name.split(".")[0] for p in Path(folder).iterdir())


# --- expansion ------------------------------------------------------------------------------------


def test_grid_expands_to_every_combination_first_key_slowest():
    st = _study(
        {"set": {"experiment.stop": 2.0}, "grid": {"road.speed_kmh": [36, 72], "road.road_class": ["A", "B", "C"]}}
    )
    assert st.mode == "grid"
    assert st.parameters == ["road.speed_kmh", "road.road_class"]
    got = [(c.case_id, c.values["road.speed_kmh"], c.values["road.road_class"]) for c in st.cases]
    assert got == [
        ("c0000", 36, "A"),
        ("c0001", 36, "B"),
        ("c0002", 36, "C"),
        ("c0003", 72, "A"),
        ("c0004", 72, "B"),
        ("c0005", 72, "C"),
    ]
    for c in st.cases:
        assert c.document["road"]["speed_kmh"] == c.values["road.speed_kmh"]
        assert c.document["road"]["road_class"] == c.values["road.road_class"]
        assert c.document["experiment"]["stop"] == 2.0  # study.set applied to every case
    assert BASE["road"]["speed_kmh"] == 72  # the base itself is not modified
    assert len({c.fingerprint for c in st.cases}) == 6


def test_list_of_cases_sets_only_the_given_keys():
    st = _study(
        {
            "cases": [
                {"road.speed_kmh": 50},
                {"road.speed_kmh": 80, "fmus.vehicle.fmu": "quarter_car"},
                {"fmus.occupant.parameters.backrest_angle": 10.0},
            ]
        }
    )
    assert st.mode == "cases"
    assert st.parameters == ["road.speed_kmh", "fmus.vehicle.fmu", "fmus.occupant.parameters.backrest_angle"]
    a, b, c = st.cases
    assert a.document["road"]["speed_kmh"] == 50 and a.document["fmus"]["vehicle"]["fmu"] == "full_car"
    assert b.document["fmus"]["vehicle"]["fmu"] == "quarter_car"
    assert c.document["road"]["speed_kmh"] == 72
    assert c.document["fmus"]["occupant"]["parameters"] == {"backrest_angle": 10.0}  # table created
    sc = S.case_scenario(st, b)
    assert sc.fmus["vehicle"].fmu == "quarter_car"
    assert sc.fmus["road"].parameters["speed"] == pytest.approx(80 / 3.6, rel=1e-15)


@pytest.mark.parametrize("method", ["lhs", "monte-carlo"])
def test_random_sampling_is_reproducible_and_within_bounds(method):
    spec = {
        "random": {
            "method": method,
            "samples": 16,
            "seed": 3,
            "parameters": {
                "road.speed_kmh": {"uniform": [30.0, 110.0]},
                "road.seed": {"integers": [0, 4]},
                "road.road_class": {"choice": ["B", "C", "D"]},
                "occupant_scale.mass": {"loguniform": [0.8, 1.25]},
                "fmus.occupant.parameters.backrest_angle": {"normal": [24.0, 3.0]},
            },
        }
    }
    st = _study(spec)
    assert len(st.cases) == 16
    again = _study(spec)
    assert [c.values for c in again.cases] == [c.values for c in st.cases]
    other = _study({"random": {**spec["random"], "seed": 4}})
    assert [c.values for c in other.cases] != [c.values for c in st.cases]
    for c in st.cases:
        v = c.values
        assert 30.0 <= v["road.speed_kmh"] < 110.0
        assert isinstance(v["road.seed"], int) and 0 <= v["road.seed"] <= 4
        assert v["road.road_class"] in ("B", "C", "D")
        assert 0.8 <= v["occupant_scale.mass"] < 1.25
        assert c.derived == {"occupant_scale.mass": v["occupant_scale.mass"]}
        assert "occupant_scale" not in c.document  # virtual: not a scenario key
        assert c.document["road"]["seed"] == v["road.seed"]


def test_latin_hypercube_puts_one_sample_in_every_stratum():
    n = 10
    st = _study(
        {
            "random": {
                "method": "lhs",
                "samples": n,
                "seed": 11,
                "parameters": {
                    "road.speed_kmh": {"uniform": [20.0, 120.0]},
                    "fmus.occupant.parameters.backrest_angle": {"uniform": [0.0, 40.0]},
                },
            }
        }
    )
    for path, (lo, hi) in (("road.speed_kmh", (20.0, 120.0)), ("fmus.occupant.parameters.backrest_angle", (0.0, 40.0))):
        x = np.array([c.values[path] for c in st.cases])
        strata = np.floor((x - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))  # the defining property of a Latin hypercube


def test_normal_samples_follow_the_distribution():
    st = _study(
        {
            "random": {
                "method": "lhs",
                "samples": 400,
                "seed": 1,
                "parameters": {"fmus.occupant.parameters.backrest_angle": {"normal": [24.0, 3.0]}},
            }
        }
    )
    x = np.array([c.values["fmus.occupant.parameters.backrest_angle"] for c in st.cases])
    # stratified sampling of a normal: mean and sd within a few percent of the parameters
    np.testing.assert_allclose([x.mean(), x.std()], [24.0, 3.0], rtol=0.03)


def test_every_problem_is_listed_at_once():
    with pytest.raises(S.StudyError) as ei:
        S.parse(
            {
                "base": copy.deepcopy(BASE),
                "extra": 1,
                "study": {
                    "titel": "typo",
                    "grid": {"road.speed_kmh": [-3, 5, 5], "fmus.vehicl.parameters.k": [1], "nonsense.key": [1]},
                    "random": {"method": "sobol", "samples": 0, "parameters": {"road.seed": {"gauss": [1, 2]}}},
                    "plots": [{"kind": "bar"}],
                },
            }
        )
    text = "\n".join(ei.value.problems)
    for needle in (
        "unknown top-level key 'extra'",
        "unknown key 'titel'",
        "exactly one of",
        "repeated value(s) 5",
        "no FMU instance 'vehicl'",
        "'nonsense' is not a scenario key",
        "method must be one of lhs, monte-carlo",
        "samples must be a positive integer",
        "seed must be a non-negative integer",
        "unknown distribution 'gauss'",
        "road.speed_kmh must be a positive number, got -3",
        "kind must be 'line' or 'map'",
    ):
        assert needle in text, needle
    assert len(ei.value.problems) >= 12


def test_case_problems_name_the_cases():
    with pytest.raises(S.StudyError) as ei:
        _study({"grid": {"road.speed_kmh": [-3, 5], "experiment.stop": [0.5, 0.0]}})
    p = ei.value.problems
    assert "case c0000, c0001: road.speed_kmh must be a positive number, got -3" in p
    assert any(x.startswith("case c0001, c0003: experiment.stop (0.0)") for x in p)


def test_base_from_a_file_and_validate_file(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text(
        '[experiment]\nstop = 1.0\nstep = 0.001\n[fmus.road]\nfmu = "road"\n[fmus.vehicle]\n'
        'fmu = "full_car"\n[fmus.occupant]\nfmu = "occupant"\n[road]\nmode = "iso8608"\nspeed_kmh = 72\n'
    )
    good = tmp_path / "good.toml"
    good.write_text('[study]\nbase = "base.toml"\n[study.grid]\n"road.speed_kmh" = [40, 80]\n')
    st = S.load(good)
    assert st.base_path == base.resolve() and len(st.cases) == 2
    assert S.validate_file(good, fmus=False) == []
    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\nbase = "missing.toml"\n[study.grid]\n"road.speed_kmh" = [40]\n')
    probs = S.validate_file(bad, fmus=False)
    assert len(probs) == 1 and "missing.toml" in probs[0]


def test_validate_command_dispatches_a_study(tmp_path, capsys):
    from orchestrator.cli.main import main

    bad = tmp_path / "bad.toml"
    bad.write_text('[study]\n[study.grid]\n"road.speed_kmh" = []\n')
    assert main(["validate", str(bad)]) == 1
    assert "no base scenario" in capsys.readouterr().err


def test_occupant_scale_scales_the_parameter_set(tmp_path):
    from ridecomfort_analysis.params import load_parameters

    st = _study({"cases": [{"occupant_scale.mass": 1.1, "occupant_scale.stiffness": 0.5}]})
    sc = S.case_scenario(st, st.cases[0])
    path = S.apply_occupant_scale(sc, st.cases[0].derived, tmp_path)
    assert sc.fmus["occupant"].parameters["parameter_set"] == str(path)
    ref, new = load_parameters(None), load_parameters(path)
    np.testing.assert_allclose(new.total_mass, 1.1 * ref.total_mass, rtol=1e-12)
    for g, c in ref.contacts.items():
        np.testing.assert_allclose([new.contacts[g].kzz, new.contacts[g].czz], [0.5 * c.kzz, c.czz], rtol=1e-12)
    # no scale, no file
    st1 = _study({"cases": [{"road.speed_kmh": 50}]})
    assert S.apply_occupant_scale(S.case_scenario(st1, st1.cases[0]), {}, tmp_path) is None


def test_flatten_results():
    flat = S.flatten_results({"signals": {"head.z": {"aw": 0.5, "comfort": ["x", "y"], "series": [[1, 2]]}}, "n": 3})
    assert flat == {"signals.head.z.aw": 0.5, "signals.head.z.comfort": "x;y", "n": 3}


# --- execution with fake runners ------------------------------------------------------------------

GRID = {"grid": {"road.speed_kmh": [36, 90], "road.road_class": ["A", "D"]}}


def _read(out):
    return S.read_table(Path(out) / "cases.csv")


def test_local_pool_writes_every_case_and_a_failure_does_not_stop_the_others(tmp_path, monkeypatch):
    monkeypatch.setenv("RC_TEST_MARKS", str(tmp_path / "marks"))
    (tmp_path / "marks").mkdir()
    st = _study(GRID)
    s = run_study(st, tmp_path / "out", LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    assert (s["cases"], s["ok"], s["failed"], s["ran"]) == (4, 3, 1, 4)
    cols, rows = _read(tmp_path / "out")
    assert cols[:4] == ["case_id", "status", "road.speed_kmh", "road.road_class"]
    assert "head.z.aw" in cols and "seat.z.aw" in cols and cols[-1] == "error"
    by = {r["case_id"]: r for r in rows}
    assert by["c0003"]["status"] == "failed" and "synthetic failure for D at 90 km/h" in by["c0003"]["error"]
    for r in rows[:3]:
        assert r["status"] == "ok"
        expected = _closed_form({"road.speed_kmh": float(r["road.speed_kmh"]), "road.road_class": r["road.road_class"]})
        assert float(r["head.z.aw"]) == pytest.approx(expected, rel=1e-15)
        assert r["head.z.comfort"] == "a;b"
    rec = json.loads((tmp_path / "out" / "cases" / "c0003.json").read_text())
    assert rec["status"] == "failed" and "RuntimeError" in rec["error"]
    # one fresh process per case (max_tasks_per_child=1)
    pids = {m.split(".")[1] for m in os.listdir(tmp_path / "marks")}
    assert len(pids) == 4
    assert not list((tmp_path / "out" / "cases").glob(".*tmp"))  # no temporary left behind


def test_a_crashing_worker_process_is_recorded_and_the_rest_complete(tmp_path, monkeypatch):
    monkeypatch.setenv("RC_TEST_CRASH", "1")
    st = _study(GRID)
    s = run_study(st, tmp_path / "out", LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    by = {r["case_id"]: r for r in _read(tmp_path / "out")[1]}
    assert by["c0000"]["status"] == "failed" and "worker process" in by["c0000"]["error"]
    assert by["c0001"]["status"] == "ok" and by["c0002"]["status"] == "ok"
    assert by["c0003"]["status"] == "failed" and "synthetic failure" in by["c0003"]["error"]
    assert (s["ok"], s["failed"]) == (2, 2)


def test_resume_skips_finished_cases(tmp_path, monkeypatch):
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("RC_TEST_MARKS", str(marks))
    st = _study({"grid": {"road.speed_kmh": [36, 72, 108], "road.road_class": ["A", "B"]}})
    out = tmp_path / "out"
    # interrupted: the first class-B case raises KeyboardInterrupt (as Ctrl-C would)
    monkeypatch.setenv("RC_TEST_INTERRUPT", "1")
    with pytest.raises(KeyboardInterrupt):
        run_study(st, out, LocalExecutor(1), progress=False, runner=fake_runner, fmu_files={})
    monkeypatch.delenv("RC_TEST_INTERRUPT")
    first = load_records(out)
    assert "c0000" in first and first["c0000"]["status"] == "ok"
    status = {r["case_id"]: r["status"] for r in _read(out)[1]}
    assert status["c0000"] == "ok" and "pending" in status.values()  # table written at the interruption
    for p in marks.iterdir():
        p.unlink()
    s = run_study(st, out, LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    assert s["skipped"] == len(first) and s["ran"] == 6 - len(first)
    assert sorted(_marks(marks)) == sorted({c.case_id for c in st.cases} - set(first))
    assert all(r["status"] == "ok" for r in _read(out)[1])
    # nothing left to do
    for p in marks.iterdir():
        p.unlink()
    s = run_study(st, out, LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    assert (s["ran"], s["skipped"]) == (0, 6) and _marks(marks) == []
    # a changed case (different fingerprint) is recomputed, the others are not
    st2 = _study(
        {"set": {"experiment.stop": 2.0}, "grid": {"road.speed_kmh": [36, 72, 108], "road.road_class": ["A", "B"]}}
    )
    s = run_study(st2, out, LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    assert s["ran"] == 6


@pytest.mark.parametrize("edit", ["value", "no digest", "copied from another case"])
def test_resume_runs_an_edited_record_again_and_says_so(tmp_path, monkeypatch, capsys, edit):
    """A record changed since the sweep wrote it (issue 24, point 12) is not
    copied into cases.csv on resume: it is run again, and a note names it."""
    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("RC_TEST_MARKS", str(marks))
    st = _study({"grid": {"road.speed_kmh": [36, 72]}})
    out = tmp_path / "out"
    run_study(st, out, LocalExecutor(1), progress=False, runner=fake_runner, fmu_files={})
    path = out / "cases" / "c0000.json"
    rec = json.loads(path.read_text())
    if edit == "value":
        rec["iso2631"]["signals"]["head.z"]["aw"] = 123.456
    elif edit == "no digest":
        del rec["record_sha256"]
    else:  # the other case's sealed record under this case's id: its fingerprint is not this case's
        rec = {**json.loads((out / "cases" / "c0001.json").read_text()), "case_id": "c0000"}
    path.write_text(json.dumps(rec, indent=1))
    for p in marks.iterdir():
        p.unlink()
    capsys.readouterr()
    s = run_study(st, out, LocalExecutor(1), progress=False, runner=fake_runner, fmu_files={})
    err = capsys.readouterr().err
    assert (s["ran"], s["skipped"]) == (1, 1) and _marks(marks) == ["c0000"]
    rows = {r["case_id"]: r for r in _read(out)[1]}
    assert float(rows["c0000"]["head.z.aw"]) == pytest.approx(_closed_form({"road.speed_kmh": 36}), rel=1e-12)
    if edit == "copied from another case":  # found by its fingerprint, as before
        assert s["changed_records_run_again"] == [] and "c0000" not in err
    else:
        assert s["changed_records_run_again"] == ["c0000"]
        assert "note: the record of case c0000" in err and "is not the one this sweep wrote" in err, err
    assert json.loads(path.read_text())["record_sha256"]  # sealed again


def test_retry_failed(tmp_path):
    st = _study(GRID)
    out = tmp_path / "out"
    run_study(st, out, LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    s = run_study(st, out, LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={})
    assert s["ran"] == 0
    s = run_study(st, out, LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={}, retry_failed=True)
    assert s["ran"] == 1 and s["failed"] == 1


def test_dask_local_cluster_gives_the_same_table_as_the_local_pool(tmp_path):
    st = _study(GRID)
    run_study(st, tmp_path / "local", LocalExecutor(2), progress=False, runner=fake_runner, fmu_files={}, plots=False)
    s = run_study(st, tmp_path / "dask", DaskExecutor(2), progress=False, runner=fake_runner, fmu_files={}, plots=False)
    assert (s["ok"], s["failed"]) == (3, 1)
    assert (tmp_path / "local" / "cases.csv").read_text() == (tmp_path / "dask" / "cases.csv").read_text()


def test_bad_executor_arguments():
    with pytest.raises(ValueError, match="--executor must be one of local, dask"):
        make_executor("ray")
    with pytest.raises(ValueError, match="--scheduler needs --executor dask"):
        make_executor("local", scheduler="tcp://x:1")
    with pytest.raises(ValueError, match="at least 1"):
        make_executor("local", workers=0)


def test_fmu_payload_is_materialised_once(tmp_path):
    import hashlib

    from orchestrator.apps.executors import _materialise

    data = b"not really an fmu"
    payload = {"occupant": ("occupant.fmu", hashlib.sha256(data).hexdigest(), data)}
    a = _materialise(payload, tmp_path)
    mtime = os.stat(a["occupant"]).st_mtime_ns
    b = _materialise(payload, tmp_path)
    assert a == b and Path(a["occupant"]).read_bytes() == data and os.stat(b["occupant"]).st_mtime_ns == mtime


# --- with the FMUs ---------------------------------------------------------------------------------

FMU_STUDY = {
    "base": "class_c_72kmh",
    "set": {"experiment.stop": 1.5, "iso2631.discard_initial": 0.5},
    "grid": {"road.speed_kmh": [54.0, 90.0], "road.road_class": ["B", "C"]},
}


@pytest.mark.fmu
@pytest.mark.slow
def test_local_and_dask_executors_give_identical_tables_with_the_fmus(tmp_path):
    st = S.parse({"study": copy.deepcopy(FMU_STUDY)})
    a = run_study(st, tmp_path / "local", LocalExecutor(2), progress=False, plots=False)
    b = run_study(st, tmp_path / "dask", DaskExecutor(2), progress=False, plots=False)
    assert (a["ok"], b["ok"]) == (4, 4), (load_records(tmp_path / "local"), load_records(tmp_path / "dask"))
    # byte for byte: every value to the last digit (single-threaded BLAS in both)
    assert (tmp_path / "local" / "cases.csv").read_text() == (tmp_path / "dask" / "cases.csv").read_text()
    cols, rows = _read(tmp_path / "local")
    assert "head.z.aw" in cols and "pelvis.z.vdv" in cols and "seat.z.aw" in cols
    for r in load_records(tmp_path / "dask").values():  # every case names the FMUs it ran with
        assert set(r["fmus"]) == {"road", "full_car", "occupant"}
    units = json.loads((tmp_path / "local" / "cases_units.json").read_text())
    assert units["head.z.aw"] == "m/s2" and units["pelvis.z.vdv"] == "m/s1.75"
    # independent oracle: ISO 8608 class C has 4x the displacement PSD of class B, i.e. twice the
    # amplitude for the same seed; the whole chain (road, car, passenger, Wk filter, r.m.s.) is
    # linear, so every a_w doubles
    by = {(float(r["road.speed_kmh"]), r["road.road_class"]): r for r in rows}
    for v in (54.0, 90.0):
        for metric in ("head.z.aw", "pelvis.z.aw", "seat.z.aw", "head.z.vdv"):
            ratio = float(by[(v, "C")][metric]) / float(by[(v, "B")][metric])
            assert ratio == pytest.approx(2.0, rel=1e-9), (v, metric)
    # a faster ride on the same road is rougher at the head (more energy in the 1-20 Hz band)
    assert float(by[(90.0, "C")]["head.z.aw"]) > float(by[(54.0, "C")]["head.z.aw"])


@pytest.mark.fmu
def test_shipped_studies_validate_against_the_fmus():
    folder = Path(__file__).resolve().parents[1] / "studies"
    files = sorted(folder.glob("*.toml"))
    assert files
    for f in files:
        assert S.validate_file(f) == [], f


@pytest.mark.fmu
def test_validate_finds_unknown_fmu_parameters(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[study]\nbase = "class_c_72kmh"\n[study.grid]\n"fmus.vehicle.parameters.spring_rate" = [1.0, 2.0]\n')
    probs = S.validate_file(f)
    assert len(probs) == 1 and "case c0000, c0001" in probs[0] and "'spring_rate' is not a variable" in probs[0]


@pytest.mark.fmu
def test_sweep_command_records_an_fmu_failure_and_resumes(tmp_path, capsys):
    from orchestrator.cli.main import main

    f = tmp_path / "study.toml"
    f.write_text(
        '[study]\nbase = "class_c_72kmh"\n[study.set]\n"experiment.stop" = 1.5\n'
        '"iso2631.discard_initial" = 0.5\n'
        '[[study.cases]]\n"fmus.occupant.parameters.backrest_angle" = 24.0\n'
        '[[study.cases]]\n"fmus.occupant.parameters.backrest_angle" = 75.0\n'  # outside [-10, 60] deg
        '[[study.cases]]\n"fmus.occupant.parameters.backrest_angle" = 10.0\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "2", "--quiet", "--no-plots"]) == 1
    text = capsys.readouterr().out
    assert "2 ok, 1 failed, 0 pending of 3" in text
    rows = _read(out)[1]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "backrest_angle = 75.0 deg is outside" in rows[1]["error"]
    assert float(rows[0]["head.z.aw"]) > 0 and float(rows[2]["head.z.aw"]) > 0
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()}
    assert main(["sweep", str(f), "--out", str(out), "--quiet", "--no-plots"]) == 1
    again = capsys.readouterr().out
    assert "this run: 0 case(s) in" in again and "3 skipped as finished" in again
    assert {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()} == before  # nothing rewritten


def test_unreachable_scheduler_is_a_clear_error():
    from orchestrator.apps.executors import ExecutorError

    ex = DaskExecutor(scheduler="tcp://127.0.0.1:9", timeout=2)
    with pytest.raises(ExecutorError, match="cannot reach a Dask scheduler"):
        ex.client()


def test_dask_executor_on_a_scheduler_address(tmp_path):
    from distributed import LocalCluster

    st = _study(GRID)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        ex = DaskExecutor(scheduler=cluster.scheduler_address)
        assert cluster.scheduler_address in ex.describe()
        s = run_study(st, tmp_path / "out", ex, progress=False, runner=fake_runner, fmu_files={}, plots=False)
    assert (s["ok"], s["failed"]) == (3, 1)
    recs = load_records(tmp_path / "out")
    assert {r["executor"] for r in recs.values()} == {"dask"}


def test_fmus_are_snapshot_into_the_output_folder(tmp_path):
    import hashlib

    from orchestrator.apps.executors import snapshot_fmus

    src = tmp_path / "road.fmu"
    src.write_bytes(b"version 1")
    paths, digests = snapshot_fmus({"road": str(src)}, tmp_path / "out")
    assert digests["road"] == hashlib.sha256(b"version 1").hexdigest()[:16]
    src.write_bytes(b"version 2")  # a rebuild during the study
    assert Path(paths["road"]).read_bytes() == b"version 1"
    assert Path(paths["road"]).parent.parent == (tmp_path / "out" / "fmus").resolve()


@pytest.mark.parametrize(
    "refs, standalone, processes",
    [
        (("occupant", "full_car", "road"), True, 1),  # built-in FMUs only: one worker runs case after case
        (("occupant", "full_car", "road", "seat"), True, 1),  # the seat (no standalone export) runs as pythonfmu
        (("occupant", "full_car", "road"), False, 1),  # pythonfmu builds of the built-in FMUs: the same
        (("occupant", "full_car", "mine.fmu"), False, 4),  # an FMU of the study's own: a fresh process per case
        (("occupant", "full_car", "mine.fmu"), True, 4),
    ],
)
def test_a_worker_process_runs_several_cases_only_when_every_fmu_is_a_built_in_one(
    tmp_path, monkeypatch, refs, standalone, processes
):
    monkeypatch.setenv("RC_TEST_MARKS", str(tmp_path / "marks"))
    (tmp_path / "marks").mkdir()
    files = {}
    for ref in refs:  # the runner never opens them; the sweep copies them into its folder
        files[ref] = tmp_path / (ref if ref.endswith(".fmu") else f"{ref}.fmu")
        files[ref].write_bytes(b"not an FMU")
    st = _study({"grid": {"road.speed_kmh": [36, 90], "road.road_class": ["A", "B"]}})
    s = run_study(
        st,
        tmp_path / "out",
        LocalExecutor(1),
        progress=False,
        runner=fake_runner,
        fmu_files=files,
        standalone=standalone,
    )
    assert s["ok"] == 4, s
    assert len({m.split(".")[1] for m in os.listdir(tmp_path / "marks")}) == processes
