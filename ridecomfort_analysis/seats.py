"""Seat presets against published seat figures.

Reads ``data/seat_resonance_published.csv`` (its ``#`` header gives where each
row was read and how far to trust it, and which bounds are our assumptions)
and compares a seat's floor-to-seat-surface transmissibility with it. The
transmissibility itself comes from the core
(:func:`ridecomfort_core.coupled.seat_response`) or from a run; this module
only reads the table and applies it. Frequencies in Hz.

* :func:`published_seat_figures` -- every row of the table.
* :func:`transmissibility_figures` -- resonance frequency and isolation onset
  of a transmissibility curve (the quantities the table names).
* :func:`against_published` -- a preset's figures next to the table's rows
  for its seat type, each with whether it is inside.
* :func:`resonance_frequency`, :func:`stiffness_for_resonance` -- where a
  seat with a passenger on it resonates, and the cushion or suspension
  spring that puts that resonance at a target: how the presets' springs are
  derived (``ridecomfort_core.seat.SEAT_PRESETS``, each ``source``).
"""

from __future__ import annotations

from functools import cache

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ridecomfort_core.coupled import Place, seat_response
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.seat import SeatModel, cushion_parameters, suspension_parameters

from .iso2631 import _table

__all__ = [
    "PUBLISHED_SEAT_CSV",
    "against_published",
    "published_seat_figures",
    "published_seat_header",
    "resonance_frequency",
    "stiffness_for_resonance",
    "transmissibility_figures",
]

#: the table of published seat figures (provenance in its header)
PUBLISHED_SEAT_CSV = "seat_resonance_published.csv"

_NUMBERS = ("value_hz", "lower_hz", "upper_hz")


def _number(text: str) -> float | None:
    text = (text or "").strip()
    return float(text) if text else None


@cache
def published_seat_figures() -> tuple:
    """Every row of ``data/seat_resonance_published.csv`` as a dict:
    ``seat_type``, ``quantity`` (``resonance_frequency`` or
    ``isolation_onset``), ``value_hz``, ``lower_hz``, ``upper_hz`` [Hz] (None
    when blank), ``statement``, ``source``, ``url``, ``trust`` and ``file``
    (the table's path in the package). The header lines:
    :func:`published_seat_header`."""
    _, rows = _table(PUBLISHED_SEAT_CSV)
    return tuple(
        {**r, **{k: _number(r[k]) for k in _NUMBERS}, "file": f"ridecomfort_analysis/data/{PUBLISHED_SEAT_CSV}"}
        for r in rows
    )


def published_seat_header() -> tuple:
    """The table's ``#`` header lines (provenance, trust, what is assumed)."""
    return _table(PUBLISHED_SEAT_CSV)[0]


def transmissibility_figures(f, transmissibility) -> dict:
    """The quantities of the published table for one curve.

    f : frequencies [Hz], increasing; transmissibility : ``T(f)`` (complex or
    magnitude) [-]. Returns ``resonance_frequency`` (where ``|T|`` is
    largest) and ``isolation_onset`` (the first frequency above it with
    ``|T| < 1``; None if ``|T|`` stays at or above 1 up to ``f[-1]``) [Hz],
    and ``peak`` (``|T|`` there) [-]."""
    f = np.asarray(f, dtype=float)
    mag = np.abs(np.asarray(transmissibility))
    i = int(np.argmax(mag))
    below = np.flatnonzero(mag[i:] < 1.0)
    return {
        "resonance_frequency": float(f[i]),
        "peak": float(mag[i]),
        "isolation_onset": float(f[i + below[0]]) if below.size else None,
    }


def against_published(seat_type: str, figures: dict) -> list:
    """The table's rows for ``seat_type`` (a preset name: ``cushion``,
    ``suspension``; none for ``rigid``), each with the preset's figure of
    that quantity (``model_hz``, from :func:`transmissibility_figures`) and
    ``inside``: True or False against the row's bounds, None when the row
    has no number (nothing published was found) or the figure is missing."""
    out = []
    for r in published_seat_figures():
        if r["seat_type"] != seat_type:
            continue
        got = figures.get(r["quantity"])
        if r["value_hz"] is None or got is None:
            inside = None
        else:
            inside = (r["lower_hz"] is None or got >= r["lower_hz"]) and (r["upper_hz"] is None or got <= r["upper_hz"])
        out.append({**r, "model_hz": got, "inside": inside})
    return out


def resonance_frequency(seat, occupant, backrest_angle: float = 24.0, f_max: float = 20.0) -> float:
    """Where the seat-pan surface moves most per unit floor motion [Hz].

    seat : SeatParameters; occupant : an
    :class:`~ridecomfort_core.occupant.OccupantModel` on separate supports
    (the passenger on the seat, its feet on the floor); backrest_angle [deg].
    The largest ``|T|`` of :func:`ridecomfort_core.coupled.seat_response` on
    a 0.05 Hz grid from 0.5 Hz to ``f_max``, refined between the grid
    points either side to 1e-6 Hz (bounded scalar search): the quantity
    ``resonance_frequency`` of :func:`transmissibility_figures`, without the
    grid's resolution."""
    place = Place(None, SeatModel(seat, backrest_angle=backrest_angle), occupant)

    def mag(f):
        return np.abs(seat_response(place, f)["transmissibility"])

    grid = np.arange(0.5, f_max + 1e-9, 0.05)
    i = int(np.argmax(mag(grid)))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    found = minimize_scalar(lambda f: -mag([f])[0], bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    return float(found.x)


#: the seat forms :func:`stiffness_for_resonance` tunes: spring -> SeatParameters
_FORMS = {"cushion": cushion_parameters, "suspension": suspension_parameters}
#: the springs it searches between [N/m]
_BRACKETS = {"cushion": (5e3, 5e5), "suspension": (1.0, 1e5)}


def stiffness_for_resonance(preset: str, occupant, target_hz: float, backrest_angle: float = 24.0) -> float:
    """The spring that puts a seat's resonance with ``occupant`` at ``target_hz``.

    preset : ``cushion`` (the vertical cushion stiffness, the preset's other
    stiffnesses and dampers following in its fixed ratios:
    :func:`~ridecomfort_core.seat.cushion_parameters`) or ``suspension``
    (the suspension spring, on the shipped cushion:
    :func:`~ridecomfort_core.seat.suspension_parameters`); occupant : an
    :class:`~ridecomfort_core.occupant.OccupantModel` on separate supports;
    target_hz [Hz]; backrest_angle [deg]. The resonance
    (:func:`resonance_frequency`) rises with the spring, so the root of
    ``resonance_frequency(spring) - target_hz`` is found by Brent's method
    (to 0.01 N/m). Returns the spring [N/m]; a target no spring in the
    search range reaches (with the suspension seat, a passenger whose legs
    hold the frame above it even with no spring) is refused with the range
    that is reachable."""
    if preset not in _FORMS:
        raise ParameterError(f"preset {preset!r}: a spring can be derived for one of {', '.join(_FORMS)}")
    form = _FORMS[preset]

    def miss(k):
        return resonance_frequency(form(k), occupant, backrest_angle) - target_hz

    lo, hi = _BRACKETS[preset]
    f_lo, f_hi = miss(lo) + target_hz, miss(hi) + target_hz
    if not f_lo <= target_hz <= f_hi:
        raise ParameterError(
            f"{preset} resonance target {target_hz:g} Hz: with this occupant a spring of {lo:g}-{hi:g} N/m gives "
            f"{f_lo:.3f}-{f_hi:.3f} Hz; give a target in that range"
        )
    return float(brentq(miss, lo, hi, xtol=0.01))
