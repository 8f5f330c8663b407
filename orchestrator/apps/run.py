"""``run(scenario) -> Result``: resolve FMUs, couple, simulate, evaluate and
write results atomically.

Outputs in ``out_dir``:

* ``results.csv`` — ``time`` and ``instance.variable`` columns; units in the
  sidecar ``units.json`` (and in ``summary.json``);
* ``summary.json`` — scenario, FMU versions, steps, wall time, complete or
  not, and per-segment ISO 2631-1 results (top level: of the first
  occupant, as with one; with several, ``occupants`` gives each one's, with
  its coupling error against the extended monolithic reference and its
  seat-to-head transmissibility check);
* ``plots.png`` — time histories: segment and seat accelerations, the
  occupant's force, the road input, each as the last seconds and the whole
  run's envelope;
* ``comfort.png`` — weighted a_w (k a_w) per evaluated signal against the
  ISO 2631-1 Annex C comfort ranges, labelled by where it is measured;
* ``spectra.png`` — one-third-octave spectra of the evaluated signals;
* ``transmissibility.png`` — the seat-to-head transmissibility estimated
  from the run (H1, with coherence) beside the model's frequency response
  (only when the occupant's head and the seat's accelerations are recorded);
* ``seat_transmissibility.png`` — with a seat FMU, its floor-to-seat-pan
  transmissibility estimated from the run beside the core's;
* with several occupants, per occupant ``<name>``: ``comfort_<name>.png``,
  ``spectra_<name>.png`` and ``transmissibility_<name>.png`` (the figures
  above of that occupant; ``comfort.png``, ``spectra.png`` and
  ``transmissibility.png`` stay the first occupant's),
  and ``plots.png`` shows every occupant's segments.

``summary.json`` lists the figures written (``plots``) and the run's STHT
check (``transmissibility``).

A run that did not finish writes ``results.partial.csv`` and a summary with
``"complete": false`` instead; nothing half-written carries a complete name.

:func:`summarise` and :func:`figures` give the same summary and figures in
memory, writing nothing (the Python API, :mod:`ridecomfort`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import re
import time as _time
from pathlib import Path

import numpy as np

from orchestrator.apps import evaluator
from orchestrator.apps.common import to_jsonable
from orchestrator.apps.scenario import (
    BUILTIN_FMUS,
    Scenario,
    ScenarioError,
    fmu_settings,
    links_for,
    occupant_seat_suffix,
    seat_of,
    validate,
)
from orchestrator.engine.master import Master, Result
from orchestrator.fmubuild.buildinfo import hash_sources
from ridecomfort_analysis.atomic import atomic_write_text
from ridecomfort_analysis.outputs import OutputFolder
from ridecomfort_core.naming import evaluation_key

__all__ = [
    "EvaluationError",
    "NothingToEvaluate",
    "evaluate_iso",
    "figures",
    "occupant_plot_files",
    "occupant_results",
    "occupants_iso",
    "resolve_fmus",
    "run",
    "simulate",
    "summarise",
    "write_outputs",
]


def resolve_fmus(sc: Scenario, build_dir=None, standalone: bool = False) -> dict:
    """Instance -> FMU path; built-in names are built (only if missing or
    stale) into ``build_dir`` (default :func:`orchestrator.fmubuild.builder.default_out_dir`).
    ``standalone``: built-in FMUs as standalone C FMUs exported for the
    instance's parameter values (:func:`orchestrator.fmubuild.standalone.fmu_path`, cached)."""
    if standalone:
        from orchestrator.fmubuild import standalone as sa

        why = sa.scenario_problem(sc)
        if why:
            raise ScenarioError([why], str(sc.path or "scenario"))
        out = sa.default_out_dir() if build_dir is None else Path(build_dir) / sa.SUBFOLDER
        exported = {n: e for n, e in sc.fmus.items() if e.fmu in BUILTIN_FMUS and e.fmu not in sa.NOT_EXPORTED}
        values = {n: sa.export_values(e.fmu, e.parameters, sc.step) for n, e in exported.items()}
        jobs = {n: sa.cache_path(e.fmu, values[n], out) for n, e in exported.items()}
        sa.build({p: (sc.fmus[n].fmu, values[n]) for n, p in jobs.items()})
        # a built-in FMU with no standalone export (the seat) runs as its pythonfmu build
        rest = resolve_fmus(
            dataclasses.replace(sc, fmus={n: e for n, e in sc.fmus.items() if n not in jobs}), build_dir
        )
        return {name: jobs[name] if name in jobs else rest[name] for name in sc.fmus}
    builtin = sorted({e.fmu for e in sc.fmus.values() if e.fmu in BUILTIN_FMUS})
    built = {}
    if builtin:
        from orchestrator.fmubuild import builder

        built = builder.build(builtin, out_dir=build_dir)
    return {name: Path(built[e.fmu]) if e.fmu in BUILTIN_FMUS else Path(e.fmu) for name, e in sc.fmus.items()}


def simulate(
    sc: Scenario,
    fmu_paths=None,
    progress=False,
    echo=True,
    step=None,
    scheme=None,
    abort_after=None,
    warnings=None,
    standalone: bool = False,
    unzipdirs=None,
) -> Result:
    """Validate against the FMUs (the checks ``validate`` runs), then
    co-simulate. ``step``/``scheme`` override the scenario's (for
    convergence studies); ``warnings`` (a list) receives the plausibility
    warnings of the inputs; ``standalone``: the built-in FMUs as standalone
    C FMUs (:func:`resolve_fmus`); ``unzipdirs``: instance -> an unpacked
    copy of its FMU to instantiate from (kept; a sweep's worker process
    unpacks each FMU once), by default the standalone FMUs' shared folders
    (:func:`_shared_unpacked`) and a fresh copy of every other FMU."""
    fmu_paths = fmu_paths or resolve_fmus(sc, standalone=standalone)
    problems = validate(sc, fmu_paths, warnings=warnings)
    if problems:
        raise ScenarioError(problems, str(sc.path or "scenario"))
    return master_for(
        sc,
        fmu_paths,
        progress=progress,
        echo=echo,
        step=step,
        scheme=scheme,
        abort_after=abort_after,
        unzipdirs=unzipdirs,
    ).run()


def master_for(
    sc: Scenario,
    fmu_paths: dict,
    progress=False,
    echo=True,
    step=None,
    scheme=None,
    abort_after=None,
    unzipdirs=None,
):
    """The :class:`~orchestrator.engine.master.Master` that co-simulates ``sc``
    with the FMUs at ``fmu_paths`` (instance -> path, validated as
    :func:`simulate` does): its links, parameters, records and control
    settings, nothing loaded yet (it holds plain values, so it pickles: a
    test runs it in another process, e.g. under valgrind). ``step`` [s] and
    ``scheme`` override the scenario's; ``unzipdirs`` as in :func:`simulate`."""
    from orchestrator.engine.fmuhost import read_variables

    variables = {n: read_variables(p)[1] for n, p in fmu_paths.items()}
    links = links_for(sc, variables)
    if (step or sc.step) != sc.step or (scheme or sc.scheme) != sc.scheme:
        from orchestrator.apps.stability import (
            stability_problems,  # validate checked the scenario's own step and scheme
        )

        settings = {n: fmu_settings(vs, sc.fmus[n].parameters) for n, vs in variables.items()}
        problems = stability_problems(sc, fmu_paths, variables, links, settings, step=step, scheme=scheme)
        if problems:
            raise ScenarioError(problems, str(sc.path or "scenario"))
    h = step or sc.step
    record_every = sc.record_every if step is None else max(1, int(round(sc.record_every * sc.step / h)))
    return Master(
        {n: str(p) for n, p in fmu_paths.items()},
        links,
        start=sc.start,
        stop=sc.stop,
        step=h,
        parameters={n: e.parameters for n, e in sc.fmus.items()},
        scheme=scheme or sc.scheme,
        order=sc.order,
        record=sc.record + evaluator.extra_records(sc, variables),
        record_every=record_every,
        progress=progress,
        echo=echo,
        abort_after=abort_after,
        unzipdirs=_shared_unpacked(fmu_paths) if unzipdirs is None else unzipdirs,
        **sc.control(),
    )


