"""Seats: the rigid seat is today's seat point, the cushion's closed forms,
the seat contract, and the monolithic reference with seats."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.seats import (
    against_published,
    published_seat_figures,
    resonance_frequency,
    stiffness_for_resonance,
    transmissibility_figures,
)
from ridecomfort_core.coupled import Place, couple, couple_places, seat_response
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.occupant import OccupantModel
from ridecomfort_core.seat import (
    SEAT_PRESETS,
    SeatModel,
    check_seat_variables,
    seat_contract,
    seat_parameters,
    suspension_parameters,
)
from ridecomfort_core.vehicle import FullCar


@pytest.fixture(scope="module")
def occupant():
    return OccupantModel(load_parameters(), backrest_angle=24.0)


def test_rigid_seat_place_is_the_single_seat_point_coupling(occupant):
    """Two independent assemblies (couple: u = E T q_v substituted into the
    energy; couple_places: every component as P^T Kf P) of the same physics."""
    v = FullCar()
    a = couple(occupant, v).ss
    b = couple_places(v, [Place(v.T, SeatModel(seat_parameters("rigid")), occupant)]).ss
    np.testing.assert_allclose(b.A, a.A, rtol=0, atol=1e-12 * np.abs(a.A).max())
    np.testing.assert_allclose(b.B, a.B, rtol=0, atol=1e-12 * np.abs(a.B).max())
    i, j = a.output_index("force(total.z)"), b.output_index("occupant/force(body.z)")
    np.testing.assert_allclose(b.Cy[j], a.Cy[i], rtol=0, atol=1e-9 * np.abs(a.Cy[i]).max())


def test_rigid_seat_transmits_one(occupant):
    r = seat_response(Place(None, SeatModel(seat_parameters("rigid")), occupant), [0.5, 4.0, 20.0])
    np.testing.assert_allclose(r["transmissibility"], 1.0, rtol=0, atol=1e-12)


def test_cushion_static_deflection_is_force_over_stiffness():
    """Closed form: a steady force F on the seat-pan surface deflects the
    cushion by F / k_z (the state space's static gain)."""
    p = seat_parameters("cushion")
    ss = SeatModel(p, backrest_angle=0.0).state_space()
    gain = -ss.Cy @ np.linalg.solve(ss.A, ss.B) + ss.Dy
    j = ss.input_names.index("force(pan.z)")
    np.testing.assert_allclose(gain[ss.output_index("pos(pan.z)"), j], 1.0 / p.cushion_stiffness_z, rtol=1e-12)
    # the force on the body is the force put on the surface (static equilibrium of the seat)
    np.testing.assert_allclose(gain[ss.output_index("force(body.z)"), j], 1.0, rtol=1e-12)
    # backrest at 0 deg: a normal (x) force meets the normal stiffness
    k = ss.input_names.index("force(backrest.x)")
    np.testing.assert_allclose(
        gain[ss.output_index("pos(backrest.x)"), k], 1.0 / p.backrest_stiffness_normal, rtol=1e-12
    )


def _figures(occupant, preset):
    f = np.linspace(0.5, 20.0, 3901)
    T = seat_response(Place(None, SeatModel(seat_parameters(preset)), occupant), f)["transmissibility"]
    return f, np.abs(T), transmissibility_figures(f, T)


def test_cushion_with_the_identified_passenger_resonates_near_4_hz(occupant):
    """The oracle is the published figure in ridecomfort_analysis/data/seat_resonance_published.csv
    (conventional seats resonate "around 4 Hz"; a secondary quote, and the
    3.5-4.5 Hz bounds are our reading of "around", as its header says). The
    cushion's stiffness was chosen for it (SEAT_PRESETS['cushion'].source)."""
    _, T, fig = _figures(occupant, "cushion")
    (row,) = [
        r for r in published_seat_figures() if (r["seat_type"], r["quantity"]) == ("cushion", "resonance_frequency")
    ]
    assert row["lower_hz"] <= fig["resonance_frequency"] <= row["upper_hz"]
    assert T.max() > 1.2 and T[-1] < 1.0  # amplifies at resonance, isolates at 20 Hz
    np.testing.assert_allclose(T[0], 1.0, atol=0.05)  # follows the floor at 0.5 Hz


@pytest.mark.parametrize("seat_type, quantity", [("cushion", "resonance_frequency"), ("cushion", "isolation_onset")])
def test_presets_against_the_published_seat_figures(occupant, seat_type, quantity):
    """Every row of the published table with a number, against the preset of
    its seat type with the identified passenger (against_published)."""
    _, _, fig = _figures(occupant, seat_type)
    (row,) = [r for r in against_published(seat_type, fig) if r["quantity"] == quantity]
    assert row["value_hz"] is not None and row["model_hz"] is not None
    assert row["inside"], (
        f"{seat_type} {quantity} {row['model_hz']:.2f} Hz outside {row['lower_hz']}-{row['upper_hz']} Hz"
    )


def test_the_published_table_says_what_it_lacks():
    """No number was found for a suspension seat's resonance: the table says
    so (no value, trust 'none') and the comparison gives None, not a pass."""
    rows = {(r["seat_type"], r["quantity"]): r for r in published_seat_figures()}
    assert rows[("suspension", "resonance_frequency")]["value_hz"] is None
    assert rows[("suspension", "resonance_frequency")]["trust"] == "none"
    got = {r["quantity"]: r["inside"] for r in against_published("suspension", {"resonance_frequency": 2.25})}
    assert got["resonance_frequency"] is None
    assert all(r["url"] and r["trust"] in ("secondary quote", "abstract only") for r in rows.values() if r["value_hz"])


def test_seat_parameters_are_checked():
    with pytest.raises(ParameterError, match="pan_mass = -1"):
        seat_parameters("cushion", pan_mass=-1.0)
    with pytest.raises(ParameterError, match="both 0"):
        seat_parameters("rigid", pan_mass=2.0)
    with pytest.raises(ParameterError, match="valid: rigid, cushion, suspension"):
        seat_parameters("hammock")
    assert all(p.source for p in SEAT_PRESETS.values())
    with pytest.raises(ParameterError, match="free_travel = 0.0 m"):
        seat_parameters("suspension", free_travel=0.0)


def test_suspension_seat_with_the_identified_passenger_resonates_near_2_hz(occupant):
    """The suspension preset's spring was chosen for a seat-plus-passenger
    resonance near 2 Hz (an ASSUMPTION, SEAT_PRESETS['suspension'].source: no
    published number for it was found, see seat_resonance_published.csv; with
    this passenger 2.25 Hz, since 2 Hz is out of a spring's reach, below):
    guarded here, 1.5-2.5 Hz; above about 3 Hz it isolates better than the
    cushion alone (the point of a suspension seat)."""
    f = np.linspace(0.5, 20.0, 3901)
    sus = np.abs(seat_response(Place(None, SeatModel(seat_parameters("suspension")), occupant), f)["transmissibility"])
    cus = np.abs(seat_response(Place(None, SeatModel(seat_parameters("cushion")), occupant), f)["transmissibility"])
    assert 1.5 <= f[sus.argmax()] <= 2.5
    above = f >= 3.0
    assert np.all(sus[above] < cus[above])


@pytest.mark.parametrize("preset, target_hz", [("cushion", 4.0), ("suspension", 2.25)])
def test_preset_springs_are_derived_for_their_resonance_with_the_identified_passenger(occupant, preset, target_hz):
    """The presets' springs are what their rule gives with the shipped
    passenger (SEAT_PRESETS[...].source: the spring at which the seat with it
    resonates at the target), to the preset's rounding (3 significant
    figures): a refit of the passenger that moves the seat's resonance fails
    here instead of leaving a stale preset. The oracle of the resonance is
    the grid maximum of seat_response, not the refined search the rule
    solves with."""
    k = stiffness_for_resonance(preset, occupant, target_hz)
    got = SEAT_PRESETS[preset].cushion_stiffness_z if preset == "cushion" else SEAT_PRESETS[preset].suspension_stiffness
    assert got == pytest.approx(k, rel=5e-3)
    _, _, fig = _figures(occupant, preset)
    assert fig["resonance_frequency"] == pytest.approx(target_hz, abs=0.01)


def test_a_resonance_no_spring_reaches_is_refused_with_the_reachable_range(occupant):
    """With this passenger's feet on the floor its legs hold the suspension
    frame: with no spring (1 N/m) the seat still resonates above 2 Hz, so a
    2 Hz target is refused, naming the range a spring gives."""
    assert resonance_frequency(suspension_parameters(1.0), occupant) > 2.0
    with pytest.raises(
        ParameterError, match=r"suspension resonance target 2 Hz: .* gives 2\.0\d*-.*give a target in that range"
    ):
        stiffness_for_resonance("suspension", occupant, 2.0)
    with pytest.raises(ParameterError, match="one of cushion, suspension"):
        stiffness_for_resonance("rigid", occupant, 2.0)


def test_seat_contract_check_names_what_is_wrong():
    good = {n: (c, u) for n, (c, u, _m) in seat_contract().items()}
    assert check_seat_variables(good) == []
    bad = dict(good)
    del bad["seat_pan_az"]
    bad["seat_force_z"] = ("input", "N")
    msgs = check_seat_variables(bad)
    assert any("seat_pan_az" in m for m in msgs) and any("'seat_force_z' has causality 'input'" in m for m in msgs)


@pytest.mark.fmu
def test_seat_fmu_satisfies_the_seat_contract(built_fmus):
    from orchestrator.fmubuild.compliance import is_seat, is_vehicle
    from orchestrator.fmubuild.contract import check_seat_fmu

    assert check_seat_fmu(built_fmus["seat"]) == []
    assert is_seat(built_fmus["seat"]) and not is_vehicle(built_fmus["seat"])


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["class_c_72kmh", "class_c_72kmh_quarter_car", "harmonic_5hz", "speed_bump"])
def test_rigid_seat_fmu_gives_todays_results(built_fmus, name):
    """Every shipped scenario with a vehicle (3 s), with a rigid seat FMU
    between car and passenger (occupant on separate supports), against the
    same scenario without one: equal to rounding (the seat passes motion
    through; its state-space inputs differ only by the map E)."""
    from orchestrator.apps import shipped
    from orchestrator.apps.run import simulate
    from orchestrator.apps.scenario import parse

    doc = tomllib.loads(shipped.scenario(name).read_text())
    doc["experiment"]["stop"] = 3.0
    doc.setdefault("iso2631", {})["discard_initial"] = 0.5
    base = parse(copy.deepcopy(doc))
    doc["fmus"]["seat"] = {"fmu": "seat", "parameters": {"preset": "rigid"}}
    doc["experiment"].pop("order", None)
    seated = parse(doc)
    assert seated.order == ["road", "vehicle", "seat", "occupant"]
    assert seated.fmus["occupant"].fmu == "occupant_supports"
    r0 = simulate(base, {n: built_fmus[e.fmu] for n, e in base.fmus.items()}, echo=False)
    r1 = simulate(seated, {n: built_fmus[e.fmu] for n, e in seated.fmus.items()}, echo=False)
    assert r0.complete and r1.complete
    for k, a in r0.columns.items():
        np.testing.assert_allclose(r1.columns[k], a, rtol=0, atol=1e-9 * max(np.abs(a).max(), 1e-12), err_msg=k)
    np.testing.assert_array_equal(r1.columns["seat.seat_pan_az"], r1.columns["vehicle.seat_az"])


