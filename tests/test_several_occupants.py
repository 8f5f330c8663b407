"""Several occupants: the full car with four seat points (full_car_4seats),
each seat point its own occupant's, forces summed into the body; scenarios
with one occupant instance per seat point; the extended monolithic
reference (every occupant in one linear system) and the coupling error
against it per occupant.

Oracles: the single-seat full car (FullCar with its seat point moved to the
seat point in question, its FMU and its co-simulation), superposition of
static deflections, and the monolithic reference (couple_places; its
single-place case is couple, tests/test_seat.py)."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator.apps import scenario as scn
from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.coupled import Place, couple, couple_places
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import OccupantModel
from ridecomfort_core.seat import SeatModel, seat_parameters
from ridecomfort_core.vehicle import (
    FMU_PARAMETER_NAMES,
    FOUR_SEAT_POINTS,
    SET_A,
    FullCar,
    FullCarSeats,
    check_vehicle_variables,
    contract_seats,
    vehicle_contract,
    vehicle_from_parameters,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "driver_and_rear_passenger.toml"


def _single(k, seats=FOUR_SEAT_POINTS):
    """The single-seat full car with its seat point at seat point ``k``."""
    x, y, h = seats[k - 1]
    return FullCar(SET_A.with_updates(seat_x=x, seat_y=y, seat_h=h))


# --- the core -------------------------------------------------------------------------------------


def test_each_seat_point_is_the_single_seat_cars_seat_point_there():
    """Mass, damping and stiffness are the full car's; seat point k's map,
    force input columns and motion outputs are those of the single-seat car
    whose seat point is there."""
    car = FullCarSeats()
    assert car.n_seats == 4
    assert car.input_names[8:] == tuple(f"seat_force_{ax}_{k}" for k in range(1, 5) for ax in "xz")
    ss = car.state_space()
    for k in range(1, 5):
        one = _single(k)
        np.testing.assert_array_equal(car.M, one.M)
        np.testing.assert_array_equal(car.K, one.K)
        np.testing.assert_array_equal(car.C, one.C)
        np.testing.assert_array_equal(car.seat_maps[k - 1], one.T)
        s1 = one.state_space()
        for ax in "xz":
            np.testing.assert_allclose(
                ss.B[:, ss.input_index(f"seat_force_{ax}_{k}")], s1.B[:, s1.input_index(f"seat_force_{ax}")], rtol=1e-12
            )
            for q in ("", "v", "a"):
                i, j = ss.output_index(f"seat_{q}{ax}_{k}"), s1.output_index(f"seat_{q}{ax}")
                np.testing.assert_allclose(ss.Cy[i], s1.Cy[j], rtol=1e-12, atol=1e-15)
    assert car.T is car.seat_maps[0] or np.array_equal(car.T, car.seat_maps[0])  # couple() uses seat 1


def test_seat_forces_are_summed_into_the_body_static_superposition():
    """Gravity-free static check: constant forces at all four seat points
    deflect the body as the sum of the single-seat cars' deflections under
    each force alone (K q = sum_k T_k^T F_k), and every seat point's
    displacement follows; the static tyre loads of four seat masses are the
    empty car's plus each mass's share."""
    car = FullCarSeats()
    F = np.array([[30.0, -700.0], [-20.0, -500.0], [10.0, -650.0], [0.0, -300.0]])
    q = np.linalg.solve(car.K, sum(T.T @ f for T, f in zip(car.seat_maps, F)))
    want = sum(_single(k).static_deflection(*F[k - 1]) for k in range(1, 5))
    np.testing.assert_allclose(q, want, rtol=1e-10, atol=1e-15)
    # through the state space (what the FMU steps): DC gain of every seat point's displacement
    ss = car.state_space()
    u = np.zeros(len(ss.input_names))
    for k in range(1, 5):
        u[ss.input_index(f"seat_force_x_{k}")], u[ss.input_index(f"seat_force_z_{k}")] = F[k - 1]
    x = np.linalg.solve(ss.A, -ss.B @ u)
    for k in range(1, 5):
        got = ss.Cy[ss.output_index(f"seat_z_{k}")] @ x
        assert got == pytest.approx(car.seat_maps[k - 1][1] @ want, rel=1e-9)
    m = [77.3, 60.0, 0.0, 80.0]
    loads = car.static_wheel_loads(m)
    empty = car.static_wheel_loads([0.0] * 4)
    share = sum(_single(k).static_wheel_loads(m[k - 1]) - _single(k).static_wheel_loads(0.0) for k in range(1, 5))
    np.testing.assert_allclose(loads, empty + share, rtol=1e-12)
    assert loads.sum() == pytest.approx(empty.sum() + 9.81 * sum(m), rel=1e-12)  # vertical equilibrium
    with pytest.raises(ParameterError, match="one per seat point"):
        car.static_wheel_loads(77.3)


def test_fmu_parameters_map_to_the_seat_points_and_the_contract_has_four_seats():
    names = FMU_PARAMETER_NAMES["full_car_4seats"]
    values = {n: float(getattr(SET_A, f)) for f, n in names.items() if not f.startswith("seat_")}
    moved = [(0.2, 0.4, 0.05), (0.2, -0.4, 0.05), (-0.8, 0.3, 0.15), (-0.8, -0.3, 0.15)]
    for k, p in enumerate(moved, 1):
        for q, v in zip("xyh", p):
            values[f"seat_position_{q}_{k}"] = v
    car = vehicle_from_parameters("full_car_4seats", values)
    assert car.seat_points == tuple(moved)
    np.testing.assert_array_equal(car.seat_maps[2], _single(3, moved).T)
    contract = vehicle_contract(4, seats=4)
    assert {"seat_force_z_4", "seat_az_1", "seat_vx_3"} <= set(contract) and "seat_force_z" not in contract
    have = {n: (c, u) for n, (c, u, _) in contract.items()}
    assert contract_seats(have) == 4 and check_vehicle_variables(have) == []
    del have["seat_az_3"]
    assert any("seat_az_3" in p for p in check_vehicle_variables(have))


def test_extended_reference_with_one_occupant_on_seat_1_is_couple():
    """couple_places on the four-seat car with one occupant on seat point 1
    (rigid seat) is couple() of that occupant on the single-seat car with
    its seat point there: the same poles and the same head response."""
    occ = OccupantModel(load_parameters(), backrest_angle=24.0)
    car = FullCarSeats()
    a = couple(occ, _single(1))
    b = couple_places(car, [Place(car.seat_maps[0], SeatModel(seat_parameters("rigid")), occ, "driver")])
    f = [0.8, 4.0, 11.0]
    ha = a.frequency_response(f)[:, a.ss.output_index("acc(head.z)")]
    hb = b.frequency_response(f)[:, b.ss.output_index("driver/acc(head.z)")]
    np.testing.assert_allclose(hb, ha, rtol=1e-9)


# --- the FMU and the scenarios -----------------------------------------------------------------------


def _doc(stop, step=0.001):
    doc = tomllib.loads(SCENARIO.read_text())
    doc["experiment"].update(stop=stop, step=step, record_interval=step)
    doc["iso2631"]["discard_initial"] = 2.0
    return doc


def _paths(sc, built_fmus):
    return {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}


@pytest.mark.fmu
def test_fmu_constant_forces_settle_to_the_summed_static_deflection(built_fmus):
    """The FMU under constant forces at seat points 1 and 4 settles to the
    core's superposition of the single-seat deflections."""
    from orchestrator.engine.fmuhost import FmuInstance

    car = FullCarSeats()
    q = _single(1).static_deflection(0.0, -600.0) + _single(4).static_deflection(40.0, -450.0)
    sigma = -float(np.max(np.real(car.state_space().poles())))
    h = 5e-3
    with FmuInstance(built_fmus["full_car_4seats"], "static") as inst:
        inst.initialize()
        for k in range(int(9 * math.log(10) / sigma / h)):
            inst.set(seat_force_z_1=-600.0, seat_force_x_4=40.0, seat_force_z_4=-450.0)
            inst.slave.doStep(k * h, h)
        got = inst.get("seat_z_1", "seat_z_2", "seat_z_4", "heave", "pitch", "roll")
    want = [car.seat_maps[0][1] @ q, car.seat_maps[1][1] @ q, car.seat_maps[3][1] @ q, q[0], q[1], q[2]]
    np.testing.assert_allclose(got, want, rtol=1e-6)