def _shared_unpacked(fmu_paths) -> dict:
    """Instance -> the shared unpacked folder of its FMU, for the standalone
    C FMUs (:func:`orchestrator.fmubuild.standalone.unpacked`: they only read their
    folder, so a run, a sweep's case, need not unpack and delete them)."""
    from orchestrator.engine.fmuhost import read_variables
    from orchestrator.engine.native_loop import STANDALONE_GENERATION_TOOL

    out = {}
    for name, path in fmu_paths.items():  # validated: every model description was read (and is cached)
        if read_variables(path)[0].generationTool == STANDALONE_GENERATION_TOOL:
            from orchestrator.fmubuild.standalone import unpacked

            folder = unpacked(path)
            if folder is not None:
                out[name] = folder
    return out


class EvaluationError(ValueError):
    """A result cannot be evaluated against ISO 2631-1 (too few samples, no
    segment acceleration recorded, a record the evaluation refuses); the
    message says which and why."""


class NothingToEvaluate(EvaluationError):
    """The scenario has nothing to evaluate against ISO 2631-1: no occupant,
    no vehicle and no ``[iso2631] signals`` (FMUs of other kinds only); not
    a fault, the summary says so."""


def evaluate_iso(sc: Scenario, res: Result, occupant: str | None = None) -> dict:
    """ISO 2631-1 results per segment (and the seat surface: the seat FMU's seat
    pan if the scenario has one, else the vehicle's seat point) from a result,
    of ``occupant`` (default the first; on a vehicle with several seat points
    its seat point's ``seat_a<x|z>_<k>``); :class:`EvaluationError` when there
    is nothing to evaluate."""
    from ridecomfort_analysis.iso2631 import evaluate_record

    iso = sc.iso2631
    t = res.time
    occ = [occupant] if occupant else sc.role("occupant")
    veh = sc.role("vehicle")
    named = iso.get("signals") or {}
    if not (occupant or sc.evaluates_iso2631()):
        by_fmu = " (the evaluator FMUs' results: summary.json evaluators)" if sc.role("evaluator") else ""
        raise NothingToEvaluate(
            "nothing to evaluate: no occupant or vehicle, and [iso2631] names no signals (signals = "
            '{"instance.variable" = "z"} evaluates a recorded acceleration [m/s2] on that axis)' + by_fmu
        )
    if len(t) < 3:
        raise EvaluationError(f"too few samples to evaluate ({len(t)}; at least 3)")
    keep = t >= sc.start + iso["discard_initial"] - 1e-12
    signals = {}
    if named:  # the signals the scenario names, and only those
        missing = [c for c in named if c not in res.columns]
        if missing:
            raise EvaluationError(
                f"[iso2631] signals not recorded: {', '.join(missing)} (add them to [outputs] record)"
            )
        try:
            return evaluate_record(
                t[keep],
                {c: np.asarray(res.columns[c][keep], dtype=float) for c in named},
                {"exposure_hours": iso["exposure_hours"], "axes": dict(named)},
            )
        except ValueError as exc:
            raise EvaluationError(str(exc)) from None
    if occ:
        for s in iso["segments"]:
            for ax in iso["axes"]:
                var = f"{s}_a{ax}"
                if f"{occ[0]}.{var}" in res.columns:
                    signals[evaluation_key(var)] = res.columns[f"{occ[0]}.{var}"][keep]
    seat = seat_of(sc, occ[0]) if occ else None
    point = occupant_seat_suffix(sc, occ[0]) if occ else ""
    if veh and iso.get("include_seat", True):
        for ax in iso["axes"]:
            var = f"seat_a{ax}"
            # the seat surface: the seat FMU's seat pan when there is one (ISO 2631-1 measures on the seat
            # surface), else the vehicle's seat point (the same for a rigid seat)
            src = f"{seat}.seat_pan_a{ax}" if seat else f"{veh[0]}.{var}{point}"
            if src in res.columns:
                signals[evaluation_key(var)] = res.columns[src][keep]
    if not signals:
        raise EvaluationError("no segment accelerations recorded (record <occupant>.<segment>_az in [outputs])")
    try:
        return evaluate_record(
            t[keep],
            signals,
            {
                "exposure_hours": iso["exposure_hours"],
                "weighting_z": iso["weighting_z"],
                "weighting_x": iso["weighting_x"],
            },
        )
    except ValueError as exc:
        raise EvaluationError(str(exc)) from None


def case_evaluation(sc: Scenario, res: Result) -> dict:
    """What a sweep records of a complete case's result (and the columns of
    its ``cases.csv`` are made of): ``iso2631`` (:func:`evaluate_iso`),
    ``seats`` (:func:`seat_results`) and, with several occupants,
    ``occupants`` (:func:`occupants_iso`); :class:`EvaluationError` as
    :func:`evaluate_iso` raises it."""
    out = {"iso2631": evaluate_iso(sc, res), "seats": seat_results(sc, res)}
    several = occupants_iso(sc, res)  # several occupants: each one's (the top level is the first's)
    if several:
        out["occupants"] = several
    return out


def occupants_iso(sc: Scenario, res: Result, every: bool = False) -> dict | None:
    """``{occupant: {"seat_point", "iso2631"}}`` (:func:`evaluate_iso` of
    each; an evaluation error as ``{"error": ...}``) when the scenario has
    several occupants (``every``: also for one), else ``None``: what a sweep
    records per case and :func:`occupant_results` extends."""
    occ = sc.role("occupant")
    if not occ or (len(occ) < 2 and not every):
        return None
    out = {}
    for o in occ:
        try:
            iso = evaluate_iso(sc, res, o)
        except EvaluationError as exc:
            iso = {"error": str(exc)}
        out[o] = {"seat_point": sc.fmus[o].seat_point, "iso2631": iso}
    return out


def occupant_results(sc: Scenario, res: Result, fmu_paths=None) -> dict | None:
    """Per occupant instance, for a scenario with several occupants (or one
    on a numbered seat point): its ``seat_point``, its ISO 2631-1 results
    (:func:`evaluate_iso`) and its ``coupling_error`` against the extended
    monolithic reference, every occupant in one linear system
    (:func:`orchestrator.apps.reference.coupling_errors`: relative error of the
    Wk-weighted r.m.s. of each segment's vertical acceleration; ``None``
    with the reason under ``coupling_error_note`` where the reference cannot
    be built, e.g. a vehicle given by path). ``None`` otherwise (the
    top-level ``iso2631`` is the one occupant's)."""
    from orchestrator.apps.reference import coupling_errors, several_places

    if not sc.role("occupant") or not several_places(sc):
        return None
    out = occupants_iso(sc, res, every=True)
    segments = [s for s in sc.iso2631["segments"] if all(f"{o}.{s}_az" in res.columns for o in out)]
    try:
        errors = coupling_errors(sc, res, fmu_paths or resolve_fmus(sc), segments=segments)
        note = (
            "(cosim - reference) / reference of the Wk-weighted r.m.s. of each segment's vertical acceleration "
            "after discard_initial; reference: every occupant on its seat point in one linear system "
            "(ridecomfort_core.coupled.couple_places), stepped exactly at the communication step"
        )
    except (ValueError, KeyError, IndexError) as exc:
        errors, note = {}, f"no monolithic reference: {exc}"
    for o, entry in out.items():
        entry["coupling_error"] = errors.get(o)
        entry["coupling_error_note"] = note
    return out


