"""The monolithic reference of a scenario: the same road, vehicle and
occupant (same parameter values as the FMUs get) assembled into one linear
system (:mod:`ridecomfort_core.coupled`) and stepped exactly, for measuring
the co-simulation's coupling error.

Parameter values are resolved as the FMUs resolve them: the FMU's start
values from its model description, overlaid with the scenario's. The road and
vehicle objects are built by the core functions the FMUs use themselves
(:func:`ridecomfort_core.road.road_from_parameters`,
:func:`ridecomfort_core.vehicle.vehicle_from_parameters`), so the two sides
cannot drift apart.
"""

from __future__ import annotations

import time as _time

import numpy as np

from orchestrator.apps.scenario import Scenario, fmu_settings, seat_of
from orchestrator.engine.fmuhost import read_variables
from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.coupled import Place, couple, couple_places
from ridecomfort_core.iso2631 import magnitude
from ridecomfort_core.naming import variable_name
from ridecomfort_core.occupant import OccupantModel
from ridecomfort_core.road import road_from_parameters
from ridecomfort_core.seat import SeatModel, seat_model_from_parameters, seat_parameters
from ridecomfort_core.vehicle import FMU_PARAMETER_NAMES, vehicle_from_parameters, vehicle_static_loads

__all__ = [
    "compare",
    "coupling_errors",
    "reference_models",
    "reference_places",
    "reference_static_loads",
    "simulate_places_reference",
    "simulate_reference",
]


def _settings(fmu_path, overrides):
    return fmu_settings(read_variables(fmu_path)[1], overrides)


def _occupant(sc: Scenario, fmu_paths: dict, o: str) -> OccupantModel:
    os_ = _settings(fmu_paths[o], sc.fmus[o].parameters)
    return OccupantModel(
        load_parameters(os_.get("parameter_set") or None),
        backrest_angle=float(os_["backrest_angle"]),
        lower_limbs=bool(os_["lower_limbs"]),
        excitation=str(os_.get("excitation", "platform")),  # occupant_supports.fmu: every support driven
    )


def _road_and_vehicle(sc: Scenario, fmu_paths: dict):
    r, v = sc.role("road")[0], sc.role("vehicle")[0]
    road = road_from_parameters(_settings(fmu_paths[r], sc.fmus[r].parameters))
    kind = sc.fmus[v].fmu
    if kind not in FMU_PARAMETER_NAMES:
        raise ValueError(
            f"the monolithic reference needs a built-in vehicle ({', '.join(FMU_PARAMETER_NAMES)}), got {kind!r}"
        )
    return road, vehicle_from_parameters(kind, _settings(fmu_paths[v], sc.fmus[v].parameters))


def reference_static_loads(sc: Scenario, fmu_paths: dict, vehicle):
    """The static tyre loads [N] of the scenario's vehicle when its tyres are
    unilateral (``tyre``, the FMU's default ``unilateral``: the reference
    then lets the wheels leave the road as the FMU does), ``None`` for the
    linear tyre."""
    v = sc.role("vehicle")[0]
    settings = _settings(fmu_paths[v], sc.fmus[v].parameters)
    if str(settings.get("tyre", "linear")) != "unilateral":
        return None
    return vehicle_static_loads(vehicle, settings)


def reference_models(sc: Scenario, fmu_paths: dict):
    """``(road, vehicle, occupant_model)`` core objects for a scenario with a
    road, a built-in vehicle and the (first) occupant."""
    road, vehicle = _road_and_vehicle(sc, fmu_paths)
    return road, vehicle, _occupant(sc, fmu_paths, sc.role("occupant")[0])