@pytest.mark.fmu
@pytest.mark.parametrize(
    "preset, step, bound, seat_bound",
    [("cushion", 1e-3, 0.02, 0.02), ("cushion", 5e-3, 0.03, 0.06), ("suspension", 1e-3, 0.03, 0.03)],
)
def test_compliant_seat_cosimulates_near_the_monolithic_reference(built_fmus, preset, step, bound, seat_bound):
    """The class C ride with a compliant seat between car and passenger in ONE
    pass (``coupling_iterations = 1``; the shipped scenarios iterate:
    tests/test_seat_loop.py) (the seat carrying the occupant's contact
    impedance, still forces held, quadratic Taylor extension, the defaults of
    one pass) stays finite; its head and pelvis weighted
    r.m.s. are within ``bound`` and its SEAT within ``seat_bound`` of the
    monolithic reference of the same system
    (ridecomfort_core.coupled.couple_places). Measured over these 6 s:
    see ``fmus/seat/README.md`` (the bounds are those figures rounded up: a
    regression bound, not a target). Before the impedance split it
    overflowed within 0.3 s. The suspension seat's stops are not reached on
    this road (end_stop_events 0), so the linear reference applies."""
    from orchestrator.apps import shipped
    from orchestrator.apps.reference import compare, simulate_reference
    from orchestrator.apps.run import simulate
    from orchestrator.apps.scenario import parse
    from ridecomfort_analysis.iso2631 import seat_value

    doc = tomllib.loads(shipped.scenario(f"{preset}_seat").read_text())
    doc["experiment"].update(stop=6.0, step=step, coupling_iterations=1)
    doc["experiment"].pop("record_interval", None)
    sc = parse(doc)
    assert sc.fmus["occupant"].parameters["input_extension"] == "taylor2"
    paths = {n: built_fmus[e.fmu] for n, e in sc.fmus.items()}
    res = simulate(sc, paths, echo=False)
    assert res.complete
    t, ref, _ = simulate_reference(sc, paths)
    errors = compare(sc, res, t, ref, segments=("head", "pelvis"))
    for seg, e in errors.items():
        assert abs(e["relative_error"]) < bound, (seg, e)
    keep = t >= 2.0
    fs = 1.0 / step
    got = seat_value(res.columns["seat.seat_pan_az"][keep], res.columns["vehicle.seat_az"][keep], fs)
    want = seat_value(ref["seat_pan_az"][keep], ref["seat_az"][keep], fs)
    print(f"{preset} step {step}: {errors}, SEAT {got:.3f} % against {want:.3f} %")
    assert res.columns["seat.end_stop_events"][-1] == 0
    assert got == pytest.approx(want, rel=seat_bound)
    assert want < 90.0  # the cushion isolates on this road (the rigid seat is 100 %)