def tyre_contact(sc: Scenario, res: Result) -> dict | None:
    """How the vehicle's wheels kept to the road, from its recorded
    ``airborne_time_<w>`` (the built-in vehicles' exact time off the road so
    far): ``{"tyre", "airborne_time_s": {wheel: s}, "airborne_fraction":
    {wheel: of the recorded time}, "first_lift_off_s": {wheel: s or None},
    "message"}`` (``first_lift_off_s``: the first record with time in the
    air minus that time, the exact instant where the first flight lasts
    until that record; ``message``: ``None`` where no wheel left the road),
    or ``None`` (no such columns: a third-party vehicle, or not recorded)."""
    veh = sc.role("vehicle")
    if not veh or not len(res.time):
        return None
    prefix = f"{veh[0]}.airborne_time_"
    wheels = [c[len(prefix) :] for c in res.columns if c.startswith(prefix)]
    if not wheels:
        return None
    duration = float(res.time[-1] - res.time[0])
    air = {w: float(res.columns[prefix + w][-1]) for w in wheels}
    first = {}
    for w in wheels:
        a = np.asarray(res.columns[prefix + w])
        hit = np.flatnonzero(a > 0)
        first[w] = float(res.time[hit[0]] - a[hit[0]]) if len(hit) else None
    lifted = [w for w in wheels if air[w] > 0]
    message = None
    if lifted:
        listed = ", ".join(f"{w} {air[w]:.4g} s ({100 * air[w] / duration:.3g} %)" for w in lifted)
        message = f"wheels off the road (unilateral tyre, time in the air): {listed}"
    return {
        "tyre": str(sc.fmus[veh[0]].parameters.get("tyre", "unilateral")),
        "airborne_time_s": air,
        "airborne_fraction": {w: air[w] / duration if duration > 0 else 0.0 for w in wheels},
        "first_lift_off_s": first,
        "message": message,
    }


def tyre_lift_off(sc: Scenario, res: Result) -> dict | None:
    """The first recorded instant a vehicle's total tyre load goes tensile
    (only a linear tyre, ``tyre = "linear"``, pulls on the road: results are
    not physical from then on): ``{"time_s", "wheel", "load_n", "wheels",
    "message"}``, or ``None`` (no tension, or no ``<vehicle>.tyre_load_<w>``
    recorded; the unilateral tyre's load is never negative)."""
    from ridecomfort_core.vehicle import tyre_lift_off as first_lift_off

    veh = sc.role("vehicle")
    if not veh:
        return None
    cols = {c.rsplit("_", 1)[1]: c for c in res.columns if c.startswith(f"{veh[0]}.tyre_load_")}
    if not cols:
        return None
    wheels = tuple(cols)
    hit = first_lift_off(res.time, np.column_stack([res.columns[cols[w]] for w in wheels]), wheels)
    if hit is not None:
        hit["message"] = (
            f"tyre lift-off: wheel {hit['wheel']} at t = {hit['time_s']:.4g} s (total tyre load "
            f"{hit['load_n']:.4g} N); the linear tyre pulls on the road from then on, so the results "
            "(and the ISO 2631-1 values) overstate how well the wheel follows the road there: not physical"
        )
    return hit


def data_note(sc: Scenario) -> str:
    """Which inputs of this run are synthetic, in one sentence."""
    notes = ["simulation results"]
    for e in sc.fmus.values():
        if e.role == "road":
            mode = e.parameters.get("mode", "harmonic")
            if mode == "iso8608":
                notes.append(
                    f"the road is a SYNTHETIC ISO 8608 class {e.parameters.get('road_class', 'C')} profile "
                    f"(random phases, seed {e.parameters.get('seed', 0)})"
                )
            elif mode != "csv":
                notes.append(f"the road is an idealised {mode} input")
        if e.role == "occupant":
            ps = e.parameters.get("parameter_set") or "identified (default)"
            if any(n.startswith(f"occupant parameter set {ps};") for n in notes):
                continue  # several occupants of one set: said once
            notes.append(
                f"occupant parameter set {ps}; the shipped sets were fitted to a SYNTHETIC target "
                "(responses of a published 4-DOF model), not to measured passengers"
            )
    return "; ".join(notes)


def _csv(res: Result) -> str:
    """``time`` and every recorded column, numbers with 10 significant
    digits; a String record's column as text (quoted where it holds a comma,
    a quote or a line break, as the csv module writes it)."""
    names = list(res.columns)
    buf = io.StringIO()
    buf.write(",".join(["time"] + names) + "\n")
    if any(np.asarray(res.columns[n]).dtype == object for n in names):
        import csv

        w = csv.writer(buf, lineterminator="\n")
        cols = [res.time] + [res.columns[n] for n in names]
        for k in range(len(res.time)):
            w.writerow([c[k] if isinstance(c[k], str) else f"{c[k]:.10g}" for c in cols])
        return buf.getvalue()
    M = np.column_stack([res.time] + [res.columns[n] for n in names]) if names else res.time[:, None]
    # what np.savetxt(fmt="%.10g", delimiter=",") writes, a block of rows per % operation instead of one
    row = ",".join(["%.10g"] * M.shape[1]) + "\n"
    for i in range(0, M.shape[0], _CSV_BLOCK_ROWS):
        block = M[i : i + _CSV_BLOCK_ROWS]
        buf.write((row * block.shape[0]) % tuple(block.ravel().tolist()))
    return buf.getvalue()


#: rows formatted at a time by :func:`_csv` (bounds the memory of its argument tuple)
_CSV_BLOCK_ROWS = 4096


_CORE_TAG = re.compile(r"\.core([0-9a-f]{12})\b")


def host_core_hash() -> str:
    """First 12 hex digits of the hash of this process's ``ridecomfort_core``
    sources, as :func:`orchestrator.fmubuild.builder.core_hash` stamps it into each FMU."""
    import ridecomfort_core

    pkg = Path(ridecomfort_core.__file__).resolve().parent
    return hash_sources([pkg])[:12]


def build_warnings(fmu_info: dict) -> list:
    """Warnings about ridecomfort FMUs (version ``...core<hash>``) built from
    another physics core than the one this orchestrator uses for the
    reference and the evaluation (FMUs of different cores among themselves
    cannot all match it, so they are caught too). Each FMU runs its own copy, so such a set still runs; the warning says
    that its results and this orchestrator's frequency-domain figures come
    from different code."""
    stamped = {}
    for name, info in fmu_info.items():
        m = _CORE_TAG.search(str(info.get("version") or ""))
        if m:
            stamped[name] = m.group(1)
    if not stamped:
        return []
    host = host_core_hash()
    out = []
    other = {n: h for n, h in stamped.items() if h != host}
    if other:
        listed = ", ".join(f"{n} (core{h})" for n, h in other.items())
        out.append(
            f"FMU(s) {listed} were built from another physics core than this orchestrator's (core{host}); "
            "rebuild them (python -m orchestrator.fmubuild.builder, or build_fmus.py in a checkout) for results that match its reference and reports"
        )
    return out


