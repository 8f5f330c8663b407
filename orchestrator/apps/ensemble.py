"""Parameter ensembles for an occupant: the sets ``fit --ensemble N`` writes
(``manifest.json`` beside ``member_000.toml`` ...), run as a study.

:func:`load_ensemble` reads and checks a manifest; :func:`ensemble_study`
crosses a scenario (or a study's cases) with the members, each member handed
to the occupant FMU as its ``parameter_set``; :func:`summarise` gives every
numeric result column (every ISO 2631-1 metric, SEAT, exposure times) as the
median and the 5/95 % band over the members; :func:`run_ensemble` runs it
through the sweep machinery (:func:`orchestrator.apps.executors.run_study`),
writes ``ensemble_summary.json`` and ``ensemble_summary.csv`` and draws the
bands (:func:`plot_ensemble`: the comfort values as bars with 5/95 %
whiskers, the members' STHT as a shaded band).

The band is what the linearised posterior of the identification leaves open
(misfit-scaled, with a prior on what the data do not see; see the manifest's
``method``), not a population of passengers.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from ridecomfort_analysis.atomic import atomic_write_text
from ridecomfort_analysis.ensembles import (
    BAND,
    ENSEMBLE_KIND,
    MEMBER_COLUMN,
    EnsembleError,
    load_ensemble,
    resolve_ensemble,
    summarise,
)
from ridecomfort_analysis.ensembles import finite_number as _number

__all__ = [
    "BAND",
    "ENSEMBLE_KIND",
    "ENSEMBLE_PLOTS",
    "EnsembleError",
    "ensemble_study",
    "exposure_times",
    "load_ensemble",
    "plot_ensemble",
    "run_ensemble",
    "run_ensemble_study",
    "summarise",
]


def ensemble_study(base, manifest=None, occupant=None, title: str | None = None):
    """A :class:`orchestrator.apps.study.Study` running the scenario ``base`` (a
    path) once per member of the ensemble ``manifest`` (a shipped ensemble's
    name, a manifest.json or its folder), as a study file's
    ``[study.ensemble]`` does; ``manifest=None``: the ensemble the scenario
    names itself (``fmus.<occupant>.ensemble``)."""
    from orchestrator.apps.study import parse

    base = Path(base)
    doc = {"study": {"title": title or f"{base.stem}: occupant parameter ensemble", "base": str(base.resolve())}}
    if manifest is not None:
        spec = {"manifest": str(resolve_ensemble(manifest).resolve())}
        if occupant is not None:
            spec["occupant"] = occupant
        doc["study"]["ensemble"] = spec
    return parse(doc, base)


def exposure_times(row: dict, record: dict, exposure_hours: float) -> dict:
    """Exposure times [h] of one case: for every signal with a Directive
    2002/44/EC A(8) (the seat surface), the daily exposure at which A(8)
    reaches the action value 0.5 m/s2 and the limit value 1.15 m/s2
    (``A(8) = a sqrt(T / 8 h)`` solved for ``T``); for every signal with the
    old FDP comparison, its allowed exposure (``fdp_1985``, from the case
    record: withdrawn curves, labelled as such in every record)."""
    from ridecomfort_analysis.iso2631 import DIRECTIVE

    out = {}
    suffix = ".health.directive_2002_44_ec.A8"
    for c, v in row.items():
        if c.endswith(suffix) and _number(v):
            a = _number(v) / np.sqrt(exposure_hours / 8.0)  # the axis value behind A(8)
            sig = c[: -len(suffix)]
            out[f"{sig}.hours_to_A8_action"] = 8.0 * (DIRECTIVE["A8_action"] / a) ** 2
            out[f"{sig}.hours_to_A8_limit"] = 8.0 * (DIRECTIVE["A8_limit"] / a) ** 2
    iso = record.get("iso2631") if isinstance(record, dict) else None
    for name, res in ((iso or {}).get("signals") or {}).items():
        h = ((res or {}).get("fdp_1985") or {}).get("governing", {}).get("allowed_exposure_h")
        if _number(h) is not None:
            out[f"{name}.fdp_1985_allowed_exposure_h"] = _number(h)
    return out


def summarise_study(st, out, table) -> dict:
    """The ensemble summary of a finished study with ``[study.ensemble]``:
    every numeric column of its table (and the exposure times of
    :func:`exposure_times`) as median and 5/95 % band per group of the other
    varied values; writes ``out/ensemble_summary.json`` and ``.csv``."""
    from orchestrator.apps.executors import load_records
    from orchestrator.apps.study import read_table

    ens = st.ensemble
    cols, rows = read_table(table)
    member_of = {m: k for k, m in enumerate(ens["members"])}
    records = load_records(out)
    exposure = float((st.base.get("iso2631") or {}).get("exposure_hours", 8.0))
    extra = []
    for r in rows:
        r[MEMBER_COLUMN] = member_of.get(r.get(ens["key"]))
        for c, v in exposure_times(r, records.get(r["case_id"]) or {}, exposure).items():
            r[c] = v
            if c not in extra:
                extra.append(c)
    group_by = [c for c in st.parameters if c != ens["key"]]
    groups = summarise([*cols, *extra], rows, group_by)
    out = Path(out)
    doc = {
        "scenario": str(st.base_path or st.path),
        "occupant": ens["occupant"],
        "manifest": ens["manifest"],
        "of": ens.get("of"),
        "members": len(ens["members"]),
        "band_percent": list(BAND),
        "method": ens["method"],
        "what_the_band_is": "the spread over parameter sets the identification data leave open (linearised "
        "posterior, misfit-scaled, with a prior on what the data do not see): not a population of passengers",
        "ok": sum(r.get("status") == "ok" for r in rows),
        "failed": sum(r.get("status") == "failed" for r in rows),
        "groups": groups,
        "cases_table": str(table),
        "summary_json": str(out / "ensemble_summary.json"),
        "summary_csv": str(out / "ensemble_summary.csv"),
    }
    atomic_write_text(out / "ensemble_summary.json", json.dumps(doc, indent=1))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*group_by, "metric", "median", "p5", "p95", "members"])
    for g in groups:
        for c, m in g["metrics"].items():
            w.writerow(
                [
                    *(g["group"].get(k) for k in group_by),
                    c,
                    repr(m["median"]),
                    repr(m["p5"]),
                    repr(m["p95"]),
                    g["members"],
                ]
            )
    atomic_write_text(out / "ensemble_summary.csv", buf.getvalue())
    return doc


#: the figures of an ensemble run, in its output folder
ENSEMBLE_PLOTS = ("ensemble_comfort.png", "ensemble_transmissibility.png")
#: the frequencies [Hz] of the members' STHT band
_STHT_F = np.linspace(0.5, 20.0, 240)


def members_stht(parameters: dict, members, f=_STHT_F) -> np.ndarray:
    """The seat-to-head transmissibility (head z over seat z) of every member
    parameter set (paths) in the posture of a built-in occupant FMU entry's
    ``parameters`` (backrest angle, lower limbs, excitation), as the run's
    STHT check builds it (:func:`orchestrator.apps.run.run_transmissibility`);
    complex, members x frequencies over ``f`` [Hz]."""
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel

    kw = {
        "backrest_angle": float(parameters.get("backrest_angle", 24.0)),
        "lower_limbs": bool(parameters.get("lower_limbs", True)),
        "excitation": str(parameters.get("excitation", "platform")),
    }
    return np.array(
        [OccupantModel(load_parameters(m), **kw).response(f)["transmissibility"]["head"]["z"] for m in members]
    )


def plot_ensemble(st, out, doc) -> list:
    """The figures of an ensemble run of one scenario (one group; a sweep's
    several groups are in ``ensemble_summary``, not drawn): the members'
    median comfort value (k a_w) of every signal as bars with the 5/95 %
    band as whiskers, over the Annex C ranges
    (:func:`ridecomfort_analysis.run_figures.plot_comfort`), and the members' STHT in
    the occupant's posture as median and shaded band
    (:func:`ridecomfort_analysis.run_figures.plot_response_band`). Returns the paths."""
    from orchestrator.apps.executors import load_records
    from ridecomfort_analysis.params import named_sets
    from ridecomfort_analysis.run_figures import plot_comfort, plot_response_band

    if len(doc["groups"]) != 1:
        return []
    out = Path(out)
    (g,) = doc["groups"]
    m = g["metrics"]
    title = f"{st.title}: median and 5/95 % band over {g['members']} parameter sets"
    paths = []
    recs = [r for r in load_records(out).values() if r.get("status") == "ok"]
    signals = next((r["iso2631"]["signals"] for r in recs if (r.get("iso2631") or {}).get("signals")), {})
    sig, band = {}, {}
    for n, r in signals.items():
        c = m.get(f"{n}.comfort_value")
        if c is not None:
            sig[n], band[n] = {**r, "comfort_value": c["median"]}, (c["p5"], c["p95"])
    if sig:
        paths.append(plot_comfort({"signals": sig}, out / ENSEMBLE_PLOTS[0], title, band=band))
    ens = st.ensemble
    entry = (st.base.get("fmus") or {}).get(ens["occupant"]) or {}
    params = entry.get("parameters") or {}
    of = doc.get("of")
    central = None
    if of in named_sets():
        central = members_stht(params, [of])[0]
    paths.append(
        plot_response_band(
            _STHT_F,
            members_stht(params, ens["members"]),
            out / ENSEMBLE_PLOTS[1],
            f"{st.title}: the occupant's seat-to-head transmissibility (OccupantModel.response, backrest "
            f"{float(params.get('backrest_angle', 24.0)):g} deg)",
            ylabel="|head z / seat z| [-]",
            central=central,
            label=f"{g['members']} parameter sets of the ensemble {Path(ens['manifest']).parent.name!r} "
            "(what the identification data leave open, not a population of passengers)",
        )
    )
    return [str(p) for p in paths]


def run_ensemble(base, manifest, out, executor, occupant=None, progress=True, standalone=False, plots=True) -> dict:
    """Run the scenario ``base`` (a path) once per member of ``manifest`` (for
    its ``occupant``, default the scenario's one; ``None``: the ensemble the
    scenario names): :func:`run_ensemble_study` of :func:`ensemble_study`."""
    return run_ensemble_study(ensemble_study(base, manifest, occupant), out, executor, progress, standalone, plots)


def run_ensemble_study(st, out, executor, progress=True, standalone=False, plots=True) -> dict:
    """Run a study with an ensemble (``st.ensemble``) through the sweep
    machinery (:func:`orchestrator.apps.executors.run_study`), summarise
    (:func:`summarise_study`) and, with ``plots``, draw the bands
    (:func:`plot_ensemble`; ``plots`` in the returned summary)."""
    from orchestrator.apps.executors import run_study

    s = run_study(st, Path(out), executor, progress=progress, plots=False, standalone=standalone)
    doc = summarise_study(st, out, s["table"])
    doc["plots"] = plot_ensemble(st, out, doc) if plots and doc["ok"] else []
    doc["wall_time_s"] = s["wall_time_s"]
    return doc