@pytest.mark.fmu
def test_run_summary_reports_seat_and_the_seat_transmissibility(built_fmus, tmp_path):
    """summary.json "seats" of the shipped cushion scenario (shortened to
    18 s, at 5 ms steps): SEAT by r.m.s. and VDV, the run's transmissibility
    peak (H1 from the records) near the core's (seat_response with the same
    passenger): within 0.25 Hz (two bins of the 8 s Welch segments) and 5 %
    in magnitude; its STHT check is of the head over the seat-pan surface
    (and over the floor) against the seat with the occupant, drawn in
    transmissibility.png."""
    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped
    from orchestrator.apps.run import run

    doc = tomllib.loads(shipped.scenario("cushion_seat").read_text())
    doc["experiment"].update(stop=18.0, step=5e-3, record_interval=5e-3)
    sc = scn.parse(doc, shipped.scenario("cushion_seat"))
    _, summary = run(sc, tmp_path / "out", progress=False, echo=False)
    seat = summary["seats"]["seat"]
    assert seat["preset"] == "cushion"
    assert 40.0 < seat["seat_rms_percent"] < 100.0 and 40.0 < seat["seat_vdv_percent"] < 100.0
    run_peak, model_peak = seat["transmissibility_run_peak"], seat["transmissibility_model_peak"]
    assert abs(run_peak["frequency_hz"] - model_peak["frequency_hz"]) <= 0.25
    assert run_peak["magnitude"] == pytest.approx(model_peak["magnitude"], rel=0.05)
    # the resonance next to the published range, with its source (ridecomfort_analysis/data/seat_resonance_published.csv)
    pub = {r["quantity"]: r for r in seat["published"]}
    res = pub["resonance_frequency"]
    assert res["model_hz"] == pytest.approx(model_peak["frequency_hz"], abs=0.05)  # 0.05 Hz grid of the summary
    assert (res["lower_hz"], res["upper_hz"], res["inside"], res["trust"]) == (3.5, 4.5, True, "secondary quote")
    assert "seat_resonance_published.csv" in res["file"] and res["source"]
    from PIL import Image

    stht = summary["transmissibility"]
    assert stht["inputs"] == ["seat_pan_az", "seat_pan_ax"] and "seat-pan surface" in stht["measured_at"]
    assert stht["floor"]["inputs"] == ["seat_az", "seat_ax"] and "stht" in stht["floor"]["model"]
    assert stht["same_inputs"]["max_magnitude_difference"] < 0.05
    assert "seat_transmissibility.png" in summary["plots"] and "transmissibility.png" in summary["plots"]
    with Image.open(tmp_path / "out" / "seat_transmissibility.png") as im:
        im.load()  # decodes the whole image
        assert im.format == "PNG" and im.size[0] > 500 and im.size[1] > 300


def test_the_seat_has_no_standalone_export():
    """Its engines are not one linear model the C runtime steps: the default
    export leaves it out and asking for it says so."""
    from orchestrator.fmubuild import standalone

    assert "seat" not in standalone._names(None) and "occupant_supports" in standalone._names(None)
    with pytest.raises(ValueError, match="no standalone export"):
        standalone._names(["seat"])
