"""The monolithic reference of a scenario: the same road, vehicle and
occupant (same parameter values as the FMUs get) assembled into one linear
system (:mod:`ridecomfort_core.coupled`) and stepped exactly, for measuring
the co-simulation's coupling error.

Parameter values are resolved as the FMUs resolve them: the FMU's start
values from its model description, overlaid with the scenario's. The road and
vehicle objects are built by the FMU scripts' own builders
(``fmus/road/road_fmu.py: make_road``, the vehicle parameter-name map), so
the two sides cannot drift apart.
"""

from __future__ import annotations

import importlib.util
import sys
import time as _time
from pathlib import Path

import numpy as np

from .scenario import Scenario

REPO = Path(__file__).resolve().parent.parent
FMU_DIR = REPO / "fmus"

__all__ = ["compare", "reference_models", "simulate_reference"]


def _load_script(rel):
    """Import an FMU script as a module (its glue lives in fmus/)."""
    path = FMU_DIR / rel
    name = f"_ridecomfort_ref_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    if str(FMU_DIR) not in sys.path:
        sys.path.insert(0, str(FMU_DIR))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _settings(fmu_path, overrides):
    from .master import read_variables

    s = {}
    for v in read_variables(fmu_path)[1].values():
        if v.causality != "parameter":
            continue
        start = v.start
        if v.type == "Real":
            start = float(start)
        elif v.type in ("Integer", "Enumeration"):
            start = int(start)
        elif v.type == "Boolean":
            start = start in (True, "true", "1", 1)
        s[v.name] = start
    s.update(overrides)
    return s


def reference_models(sc: Scenario, fmu_paths: dict):
    """``(road, vehicle, occupant_model)`` core objects for a scenario with a
    road, a built-in vehicle (full or quarter car) and the occupant."""
    from ridecomfort.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.vehicle import FullCar, FullCarParameters, QuarterCar, QuarterCarParameters

    r, v, o = sc.role("road")[0], sc.role("vehicle")[0], sc.role("occupant")[0]
    road_mod = _load_script("road/road_fmu.py")
    rs = _settings(fmu_paths[r], sc.fmus[r].parameters)
    road = road_mod.make_road(rs)
    vs = _settings(fmu_paths[v], sc.fmus[v].parameters)
    kind = sc.fmus[v].fmu
    if kind == "full_car":
        mod = _load_script("vehicle/full_car_fmu.py")
        params = FullCarParameters(**{k: float(vs[mod.PARAMETER_NAMES[k]]) for k in mod.PARAMETER_FIELDS})
        vehicle = FullCar(params)
    elif kind == "quarter_car":
        mod = _load_script("vehicle/quarter_car_fmu.py")
        names = getattr(mod, "PARAMETER_NAMES", {k: k for k in mod.PARAMETER_FIELDS})
        params = QuarterCarParameters(**{k: float(vs[names[k]]) for k in mod.PARAMETER_FIELDS})
        vehicle = QuarterCar(params)
    else:
        raise ValueError(f"the monolithic reference needs a built-in vehicle (full_car or quarter_car), got {kind!r}")
    os_ = _settings(fmu_paths[o], sc.fmus[o].parameters)
    params = load_parameters(os_.get("parameter_set") or None)
    occ = OccupantModel(
        params,
        backrest_angle=float(os_["backrest_angle"]),
        lower_limbs=bool(os_["lower_limbs"]),
        excitation=str(os_["excitation"]),
    )
    return road, vehicle, occ


class _RoadAdapter:
    """Road object -> (z, v) arrays for the wheels the vehicle has."""

    def __init__(self, road, nw):
        self.road, self.nw = road, nw

    def evaluate(self, t):
        Z, V = self.road.evaluate(t)
        return np.asarray(Z)[:, : self.nw], np.asarray(V)[:, : self.nw]


def simulate_reference(sc: Scenario, fmu_paths: dict, h=None, segments=("head", "thorax", "abdomen", "pelvis")):
    """Returns ``(t, {"<segment>_az": ndarray, ...}, wall_time)`` on the
    scenario's recording grid."""
    from ridecomfort_core.coupled import couple

    road, vehicle, occ = reference_models(sc, fmu_paths)
    cs = couple(occ, vehicle)
    h = h or sc.step
    names = [f"acc({s}.z)" for s in segments] + [f"acc({s}.x)" for s in segments] + ["seat.az", "force(total.z)"]
    keys = [f"{s}_az" for s in segments] + [f"{s}_ax" for s in segments] + ["seat_az", "force_total_z"]
    t0 = _time.perf_counter()
    record_every = max(1, int(round(sc.record_every * sc.step / h)))
    t, Y = cs.simulate(
        _RoadAdapter(road, vehicle.K_road.shape[1]),
        t_end=sc.stop,
        t0=sc.start,
        h=h,
        outputs=names,
        record_every=record_every,
    )
    wall = _time.perf_counter() - t0
    return t, {k: Y[:, i] for i, k in enumerate(keys)}, wall


def weighted_rms(t, a, discard=0.0, weighting="Wk"):
    """Frequency-weighted r.m.s. by the analog weighting applied in the
    frequency domain (FFT, Parseval). Used for coupling-error comparisons so
    that co-simulation and reference are processed identically at every
    communication step, including steps too coarse for a digital Wk filter
    (ISO 2631-1 evaluation proper uses :mod:`ridecomfort.iso2631`)."""
    from ridecomfort_core.iso2631 import magnitude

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


def compare(sc: Scenario, res, ref_t, ref, segments=("head", "thorax", "abdomen", "pelvis")) -> dict:
    """Relative error of Wk-weighted r.m.s. (vertical) per segment:
    ``(cosim - reference) / reference``."""
    occ = sc.role("occupant")[0]
    discard = sc.iso2631.get("discard_initial", 0.0)
    out = {}
    n = min(len(res.time), len(ref_t))
    for s in segments:
        a_c = weighted_rms(res.time[:n], res.columns[f"{occ}.{s}_az"][:n], discard)
        a_r = weighted_rms(ref_t[:n], ref[f"{s}_az"][:n], discard)
        out[s] = {"cosim_aw": a_c, "reference_aw": a_r, "relative_error": (a_c - a_r) / a_r}
    return out
