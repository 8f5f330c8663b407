"""Parameter ensembles for an occupant: the sets ``fit --ensemble N`` writes
(``manifest.json`` beside ``member_000.toml`` ...), run as a study.

:func:`load_ensemble` reads and checks a manifest; :func:`ensemble_study`
crosses a scenario (or a study's cases) with the members, each member handed
to the occupant FMU as its ``parameter_set``; :func:`summarise` gives every
numeric result column (every ISO 2631-1 metric, SEAT, exposure times) as the
median and the 5/95 % band over the members; :func:`run_ensemble` runs it
through the sweep machinery (:func:`orchestrator.executors.run_study`) and
writes ``ensemble_summary.json`` and ``ensemble_summary.csv``.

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

from ridecomfort.atomic import atomic_write_text
from ridecomfort.ensembles import (
    BAND,
    ENSEMBLE_KIND,
    MEMBER_COLUMN,
    EnsembleError,
    load_ensemble,
    resolve_ensemble,
    summarise,
)
from ridecomfort.ensembles import finite_number as _number

__all__ = [
    "BAND",
    "ENSEMBLE_KIND",
    "EnsembleError",
    "ensemble_study",
    "exposure_times",
    "load_ensemble",
    "run_ensemble",
    "summarise",
]


def ensemble_study(base, manifest=None, occupant=None, title: str | None = None):
    """A :class:`orchestrator.study.Study` running the scenario ``base`` (a
    path) once per member of the ensemble ``manifest`` (a shipped ensemble's
    name, a manifest.json or its folder), as a study file's
    ``[study.ensemble]`` does; ``manifest=None``: the ensemble the scenario
    names itself (``fmus.<occupant>.ensemble``)."""
    from orchestrator.study import parse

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
    from ridecomfort.iso2631 import DIRECTIVE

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
    from orchestrator.executors import load_records
    from orchestrator.study import read_table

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


def run_ensemble(base, manifest, out, executor, occupant=None, progress=True, standalone=False) -> dict:
    """Run the scenario ``base`` (a path) once per member of ``manifest`` (for
    its ``occupant``, default the scenario's one; ``None``: the ensemble the
    scenario names) and summarise (:func:`summarise_study`)."""
    from orchestrator.executors import run_study

    st = ensemble_study(base, manifest, occupant)
    s = run_study(st, Path(out), executor, progress=progress, plots=False, standalone=standalone)
    return summarise_study(st, out, s["table"])
