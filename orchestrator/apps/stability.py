"""The stability limit of a scenario's explicit coupling, found before it runs.

A co-simulation of linear FMUs coupled in one pass per step (no iteration)
is itself a linear recursion ``s_{k+1} = G(h) s_k`` over every FMU's state
and the inputs its extension remembers: each FMU steps exactly for inputs
it extends from the start of the step (the occupant's seat motion as a
quintic Hermite through two steps, the vehicle's seat force held or along
the line through two steps), so the coupled step can grow a mode that
neither model has. Where the spectral radius of ``G`` exceeds 1 the run
diverges whatever the road; below it the coupling is stable.

:func:`coupling_parts` builds the FMUs' own steppers (the FMU scripts'
engines for the scenario's parameter values, as the standalone export does)
for the built-in vehicle and the built-in occupants on its seat points,
:func:`coupled_radius` composes them with the scenario's links and scheme
(:func:`ridecomfort_core.stepping.coupled_step_matrix`), and
:func:`stability_problems` refuses a fixed-step run whose step is past the
limit, naming the largest stable step (docs/orchestrator.md, "Stability of
the explicit coupling"). Only that case is checked: runs with a seat FMU,
another FMU in the loop, iterated steps or end-of-step inputs are not.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from ridecomfort_core.stepping import coupled_step_matrix
from ridecomfort_core.vehicle import BUILTIN_VEHICLES

__all__ = ["coupled_radius", "coupling_parts", "largest_stable_step", "stability_problems", "stability_warnings"]

#: the built-in occupant FMU whose stepper is checked (on a seat point, no seat FMU)
_OCCUPANTS = ("occupant",)
#: spectral radii up to this count as stable (rounding of a radius that is 1 - O(h) for the slowest mode)
_RADIUS_TOLERANCE = 1e-9


def coupling_parts(sc, variables: dict, links, settings: dict) -> tuple | None:
    """``(parts, links)`` for :func:`~ridecomfort_core.stepping.coupled_step_matrix`:
    the built-in vehicle and occupants of the scenario (name -> ``(stepper,
    input names, output names)``, the FMU's own stepper for its parameter
    values) and the links between them (``(dst, input, src, output,
    at_start)``); ``None`` when the scenario's loop is not only theirs: no
    built-in vehicle or occupant, a seat or another FMU feeding one of them
    (the road, an exogenous input, may), iterated steps or end-of-step
    inputs. ``variables``: instance -> ``{name: Variable}``; ``settings``:
    instance -> the parameter values it starts from
    (:func:`orchestrator.apps.scenario.fmu_settings`). Built once per distinct
    set of values in a process."""
    key = _parts_key(sc, variables, links, settings)
    if key is None:
        return None
    from orchestrator.fmubuild.builder import BuildError

    try:
        return _parts(*key)
    except (BuildError, ValueError, OSError):
        return None  # the FMU refuses these values: validate's other checks say why, the FMU will again


def _parts_key(sc, variables: dict, links, all_settings: dict):
    """The hashable description :func:`_parts` builds from (``None``: not checked)."""
    if sc.coupling_iterations > 1:
        return None
    vehicles = [n for n, e in sc.fmus.items() if e.role == "vehicle" and e.builtin() in BUILTIN_VEHICLES]
    occupants = [n for n, e in sc.fmus.items() if e.role == "occupant" and e.builtin() in _OCCUPANTS]
    if len(vehicles) != 1 or not occupants or sc.role("seat"):
        return None
    members = set(vehicles) | set(occupants)
    roads = set(sc.role("road"))
    inner = []
    for ln in links:
        if ln.dst not in members or ln.src in roads:
            continue  # a sink (an evaluator) does not feed back; the road is exogenous
        if ln.src not in members or ln.end_of_step:
            return None
        inner.append((ln.dst, ln.dst_var, ln.src, ln.src_var, ln.start_of_step))
    parts = []
    for name in [*vehicles, *occupants]:
        settings = all_settings[name]
        if str(settings.get("input_timing", "start")) != "start":
            return None
        ordered = sorted(variables[name].values(), key=lambda v: v.vr)
        inputs = tuple(v.name for v in ordered if v.causality == "input" and v.type == "Real")
        outputs = tuple(v.name for v in ordered if v.causality == "output")
        parts.append((name, sc.fmus[name].builtin(), tuple(sorted(settings.items())), inputs, outputs))
    return tuple(parts), tuple(inner)


@functools.lru_cache(maxsize=16)
def _parts(parts, inner):
    from orchestrator.fmubuild.builder import script_engine

    built = {}
    for name, kind, settings, inputs, outputs in parts:
        engine, _warnings = script_engine(kind, dict(settings))
        built[name] = (engine.stepper, list(inputs), list(outputs))
    return built, list(inner)


def coupled_radius(parts, links, h: float, scheme: str, order) -> float:
    """Spectral radius of the coupled step at ``h`` [s] under ``scheme``
    (``jacobi`` or ``gauss-seidel`` in ``order``, the instances of ``parts``
    in the scenario's order) [-]."""
    seq = None if scheme == "jacobi" else [n for n in order if n in parts]
    return float(np.abs(np.linalg.eigvals(coupled_step_matrix(parts, links, h, seq))).max())


@functools.lru_cache(maxsize=64)
def _radius_of(key, h: float, scheme: str, order: tuple) -> float | None:
    """:func:`coupled_radius` of the parts :func:`_parts` builds from ``key``
    (:func:`_parts_key`), once per key, step, scheme and order in a process
    (every case of a sweep over roads has the same coupled loop); ``None``
    when the FMU refuses these values (as :func:`coupling_parts`)."""
    from orchestrator.fmubuild.builder import BuildError

    try:
        parts, inner = _parts(*key)
    except (BuildError, ValueError, OSError):
        return None
    return coupled_radius(parts, inner, h, scheme, order)


def largest_stable_step(parts, links, h: float, scheme: str, order, resolution: float = 1e-5) -> float:
    """The largest step at most ``h`` [s] at which the coupled step is
    stable, by bisection between ``h / 1024`` and ``h`` to ``resolution``
    [s] (the radius grows with the step in the cases checked: one
    crossing); 0 when even ``h / 1024`` is unstable."""
    lo, hi = h / 1024.0, h
    if coupled_radius(parts, links, lo, scheme, order) > 1.0 + _RADIUS_TOLERANCE:
        return 0.0
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if coupled_radius(parts, links, mid, scheme, order) > 1.0 + _RADIUS_TOLERANCE:
            hi = mid
        else:
            lo = mid
    return lo


def stability_warnings(sc, fmu_paths: dict, variables: dict, links, settings: dict) -> list:
    """Adaptive steps in one pass (every link at the start of the step, as
    under Jacobi): a warning when the coupled step is unstable at
    ``max_step``, naming the largest stable step; the controller then
    rejects the growing steps (its estimate sees them) instead of the run
    diverging, at the cost of the rejections. ``[]`` otherwise."""
    if sc.step_control != "adaptive" or sc.max_step is None:
        return []
    found = coupling_parts(sc, variables, links, settings)
    if found is None:
        return []
    parts, inner = found
    h = float(sc.max_step)
    radius = coupled_radius(parts, inner, h, "jacobi", sc.order)
    if radius <= 1.0 + _RADIUS_TOLERANCE:
        return []
    stable = largest_stable_step(parts, inner, h, "jacobi", sc.order)
    return [
        f"experiment.max_step = {h:g} s: the one-pass coupling of {', '.join(parts)} is unstable at steps that "
        f"long (spectral radius {radius:.4f} > 1), stable up to {stable * 1e3:.3g} ms; the step controller "
        f"rejects the steps that grow, but max_step <= {_rounded_down(stable):.3g} s avoids them"
    ]


def _rounded_down(h: float) -> float:
    """``h`` rounded down to 3 significant figures."""
    unit = 10.0 ** (math.floor(math.log10(h)) - 2)
    return math.floor(h / unit) * unit


def stability_problems(sc, fmu_paths: dict, variables: dict, links, settings: dict, step=None, scheme=None) -> list:
    """The refusal of a fixed-step run whose explicit coupling diverges at
    its step (``step``/``scheme``: overrides of the scenario's, as
    :func:`orchestrator.apps.run.simulate` takes them), one line naming the
    spectral radius, the growth per second and the largest stable step;
    ``[]`` when it is stable or not checked (:func:`coupling_parts`, which
    takes ``variables``, ``links`` and ``settings``)."""
    if sc.step_control != "fixed":
        return []
    h = float(step or sc.step)
    scheme = scheme or sc.scheme
    key = _parts_key(sc, variables, links, settings)
    radius = None if key is None else _radius_of(key, h, scheme, tuple(sc.order))
    if radius is None or radius <= 1.0 + _RADIUS_TOLERANCE:
        return []
    parts, inner = _parts(*key)
    stable = largest_stable_step(parts, inner, h, scheme, sc.order)
    vehicle = next(n for n in parts if sc.fmus[n].role == "vehicle")
    force = sc.fmus[vehicle].parameters.get("seat_force_extension", "hold")
    fmus = ", ".join(f"{n} ({Path(fmu_paths[n]).name})" for n in parts)
    if stable > 0:
        advice = f"use experiment.step <= {_rounded_down(stable):.3g} s"
    else:
        advice = "iterate the step (coupling_iterations > 1)"
    return [
        f"experiment.step = {h:g} s, scheme = {scheme!r}: the one-pass coupling of {fmus} is unstable at this step "
        f"(spectral radius of the coupled step {radius:.4f} > 1, seat_force_extension = {force!r}: every error "
        f"grows {radius ** (1.0 / h):.3g}-fold per second) and the run would diverge; it is stable up to "
        f"{stable * 1e3:.3g} ms: {advice} (docs/orchestrator.md, 'Stability of the explicit coupling')"
    ]
