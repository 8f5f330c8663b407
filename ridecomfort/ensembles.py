"""Parameter ensembles of the passenger: the manifest ``fit --ensemble N``
writes (``manifest.json`` beside ``member_000.toml`` ...) and the summary of
results over its members (median and 5/95 % band).

The members are samples of the identification's linearised posterior
(:func:`ridecomfort.identification.linearised_ensemble`): what the data leave
open, misfit-scaled, with a prior holding what the data do not see; not a
population of passengers.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["BAND", "ENSEMBLE_KIND", "MEMBER_COLUMN", "EnsembleError", "load_ensemble", "summarise"]

#: the ``kind`` a manifest states
ENSEMBLE_KIND = "ridecomfort occupant parameter ensemble"
#: the band reported [%]
BAND = (5.0, 95.0)
#: the column that names a case's member
MEMBER_COLUMN = "ensemble.member"


class EnsembleError(ValueError):
    """An ensemble manifest cannot be used as given; the message says what is wrong."""


def load_ensemble(path) -> tuple:
    """``(manifest, member_paths)`` from a ``manifest.json`` or the folder
    holding one; every member file must exist."""
    p = Path(path)
    if p.is_dir():
        p = p / "manifest.json"
    if not p.is_file():
        raise EnsembleError(f"ensemble {str(path)!r}: no manifest.json there; write one with 'fit --ensemble N'")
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
