"""The ISO 2631-1 evaluator FMU in a scenario: its links, its records and
its check against the offline evaluation.

A scenario puts the evaluator (``fmus/iso2631``, built-in name
``iso2631``, role ``evaluator``) on a signal of another instance::

    [fmus.head_comfort]
    fmu = "iso2631"
    signal = "occupant.head"        # reads occupant.head_ax, head_ay, head_az (those that exist)
    [fmus.head_comfort.parameters]
    location = "segment"

``signal`` is ``"<instance>.<prefix>"`` (the variables ``<prefix>_a<axis>``)
or a pattern with ``{axis}`` (``"vehicle.seat_a{axis}_1"``: seat point 1 of
the four-seat car). The evaluator reads each at the start of every
communication step (a ``start`` link: the value at ``t_k`` for the step
from ``t_k``), so it weights exactly the samples ``t_0 .. t_N-1`` of the
record. :func:`results` evaluates those rows of the record offline
(``ridecomfort_analysis.iso2631``) with the evaluator's own settings and puts both
beside each other in ``summary.json`` (``evaluators``).
"""

from __future__ import annotations

import math

import numpy as np

from orchestrator.engine.master import Link

__all__ = ["AXES", "ROLE", "extra_records", "links", "problems", "results", "source_variables"]

ROLE = "evaluator"
AXES = ("x", "y", "z", "rx", "ry", "rz")
#: what is recorded of each evaluator, per axis linked, and once
RECORDED_PER_AXIS = ("aw", "vdv", "mtvv")
RECORDED_TOTALS = ("a_v", "a_v_health", "A8", "evaluated_time")


def _evaluators(sc) -> list:
    return [n for n, e in sc.fmus.items() if e.role == ROLE]


def _pattern(signal: str) -> tuple:
    inst, var = signal.split(".", 1)
    return inst, (var if "{axis}" in var else var + "_a{axis}")


def source_variables(sc, name: str, variables: dict) -> dict:
    """``{axis: (instance, variable)}`` of the outputs evaluator ``name``
    reads (those of its ``signal`` that exist)."""
    signal = sc.fmus[name].signal
    if not signal:
        return {}
    inst, pattern = _pattern(signal)
    have = variables.get(inst, {})
    out = {}
    for ax in AXES:
        var = pattern.format(axis=ax)
        if var in have and getattr(have[var], "causality", "output") == "output":
            out[ax] = (inst, var)
    return out


#: the canonical places of ridecomfort_analysis.iso2631 -> the evaluator FMU's location parameter
_PLACE_TO_PARAMETER = {"seat surface": "seat", "seat-back": "seat-back", "feet": "feet", "body segment": "segment"}


def location_defaults(fmus: dict) -> list:
    """Give every evaluator without a ``location`` parameter the place its
    ``signal`` names (``occupant.head`` a body segment, ``vehicle.seat`` or
    ``seat.seat_pan`` the seat surface, ``floor`` the feet: the rule of
    ``python -m orchestrator iso2631``), so that a segment never gets the
    seat surface's health verdict by default; returns the problems (a
    signal whose place its name does not tell)."""
    P = []
    for name, e in fmus.items():
        if e.role != ROLE or not e.signal or "location" in e.parameters:
            continue
        # here, not above: a scenario without an evaluator (a sweep's driver parsing every case) need not
        # import scipy.signal with ridecomfort_analysis.iso2631
        from ridecomfort_analysis.iso2631 import default_location, location_name

        inst, pattern = _pattern(e.signal)
        point = pattern.replace("_a{axis}", "").replace("{axis}", "")
        place = default_location(f"{inst}.{point}")
        if place == "unknown":
            P.append(
                f"fmus.{name}: the place of signal {e.signal!r} is not known from its name; give "
                f"fmus.{name}.parameters.location = 'seat', 'seat-back', 'feet' or 'segment'"
            )
            continue
        e.parameters["location"] = _PLACE_TO_PARAMETER[location_name(place)]
    return P


def problems(sc, variables: dict) -> list:
    """What is wrong with the evaluators' ``signal`` (every problem)."""
    P = []
    for n in _evaluators(sc):
        signal = sc.fmus[n].signal
        if not signal:
            if sc.connections == "standard":
                P.append(
                    f"fmus.{n} (an ISO 2631-1 evaluator) has no signal: give signal = '<instance>.<prefix>' "
                    "(for example 'occupant.head' or 'vehicle.seat'), or connect its a_x, a_y, a_z in [[connections]]"
                )
            continue
        inst, pattern = _pattern(signal)
        if inst not in sc.fmus:
            P.append(f"fmus.{n}.signal = {signal!r}: unknown instance {inst!r}; instances: {', '.join(sc.fmus)}")
        elif inst in variables and not source_variables(sc, n, variables):
            names = ", ".join(pattern.format(axis=a) for a in ("x", "y", "z"))
            P.append(f"fmus.{n}.signal = {signal!r}: {inst} has none of the outputs {names}")
    return P