def fmu_build(fmu_info: dict) -> dict:
    """Which build ran, per instance: ``standalone`` (C FMUs of
    :mod:`orchestrator.fmubuild.standalone`), ``pythonfmu`` or ``other``, from the
    model descriptions' generation tool."""
    from orchestrator.engine.native_loop import STANDALONE_GENERATION_TOOL

    out = {}
    for name, info in fmu_info.items():
        tool = str(info.get("generation_tool") or "")
        out[name] = (
            "standalone"
            if tool == STANDALONE_GENERATION_TOOL
            else "pythonfmu"
            if tool.startswith("PythonFMU")
            else "other"
        )
    return out


#: the figures ``run`` writes (see the module docstring)
PLOT_FILES = ("plots.png", "comfort.png", "spectra.png", "transmissibility.png", "seat_transmissibility.png")
#: every file ``run`` writes into its output folder
OUTPUT_FILES = ("results.csv", "results.partial.csv", "units.json", "summary.json") + PLOT_FILES


def write_outputs(
    sc: Scenario, res: Result, out_dir, plots=True, folder=None, input_warnings=(), fmu_paths=None, figures=None
) -> dict:
    """Write the outputs of a result into ``out_dir``, claimed (locked and
    checked, :class:`ridecomfort_analysis.outputs.OutputFolder`) for the duration
    unless the caller holds ``folder`` already. Only files an earlier run
    wrote there are replaced or removed; a file of the same name the user
    put there is an :class:`~ridecomfort_analysis.outputs.OutputFolderError`.
    ``fmu_paths``: the FMUs that ran (for the monolithic reference of
    several occupants; default resolved from the scenario). ``figures``:
    where the figures are drawn, a :class:`ridecomfort_analysis.forked.ForkedHelper`
    made ready beforehand (:func:`figure_helper`; :func:`run` starts one
    before the simulation); default: children forked from here, matplotlib
    imported here first."""
    with contextlib.ExitStack() as stack:
        if folder is None:
            folder = stack.enter_context(OutputFolder(out_dir, "run"))
        return _write_outputs(sc, res, folder, plots, list(input_warnings), fmu_paths, figures)


def figure_helper(plots: bool = True):
    """A context manager giving where a run's figures are drawn (``None``
    without ``plots``): a :class:`ridecomfort_analysis.forked.ForkedHelper` forked
    now that imports matplotlib (:func:`ridecomfort_analysis.figures._plt`) on
    another CPU while this process simulates, then draws each figure in a
    child of its own (:func:`_figure_workers` at a time)."""
    from ridecomfort_analysis.figures import _plt
    from ridecomfort_analysis.forked import ForkedHelper

    return ForkedHelper(_plt, _figure_workers()) if plots else contextlib.nullcontext()


def _write_outputs(sc, res, folder, plots, input_warnings, fmu_paths=None, figures=None) -> dict:
    from ridecomfort_analysis.forked import ForkedJobs

    out = folder.path
    name = "results.csv" if res.complete else "results.partial.csv"
    folder.check_writable(OUTPUT_FILES)
    # a previous complete result in the same folder must not be mistaken for this run's
    for stale in ("summary.json", "results.csv", "results.partial.csv") + PLOT_FILES:
        folder.remove(stale)  # the summary too: written last, a summary there is this run's
    for stale in [n for n in folder.files if _OCCUPANT_PLOT.fullmatch(n)]:
        folder.remove(stale)
    folder.expect(name, "units.json", "summary.json")
    # results.csv and the figures are written by child processes (ridecomfort_analysis.forked) while this one
    # evaluates the record: the table and the time histories from now on, the other figures once their
    # numbers are known
    with (
        ForkedJobs() as record,
        contextlib.nullcontext(figures) if figures is not None else ForkedJobs(_figure_workers()) as jobs,
    ):
        record.submit(name, lambda: atomic_write_text(out / name, _csv(res)))
        started = set()
        if plots and res.complete:
            if figures is None and jobs.forked:  # matplotlib started once here, not once per child
                from ridecomfort_analysis.figures import _plt

                _plt()
            jobs.keep(_RECORD, (sc, res))
            folder.expect("plots.png")  # planned_plots always lists it
            plot(sc, res, out, names=("plots.png",), jobs=jobs)
            started.add("plots.png")
        return _write_numbers_and_figures(
            sc, res, folder, plots, input_warnings, fmu_paths, name, record, jobs, started
        )


def _figure_workers() -> int:
    """Figures drawn at a time: more than the CPUs where there are several,
    so that the parent never waits to start one (the system shares the CPUs
    among them); one where there is one CPU (drawn in the parent)."""
    from ridecomfort_analysis.forked import usable_cpus

    cpus = usable_cpus()
    return max(len(PLOT_FILES), cpus) if cpus > 1 else 1


def _iso_or_reason(sc: Scenario, res: Result) -> dict:
    """:func:`evaluate_iso` of a complete run, else why there is none: the
    summary's ``iso2631`` (``{"skipped": ...}``: incomplete, or nothing to
    evaluate; ``{"error": ...}``: the evaluation refused the record)."""
    if not res.complete:
        return {"skipped": "run incomplete"}
    try:
        return evaluate_iso(sc, res)
    except NothingToEvaluate as exc:
        return {"skipped": str(exc)}
    except EvaluationError as exc:  # the run itself is complete: the summary says why there is no verdict
        return {"error": str(exc)}


def _checks(sc: Scenario, res: Result, fmu_paths=None) -> tuple:
    """``(stht, seat_curves, seats, occupants, each)`` of a run: its STHT
    check (:func:`run_transmissibility`), the seats' curves and results
    (:func:`seat_results`), the occupants' (:func:`occupant_results`) and,
    with several occupants, each one's ``(ISO 2631-1 results, STHT check)``
    for its figures; ``None`` and empty for an incomplete run."""
    stht = run_transmissibility(sc, res) if res.complete else None
    seat_curves = {}
    seats = seat_results(sc, res, curves=seat_curves) if res.complete else None
    occupants = occupant_results(sc, res, fmu_paths) if res.complete else None
    each = {}  # several occupants: each one's ISO 2631-1 results and STHT check, for its figures
    if res.complete and occupants and len(sc.role("occupant")) > 1:
        first = sc.role("occupant")[0]
        for o, entry in occupants.items():
            st = stht if o == first else run_transmissibility(sc, res, occupant=o)  # the first's is the top level
            entry["transmissibility"] = None if st is None else st["summary"]
            each[o] = (entry["iso2631"], st)
    return stht, seat_curves, seats, occupants, each


def _summary(sc: Scenario, res: Result, iso, stht, seats, occupants, input_warnings, name, figures, units) -> dict:
    """The document ``summary.json`` holds (:func:`write_outputs`), the figures ``figures`` listed."""
    return {
        "scenario": {"title": sc.title, "path": str(sc.path) if sc.path else None, "document": sc.raw},
        "complete": res.complete,
        "interrupted": bool(getattr(res, "interrupted", False)),
        "error": res.error,
        "input_warnings": input_warnings,
        "results_file": name,
        "experiment": {
            "start": sc.start,
            "stop": sc.stop,
            "step": sc.step,
            "scheme": sc.scheme,
            "order": sc.order,
            **sc.control(),
        },
        **res.step_statistics(),
        "coupling_events": res.events,
        "stop_reason": res.stop_reason,
        "wall_time_s": res.wall_time,
        "fmus": res.fmu_info,
        "build_warnings": build_warnings(res.fmu_info),
        "fmu_build": fmu_build(res.fmu_info),
        "units": units,
        "iso2631": iso,
        "tyre_lift_off": tyre_lift_off(sc, res),
        "tyre_contact": tyre_contact(sc, res),
        "data_note": data_note(sc),
        "plots": figures,
        "transmissibility": None if stht is None else stht["summary"],
        "seats": seats,
        "occupants": occupants,
        "evaluators": evaluator.results(sc, res) if res.complete else None,
    }