def reference_places(sc: Scenario, fmu_paths: dict):
    """``(road, vehicle, places)``: every occupant of the scenario as a
    :class:`~ridecomfort_core.coupled.Place` named by its instance, on its
    seat point (``seat_point`` k: the vehicle's ``seat_maps[k - 1]``; else
    the vehicle's only one) and on its seat FMU's seat (rigid without one):
    the extended monolithic reference of several occupants."""
    road, vehicle = _road_and_vehicle(sc, fmu_paths)
    places = []
    for o in sc.role("occupant"):
        k = sc.fmus[o].seat_point
        T = vehicle.T if k is None else vehicle.seat_maps[k - 1]
        st = seat_of(sc, o)
        seat = (
            SeatModel(seat_parameters("rigid"))
            if st is None
            else seat_model_from_parameters(_settings(fmu_paths[st], sc.fmus[st].parameters))
        )
        places.append(Place(T, seat, _occupant(sc, fmu_paths, o), o))
    return road, vehicle, places


def reference_seat(sc: Scenario, fmu_paths: dict):
    """The scenario's seat as the seat FMU builds it (``None``: no seat)."""
    seats = sc.role("seat")
    if not seats:
        return None
    return seat_model_from_parameters(_settings(fmu_paths[seats[0]], sc.fmus[seats[0]].parameters))


class _RoadAdapter:
    """Road object (four wheels fl, fr, rl, rr) -> (z, v) arrays for the
    wheels the vehicle has, by name (a half car's axles are fl and rl)."""

    ROAD_WHEELS = ("fl", "fr", "rl", "rr")

    def __init__(self, road, wheels):
        self.road = road
        self.columns = [self.ROAD_WHEELS.index(w) for w in wheels]

    def evaluate(self, t):
        Z, V = self.road.evaluate(t)
        return np.asarray(Z)[:, self.columns], np.asarray(V)[:, self.columns]


def several_places(sc: Scenario) -> bool:
    """Whether the scenario's reference is that of several places: more than
    one occupant, or an occupant on a numbered seat point."""
    occ = sc.role("occupant")
    return len(occ) > 1 or any(sc.fmus[o].seat_point is not None for o in occ)


def simulate_places_reference(sc: Scenario, fmu_paths: dict, h=None, segments=("head", "thorax", "abdomen", "pelvis")):
    """The extended monolithic reference (:func:`reference_places`, every
    occupant on its seat point, one linear system): ``(t, {occupant:
    {"<segment>_az": ndarray, "<segment>_ax": ..., "seat_az": ...,
    "force_total_z": ...}}, wall_time)`` on the scenario's recording grid
    (``seat_az``: the occupant's seat point; ``force_total_z``: its force on
    the body; with a seat, also ``seat_pan_az``)."""
    road, vehicle, places = reference_places(sc, fmu_paths)
    h = h or sc.step
    local = [f"acc({s}.z)" for s in segments] + [f"acc({s}.x)" for s in segments]
    local += ["seat.az", "force(body.z)", "pan.az"]
    keys = [variable_name(n) for n in local[:-3]] + ["seat_az", "force_total_z", "seat_pan_az"]
    names = [f"{pl.name}/{n}" for pl in places for n in local]
    cs = couple_places(vehicle, places, reference_static_loads(sc, fmu_paths, vehicle))
    t0 = _time.perf_counter()
    record_every = max(1, int(round(sc.record_every * sc.step / h)))
    t, Y = cs.simulate(
        _RoadAdapter(road, vehicle.wheels), t_end=sc.stop, t0=sc.start, h=h, outputs=names, record_every=record_every
    )
    wall = _time.perf_counter() - t0
    out = {}
    for i, pl in enumerate(places):
        out[pl.name] = {k: Y[:, i * len(local) + j] for j, k in enumerate(keys)}
    return t, out, wall