def links(sc, variables: dict) -> list:
    """The links from each evaluator's signal to its inputs ``a_<axis>``."""
    out = []
    for n in _evaluators(sc):
        for ax, (inst, var) in source_variables(sc, n, variables).items():
            if f"a_{ax}" in variables.get(n, {f"a_{ax}": None}):
                out.append(Link(inst, var, n, f"a_{ax}", True))
    return out


def extra_records(sc, variables: dict) -> list:
    """What the run must record for the evaluators' check: each one's
    signal and its main outputs (appended to the scenario's record when
    missing)."""
    have = set(sc.record)
    out = []
    for n in _evaluators(sc):
        src = source_variables(sc, n, variables)
        names = [f"{i}.{v}" for i, v in src.values()]
        own = variables.get(n, {})
        names += [f"{n}.{q}_{ax}" for ax in src for q in RECORDED_PER_AXIS if f"{q}_{ax}" in own]
        names += [f"{n}.{q}" for q in RECORDED_TOTALS if q in own]
        for r in names:
            if r not in have:
                have.add(r)
                out.append(r)
    return out


def _rel(a, b):
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return None
    return 0.0 if a == b else (a - b) / abs(b) if b else math.inf


def results(sc, res) -> dict | None:
    """``{evaluator: {"signal", "location", "axes": {axis: {"fmu": {aw, vdv,
    mtvv}, "offline": {...}, "relative_difference": {...}}}, "a_v": ...,
    "note"}}`` from a complete result; ``None`` without evaluators. The
    offline side is :func:`ridecomfort_analysis.iso2631.evaluate` of the record's
    rows ``t_0 .. t_N-1`` (what the evaluator was given) at the communication
    rate; it is computed only where that is what the FMU sampled (a fixed
    step recorded every step, ``sample_rate`` 0 or 1 / step); elsewhere the
    entry says why not."""
    names = _evaluators(sc)
    if not names:
        return None
    from ridecomfort_analysis import iso2631 as iso
    from ridecomfort_core.iso2631_meter import evaluation_plan

    factors = iso.axis_factor_table()
    out = {}
    t = res.time
    for n in names:
        s = evaluation_plan(sc.fmus[n].parameters, factors)  # what the FMU evaluates, by its own rule
        weighting = {ax: w for ax, w, _, _ in s["channels"]}
        entry = {"signal": sc.fmus[n].signal, "location": sc.fmus[n].parameters.get("location", "seat"), "axes": {}}
        out[n] = entry
        axes = [ax for ax in AXES if f"{n}.aw_{ax}" in res.columns and ax in weighting]
        src = {ax: c for ax in axes for c in [_source_column(sc, n, ax, res)] if c is not None}
        last = {ax: {q: float(res.columns[f"{n}.{q}_{ax}"][-1]) for q in RECORDED_PER_AXIS} for ax in axes}
        for q in RECORDED_TOTALS:
            if f"{n}.{q}" in res.columns:
                entry[q] = float(res.columns[f"{n}.{q}"][-1])
        why = None
        fixed = sc.step_control == "fixed" and sc.record_every == 1
        fs_run = 1.0 / sc.step
        if not fixed:
            why = "the offline check needs a fixed step recorded every step (record_interval = step)"
        elif s["sample_rate"] and abs(s["sample_rate"] - fs_run) > 1e-9 * fs_run:
            why = f"the evaluator samples at {s['sample_rate']:g} Hz, not at the communication rate {fs_run:g} Hz"
        elif len(t) < 3:
            why = "too few samples"
        for ax in axes:
            item = {"fmu": last[ax]}
            entry["axes"][ax] = item
            if why is not None or ax not in src:
                continue
            try:
                r = iso.evaluate(
                    np.asarray(src[ax])[:-1],  # rows t_0 .. t_N-1: what a start-of-step link handed over
                    fs_run,
                    weighting[ax],
                    ax,
                    s["location"],
                    s["exposure_duration"],
                    s["integration_time"],
                    discard_s=s["discard_time"],
                )
            except ValueError as exc:
                item["offline_error"] = str(exc)
                continue
            off = {q: float(r[q]) for q in RECORDED_PER_AXIS}
            item["offline"] = off
            item["relative_difference"] = {q: _rel(last[ax][q], off[q]) for q in RECORDED_PER_AXIS}
        if why:
            entry["offline_note"] = why
        entry["note"] = (
            "fmu: the evaluator FMU's values at the end of the run; offline: ridecomfort_analysis.iso2631.evaluate of the "
            "recorded signal's rows t_0 .. t_N-1 (the samples the evaluator was handed) at the communication rate, "
            "with the evaluator's weighting, location, discard_time, integration_time and exposure_duration"
        )
    return out


def _source_column(sc, name, ax, res):
    signal = sc.fmus[name].signal
    if not signal:
        return None
    inst, pattern = _pattern(signal)
    return res.columns.get(f"{inst}.{pattern.format(axis=ax)}")
