"""The harmonic ride study's co-simulation: the stepped sine through the
road, vehicle and occupant FMUs, and the whole study with it.

The analysis (monolithic frequency response, the old and new ISO 2631
assessments, the comparison with the study's claims, the figures) is
:mod:`ridecomfort_analysis.ride_study`; this module adds what needs the master."""

from __future__ import annotations

import math
import time

import numpy as np

from orchestrator.apps.run import resolve_fmus, simulate
from orchestrator.apps.scenario import parse
from ridecomfort_analysis import ride_study as analysis
from ridecomfort_analysis.ride_study import SEGMENTS, RideStudySettings, stepped_sine_amplitude, stepped_sine_plan

__all__ = ["cosim_stepped_sine", "harmonic_scenario", "run_ride_study"]


def harmonic_scenario(settings: RideStudySettings, f: float, plan: dict | None = None) -> dict:
    """The scenario document (as :func:`orchestrator.apps.scenario.parse` takes it)
    of one stepped-sine frequency ``f`` [Hz]."""
    plan = stepped_sine_plan(f, settings.step) if plan is None else plan
    vehicle = {"full-car": "full_car", "quarter-car": "quarter_car"}.get(settings.vehicle, settings.vehicle)
    road = {"mode": "harmonic", "amplitude": float(settings.amplitude), "frequency": float(f)}
    if settings.rear_delayed:
        road.update({"rear_delayed": True, "speed": float(settings.speed), "wheelbase": float(settings.wheelbase)})
    record = [f"occupant.{s}_az" for s in SEGMENTS] + ["vehicle.seat_az"]
    return {
        "title": f"ride study: harmonic road {1e3 * settings.amplitude:g} mm at {f:g} Hz",
        "experiment": {"start": 0.0, "stop": plan["stop_s"], "step": plan["step_s"], "scheme": "gauss-seidel"},
        "fmus": {
            "road": {"fmu": "road", "role": "road"},
            # the linear tyre: the study compares co-simulation and frequency response of the linear model and
            # marks where a wheel would leave the road (ridecomfort_analysis.ride_study.lift_off_assessment)
            "vehicle": {"fmu": vehicle, "role": "vehicle", "parameters": {"tyre": "linear"}},
            "occupant": {
                "fmu": "occupant",
                "role": "occupant",
                "parameters": {
                    "parameter_set": analysis.parameter_set_path(settings.params),
                    "backrest_angle": float(settings.backrest_angle),
                },
            },
        },
        "road": road,
        "outputs": {"record": record},
    }


def cosim_stepped_sine(settings: RideStudySettings, frequencies=None, progress=None, fmu_paths=None) -> dict:
    """Steady-state r.m.s. accelerations [m/s2] from the co-simulation of the
    three FMUs at each frequency [Hz].

    ``progress``: a callable taking a message (e.g. ``print``).
    Returns ``{"frequency_hz": [...], "rms": {segment: [...]}, "runs": [plan +
    wall time per frequency], "seconds": total}``.
    """
    fs = settings.selected_cosim_frequencies() if frequencies is None else np.asarray(frequencies, dtype=float)
    keys = list(SEGMENTS) + ["seat"]
    rms = {k: [] for k in keys}
    runs = []
    t_all = time.perf_counter()
    for n, f in enumerate(fs, 1):
        plan = stepped_sine_plan(float(f), settings.step)
        sc = parse(harmonic_scenario(settings, float(f), plan))
        if fmu_paths is None:
            fmu_paths = resolve_fmus(sc)
        t0 = time.perf_counter()
        res = simulate(sc, fmu_paths=fmu_paths, progress=False, echo=False)
        wall = time.perf_counter() - t0
        if not res.complete:
            raise RuntimeError(f"co-simulation at {f:g} Hz did not complete: {res.error}")
        t_from = plan["stop_s"] - plan["window_s"]
        for k in keys:
            col = "vehicle.seat_az" if k == "seat" else f"occupant.{k}_az"
            rms[k].append(stepped_sine_amplitude(res.time, res.columns[col], float(f), t_from) / math.sqrt(2.0))
        runs.append({**plan, "wall_s": wall})
        if progress:
            progress(
                f"  co-simulation {n}/{len(fs)}: {f:g} Hz, {plan['steps']} steps of {1e3 * plan['step_s']:g} ms, "
                f"{wall:.1f} s"
            )
    return {
        "frequency_hz": fs,
        "rms": {k: np.array(v) for k, v in rms.items()},
        "runs": runs,
        "seconds": time.perf_counter() - t_all,
    }


def run_ride_study(settings: RideStudySettings | None = None, progress=None, fmu_paths=None) -> dict:
    """:func:`ridecomfort_analysis.ride_study.run_ride_study` with the stepped-sine
    co-simulation of :func:`cosim_stepped_sine` (``fmu_paths``: the road,
    vehicle and occupant FMUs, built if ``None``)."""

    def cosim(st, frequencies, progress=None):
        return cosim_stepped_sine(st, frequencies, progress=progress, fmu_paths=fmu_paths)

    return analysis.run_ride_study(settings, progress=progress, cosim=cosim)