@pytest.mark.fmu
def test_one_occupant_on_seat_1_equals_the_full_car_with_that_occupant(built_fmus):
    """The class C ride (3 s) with one occupant on seat point 1 of
    full_car_4seats is the ride of full_car with its seat point there and
    the same occupant, to 1e-9 of the signal (the other three seats' forces
    are zero)."""
    from orchestrator.apps.run import simulate

    x, y, h = FOUR_SEAT_POINTS[0]
    base = _doc(3.0)
    del base["fmus"]["rear_passenger"]
    base["experiment"]["order"] = ["road", "vehicle", "driver"]
    four = scn.parse(copy.deepcopy(base), SCENARIO)
    base["fmus"]["vehicle"] = {
        "fmu": "full_car",
        "role": "vehicle",
        "parameters": {"seat_position_x": x, "seat_position_y": y, "seat_position_h": h},
    }
    del base["fmus"]["driver"]["seat_point"]
    one = scn.parse(base, SCENARIO)
    a = simulate(four, _paths(four, built_fmus), echo=False)
    b = simulate(one, _paths(one, built_fmus), echo=False)
    assert a.complete and b.complete
    pairs = [(f"driver.{s}_a{ax}",) * 2 for s in ("head", "pelvis") for ax in "zx"]
    pairs += [("driver.force_total_z",) * 2, ("vehicle.seat_az_1", "vehicle.seat_az"), ("vehicle.tyre_load_fl",) * 2]
    for ka, kb in pairs:
        ref = b.columns[kb]
        scale = np.abs(ref).max() if not kb.endswith("tyre_load_fl") else np.ptp(ref)
        np.testing.assert_allclose(a.columns[ka], ref, rtol=0, atol=1e-9 * scale, err_msg=ka)