def summarise(sc: Scenario, res: Result, input_warnings=(), fmu_paths=None) -> tuple:
    """What :func:`write_outputs` computes of a result, in memory and writing
    nothing (the Python API's run without an output folder): ``(summary,
    curves)``, ``summary`` the document ``summary.json`` would hold (no
    figures listed under ``plots``), ``curves`` what the figures need
    besides it (``{"stht", "seat_curves", "each"}``, for :func:`figures`).
    ``fmu_paths``: the FMUs that ran (default resolved from the scenario)."""
    iso = _iso_or_reason(sc, res)
    stht, seat_curves, seats, occupants, each = _checks(sc, res, fmu_paths)
    name = "results.csv" if res.complete else "results.partial.csv"
    units = {"time": "s", **res.units}
    summary = _summary(sc, res, iso, stht, seats, occupants, list(input_warnings), name, [], units)
    return summary, {"stht": stht, "seat_curves": seat_curves, "each": each}


def _write_numbers_and_figures(sc, res, folder, plots, input_warnings, fmu_paths, name, record, jobs, started) -> dict:
    """:func:`_write_outputs` once ``results.csv`` (in ``record``) and the
    time histories (in ``jobs``, named in ``started``) are under way: the
    evaluation, the other figures, each started as soon as its numbers are
    known, then the summary (after the table is written, or its error
    raised), listing only the figures that exist."""
    out = folder.path
    units = {"time": "s", **res.units}
    atomic_write_text(out / "units.json", json.dumps(units, indent=1))
    iso = _iso_or_reason(sc, res)
    if plots and res.complete:  # the comfort bars and the spectra need no more than the evaluation
        early = [f for f in planned_plots(iso, None) if f not in started]
        if early:
            folder.expect(*early)
            plot(sc, res, out, iso, names=early, jobs=jobs)
            started.update(early)
    stht, seat_curves, seats, occupants, each = _checks(sc, res, fmu_paths)
    figures = planned_plots(iso, stht, seat_curves, each) if plots and res.complete else []
    record.wait()  # results.csv written, or its error raised before any summary is
    summary = _summary(sc, res, iso, stht, seats, occupants, input_warnings, name, figures, units)
    if figures:
        folder.expect(*figures)
        try:
            plot(sc, res, out, iso, stht, [f for f in figures if f not in started], seat_curves, each, jobs=jobs)
            jobs.wait()
        except BaseException as exc:  # Ctrl-C, a full disk...: the summary lists only the figures that exist
            jobs.terminate()  # none still drawing: what exists now is what there is
            summary["plots"] = [f for f in figures if (out / f).is_file()]
            summary["complete"] = False
            summary["interrupted"] = summary["interrupted"] or isinstance(exc, KeyboardInterrupt)
            summary["error"] = f"the figures were not all written: {type(exc).__name__}: {exc}".rstrip(": ")
            with contextlib.suppress(OSError):
                atomic_write_text(out / "summary.json", json.dumps(to_jsonable(summary), indent=1))
            folder.record(name, "units.json", "summary.json", *summary["plots"])
            raise
    atomic_write_text(out / "summary.json", json.dumps(to_jsonable(summary), indent=1))  # last: lists what exists
    folder.record(name, "units.json", "summary.json", *figures)
    return summary


#: the run's STHT estimate is compared with the model where the coherence reaches this [-]
STHT_COHERENCE_MIN = 0.9
#: and within this band [Hz] (the target's and the identification's)
STHT_BAND_HZ = (0.5, 20.0)
#: no check on a shorter record after ``discard_initial`` [s]: the local polynomial estimate's fits span 13 bins of
#: 1 / record Hz, which must stay narrow against the seat's resonance (suspension seat, head over floor, largest
#: error over 1-10 Hz: 1.4-1.6 % on 16 s, 5.6 % on 10 s; docs/orchestrator.md)
STHT_MIN_RECORD_S = 16.0


def run_transmissibility(sc: Scenario, res: Result, occupant=None):
    """The seat-to-head transmissibility estimated from a run
    (:func:`ridecomfort_analysis.spectral.transmissibility_lpm`, inputs the
    seat's vertical ``a_z`` and, when it moves, fore-aft ``a_x``; output the
    head's ``head_az``; after ``discard_initial``) against its model: like
    with like.

    * Occupant on the vehicle's seat point: head over the seat point against
      the occupant model's own
      (:meth:`~ridecomfort_core.occupant.OccupantModel.response`, with the
      occupant FMU's parameter set, backrest angle, lower limbs and
      excitation).
    * Occupant on a seat FMU: head over the seat-pan surface (the seat's
      ``seat_pan_az``, ``seat_pan_ax``) against the core's seat with this
      occupant (:func:`ridecomfort_core.coupled.seat_response`, ``stht_pan``:
      the feet on the floor and the back on the backrest as the seat moves
      them, which the occupant's own STHT, every support moving with the seat
      pan, leaves out); and, under ``floor``, head over the floor (the
      vehicle's seat point) against the same core model's ``stht``.

    ``None`` when the head or the seat acceleration is not recorded or the
    record is shorter than :data:`STHT_MIN_RECORD_S`. ``summary``: where the
    coherence is at least :data:`STHT_COHERENCE_MIN` within
    :data:`STHT_BAND_HZ`: how many frequencies, the largest and median
    relative magnitude difference ||H_run| / |H_model| - 1| [-], the largest
    phase difference [deg], and ``head_delay_s``, the time shift of the
    recorded head against the recorded seat that best explains the phase
    difference (``dphi = -2 pi f tau``; negative: the head leads) [s].
    ``occupant``: whose head (default the first)."""
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.coupled import Place, seat_response
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.seat import SeatModel, seat_model_from_parameters, seat_parameters

    occ, veh = sc.role("occupant"), sc.role("vehicle")
    src = veh[0] if veh else None
    if not occ or src is None:
        return None
    who = occupant or occ[0]
    point = occupant_seat_suffix(sc, who)
    p = sc.fmus[who].parameters
    st = seat_of(sc, who)
    floor = (f"{src}.seat_az{point}", f"{src}.seat_ax{point}")
    if st is None:
        model = OccupantModel(
            load_parameters(p.get("parameter_set") or None),
            backrest_angle=float(p.get("backrest_angle", 24.0)),
            lower_limbs=bool(p.get("lower_limbs", True)),
            excitation=str(p.get("excitation", "platform")),
        )

        def stht(f):
            return model.response(f)["transmissibility"]["head"]["z"]

        place = None
        if model.excitation == "platform":  # the same occupant on a rigid seat: its response to the seat's x and z
            place = Place(None, SeatModel(seat_parameters("rigid")), model)
        out = _stht_check(sc, res, f"{who}.head_az", floor, "seat_a", stht, place, floor)
        if out is not None:
            out["summary"]["measured_at"] = "head over the seat point"
            out["summary"]["model"] = "OccupantModel.response, head z per seat z (fore-aft seat motion held zero)"
        return out
    model = OccupantModel(
        load_parameters(p.get("parameter_set") or None),
        backrest_angle=float(p.get("backrest_angle", 24.0)),
        lower_limbs=bool(p.get("lower_limbs", True)),
    )
    place = Place(None, seat_model_from_parameters(sc.fmus[st].parameters), model)
    pan = (f"{st}.seat_pan_az", f"{st}.seat_pan_ax")
    out = _stht_check(
        sc,
        res,
        f"{who}.head_az",
        pan,
        "seat_pan_a",
        lambda f: seat_response(place, f)["stht_pan"],
        place,
        floor,
    )
    if out is None:
        return None
    out["summary"]["measured_at"] = f"head over the seat-pan surface of {st}"
    out["summary"]["model"] = (
        "ridecomfort_core.coupled.seat_response stht_pan: the seat with this occupant, head z per seat-pan surface z "
        "(surface fore-aft held zero), the feet on the floor and the back on the backrest as the seat moves them"
    )
    fl = _stht_check(
        sc, res, f"{who}.head_az", floor, "seat_a", lambda f: seat_response(place, f)["stht"], place, floor
    )
    if fl is not None:
        fl["summary"]["measured_at"] = "head over the floor (the vehicle's seat point)"
        fl["summary"]["model"] = (
            "ridecomfort_core.coupled.seat_response stht: the seat with this occupant, head z per seat-point z "
            "(fore-aft seat-point motion held zero)"
        )
        out["summary"]["floor"] = fl["summary"]
    out["floor"] = fl
    out["occupant_alone"] = model.response(out["model_f"])["transmissibility"]["head"]["z"]
    return out


