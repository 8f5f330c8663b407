"""Identification targets: measured (or synthetic) STHT and apparent mass.

A target file is CSV with ``#`` comment lines first (provenance: keep them)
and a header row. Columns:

==========================  ======  =========================================
column                      unit    meaning
==========================  ======  =========================================
``frequency_hz``            Hz      strictly increasing, > 0
``stht_magnitude``          -       \\|z_head / z_seat\\|
``stht_phase_deg``          deg     phase of the STHT, lag negative
``apparent_mass_kg``        kg      \\|F_seat / a_seat\\|
``apparent_mass_phase_deg`` deg     phase of the apparent mass
==========================  ======  =========================================

Either response may be absent (both its columns left out), not both; a
magnitude without its phase (or the reverse) is an error. Phases must be in
degrees: a phase column whose values all lie within +/- 2 pi while not being
essentially zero is rejected as "looks like radians".

The shipped targets, by name (:data:`NAMED_TARGETS`; ``load_target`` and
``fit --target`` take a name or a path):

* ``br1998`` (the default), ``data/target_stht_am_br1998.csv``: STHT and
  apparent mass, SYNTHETIC (the responses of a published 4-DOF model, see its
  header);
* ``iso5982``, ``data/target_stht_iso5982.csv``: the ISO 5982:2001 Annex C
  mean STHT (a rational-function fit of the standard's idealised values, no
  backrest, 0.5-20 Hz), coefficients from a third-party transcription, trust
  medium; no apparent mass, so a fit against it uses the STHT terms only.

Every output that shows a fit names the target and says whether it is
synthetic. A ``Trust: <level>`` line in the header is carried as
:attr:`Target.trust`.

A target states the posture it was measured (or defined) in, on a header
line of its own::

    # Posture: backrest = none; feet = supported; hands = lap

(``backrest = none`` or ``backrest = <angle> deg``; ``feet = supported |
free``; ``hands = lap | free``: :func:`ridecomfort_core.occupant.parse_posture`),
carried as :attr:`Target.posture`. ``fit`` builds the model in exactly that
posture and refuses a target without one. A malformed posture line is a
:class:`TargetError`; a file without one loads (``posture`` None) so that it
can still be plotted or compared.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ridecomfort_core.errors import InputFileError, ParameterError
from ridecomfort_core.occupant import Posture, parse_posture
from ridecomfort_core.textfiles import parse_csv_text, read_text_file

__all__ = [
    "COLUMNS",
    "DEFAULT_TARGET",
    "NAMED_TARGETS",
    "RESPONSES",
    "Target",
    "TargetError",
    "TargetWarning",
    "load_target",
]

DATA_DIR = Path(__file__).parent / "data"
#: the shipped (synthetic) target
DEFAULT_TARGET = DATA_DIR / "target_stht_am_br1998.csv"
#: shipped targets by name (see the module docstring)
NAMED_TARGETS = {"br1998": DEFAULT_TARGET, "iso5982": DATA_DIR / "target_stht_iso5982.csv"}

#: response -> (magnitude column, phase column)
RESPONSES = {
    "stht": ("stht_magnitude", "stht_phase_deg"),
    "apparent_mass": ("apparent_mass_kg", "apparent_mass_phase_deg"),
}
COLUMNS = ("frequency_hz",) + tuple(c for pair in RESPONSES.values() for c in pair)
_UNITS = {
    "frequency_hz": "Hz",
    "stht_magnitude": "-",
    "stht_phase_deg": "deg",
    "apparent_mass_kg": "kg",
    "apparent_mass_phase_deg": "deg",
}

#: phases whose largest absolute value is at most this are "essentially zero"
#: and not judged for radians [deg]
_PHASE_TRIVIAL_DEG = 0.5


class TargetError(ParameterError):
    """A target file is malformed; the message names file, column and row."""


class TargetWarning(UserWarning):
    """A target loads but a value is implausible (the message says which)."""


#: the header line that states a target's posture (its text after the colon)
_POSTURE_LINE = re.compile(r"^\s*posture\s*:\s*(.*)$", re.IGNORECASE)

#: a seated person's apparent mass stays well below this [kg] (about 1.5 times the
#: static seat load at resonance); a larger value is taken for a unit mistake and warned about
MAX_APPARENT_MASS_KG = 500.0


@dataclass(frozen=True)
class Target:
    """A target response table.

    Attributes
    ----------
    frequency_hz : (p,) array [Hz]
    magnitude, phase_deg : dict response -> (p,) array, only for the
        responses present (``stht`` [-], ``apparent_mass`` [kg]; phases [deg])
    name : str
        File name (carried into every output that shows a fit).
    path : str
    provenance : str
        The file's ``#`` header lines.
    synthetic : bool
        True when the provenance says "synthetic" (the shipped default target).
    trust : str or None
        The header's ``Trust: <level>`` (``medium`` for ``iso5982``), if any.
    posture : Posture or None
        The header's ``Posture:`` line (None: the file states none, and
        ``fit`` refuses it).
    """

    frequency_hz: np.ndarray
    magnitude: dict
    phase_deg: dict
    name: str = "target"
    path: str = ""
    provenance: str = ""
    synthetic: bool = False
    trust: str | None = None
    posture: Posture | None = None

    @property
    def responses(self) -> tuple:
        return tuple(r for r in RESPONSES if r in self.magnitude)

    def complex(self, response: str) -> np.ndarray:
        return self.magnitude[response] * np.exp(1j * np.deg2rad(self.phase_deg[response]))

    @property
    def label(self) -> str:
        return f"{self.name} (SYNTHETIC)" if self.synthetic else self.name


def _fail(path, problems, shown=20):
    lines = problems[:shown] + ([f"... and {len(problems) - shown} more"] if len(problems) > shown else [])
    raise TargetError(f"target file {path} has {len(problems)} problem(s):\n  " + "\n  ".join(lines))


def load_target(path=None) -> Target:
    """Read and validate a target CSV: a path, a shipped name of
    :data:`NAMED_TARGETS` (``br1998``, ``iso5982``) or ``None`` (the shipped
    synthetic ``br1998``).

    Every problem found is reported at once in one :class:`TargetError`.
    """
    if path is None or (isinstance(path, str) and path in NAMED_TARGETS):
        path = NAMED_TARGETS["br1998" if path is None else path]
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"target file {path} does not exist; give a CSV file or a shipped target name: {', '.join(NAMED_TARGETS)}"
        )
    if path.is_dir():
        raise TargetError(f"target {path} is a directory, expected a CSV file with columns {', '.join(COLUMNS)}")
    try:
        table = parse_csv_text(read_text_file(path, "target file"), f"target file {path}")
    except InputFileError as exc:
        raise TargetError(f"{exc}; expected columns {', '.join(COLUMNS)}") from None
    comments = list(table.comments)
    names = list(table.columns)
    body = list(table.lines)
    problems = []
    posture = None
    stated = [c for c in comments if _POSTURE_LINE.match(c)]
    if len(stated) > 1:
        problems.append(f"{len(stated)} 'Posture:' header lines; give exactly one")
    elif stated:
        try:
            posture = parse_posture(_POSTURE_LINE.match(stated[0]).group(1), "header line 'Posture:'")
        except ParameterError as exc:
            problems.append(str(exc))
    unknown = [c for c in names if c not in COLUMNS]
    if unknown:
        problems.append(f"unknown column(s) {unknown}; valid columns: {', '.join(COLUMNS)}")
    if "frequency_hz" not in names:
        problems.append("missing column 'frequency_hz' [Hz]")
    present = []
    for resp, (mag, pha) in RESPONSES.items():
        has = (mag in names, pha in names)
        if all(has):
            present.append(resp)
        elif any(has):
            missing = pha if has[0] else mag
            problems.append(
                f"missing column {missing!r} [{_UNITS[missing]}]: {resp} needs both {mag!r} and {pha!r}"
                " (or neither, to leave that response out)"
            )
    if not present and not any(c in names for pair in RESPONSES.values() for c in pair):
        problems.append(
            "no response columns: give stht_magnitude + stht_phase_deg and/or "
            "apparent_mass_kg + apparent_mass_phase_deg"
        )
    if problems:
        _fail(path, problems)
    cols = {c: [] for c in names}
    for lineno, ln in body:
        row = table.cells(ln)
        if len(row) != len(names):
            problems.append(f"line {lineno}: {len(row)} value(s), expected {len(names)} ({', '.join(names)})")
            continue
        for c, s in zip(names, row):
            s = s.strip()
            try:
                v = float(s)
            except ValueError:
                problems.append(f"line {lineno}, column {c!r}: {s!r} is not a number [{_UNITS[c]}]")
                v = math.nan
                cols[c].append(v)
                continue
            if not math.isfinite(v):
                problems.append(f"line {lineno}, column {c!r}: {s!r} is not a finite number (NaN or inf)")
            cols[c].append(v)
    if problems:
        _fail(path, problems)
    arr = {c: np.array(v, dtype=float) for c, v in cols.items()}
    f = arr["frequency_hz"]
    if len(f) < 3:
        problems.append(f"only {len(f)} data row(s); at least 3 are needed (the goodness of fit divides by N - 2)")
    if np.any(f <= 0):
        i = int(np.argmax(f <= 0))
        problems.append(f"frequency_hz must be > 0 Hz; row {i + 1} has {f[i]:g}")
    d = np.diff(f)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0))
        problems.append(
            f"frequency_hz must be strictly increasing; row {i + 2} ({f[i + 1]:g} Hz) does not exceed "
            f"row {i + 1} ({f[i]:g} Hz)"
        )
    for resp in present:
        mag, pha = RESPONSES[resp]
        if np.any(arr[mag] < 0):
            i = int(np.argmax(arr[mag] < 0))
            problems.append(f"{mag} must be >= 0 [{_UNITS[mag]}]; row {i + 1} has {arr[mag][i]:g}")
        pmax = float(np.max(np.abs(arr[pha]))) if len(arr[pha]) else 0.0
        if _PHASE_TRIVIAL_DEG < pmax <= 2 * math.pi + 1e-9:
            problems.append(
                f"{pha} looks like radians (largest |phase| = {pmax:.4g}, within 2 pi); "
                "phases must be in degrees: multiply by 180/pi"
            )
        if pmax > 720:
            problems.append(
                f"{pha} reaches |phase| = {pmax:.4g} deg, more than two turns; expected degrees in about -360..360"
            )
    if problems:
        _fail(path, problems)
    notes = []
    if "apparent_mass" in present:
        top = float(np.max(arr["apparent_mass_kg"]))
        if top > MAX_APPARENT_MASS_KG:
            notes.append(
                f"target file {path}: apparent_mass_kg reaches {top:.4g} kg, more than the "
                f"{MAX_APPARENT_MASS_KG:g} kg plausible for a seated person (MAX_APPARENT_MASS_KG): "
                "is it in grams (divide by 1000) or in newtons per m/s2 of another body?"
            )
    for note in notes:
        warnings.warn(note, TargetWarning, stacklevel=2)
    text = " ".join(comments)
    return Target(
        frequency_hz=f,
        magnitude={r: arr[RESPONSES[r][0]] for r in present},
        phase_deg={r: arr[RESPONSES[r][1]] for r in present},
        name=path.name,
        path=str(path),
        provenance=text,
        synthetic="synthetic" in text.lower(),
        trust=(m.group(1).lower() if (m := re.search(r"\btrust\s*:\s*([A-Za-z-]+)", text, re.IGNORECASE)) else None),
        posture=posture,
    )
