"""Parameter ensembles of the passenger: the manifest ``fit --ensemble N``
writes (``manifest.json`` beside ``member_000.toml`` ...) and the summary of
results over its members (median and 5/95 % band).

The package ships one ensemble, ``identified`` (50 members about the shipped
``identified`` set, in ``data/ensembles/identified/``): a bare name of a
shipped ensemble is found there (:func:`resolve_ensemble`), anything else is
a manifest path or its folder.

The members are samples of the identification's linearised posterior
(:func:`ridecomfort_analysis.identification.linearised_ensemble`): what the data leave
open, misfit-scaled, with a prior holding what the data do not see; not a
population of passengers.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = [
    "BAND",
    "ENSEMBLES_DIR",
    "ENSEMBLE_KIND",
    "MEMBER_COLUMN",
    "EnsembleError",
    "load_ensemble",
    "resolve_ensemble",
    "shipped_ensembles",
    "summarise",
]

#: the ``kind`` a manifest states
ENSEMBLE_KIND = "ridecomfort occupant parameter ensemble"
#: the band reported [%]
BAND = (5.0, 95.0)
#: the column that names a case's member
MEMBER_COLUMN = "ensemble.member"
#: the shipped ensembles, one folder (``manifest.json`` and its members) per name
ENSEMBLES_DIR = Path(__file__).parent / "data" / "ensembles"


class EnsembleError(ValueError):
    """An ensemble manifest cannot be used as given; the message says what is wrong."""


def shipped_ensembles() -> list:
    """Sorted names of the ensembles shipped with the package."""
    return sorted(p.parent.name for p in ENSEMBLES_DIR.glob("*/manifest.json") if p.is_file())


def resolve_ensemble(name_or_path, relative_to=None) -> Path:
    """The ``manifest.json`` a user means: a shipped ensemble by its bare name
    (``identified``), else a manifest or the folder holding one (a relative
    path tried against the folder ``relative_to`` first, then the working
    folder). Raises :class:`EnsembleError` naming what was looked for and the
    shipped names."""
    s = str(name_or_path).strip()
    bare = s and "/" not in s and "\\" not in s and not s.endswith(".json")
    if bare and (ENSEMBLES_DIR / s / "manifest.json").is_file():
        return ENSEMBLES_DIR / s / "manifest.json"
    p = Path(s)
    candidates = [Path(relative_to) / p] if relative_to is not None and s and not p.is_absolute() else []
    candidates += [p] if s else []
    for c in candidates:
        m = c / "manifest.json" if c.is_dir() else c
        if m.is_file():
            return m
    where = " (relative to its file or the working folder)" if relative_to is not None else ""
    raise EnsembleError(
        f"ensemble {s!r}: no manifest.json there{where}; name a shipped ensemble "
        f"({', '.join(shipped_ensembles()) or 'none'}) or write one with 'fit --ensemble N'"
    )


def load_ensemble(name_or_path, relative_to=None) -> tuple:
    """``(manifest, member_paths)`` of a shipped ensemble by name, a
    ``manifest.json`` or the folder holding one (:func:`resolve_ensemble`);
    every member file must exist."""
    p = resolve_ensemble(name_or_path, relative_to)
    try:
        man = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise EnsembleError(f"ensemble manifest {p}: not readable JSON ({exc})") from None
    if not isinstance(man, dict) or man.get("kind") != ENSEMBLE_KIND or not isinstance(man.get("members"), list):
        raise EnsembleError(f"ensemble manifest {p}: not a {ENSEMBLE_KIND!r} manifest (written by 'fit --ensemble N')")
    members = [p.parent / m for m in man["members"]]
    missing = [str(m) for m in members if not m.is_file()]
    if missing:
        raise EnsembleError(f"ensemble manifest {p}: member file(s) missing: {', '.join(missing[:5])}")
    if len(members) < 2:
        raise EnsembleError(f"ensemble manifest {p}: {len(members)} member(s); a band needs at least 2")
    return man, [m.resolve() for m in members]


def finite_number(s):
    """``s`` as a finite float, else None."""
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) else None


def summarise(columns, rows, group_by=()) -> list:
    """Median and 5/95 % band of every numeric column over the rows of each
    group (rows equal in ``group_by``): a list of ``{"group": {...},
    "members": n, "metrics": {column: {"median", "p5", "p95"}}}``."""
    skip = {"case_id", "status", "error", *group_by}
    groups = {}
    for r in rows:
        if r.get("status") not in ("ok", None):
            continue
        groups.setdefault(tuple(r.get(g) for g in group_by), []).append(r)
    out = []
    for key, members in groups.items():
        metrics = {}
        for c in columns:
            if c in skip or c.endswith(".parameter_set"):
                continue
            vals = [v for v in (finite_number(m.get(c)) for m in members) if v is not None]
            if len(vals) == len(members) and len(vals) >= 2:
                p5, med, p95 = np.percentile(vals, [BAND[0], 50.0, BAND[1]])
                metrics[c] = {"median": float(med), "p5": float(p5), "p95": float(p95)}
        out.append({"group": dict(zip(group_by, key)), "members": len(members), "metrics": metrics})
    return out