def _stht_check(sc: Scenario, res: Result, head: str, seat: tuple, prefix: str, model, place, floor):
    """The local polynomial estimate of ``head`` on the seat signals
    ``seat`` (vertical, fore-aft; the latter where recorded) against
    ``model(f)`` [complex, f in Hz]: :func:`run_transmissibility`'s figures
    (``None`` as it says; ``model_response``: ``model``). With
    ``place`` (a :class:`~ridecomfort_core.coupled.Place`), ``same_inputs``:
    the run's estimate against the same estimate of the head the place
    predicts for the recorded floor signals ``floor`` (vertical, fore-aft;
    from the start of the record, at rest): the estimator's own error, the
    same for both, then drops out."""
    from ridecomfort_analysis.spectral import linear_response, transmissibility_lpm
    from ridecomfort_core.coupled import seat_response

    seat_z, seat_x = seat
    if head not in res.columns or seat_z not in res.columns:
        return None
    t = res.time
    keep = t >= sc.start + sc.iso2631["discard_initial"] - 1e-12
    fs = 1.0 / float(np.median(np.diff(t)))
    if keep.sum() < STHT_MIN_RECORD_S * fs:
        return None
    inputs = {"z": res.columns[seat_z][keep]}
    if seat_x in res.columns:
        inputs["x"] = res.columns[seat_x][keep]
    est = transmissibility_lpm(res.columns[head][keep], inputs, fs, f_max=STHT_BAND_HZ[1])
    if "z" not in est["H"]:
        return None
    f = est["f"]
    band = (f >= STHT_BAND_HZ[0]) & (f <= STHT_BAND_HZ[1])
    model_at = np.full(f.size, np.nan + 0j)
    model_at[band] = model(f[band])
    good = band & (est["coherence"] >= STHT_COHERENCE_MIN)
    fm = np.linspace(STHT_BAND_HZ[0], STHT_BAND_HZ[1], 400)
    out = {
        "estimate": est,
        "model_response": model,
        "model_f": fm,
        "model_stht": model(fm),
        "model_at_estimate": model_at,
        "summary": {
            "method": est["method"],
            "inputs": [f"{prefix}{k}" for k in est["inputs"]],
            "coherence_min": STHT_COHERENCE_MIN,
            "band_hz": list(STHT_BAND_HZ),
            "frequencies_compared": int(good.sum()),
            "frequencies_in_band": int(band.sum()),
            **_differences(f[good], est["H"]["z"][good] / model_at[good]),
        },
    }
    fz, fx = floor
    if place is not None and fz in res.columns:
        cols = [res.columns[fz], res.columns[fx] if fx in res.columns else np.zeros(t.size)]

        def per_floor(f):  # head z per floor z and x, the records' order
            return seat_response(place, f)["head_per_seat_point"][:, ::-1]

        predicted = linear_response(cols, fs, per_floor, f_max=MODEL_F_MAX_HZ)[keep]
        mine = transmissibility_lpm(predicted, inputs, fs, f_max=STHT_BAND_HZ[1])
        out["model_estimate"] = mine
        out["summary"]["same_inputs"] = {
            "what": "the same H1 estimate of the head this model predicts for the recorded floor motion",
            **_differences(f[good], est["H"]["z"][good] / mine["H"]["z"][good]),
        }
    return out


#: the model's response beyond this frequency [Hz] is left out of its prediction for a recorded input (the head's
#: response to the floor there is small; the ISO 2631-1 band ends at 80 Hz)
MODEL_F_MAX_HZ = 100.0


def _differences(f, ratio) -> dict:
    """The largest and median relative magnitude difference ``||ratio| - 1|``,
    the largest phase difference [deg] and the time shift that best explains
    it (``head_delay_s``, ``dphi = -2 pi f tau``; negative: the head leads)
    of a run's estimate over its model's, at the frequencies ``f`` [Hz]."""
    mag = np.abs(np.abs(ratio) - 1.0)
    dphi = np.angle(ratio)
    w = 2 * np.pi * np.asarray(f)
    # a pure time shift tau of the head against the seat: dphi = -w tau (least squares)
    delay = float(-np.sum(dphi * w) / np.sum(w * w)) if w.size else None
    return {
        "max_magnitude_difference": float(mag.max()) if mag.size else None,
        "median_magnitude_difference": float(np.median(mag)) if mag.size else None,
        "max_phase_difference_deg": float(np.rad2deg(np.abs(dphi)).max()) if dphi.size else None,
        "head_delay_s": delay,
    }


#: the band [Hz] in which a seat's transmissibility peak is looked for
SEAT_BAND_HZ = (0.5, 20.0)


def _peak(f, H, where=None) -> dict | None:
    """Frequency [Hz] and magnitude [-] of the largest ``|H|`` (where ``where``)."""
    mag = np.abs(np.asarray(H))
    ok = np.isfinite(mag) if where is None else (np.asarray(where) & np.isfinite(mag))
    if not ok.any():
        return None
    i = int(np.flatnonzero(ok)[np.argmax(mag[ok])])
    return {"frequency_hz": float(f[i]), "magnitude": float(mag[i])}