def simulate_reference(sc: Scenario, fmu_paths: dict, h=None, segments=("head", "thorax", "abdomen", "pelvis")):
    """Returns ``(t, {"<segment>_az": ndarray, ...}, wall_time)`` on the
    scenario's recording grid (of the first occupant where there are several:
    :func:`simulate_places_reference` gives every one)."""
    if several_places(sc):
        t, out, wall = simulate_places_reference(sc, fmu_paths, h, segments)
        return t, out[sc.role("occupant")[0]], wall
    road, vehicle, occ = reference_models(sc, fmu_paths)
    seat = reference_seat(sc, fmu_paths)
    h = h or sc.step
    names = [f"acc({s}.z)" for s in segments] + [f"acc({s}.x)" for s in segments] + ["seat.az", "force(total.z)"]
    keys = [variable_name(n) for n in names]
    static = reference_static_loads(sc, fmu_paths, vehicle)
    if seat is None:
        cs = couple(occ, vehicle, static)
    else:  # the seat's monolithic reference: seat pan surface, floor and body force per place
        cs = couple_places(vehicle, [Place(vehicle.T, seat, occ, "occupant")], static)
        names = [f"occupant/{n}" for n in names[:-2]] + ["occupant/seat.az", "occupant/force(body.z)"]
        names.append("occupant/pan.az")
        keys.append("seat_pan_az")
    t0 = _time.perf_counter()
    record_every = max(1, int(round(sc.record_every * sc.step / h)))
    t, Y = cs.simulate(
        _RoadAdapter(road, vehicle.wheels),
        t_end=sc.stop,
        t0=sc.start,
        h=h,
        outputs=names,
        record_every=record_every,
    )
    wall = _time.perf_counter() - t0
    return t, {k: Y[:, i] for i, k in enumerate(keys)}, wall


def coupling_errors(sc: Scenario, res, fmu_paths: dict, segments=("head", "thorax", "abdomen", "pelvis")) -> dict:
    """Per occupant: the co-simulation's Wk-weighted r.m.s. of every segment
    against the extended monolithic reference (:func:`compare` on
    :func:`simulate_places_reference`), ``{occupant: {segment: {"cosim_aw",
    "reference_aw", "relative_error"}}}``."""
    t, ref, _ = simulate_places_reference(sc, fmu_paths, segments=segments)
    return {o: compare(sc, res, t, ref[o], segments, occupant=o) for o in ref}


def weighted_rms(t, a, discard=0.0, weighting="Wk"):
    """Frequency-weighted r.m.s. by the analog weighting applied in the
    frequency domain (FFT, Parseval). Used for coupling-error comparisons so
    that co-simulation and reference are processed identically at every
    communication step, including steps too coarse for a digital Wk filter
    (ISO 2631-1 evaluation proper uses :mod:`ridecomfort_analysis.iso2631`)."""
    keep = t >= t[0] + discard - 1e-12
    x = np.asarray(a[keep], float)
    x = x - x.mean()
    dt = float(np.median(np.diff(t)))
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(len(x), dt)
    W = np.zeros_like(f)
    W[1:] = magnitude(weighting, f[1:])
    p = np.abs(X * W) ** 2
    p[1:-1] *= 2 if len(x) % 2 == 0 else 1
    if len(x) % 2:
        p[1:] *= 2
    return float(np.sqrt(p.sum()) / len(x))


def compare(sc: Scenario, res, ref_t, ref, segments=("head", "thorax", "abdomen", "pelvis"), occupant=None) -> dict:
    """Relative error of Wk-weighted r.m.s. (vertical) per segment:
    ``(cosim - reference) / reference``, of ``occupant`` (default the first)."""
    occ = occupant or sc.role("occupant")[0]
    discard = sc.iso2631.get("discard_initial", 0.0)
    out = {}
    n = min(len(res.time), len(ref_t))
    for s in segments:
        a_c = weighted_rms(res.time[:n], res.columns[f"{occ}.{s}_az"][:n], discard)
        a_r = weighted_rms(ref_t[:n], ref[f"{s}_az"][:n], discard)
        out[s] = {"cosim_aw": a_c, "reference_aw": a_r, "relative_error": (a_c - a_r) / a_r}
    return out