@pytest.mark.fmu
def test_driver_and_rear_passenger_coupling_error_at_1_and_5_ms(built_fmus, tmp_path, capsys):
    """The shipped scenario shortened to 10 s (2 s discarded), run by the
    CLI (which prints each occupant's results): summary.json gives each occupant its seat point, its ISO 2631-1 results (the seat
    surface from its own seat point) and its coupling error against the
    extended monolithic reference. Measured over these 10 s (relative error
    of the Wk-weighted r.m.s., head / pelvis, with the passenger identified
    in its target's posture, issue 22): at 1 ms driver -0.08 % / -0.14 %,
    rear passenger -0.12 % / -0.21 %; at 5 ms driver -0.13 % / -2.88 %, rear
    passenger -0.32 % / -3.68 % (the earlier passenger: -2.06 % and -2.63 %
    for the pelvis at 5 ms). The bounds are these rounded up (a regression
    bound, not a target); the error grows with the step."""
    from orchestrator.apps.reference import coupling_errors
    from orchestrator.apps.run import simulate
    from orchestrator.cli.main import main

    sc = scn.parse(_doc(10.0), SCENARIO)
    paths = _paths(sc, built_fmus)
    assert [
        (lk.src, lk.src_var, lk.dst, lk.dst_var)
        for lk in scn.standard_links(sc, _variables(paths))
        if lk.dst == "vehicle" and lk.dst_var.startswith("seat_force_z")
    ] == [
        ("driver", "force_total_z", "vehicle", "seat_force_z_1"),
        ("rear_passenger", "force_total_z", "vehicle", "seat_force_z_4"),
    ]
    short = tmp_path / "short.toml"
    short.write_text(SCENARIO.read_text().replace("stop = 60.0", "stop = 10.0"))
    assert main(["run", str(short), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "occupant driver (seat point 1):" in printed and "occupant rear_passenger (seat point 4):" in printed
    assert printed.count("coupling error against the monolithic reference") == 2
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    occ = summary["occupants"]
    assert {o: occ[o]["seat_point"] for o in occ} == {"driver": 1, "rear_passenger": 4}
    for o in occ:
        assert {"head.z", "pelvis.z", "seat.z"} <= set(occ[o]["iso2631"]["signals"])
    # the seat surface of each occupant is its own seat point: the rear one rides rougher here
    aw = {o: occ[o]["iso2631"]["signals"]["seat.z"]["aw"] for o in occ}
    assert aw["rear_passenger"] > aw["driver"]
    errors = {0.001: {o: occ[o]["coupling_error"] for o in occ}}
    sc5 = scn.parse(_doc(10.0, step=0.005), SCENARIO)
    res5 = simulate(sc5, paths, echo=False)
    assert res5.complete
    errors[0.005] = coupling_errors(sc5, res5, paths)
    bounds = {0.001: {"head": 2e-3, "pelvis": 3e-3}, 0.005: {"head": 6e-3, "pelvis": 4e-2}}
    for h, by_occ in errors.items():
        for o, e in by_occ.items():
            print(h, o, {s: f"{100 * v['relative_error']:+.3f} %" for s, v in e.items()})
            for s, bound in bounds[h].items():
                assert abs(e[s]["relative_error"]) < bound, (h, o, s, e[s])
    for o in occ:
        assert abs(errors[0.005][o]["pelvis"]["relative_error"]) > abs(errors[0.001][o]["pelvis"]["relative_error"])


def _variables(paths):
    from orchestrator.engine.fmuhost import read_variables

    return {n: read_variables(p)[1] for n, p in paths.items()}


def test_several_occupants_need_distinct_seat_points_and_seats_name_theirs():
    doc = _doc(3.0)
    bad = copy.deepcopy(doc)
    del bad["fmus"]["driver"]["seat_point"]
    with pytest.raises(scn.ScenarioError, match="each needs its own seat_point.*missing for driver"):
        scn.parse(bad)
    bad = copy.deepcopy(doc)
    bad["fmus"]["driver"]["seat_point"] = 4
    with pytest.raises(scn.ScenarioError, match="seat_point 4 is taken by more than one occupant"):
        scn.parse(bad)
    bad = copy.deepcopy(doc)
    bad["fmus"]["seat"] = {"fmu": "seat", "role": "seat"}
    bad["experiment"]["order"].append("seat")
    with pytest.raises(scn.ScenarioError, match="fmus.seat.seat_point is missing"):
        scn.parse(bad)
    bad["fmus"]["seat"]["seat_point"] = 2
    with pytest.raises(scn.ScenarioError, match="no occupant sits on seat point 2"):
        scn.parse(bad)
    bad["fmus"]["seat"]["seat_point"] = 1
    bad["fmus"]["seat2"] = {"fmu": "seat", "role": "seat", "seat_point": 1}
    bad["experiment"]["order"].append("seat2")
    with pytest.raises(scn.ScenarioError, match="seat_point 1 has more than one seat FMU"):
        scn.parse(bad)
    del bad["fmus"]["seat2"]
    bad["experiment"]["order"].remove("seat2")
    sc = scn.parse(bad)  # the driver on its own seat (occupant_supports), the rear passenger directly
    assert scn.seat_of(sc, "driver") == "seat" and scn.seat_of(sc, "rear_passenger") is None
    assert sc.fmus["driver"].fmu == "occupant_supports" and sc.fmus["rear_passenger"].fmu == "occupant"
    bad = copy.deepcopy(doc)
    bad["fmus"]["road"]["seat_point"] = 2
    bad["fmus"]["driver"]["seat_point"] = 0
    with pytest.raises(scn.ScenarioError) as err:
        scn.parse(bad)
    text = str(err.value)
    assert "fmus.road.seat_point is for an occupant or a seat" in text and "fmus.driver.seat_point must be" in text


@pytest.mark.fmu
def test_validation_matches_seat_points_to_the_vehicle(built_fmus):
    doc = _doc(3.0)

    def problems(d):
        sc = scn.parse(d, SCENARIO)
        return scn.validate(sc, _paths(sc, built_fmus))

    assert problems(copy.deepcopy(doc)) == []
    d = copy.deepcopy(doc)
    d["fmus"]["rear_passenger"]["seat_point"] = 5
    assert any("seat_point = 5" in p and "seat points 1..4" in p for p in problems(d))
    d = copy.deepcopy(doc)
    del d["fmus"]["rear_passenger"]
    d["experiment"]["order"].remove("rear_passenger")
    del d["fmus"]["driver"]["seat_point"]
    assert any("fmus.driver.seat_point is missing" in p for p in problems(d))
    d["fmus"]["driver"]["seat_point"] = 1
    d["fmus"]["vehicle"]["fmu"] = "full_car"
    assert any("seat_point = 1" in p and "has one seat point" in p for p in problems(d))
    d["fmus"]["seat"] = {"fmu": "seat", "role": "seat", "seat_point": 1}
    d["experiment"]["order"].append("seat")
    assert any("fmus.seat.seat_point = 1" in p and "has one seat point" in p for p in problems(d))
    d["fmus"]["vehicle"]["fmu"] = "full_car_4seats"
    assert problems(d) == []


@pytest.mark.fmu
def test_ssp_export_keeps_the_seat_points(built_fmus, tmp_path):
    """An SSP export carries each occupant's seat point in its settings
    annotation; the archive read back as a scenario validates and links the
    same ports."""
    from orchestrator.apps.ssp import export_ssp
    from orchestrator.apps.ssp_import import open_ssp

    sc = scn.parse(_doc(3.0), SCENARIO)
    paths = _paths(sc, built_fmus)
    export_ssp(sc, paths, tmp_path / "ride.ssp")
    with open_ssp(tmp_path / "ride.ssp") as back:
        assert {n: e.seat_point for n, e in back.fmus.items() if e.role == "occupant"} == {
            "driver": 1,
            "rear_passenger": 4,
        }
        back_paths = {n: e.fmu for n, e in back.fmus.items()}
        assert scn.validate(back, back_paths) == []
        got = {(lk.src, lk.src_var, lk.dst, lk.dst_var) for lk in scn.links_for(back, _variables(back_paths))}
    want = {(lk.src, lk.src_var, lk.dst, lk.dst_var) for lk in scn.standard_links(sc, _variables(paths))}
    assert got == want


@pytest.mark.fmu
def test_each_occupant_on_its_own_seat_fmu(built_fmus):
    """The driver on a cushion seat FMU of its own (seat point 1), the rear
    passenger directly on seat point 4 (6 s, 2 s discarded, 1 ms): each
    occupant's weighted r.m.s. against the extended monolithic reference
    (the cushion in the driver's place, a rigid seat in the other), and a
    rigid seat FMU on seat point 1 rides as the driver directly on it.
    Measured: cushion driver head +0.96 % / pelvis +1.06 %, rear passenger
    -0.09 % / -0.14 %; the rigid seat matches no seat to 1e-9 of the signal.
    The bounds are rounded up (regression bounds)."""
    from orchestrator.apps.reference import coupling_errors
    from orchestrator.apps.run import simulate

    doc = _doc(6.0)
    doc["fmus"]["seat"] = {"fmu": "seat", "role": "seat", "seat_point": 1, "parameters": {"preset": "cushion"}}
    doc["experiment"]["order"] = ["road", "vehicle", "seat", "driver", "rear_passenger"]
    sc = scn.parse(copy.deepcopy(doc), SCENARIO)
    paths = _paths(sc, built_fmus)
    assert scn.validate(sc, paths) == []
    res = simulate(sc, paths, echo=False)
    assert res.complete, res.error
    errors = coupling_errors(sc, res, paths, segments=("head", "pelvis"))
    print({o: {s: f"{100 * v['relative_error']:+.3f} %" for s, v in e.items()} for o, e in errors.items()})
    for o, bound in (("driver", 0.02), ("rear_passenger", 0.004)):
        for seg, e in errors[o].items():
            assert abs(e["relative_error"]) < bound, (o, seg, e)
    doc["fmus"]["seat"]["parameters"]["preset"] = "rigid"
    rigid = scn.parse(copy.deepcopy(doc), SCENARIO)
    del doc["fmus"]["seat"]
    doc["experiment"]["order"].remove("seat")
    direct = scn.parse(doc, SCENARIO)
    a = simulate(rigid, _paths(rigid, built_fmus), echo=False)
    b = simulate(direct, _paths(direct, built_fmus), echo=False)
    for key in ("driver.head_az", "rear_passenger.head_az", "vehicle.seat_az_1"):
        ref = b.columns[key]
        np.testing.assert_allclose(a.columns[key], ref, rtol=0, atol=1e-9 * np.abs(ref).max(), err_msg=key)


# --- every occupant in sweeps, summaries and figures ---------------------------------------------


def test_study_table_has_each_occupants_columns():
    """A case record with several occupants gives each one's ISO 2631-1
    columns under occupants.<name>.; the top-level columns stay the first
    occupant's, and a record with one occupant gets no occupants. columns."""
    from orchestrator.apps import study as S

    def iso(aw):
        return {"signals": {"head.z": {"aw": aw, "vdv": 2 * aw, "units": {"aw": "m/s2", "vdv": "m/s1.75"}}}}

    st = S.parse({"study": {"base": "driver_and_rear_passenger", "grid": {"road.speed_kmh": [72.0]}}})
    (case,) = st.cases
    two = {
        "status": "ok",
        "iso2631": iso(0.3),
        "occupants": {"driver": {"seat_point": 1, "iso2631": iso(0.3)}, "rear_passenger": {"iso2631": iso(0.5)}},
    }
    cols, rows = S.table_rows(st, {case.case_id: two})
    assert rows[0]["head.z.aw"] == 0.3
    assert rows[0]["occupants.driver.head.z.aw"] == 0.3 and rows[0]["occupants.rear_passenger.head.z.aw"] == 0.5
    assert rows[0]["occupants.rear_passenger.head.z.vdv"] == 1.0
    one = {"status": "ok", "iso2631": iso(0.3)}
    cols1, _ = S.table_rows(st, {case.case_id: one})
    assert not [c for c in cols1 if c.startswith("occupants.")]
    assert set(cols1) < set(cols)


@pytest.mark.fmu
def test_sweep_run_and_figures_give_every_occupant_its_own(built_fmus, tmp_path):
    """The shipped two-occupant scenario shortened to 20 s (2 s discarded,
    enough for two 8 s STHT segments): a one-case sweep of it carries each
    occupant's ISO 2631-1 values (occupants.<name>.* columns), which match
    that occupant's entry in the summary.json of a run of the same scenario
    and differ between driver and rear passenger (another seat point); the
    run checks each occupant's STHT and writes its comfort and STHT figures.
    Evaluating only the first occupant would give the rear passenger the
    driver's numbers, or none."""
    from PIL import Image

    from orchestrator.apps.run import occupant_plot_files, run
    from orchestrator.apps.study import read_table
    from orchestrator.cli.main import main

    doc = _doc(20.0)
    study = tmp_path / "two.toml"
    study.write_text(
        '[study]\ntitle = "two occupants"\nbase = "driver_and_rear_passenger"\n'
        '[study.set]\n"experiment.stop" = 20.0\n"iso2631.discard_initial" = 2.0\n'
        '[study.grid]\n"road.speed_kmh" = [72.0]\n'
    )
    assert main(["sweep", str(study), "--out", str(tmp_path / "sweep"), "--workers", "1", "--quiet", "--no-plots"]) == 0
    _cols, (row,) = read_table(tmp_path / "sweep" / "cases.csv")
    _, summary = run(scn.parse(doc, SCENARIO), tmp_path / "run", progress=False, echo=False)
    occ = summary["occupants"]
    for o in ("driver", "rear_passenger"):
        for signal in ("head.z", "pelvis.z", "seat.z"):
            want = occ[o]["iso2631"]["signals"][signal]["aw"]
            assert float(row[f"occupants.{o}.{signal}.aw"]) == pytest.approx(want, rel=1e-9), (o, signal)
    assert float(row["head.z.aw"]) == pytest.approx(float(row["occupants.driver.head.z.aw"]), rel=1e-12)
    head = {o: float(row[f"occupants.{o}.head.z.aw"]) for o in occ}
    assert abs(head["rear_passenger"] / head["driver"] - 1.0) > 0.01
    # each occupant's STHT check; the top level stays the first occupant's
    stht = {o: occ[o]["transmissibility"] for o in occ}
    assert stht["driver"] == summary["transmissibility"]
    assert stht["rear_passenger"]["frequencies_in_band"] > 0 and stht["rear_passenger"] != stht["driver"]
    for o in occ:
        for name in occupant_plot_files(o):
            assert name in summary["plots"]
            with Image.open(tmp_path / "run" / name) as im:
                im.load()
                assert im.format == "PNG" and im.size[0] > 500