def seat_results(sc: Scenario, res: Result, segment_s: float = 8.0, curves=None) -> dict | None:
    """Per seat FMU: SEAT (ISO 10326-1, :func:`ridecomfort_analysis.iso2631.seat_value`:
    the Wk-weighted seat-pan surface ``<seat>.seat_pan_az`` over the floor,
    the vehicle's ``seat_az``, by r.m.s. and by VDV, after
    ``discard_initial``) [%], and the vertical transmissibility from floor to
    seat surface: its peak from the run (H1 estimate where the coherence is
    at least :data:`STHT_COHERENCE_MIN`) and from the core
    (:func:`ridecomfort_core.coupled.seat_response`, the seat with the
    scenario's occupant on a moving seat point, no vehicle), within
    :data:`SEAT_BAND_HZ`. ``None`` without a seat and a vehicle.

    ``curves``: a dict that receives, per seat with both, the run's estimate
    and the core's response (``{"estimate": ..., "model_f": ..., "model": ...}``)
    for :func:`ridecomfort_analysis.run_figures.plot_seat_transmissibility`."""
    from ridecomfort_analysis.iso2631 import seat_value
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_analysis.spectral import transmissibility_estimate
    from ridecomfort_core.coupled import Place, seat_response
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.seat import seat_model_from_parameters

    seats, veh, occ = sc.role("seat"), sc.role("vehicle"), sc.role("occupant")
    if not seats or not veh:
        return None
    t = res.time
    keep = t >= sc.start + sc.iso2631["discard_initial"] - 1e-12
    fs = 1.0 / float(np.median(np.diff(t)))
    out = {}
    for st in seats:
        p = sc.fmus[st].parameters
        entry = {"preset": str(p.get("preset", "rigid")), "measured_at": "seat-pan surface over the floor, vertical"}
        # the occupant it carries, and the floor under it (its seat point on a vehicle with several)
        mine = [o for o in occ if seat_of(sc, o) == st]
        point = "" if sc.fmus[st].seat_point is None else f"_{sc.fmus[st].seat_point}"
        pan, floor = f"{st}.seat_pan_az", f"{veh[0]}.seat_az{point}"
        if pan in res.columns and floor in res.columns and keep.sum() >= 3:
            a, b = res.columns[pan][keep], res.columns[floor][keep]
            entry["seat_rms_percent"] = seat_value(a, b, fs, measure="rms")
            entry["seat_vdv_percent"] = seat_value(a, b, fs, measure="vdv")
        est = None
        if pan in res.columns and floor in res.columns and keep.sum() >= 2 * segment_s * fs:
            est = transmissibility_estimate(
                res.columns[pan][keep], {"z": res.columns[floor][keep]}, fs, segment_s=segment_s
            )
            f = est["f"]
            band = (f >= SEAT_BAND_HZ[0]) & (f <= SEAT_BAND_HZ[1]) & (est["coherence"] >= STHT_COHERENCE_MIN)
            entry["transmissibility_run_peak"] = _peak(f, est["H"]["z"], band) if "z" in est["H"] else None
        if mine:
            o = sc.fmus[mine[0]].parameters
            model = OccupantModel(
                load_parameters(o.get("parameter_set") or None),
                backrest_angle=float(o.get("backrest_angle", 24.0)),
                lower_limbs=bool(o.get("lower_limbs", True)),
            )
            fm = np.linspace(SEAT_BAND_HZ[0], SEAT_BAND_HZ[1], 391)
            r = seat_response(Place(None, seat_model_from_parameters(p), model), fm)
            entry["transmissibility_model_peak"] = _peak(fm, r["transmissibility"])
            published = published_comparison(entry["preset"], fm, r["transmissibility"])
            if published:  # none for a rigid seat: no key (an empty list would be an empty sweep column)
                entry["published"] = published
            if curves is not None and est is not None and "z" in est["H"]:
                curves[st] = {"estimate": est, "model_f": fm, "model": r["transmissibility"], "preset": entry["preset"]}
        entry["weighting"] = "Wk"
        out[st] = entry
    return out


def published_comparison(preset: str, f, transmissibility) -> list:
    """The core's seat figures (resonance frequency, isolation onset [Hz])
    next to the published ones for the preset's seat type
    (:func:`ridecomfort_analysis.seats.against_published`, from
    ``ridecomfort_analysis/data/seat_resonance_published.csv``): one dict per
    published row, with its bounds, source, trust and ``inside``
    (True/False; None where nothing published has a number); empty for a
    preset the table does not name (``rigid``)."""
    from ridecomfort_analysis.seats import against_published, transmissibility_figures

    keep = (
        "quantity",
        "model_hz",
        "value_hz",
        "lower_hz",
        "upper_hz",
        "inside",
        "statement",
        "source",
        "trust",
        "file",
    )
    rows = against_published(preset, transmissibility_figures(f, transmissibility))
    return [{k: r[k] for k in keep} for r in rows]


#: the per-occupant figure files (several occupants), :func:`occupant_plot_files`
_OCCUPANT_PLOT = re.compile(r"(comfort|transmissibility|spectra)_.+\.png")


def occupant_plot_files(occupant: str) -> tuple:
    """The comfort, STHT and spectra figure files of one of several occupants."""
    return f"comfort_{occupant}.png", f"transmissibility_{occupant}.png", f"spectra_{occupant}.png"


def planned_plots(iso: dict, stht, seat_curves=None, each=None) -> list:
    """The figure files a complete run writes (:data:`PLOT_FILES`): the time
    histories always; comfort and spectra when the ISO evaluation has
    signals; the transmissibility when :func:`run_transmissibility` has one;
    the seats' when :func:`seat_results` gave curves; with several
    occupants (``each``: occupant -> (its ISO results, its STHT check)) each
    one's comfort, transmissibility and spectra (:func:`occupant_plot_files`)."""
    names = ["plots.png"]
    if isinstance(iso, dict) and iso.get("signals"):
        names += ["comfort.png", "spectra.png"]
    if stht is not None:
        names.append("transmissibility.png")
    if seat_curves:
        names.append("seat_transmissibility.png")
    for o, (o_iso, o_stht) in (each or {}).items():
        comfort, transmissibility, spectra = occupant_plot_files(o)
        if isinstance(o_iso, dict) and o_iso.get("signals"):
            names += [comfort, spectra]
        if o_stht is not None:
            names.append(transmissibility)
    return names


def plot(
    sc: Scenario, res: Result, out_dir, iso=None, stht=None, names=PLOT_FILES, seat_curves=None, each=None, jobs=None
):
    """Write the figures ``names`` (of :data:`PLOT_FILES`, and the
    per-occupant ones of :func:`planned_plots` from ``each``) of a run into
    ``out_dir``; with ``jobs`` (a :class:`ridecomfort_analysis.forked.ForkedJobs` or
    :class:`~ridecomfort_analysis.forked.ForkedHelper` that keeps ``(sc, res)`` under
    :data:`_RECORD`), each figure is submitted to it (drawn in a child
    process, with what that figure needs of ``iso``, ``stht``,
    ``seat_curves`` and ``each``; the caller waits) instead of drawn here."""
    from ridecomfort_analysis.forked import Kept

    out = Path(out_dir)
    if jobs is None:
        for _name, draw in _figure_jobs(sc, res, out, iso, stht, names, seat_curves, each):
            draw()
        return
    mine = {o: (o, *occupant_plot_files(o)) for o in each or {}}
    for name in names:
        needs = {
            "comfort.png": (iso, None, None, None),
            "spectra.png": (iso, None, None, None),
            "transmissibility.png": (None, _stht_drawn(stht), None, None),
            "seat_transmissibility.png": (None, None, seat_curves, None),
        }.get(name, (None, None, None, None))
        for o, *files in mine.values():
            if name in files:  # one of several occupants' figures: that occupant's numbers only
                needs = (None, None, None, {o: (each[o][0], _stht_drawn(each[o][1]))})
        jobs.submit(name, _draw_figure, name, Kept(_RECORD), out, *needs)


def _stht_drawn(stht):
    """What :func:`_plot_stht` draws of a :func:`run_transmissibility` result
    (the numbers, not its model's function, which does not pickle)."""
    if stht is None:
        return None
    return {k: stht[k] for k in ("estimate", "model_f", "model_stht", "occupant_alone", "model_estimate") if k in stht}


#: what :func:`plot`'s ``jobs`` keep (:meth:`~ridecomfort_analysis.forked.ForkedJobs.keep`): the scenario and the result
_RECORD = "scenario and result"


def _draw_figure(name: str, record: tuple, out: Path, iso, stht, seat_curves, each) -> None:
    """Draw the figure ``name`` of a run (``record``: its scenario and result), as :func:`plot` submits it."""
    sc, res = record
    for _name, draw in _figure_jobs(sc, res, out, iso, stht, (name,), seat_curves, each):
        draw()


def figures(sc: Scenario, res: Result, summary: dict, curves: dict, names=None) -> dict:
    """The figures of a run as matplotlib Figures, drawn in memory (no file):
    ``{file name: Figure}`` for those of ``names`` the run has (default
    every one a complete run writes, :func:`planned_plots`), from its
    ``summary`` and ``curves`` (:func:`summarise`)."""
    each = curves["each"]
    planned = planned_plots(summary["iso2631"], curves["stht"], curves["seat_curves"], each)
    todo = _figure_jobs(
        sc,
        res,
        None,
        summary["iso2631"],
        curves["stht"],
        planned if names is None else [n for n in names if n in planned],
        curves["seat_curves"],
        each,
    )
    return {name: draw() for name, draw in todo}


def _figure_jobs(sc: Scenario, res: Result, out: Path, iso, stht, names, seat_curves, each) -> list:
    """``[(file name, draw)]``: :func:`plot`'s figures, each a callable that
    writes it into ``out`` (and returns its path), or with ``out`` ``None``
    draws it and returns the matplotlib Figure (:func:`figures`)."""
    from ridecomfort_analysis import run_figures as rf

    def at(name):
        return None if out is None else out / name

    todo = []
    occ, veh, road = sc.role("occupant"), sc.role("vehicle"), sc.role("road")
    if "plots.png" in names:
        acc = {}
        several = len(occ) > 1  # several occupants: each one's segments and seat point, labelled by name
        for o in occ if several else occ[:1]:
            for s in sc.iso2631["segments"]:
                key = f"{o}.{s}_az"
                if key in res.columns:
                    acc[f"{o} {s}" if several else s] = res.columns[key]
        for o in occ if several else occ[:1] or [None]:
            seat_az = f"{veh[0]}.seat_az{occupant_seat_suffix(sc, o) if o else ''}" if veh else None
            if seat_az in res.columns:
                acc[f"{o} seat" if several else "seat"] = res.columns[seat_az]
        force = {}
        if occ:
            for key, lbl in ((f"{occ[0]}.force_total_z", "total z"), (f"{occ[0]}.force_total_x", "total x")):
                if key in res.columns:
                    force[lbl] = res.columns[key]
        elevation = {
            c.split(".", 1)[1]: 1e3 * res.columns[c] for c in res.columns if road and c.startswith(f"{road[0]}.zr_")
        }
        groups = [
            ("vertical acceleration [m/s2]", acc),
            ("occupant force on body [N]", force),
            ("road elevation [mm]", elevation),
        ]
        if not any(g[1] for g in groups):  # FMUs of other kinds: the recorded numbers, one panel per unit
            groups = _by_unit(res)
        if any(g[1] for g in groups):
            todo.append(("plots.png", lambda: rf.plot_time_histories(res.time, groups, at("plots.png"), sc.title)))
    if "comfort.png" in names:
        todo.append(("comfort.png", lambda: rf.plot_comfort(iso, at("comfort.png"), sc.title)))
    if "spectra.png" in names:
        todo.append(("spectra.png", lambda: rf.plot_spectra(iso, at("spectra.png"), sc.title)))
    if "transmissibility.png" in names:
        todo.append(
            (
                "transmissibility.png",
                lambda: _plot_stht(rf.plot_transmissibility, stht, at("transmissibility.png"), sc.title),
            )
        )
    if "seat_transmissibility.png" in names and seat_curves:
        todo.append(
            (
                "seat_transmissibility.png",
                lambda: rf.plot_seat_transmissibility(
                    seat_curves, at("seat_transmissibility.png"), sc.title, STHT_COHERENCE_MIN
                ),
            )
        )
    for o, (o_iso, o_stht) in (each or {}).items():
        comfort, transmissibility, spectra = occupant_plot_files(o)
        title = f"{sc.title} - {o}"
        comfort_at, spectra_at, transmissibility_at = at(comfort), at(spectra), at(transmissibility)
        # default arguments: each lambda keeps its own occupant's values
        if comfort in names:
            todo.append((comfort, lambda p=comfort_at, i=o_iso, t=title: rf.plot_comfort(i, p, t)))
        if spectra in names:
            todo.append((spectra, lambda p=spectra_at, i=o_iso, t=title: rf.plot_spectra(i, p, t)))
        if transmissibility in names:
            todo.append(
                (
                    transmissibility,
                    lambda p=transmissibility_at, st=o_stht, t=title: _plot_stht(rf.plot_transmissibility, st, p, t),
                )
            )
    return todo


def _plot_stht(plot_transmissibility, stht, path, title):
    """One STHT figure of :func:`run_transmissibility`'s result: with a seat,
    head over the seat-pan surface against the core's seat with the occupant
    (the occupant's own STHT dashed beside it)."""
    seated = {}
    if "occupant_alone" in stht:
        seated = {
            "model_label": "seat with the occupant (ridecomfort_core.coupled.seat_response)",
            "seat_label": "seat-pan surface",
            "alone": stht["occupant_alone"],
        }
    return plot_transmissibility(
        stht["estimate"],
        stht["model_f"],
        stht["model_stht"],
        path,
        title,
        model_estimate=stht.get("model_estimate"),
        **seated,
    )


def _by_unit(res: Result) -> list:
    """The recorded numeric columns as time-history groups, one per unit
    (``(unit or "-", {column: values})``)."""
    groups = {}
    for name, col in res.columns.items():
        if np.asarray(col).dtype.kind in "fiub":
            groups.setdefault(res.units.get(name) or "-", {})[name] = col
    return [(f"[{u}]", cols) for u, cols in groups.items()]


def run(sc: Scenario, out_dir, progress=True, echo=True, abort_after=None, standalone: bool = False, plots=True):
    """Simulate and write the outputs; returns ``(result, summary)``;
    ``standalone``: with standalone C FMUs (:func:`resolve_fmus`);
    ``plots``: False writes no figures (``summary["plots"]`` is empty).

    The output folder is claimed before the simulation and held until the
    outputs are written (:class:`ridecomfort_analysis.outputs.OutputFolder`): a second
    run into it meanwhile is refused, as is a folder holding files
    ridecomfort did not write. A scenario whose occupant names an ensemble
    is refused: it is many runs (:func:`orchestrator.apps.ensemble.run_ensemble`)."""
    from orchestrator.apps.scenario import ScenarioError, ensemble_of

    named = ensemble_of(sc)
    if named is not None:
        raise ScenarioError(
            [
                f"fmus.{named[0]}.ensemble names an ensemble: one run per member, through "
                "orchestrator.apps.ensemble.run_ensemble (python -m orchestrator run does it), not one run"
            ],
            str(sc.path or "scenario"),
        )
    t0 = _time.perf_counter()
    with OutputFolder(out_dir, "run") as folder:  # before the simulation, not after it
        folder.check_writable(OUTPUT_FILES)
        with figure_helper(plots) as figures:  # matplotlib imported on another CPU while the FMUs step
            warnings = []
            paths = resolve_fmus(sc, standalone=standalone)
            res = simulate(
                sc, fmu_paths=paths, progress=progress, echo=echo, abort_after=abort_after, warnings=warnings
            )
            summary = write_outputs(
                sc, res, out_dir, plots=plots, folder=folder, input_warnings=warnings, fmu_paths=paths, figures=figures
            )
    summary["total_time_s"] = _time.perf_counter() - t0
    return res, summary
