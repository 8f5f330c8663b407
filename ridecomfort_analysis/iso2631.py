"""ISO 2631-1:1997 evaluation of acceleration records.

Frequency weighting, clause 6 metrics, vibration total value, Annex B health
guidance caution zones, Annex C comfort reactions, Directive 2002/44/EC daily
exposure values, one-third-octave spectra and the old ISO 2631 (1978/1985)
"fatigue-decreased proficiency" curves. The weightings themselves are in the
core (:mod:`ridecomfort_core.iso2631`); this layer applies them to records
(with scipy's compiled ``sosfilt`` kernel, loaded on first use without
the rest of ``scipy.signal``, so that a command that only reads the tables,
as ``validate`` does, pays for none of it and a run only for the kernel) and
reads the reference tables copied, with their provenance headers, into
``ridecomfort_analysis/data/``.

Entry points (all SI: acceleration [m/s2], time [s], frequency [Hz]):

* :func:`evaluate` -- one acceleration signal, one axis.
* :func:`evaluate_axes` -- several axes at one location, combined.
* :func:`evaluate_record` -- a simulated or measured record with named
  signals (``"head.z"``, ``"seat.x"`` ...) and a time vector; what the
  orchestrator's ``run`` summaries call.

Every result is a JSON-serialisable dict (floats, strings, lists, ``None``).

Clause and equation references are to ISO 2631-1:1997 as commonly cited;
equation numbers other than (B.1) and (B.2) have not been checked against the
standard's text. Data that are not verified (Annex C ranges, the 1985 curves,
the rotational k factors) are marked so in the CSV headers and in the results.
"""

from __future__ import annotations

import csv
import math
import re
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from ridecomfort_core import iso2631 as core
from ridecomfort_core import iso2631_meter as meter
from ridecomfort_core.errors import ParameterError

__all__ = [
    "EDITION",
    "STANDARD_GRAVITY",
    "RecordError",
    "allowed_exposure_hours",
    "axis_factor_table",
    "comfort_reactions",
    "comfort_table",
    "default_location",
    "directive_2002_44",
    "evaluate",
    "evaluate_axes",
    "evaluate_record",
    "fdp_comparison",
    "fdp_curves",
    "fdp_limit",
    "frequency_weighted",
    "health_guidance",
    "k_factor",
    "location_name",
    "one_third_octave_spectrum",
    "running_rms",
    "sampling_rate_from_time",
    "seat_value",
    "signal_location",
    "vdv",
    "weighting_for",
]

EDITION = core.EDITION
#: standard acceleration of gravity [m/s2] (3rd CGPM 1901, ISO 80000-3)
STANDARD_GRAVITY = 9.80665
DATA_DIR = Path(__file__).parent / "data"

#: clause 6.3 thresholds above which the basic r.m.s. method may underestimate
CREST_FACTOR_LIMIT = 9.0
MTVV_RATIO_LIMIT = 1.5

#: the running r.m.s. window of clause 6.3.1 [s] (tau of Eq. 2): the shortest record the MTVV can be read from
RUNNING_RMS_WINDOW = 1.0
VDV_RATIO_LIMIT = 1.75

#: Annex B anchors: Eq. (B.1) zone 0.45-0.90 m/s2 at 8 h; VDV zone
#: 8.5-17 m/s1.75 (Eq. (B.2)); see iso2631_1_annexB_health_zones.csv (one home:
#: ridecomfort_core.iso2631_meter, which the evaluator FMU carries)
B1_ANCHOR = meter.B1_ANCHOR
VDV_ZONE = meter.VDV_ZONE
#: estimated VDV of a signal of r.m.s. a_w over T: eVDV = 1.4 a_w T^(1/4);
#: used to draw the Eq. (B.2) zone in r.m.s. terms (reproduces the CSV)
EVDV_FACTOR = 1.4
#: Figure B.1 covers 10 min to 24 h
ANNEX_B_RANGE_H = (10.0 / 60.0, 24.0)
#: Directive 2002/44/EC Art. 3: A(8) action/limit [m/s2], VDV action/limit [m/s1.75]
DIRECTIVE = meter.DIRECTIVE

#: a body segment's own acceleration evaluated by the source study's method
BODY_SEGMENT = "body segment"
#: a signal whose place of measurement is neither given nor recognised from its name
UNKNOWN_PLACE = "unknown place"

_LOCATIONS = {
    "seat": "seat surface",
    "seat surface": "seat surface",
    "seat-pan": "seat surface",
    "seat_pan": "seat surface",
    "seat-back": "seat-back",
    "seatback": "seat-back",
    "backrest": "seat-back",
    "back": "seat-back",
    "feet": "feet",
    "floor": "feet",
    "segment": BODY_SEGMENT,
    "body segment": BODY_SEGMENT,
    "body-segment": BODY_SEGMENT,
    "unknown": UNKNOWN_PLACE,
    "unknown place": UNKNOWN_PLACE,
}
#: what each location is, in the words every output uses
MEASURED_AT = {
    "seat surface": "seat surface (ISO 2631-1 measuring point)",
    "seat-back": "backrest (ISO 2631-1 seat-back measuring point)",
    "feet": "floor under the feet (ISO 2631-1 measuring point)",
    BODY_SEGMENT: "body segment (the source study's method: seat-surface weightings and comfort factors "
    "applied to a segment's own acceleration; not an ISO 2631-1 measuring point)",
    UNKNOWN_PLACE: "unknown place (neither given nor recognised from the signal's name): seat-surface weightings "
    "and comfort factors, no health verdict",
}
#: why a location has no health or Directive verdict
NO_HEALTH_NOTE = {
    "seat-back": "ISO 2631-1 gives health guidance (Annex B, 7.2.3 k factors) for the seat surface only; none at "
    "the backrest, so no health zone and no Directive 2002/44/EC exposure here",
    "feet": "ISO 2631-1 gives health guidance (Annex B, 7.2.3 k factors) for the seat surface only; none at the "
    "feet, so no health zone and no Directive 2002/44/EC exposure here",
    BODY_SEGMENT: "a body segment is not a measuring point of ISO 2631-1: its health guidance (Annex B) and the "
    "Directive 2002/44/EC exposure are defined for the seat surface; applied to a segment, Wk would count the "
    "body's own resonance twice (the head's a_w is about 1.8 x the seat's at 5 Hz), so no health verdict here",
    UNKNOWN_PLACE: "the place of measurement is not known (not given, and the name is not a seat, backrest, floor or "
    "body segment): ISO 2631-1 health guidance (Annex B) and the Directive 2002/44/EC exposure hold for the seat "
    "surface only, so no health verdict; say --location seat (location='seat') if it was measured there",
}
AXES = ("x", "y", "z", "rx", "ry", "rz")


class RecordError(ValueError):
    """An acceleration record cannot be evaluated as given (NaN, too short,
    non-uniform time ...). The message names what is wrong and what would be
    right."""


# --- reference tables -----------------------------------------------------------


@cache
def _above(value: float, limit: float) -> str:
    """``value`` (greater than ``limit``) with two decimals, or as many more
    as it takes to print above the limit (1.5003 against 1.5 is "1.5003",
    not "1.50")."""
    for digits in range(2, 10):
        text = f"{value:.{digits}f}"
        if float(text) > limit:
            return text
    return repr(value)


def _table(name: str):
    path = DATA_DIR / name
    with open(path, newline="") as fh:
        lines = fh.read().splitlines()
    header = [ln[1:].strip() for ln in lines if ln.startswith("#")]
    rows = list(csv.DictReader([ln for ln in lines if ln and not ln.startswith("#")]))
    return tuple(header), tuple(rows)


@cache
def _axis_factors():
    return meter.factor_table(_table("iso2631_1_axis_factors.csv")[1])


def axis_factor_table() -> dict:
    """``{(purpose, location, axis): (weighting, k)}``: the ISO 2631-1 health
    (7.2.3) and comfort (8.2) factors of ``data/iso2631_1_axis_factors.csv``."""
    return dict(_axis_factors())


def _location(location) -> str:
    key = str(location).strip().lower()
    if key not in _LOCATIONS:
        raise ParameterError(f"unknown location {location!r}; valid: seat, seat-back, feet, segment, unknown")
    return _LOCATIONS[key]


def location_name(location) -> str:
    """The canonical name of a location (``"seat"`` -> ``"seat surface"``,
    ``"segment"`` -> ``"body segment"`` ...); :class:`ParameterError` for an
    unknown one."""
    return _location(location)


def _criteria_location(location) -> str:
    """Where the weighting and comfort factors come from: a body segment
    takes the seat surface's (the source study's method), and so does a
    signal of unknown place (for comfort only)."""
    loc = _location(location)
    return "seat surface" if loc in (BODY_SEGMENT, UNKNOWN_PLACE) else loc


def _axis(axis) -> str:
    a = str(axis).strip().lower()
    if a not in AXES:
        raise ParameterError(f"unknown axis {axis!r}; valid: {', '.join(AXES)}")
    return a


def weighting_for(axis="z", location="seat") -> str:
    """The weighting ISO 2631-1 prescribes for comfort (8.2, Table 1) at
    ``axis`` and ``location`` (seat-surface health weightings are the same;
    a body segment takes the seat surface's, the source study's method)."""
    a, loc = _axis(axis), _criteria_location(location)
    try:
        return _axis_factors()[("comfort", loc, a)][0]
    except KeyError:
        raise ParameterError(
            f"ISO 2631-1 prescribes no weighting for axis {a!r} at the {loc}; give the weighting explicitly"
        ) from None


def k_factor(purpose: str, axis="z", location="seat"):
    """Multiplying factor k (7.2.3 health, 8.2 comfort) or ``None`` where the
    standard gives none (health at the feet, the backrest or a body segment;
    a body segment's comfort factors are the seat surface's, the source
    study's method)."""
    if purpose not in ("health", "comfort"):
        raise ParameterError(f"purpose must be 'health' or 'comfort', got {purpose!r}")
    if purpose == "health" and _location(location) in (BODY_SEGMENT, UNKNOWN_PLACE):
        return None
    entry = _axis_factors().get((purpose, _criteria_location(location), _axis(axis)))
    return None if entry is None else entry[1]


@cache
def _comfort_table():
    _, rows = _table("iso2631_1_annexC_comfort.csv")
    return tuple(
        (float(r["a_v_lower_m_s2"]), float(r["a_v_upper_m_s2"]) if r["a_v_upper_m_s2"] else math.inf, r["reaction"])
        for r in rows
    )


@cache
def _fdp_table():
    header, rows = _table("iso2631_1985_fdp_boundary_vertical.csv")
    cols = [c for c in rows[0] if c != "f_Hz"]
    hours = []
    for c in cols:
        m = re.fullmatch(r"([0-9.]+)(h|min)", c)
        if m is None:
            raise ValueError(
                f"iso2631_1985_fdp_boundary_vertical.csv: column {c!r} is not a duration such as 8h or 25min"
            )
        hours.append(float(m.group(1)) / (60.0 if m.group(2) == "min" else 1.0))
    f = np.array([float(r["f_Hz"]) for r in rows])
    levels = np.array([[float(r[c]) for c in cols] for r in rows])
    return f, np.array(hours), levels, tuple(cols), " ".join(header)


def comfort_table() -> tuple:
    """Annex C comfort reactions: ``((lower, upper, reaction), ...)`` [m/s2]
    (the ranges overlap as in the standard; ``upper`` is inf for the last)."""
    return _comfort_table()


def fdp_curves() -> dict:
    """The old ISO 2631 (1978/1985) vertical 'fatigue-decreased proficiency'
    boundaries: ``{"frequency_hz": (n,), "levels": {label: (n,)}, "hours":
    {label: h}, "label": how to label them}`` [Hz, m/s2]."""
    f, hours, levels, cols, _ = _fdp_table()
    return {
        "frequency_hz": f,
        "levels": {c: levels[:, j] for j, c in enumerate(cols)},
        "hours": {c: float(hours[j]) for j, c in enumerate(cols)},
        "label": FDP_LABEL,
    }


def _interp_loglog(x, xp, yp):
    """Log-log interpolation; NaN outside ``xp``."""
    x = np.asarray(x, dtype=float)
    y = np.exp(np.interp(np.log(x), np.log(xp), np.log(yp)))
    return np.where((x < xp[0] * (1 - 1e-9)) | (x > xp[-1] * (1 + 1e-9)), np.nan, y)


def fdp_limit(f, label: str = "8h", boundary: str = "fdp") -> np.ndarray:
    """The old boundary of duration ``label`` at frequencies ``f`` [Hz]
    (log-log between the tabulated ones; NaN outside 1-80 Hz) [m/s2]."""
    c = fdp_curves()
    if label not in c["levels"]:
        raise ParameterError(f"unknown duration {label!r}; valid: {', '.join(c['levels'])}")
    return _boundary_scale(boundary) * _interp_loglog(f, c["frequency_hz"], c["levels"][label])


def _boundary_scale(boundary: str) -> float:
    if boundary not in _FDP_BOUNDARIES:
        raise ParameterError(f"unknown boundary {boundary!r}; valid: {', '.join(_FDP_BOUNDARIES)}")
    return _FDP_BOUNDARIES[boundary]


def allowed_exposure_hours(f, a, boundary: str = "fdp") -> np.ndarray:
    """Exposure time [h] the old boundaries allow for an r.m.s. acceleration
    ``a`` [m/s2] at frequency ``f`` [Hz]: the duration whose curve equals
    ``a``, log(level)-log(time) interpolated between the two neighbouring
    curves (24 h ... 1 min). ``inf`` below the 24 h curve, ``0`` above the
    1 min curve, NaN outside 1-80 Hz. ``boundary`` scales the curves:
    ``"fdp"`` (1), ``"exposure_limit"`` (2 x FDP) or ``"reduced_comfort"``
    (FDP / 3.15). The one home of this interpolation
    (:func:`fdp_comparison` and the ride study use it)."""
    f_tab, hours, levels, _, _ = _fdp_table()
    levels = levels * _boundary_scale(boundary)
    order = np.argsort(hours)  # shortest first: levels decrease as time grows
    hours, levels = hours[order], levels[:, order]
    a = np.atleast_1d(np.asarray(a, dtype=float))
    f = np.broadcast_to(np.atleast_1d(np.asarray(f, dtype=float)), a.shape)
    L = np.array([_interp_loglog(f, f_tab, levels[:, k]) for k in range(len(hours))])  # (nT, n)
    out = np.full(a.shape, np.nan)
    for n in range(a.size):
        col = L[:, n]
        if not np.all(np.isfinite(col)) or not math.isfinite(a[n]):
            continue
        if a[n] < col[-1]:
            out[n] = np.inf
        elif a[n] > col[0]:
            out[n] = 0.0
        else:
            out[n] = float(np.exp(np.interp(np.log(a[n]), np.log(col[::-1]), np.log(hours[::-1]))))
    return out


#: how the old curves are labelled wherever they are shown (the CSV header asks for it)
FDP_LABEL = (
    "ISO 2631:1978/1985 'fatigue-decreased proficiency' boundary, vertical (withdrawn standard; "
    "NOT verified against its text: computed from the widely reproduced rule)"
)
_FDP_BOUNDARIES = {"fdp": 1.0, "exposure_limit": 2.0, "reduced_comfort": 1.0 / 3.15}


# --- signal processing ---------------------------------------------------------------


@lru_cache(maxsize=64)
def _sos(weighting: str, fs: float, method: str):
    return core.design_sos(weighting, fs, method)


@lru_cache(maxsize=64)
def _digital_error(weighting: str, fs: float, method: str):
    return core.digital_error(weighting, fs, method)


def _as_signal(x, name="acceleration") -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise RecordError(f"{name} must be one-dimensional, got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise RecordError(f"{name} has {int(bad.sum())} non-finite value(s) (NaN or inf), first at sample {i}")
    return a


def _check_fs(fs) -> float:
    try:
        fs = float(fs)
    except (TypeError, ValueError):
        raise RecordError(f"sampling rate must be a number in Hz, got {fs!r}") from None
    if not (math.isfinite(fs) and fs > 0):
        raise RecordError(f"sampling rate must be a positive number in Hz, got {fs!r}")
    return fs


@cache
def _sosfilt_kernel():
    """scipy's compiled cascade of second-order sections
    (``scipy.signal._sosfilt._sosfilt(sos, x, zi)``, which filters ``x`` in
    place), loaded from its file without running ``scipy/signal/__init__.py``:
    that import costs about 0.7 s (it imports scipy.stats, scipy.interpolate
    and rewrites hundreds of docstrings), a run's whole ISO 2631-1 evaluation
    far less. ``None`` where the module is not where scipy keeps it (another
    scipy layout): :func:`_sosfilt` then calls ``scipy.signal.sosfilt``."""
    import sys

    name = "scipy.signal._sosfilt"
    mod = sys.modules.get(name)
    if mod is None:
        import importlib.machinery
        import importlib.util

        try:
            import scipy

            folder = Path(scipy.__file__).parent / "signal"
            files = [folder / f"_sosfilt{s}" for s in importlib.machinery.EXTENSION_SUFFIXES]
            found = next((f for f in files if f.is_file()), None)
            if found is None:
                return None
            loader = importlib.machinery.ExtensionFileLoader(name, str(found))
            mod = importlib.util.module_from_spec(importlib.util.spec_from_file_location(name, found, loader=loader))
            loader.exec_module(mod)
        except (ImportError, OSError):
            return None
        # scipy.signal, imported later, finds its submodule here rather than loading the file twice
        sys.modules.setdefault(name, mod)
    return getattr(mod, "_sosfilt", None)


def _sosfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfilt(sos, x)`` from rest for a 1-D float record and
    normalised float sections (``a0 = 1``, as the weighting designs are):
    the same kernel on the same copy, so the same numbers bit for bit
    (``tests/test_job_speed.py``), without importing ``scipy.signal``
    (:func:`_sosfilt_kernel`); anything else through ``scipy.signal.sosfilt``."""
    kernel = _sosfilt_kernel()
    sos = np.asarray(sos)
    x = np.asarray(x)
    if (
        kernel is None
        or x.ndim != 1
        or x.dtype != np.float64
        or sos.dtype != np.float64
        or sos.ndim != 2
        or sos.shape[1] != 6
        or not np.all(sos[:, 3] == 1.0)
    ):
        from scipy.signal import sosfilt

        return sosfilt(sos, x)
    y = np.array(x[None, :], dtype=np.float64, order="C")  # a copy: the kernel filters in place
    kernel(np.ascontiguousarray(sos), y, np.zeros((1, sos.shape[0], 2)))
    return y[0]


def frequency_weighted(acceleration, fs: float, weighting: str = "Wk", method: str = "matched") -> np.ndarray:
    """Frequency-weighted acceleration a_w(t) [m/s2] (clause 6, Annex A),
    filter starting at rest.

    acceleration : 1-D array [m/s2]; fs : sampling rate [Hz].
    """
    a = _as_signal(acceleration)
    fs = _check_fs(fs)
    sos = _sos(core.get_weighting(weighting).name, fs, method)
    return _sosfilt(sos, a)


def running_rms(aw, fs: float, tau: float = RUNNING_RMS_WINDOW, method: str = "linear") -> np.ndarray:
    """Running r.m.s. of a weighted signal [m/s2] (clause 6.3.1).

    ``method="linear"``: Eq. (2), the r.m.s. over the last ``tau`` [s]; one
    value per complete window (the first at ``t = tau``).
    ``method="exponential"``: Eq. (3), exponential averaging with time
    constant ``tau``, discretised exactly for a sample-and-hold input
    (``alpha = exp(-1/(fs tau))``); one value per sample, starting at rest.
    """
    a = np.asarray(aw, dtype=float)
    fs = _check_fs(fs)
    if method == "linear":
        n = int(round(tau * fs))
        if n < 1 or n > a.size:
            raise RecordError(
                f"record of {a.size / fs:g} s is shorter than the {tau:g} s running r.m.s. window (clause 6.3.1)"
            )
        c = np.concatenate([[0.0], np.cumsum(a * a)])
        ms = (c[n:] - c[:-n]) / n
        return np.sqrt(np.maximum(ms, 0.0))
    if method == "exponential":
        alpha = math.exp(-1.0 / (fs * tau))
        # y[k] = (1 - alpha) x[k] + alpha y[k-1] as one first-order section: the products and sums
        # scipy.signal.lfilter([1 - alpha], [1, -alpha], x) forms (tests/test_job_speed.py)
        ms = _sosfilt(np.array([[1.0 - alpha, 0.0, 0.0, 1.0, -alpha, 0.0]]), a * a)
        return np.sqrt(np.maximum(ms, 0.0))
    raise ParameterError(f"running r.m.s. method must be 'linear' or 'exponential', got {method!r}")


def vdv(aw, fs: float) -> float:
    """Fourth-power vibration dose value [m/s1.75], Eq. (5) (clause 6.3.2)."""
    a = np.asarray(aw, dtype=float)
    a2 = a * a
    return float((np.dot(a2, a2) / _check_fs(fs)) ** 0.25)


def seat_value(
    seat, floor, fs: float, weighting: str = "Wk", measure: str = "rms", discard_s: float = 0.0, method: str = "matched"
) -> float:
    """SEAT, the seat effective amplitude transmissibility [%] (ISO 10326-1,
    as commonly defined after Griffin): 100 times the frequency-weighted
    r.m.s. (``measure="rms"``) or VDV (``measure="vdv"``) of the seat-surface
    acceleration over that of the floor (the seat's mount), both weighted
    with ``weighting`` (``Wk`` for vertical).

    seat, floor : 1-D arrays of the same length, sampled together [m/s2];
    fs : sampling rate [Hz]; discard_s : initial part left out of both,
    after filtering (the weighting filter starts at rest) [s].
    100 % means the seat transmits the floor's weighted vibration unchanged
    (a rigid seat); below 100 % it isolates."""
    a, b = _as_signal(seat, "seat acceleration"), _as_signal(floor, "floor acceleration")
    if a.shape != b.shape:
        raise RecordError(f"seat and floor records must have the same length, got {a.size} and {b.size} samples")
    fs = _check_fs(fs)
    if measure not in ("rms", "vdv"):
        raise ParameterError(f"SEAT measure must be 'rms' or 'vdv', got {measure!r}")
    n0 = int(round(float(discard_s) * fs))
    if not 0 <= n0 < a.size:
        raise RecordError(f"discard_s = {discard_s!r} s leaves nothing of a {a.size / fs:g} s record")
    aw = frequency_weighted(a, fs, weighting, method)[n0:]
    bw = frequency_weighted(b, fs, weighting, method)[n0:]
    if measure == "rms":
        num, den = float(np.sqrt(np.mean(aw * aw))), float(np.sqrt(np.mean(bw * bw)))
    else:
        num, den = vdv(aw, fs), vdv(bw, fs)
    if not den > 0:
        raise RecordError("the floor record has no weighted vibration: SEAT is undefined")
    return 100.0 * num / den


@lru_cache(maxsize=8)
def _third_octave_bands(f_low: float, f_high: float) -> tuple:
    """``(bands, {"center_hz", "nominal_hz", "lower_hz", "upper_hz": tuple})``
    of :func:`ridecomfort_core.iso2631.one_third_octave_bands`, made once per
    range (every signal of every case asks for the same bands; read only)."""
    bands = core.one_third_octave_bands(f_low, f_high)
    for arr in (bands.center_hz, bands.lower_hz, bands.upper_hz, bands.nominal_hz):
        arr.setflags(write=False)
    keys = ("center_hz", "nominal_hz", "lower_hz", "upper_hz")
    return bands, {k: tuple(getattr(bands, k).tolist()) for k in keys}


@lru_cache(maxsize=32)
def _band_weights(weighting: str, center_hz: tuple) -> tuple:
    """``|W(f)|`` of ``weighting`` at the band centres [Hz], as floats (the
    same bands for every signal of every case)."""
    return tuple(float(g) for g in core.magnitude(weighting, list(center_hz)))


def one_third_octave_spectrum(acceleration, fs: float, f_low: float = 0.5, f_high: float = 80.0) -> dict:
    """One-third-octave band r.m.s. values [m/s2] of a record.

    Ideal (brick-wall) base-10 bands from the periodogram of the whole record
    (one FFT, no window): the band mean squares add up to the signal's mean
    square (Parseval) exactly, which IEC 61260 filters only approximate. A
    band whose upper edge lies above 0.45 ``fs`` is reported as ``None``.

    Returns ``{"center_hz", "nominal_hz", "lower_hz", "upper_hz", "rms",
    "method"}`` (lists).
    """
    a = _as_signal(acceleration)
    fs = _check_fs(fs)
    bands, lists = _third_octave_bands(f_low, f_high)
    n = a.size
    # numpy's pocketfft: scipy.fft's numbers bit for bit (tests/test_job_speed.py), without scipy.fft's import
    X = np.fft.rfft(a - a.mean())
    p = X.real**2 + X.imag**2
    p *= 2.0 / (n * n)
    p[0] *= 0.5
    if n % 2 == 0:
        p[-1] *= 0.5
    cum = np.concatenate([[0.0], np.cumsum(p)])
    df = fs / n
    # bin k belongs to a band if lower <= k df < upper
    lo = np.ceil(bands.lower_hz / df - 1e-9).astype(int)
    hi = np.ceil(bands.upper_hz / df - 1e-9).astype(int)
    lo = np.clip(lo, 0, p.size)
    hi = np.clip(hi, 0, p.size)
    ms = cum[hi] - cum[lo]
    rms = [float(math.sqrt(max(v, 0.0))) if up <= 0.45 * fs else None for v, up in zip(ms, bands.upper_hz)]
    return {
        **{k: list(v) for k, v in lists.items()},
        "rms": rms,
        "method": "ideal base-10 one-third-octave bands from the whole-record periodogram (Parseval-exact)",
        "resolution_hz": df,
    }


def _fmt_hours(h: float) -> str:
    if h >= 1.0:
        return f"{h:.3g} h"
    return f"{60.0 * h:.3g} min"


def fdp_comparison(spectrum: dict, boundary: str = "fdp") -> dict:
    """Allowed exposure time per band from the old ISO 2631 (1978/1985)
    vertical curves (labelled :data:`FDP_LABEL`).

    For each band of ``spectrum`` (from :func:`one_third_octave_spectrum` of
    the *unweighted* vertical acceleration) whose nominal frequency is
    tabulated (1-80 Hz), the exposure time T at which the curve equals the
    band r.m.s. is interpolated linearly in log(level)-log(time) between the
    two neighbouring curves (24 h, 16 h, 8 h, 4 h, 2.5 h, 1 h, 25 min,
    16 min, 1 min). Below the 24 h curve the answer is "> 24 h", above the
    1 min curve "< 1 min". ``boundary`` scales the curves: ``"fdp"`` (1),
    ``"exposure_limit"`` (2 x FDP) or ``"reduced_comfort"`` (FDP / 3.15).
    """
    _boundary_scale(boundary)  # an unknown boundary is refused before any work
    f_tab, hours, _, cols, source = _fdp_table()
    order = np.argsort(hours)[::-1]  # 24 h first
    hours = hours[order]
    nominal, values, allowed, text = [], [], [], []
    bands = []  # (nominal, rms, tabulated frequency) of every band on the table
    # every band against every tabulated frequency at once: np.isclose(f_tab, fn, rtol=1e-6) per band
    on_table = np.isclose(f_tab[None, :], np.asarray(spectrum["nominal_hz"], dtype=float)[:, None], rtol=1e-6)
    for fn, rms, hits in zip(spectrum["nominal_hz"], spectrum["rms"], on_table):
        if hits.any():
            bands.append((fn, rms, f_tab[int(np.argmax(hits))]))
    measured = [(f, rms) for _, rms, f in bands if rms is not None and rms > 0]
    # one call for every band (the interpolation is elementwise: the same numbers as band by band)
    times = iter(
        allowed_exposure_hours([f for f, _ in measured], [a for _, a in measured], boundary) if measured else ()
    )
    for fn, rms, _f in bands:
        nominal.append(fn)
        values.append(rms)
        if rms is None:
            allowed.append(None)
            text.append("not measured (above 0.45 fs)")
            continue
        T = float(next(times)) if rms > 0 else math.inf
        if T == math.inf:
            allowed.append(None)
            text.append(f"> {_fmt_hours(hours[0])}")
        elif T == 0.0:
            allowed.append(None)
            text.append(f"< {_fmt_hours(hours[-1])}")
        else:
            allowed.append(T)
            text.append(_fmt_hours(T))
    numeric = [(h, f) for h, f in zip(allowed, nominal) if h is not None]
    shortest = min(numeric) if numeric else None
    below_1min = [f for f, t in zip(nominal, text) if t.startswith("<")]
    if below_1min:
        governing = {
            "allowed_exposure": f"< {_fmt_hours(hours[-1])}",
            "allowed_exposure_h": None,
            "band_hz": below_1min[0],
        }
    elif shortest:
        governing = {
            "allowed_exposure": _fmt_hours(shortest[0]),
            "allowed_exposure_h": shortest[0],
            "band_hz": shortest[1],
        }
    else:
        governing = {"allowed_exposure": f"> {_fmt_hours(hours[0])}", "allowed_exposure_h": None, "band_hz": None}
    return {
        "label": FDP_LABEL,
        "source": source,
        "boundary": boundary,
        "curves": [cols[i] for i in order],
        "nominal_hz": nominal,
        "rms": values,
        "allowed_exposure_h": allowed,
        "allowed_exposure": text,
        "governing": governing,
        "method": "each band against the curves; log-log interpolation between curves",
    }


def comfort_reactions(a_v: float) -> list:
    """Every Annex C reaction whose range contains ``a_v`` [m/s2] (the ranges
    overlap on purpose; both ends inclusive). Not verified against the
    standard's text (see the CSV header)."""
    if a_v is None or not math.isfinite(a_v) or a_v < 0:
        raise ParameterError(f"a_v must be a non-negative number in m/s2, got {a_v!r}")
    return [label for lo, hi, label in _comfort_table() if lo <= a_v <= hi]


#: Annex B zone codes and their texts
ZONE_TEXT = {
    "below": "below the caution zone (health effects not clearly documented)",
    "in": "in the caution zone (caution: potential health risks)",
    "above": "above the caution zone (health risks likely)",
}


def zone_code(value, lower, upper) -> str:
    """``"below"``, ``"in"`` or ``"above"`` the caution zone ``[lower, upper]``."""
    if value < lower:
        return "below"
    if value <= upper:
        return "in"
    return "above"


def _zone(value, lower, upper) -> dict:
    code = zone_code(value, lower, upper)
    return {"zone": ZONE_TEXT[code], "zone_code": code}


def health_guidance(aw_health: float, vdv_health: float, duration_s: float, exposure_hours: float = 8.0) -> dict:
    """Annex B health guidance caution zones for a daily exposure.

    aw_health : k-weighted r.m.s. of the governing axis (7.2.3) [m/s2]
    vdv_health : k-weighted VDV of the governing axis over the record [m/s1.75]
    duration_s : length of the record [s]
    exposure_hours : daily exposure [h]

    Eq. (B.1): zone bounds ``a(T) = a(8 h) (8 h / T)^(1/2)`` from
    0.45-0.90 m/s2 at 8 h. Eq. (B.2): ``a(T) = VDV / (1.4 T^(1/4))`` from the
    VDV zone 8.5-17 m/s1.75, T in s. VDV: the record's VDV scaled to the
    exposure, ``VDV_T = VDV (T / duration)^(1/4)``, against 8.5-17.
    """
    T = float(exposure_hours)
    if not (math.isfinite(T) and T > 0):
        raise ParameterError(f"exposure_hours must be a positive number of hours, got {exposure_hours!r}")
    lo1, hi1, t1 = B1_ANCHOR
    s = math.sqrt(t1 / T)
    Ts = T * 3600.0
    lo2, hi2 = (v / (EVDV_FACTOR * Ts**0.25) for v in VDV_ZONE)
    vdv_T = vdv_health * (Ts / duration_s) ** 0.25
    out = {
        "exposure_hours": T,
        "aw_health": aw_health,
        "eq_B1": {
            "lower": lo1 * s,
            "upper": hi1 * s,
            "value": aw_health,
            **_zone(aw_health, lo1 * s, hi1 * s),
            "unit": "m/s2",
        },
        "eq_B2": {"lower": lo2, "upper": hi2, "value": aw_health, **_zone(aw_health, lo2, hi2), "unit": "m/s2"},
        "vdv": {
            "lower": VDV_ZONE[0],
            "upper": VDV_ZONE[1],
            "value": vdv_T,
            **_zone(vdv_T, *VDV_ZONE),
            "unit": "m/s1.75",
            "measured": vdv_health,
            "measured_duration_s": duration_s,
        },
        "warnings": [],
    }
    if not (ANNEX_B_RANGE_H[0] - 1e-9 <= T <= ANNEX_B_RANGE_H[1] + 1e-9):
        out["warnings"].append(f"exposure {T:g} h is outside the 10 min - 24 h range of Annex B Figure B.1")
    return out


def directive_2002_44(a8_axis_value: float, vdv_axis_value: float, duration_s: float, exposure_hours: float = 8.0):
    """Directive 2002/44/EC whole-body daily exposure.

    a8_axis_value : highest of 1.4 a_wx, 1.4 a_wy, a_wz [m/s2]
    vdv_axis_value : highest of 1.4 VDV_x, 1.4 VDV_y, VDV_z over the record [m/s1.75]
    A(8) = a (T / 8 h)^(1/2); daily VDV = VDV (T / duration)^(1/4).
    """
    T = float(exposure_hours)
    a8 = a8_axis_value * math.sqrt(T / 8.0)
    v = vdv_axis_value * (T * 3600.0 / duration_s) ** 0.25

    def status(x, action, limit):
        if x > limit:
            return "above the exposure limit value"
        if x > action:
            return "above the exposure action value"
        return "below the exposure action value"

    return {
        "A8": a8,
        "A8_action": DIRECTIVE["A8_action"],
        "A8_limit": DIRECTIVE["A8_limit"],
        "A8_status": status(a8, DIRECTIVE["A8_action"], DIRECTIVE["A8_limit"]),
        "VDV": v,
        "VDV_action": DIRECTIVE["VDV_action"],
        "VDV_limit": DIRECTIVE["VDV_limit"],
        "VDV_status": status(v, DIRECTIVE["VDV_action"], DIRECTIVE["VDV_limit"]),
        "exposure_hours": T,
    }


# --- evaluation ------------------------------------------------------------------------


def _basic(a, fs, weighting, tau, method, discard_s=0.0):
    if not (discard_s >= 0):
        raise ParameterError(f"discard_s must be >= 0 s, got {discard_s!r}")
    aw_t = frequency_weighted(a, fs, weighting, method)[int(round(discard_s * fs)) :]
    n = aw_t.size
    duration = n / fs
    if duration < tau - 1e-12:
        raise RecordError(
            f"record of {duration:g} s ({n} samples at {fs:g} Hz) is shorter than the {tau:g} s running r.m.s. "
            f"window (clause 6.3.1); give at least {math.ceil(tau * fs)} samples"
        )
    aw = float(math.sqrt(np.dot(aw_t, aw_t) / n))
    run_lin = running_rms(aw_t, fs, tau, "linear")
    run_exp = running_rms(aw_t, fs, tau, "exponential")
    peak = float(np.abs(aw_t).max())
    v = vdv(aw_t, fs)
    crest = peak / aw if aw > 0 else None
    mtvv = float(run_lin.max())
    ratio_mtvv = mtvv / aw if aw > 0 else None
    ratio_vdv = v / (aw * duration**0.25) if aw > 0 else None
    warnings = []
    if crest is not None and crest > CREST_FACTOR_LIMIT:
        warnings.append(
            f"crest factor {_above(crest, CREST_FACTOR_LIMIT)} > {CREST_FACTOR_LIMIT:g}: the basic r.m.s. method may underestimate "
            "the effects; use the running r.m.s. (MTVV) and VDV (clause 6.3)"
        )
    if ratio_mtvv is not None and ratio_mtvv > MTVV_RATIO_LIMIT:
        warnings.append(
            f"MTVV/a_w = {_above(ratio_mtvv, MTVV_RATIO_LIMIT)} > {MTVV_RATIO_LIMIT:g}: the basic method may underestimate "
            "(clause 6.3.3); report MTVV"
        )
    if ratio_vdv is not None and ratio_vdv > VDV_RATIO_LIMIT:
        warnings.append(
            f"VDV/(a_w T^1/4) = {_above(ratio_vdv, VDV_RATIO_LIMIT)} > {VDV_RATIO_LIMIT:g}: the basic method may underestimate "
            "(clause 6.3.3); report VDV"
        )
    return aw_t, {
        "aw": aw,
        "vdv": v,
        "mtvv": mtvv,
        "mtvv_exponential": float(run_exp.max()),
        "peak": peak,
        "crest_factor": crest,
        "mtvv_ratio": ratio_mtvv,
        "vdv_ratio": ratio_vdv,
        "rms_unweighted": float(np.sqrt(np.mean((a - a.mean()) ** 2))),
        "discard_s": float(discard_s),
        "mean_unweighted": float(a.mean()),
        "duration_s": duration,
        "samples": int(n),
        "tau_s": float(tau),
        "warnings": warnings,
        "_run_lin": run_lin,
    }


def evaluate(
    acceleration,
    fs: float,
    weighting: str | None = None,
    axis: str = "z",
    location: str = "seat",
    exposure_hours: float = 8.0,
    tau: float = 1.0,
    fdp_boundary: str = "fdp",
    method: str = "matched",
    discard_s: float = 0.0,
    _keep_series: bool = False,
) -> dict:
    """Evaluate one acceleration signal along one axis.

    Parameters
    ----------
    acceleration : array_like, 1-D
        Unweighted acceleration [m/s2] (rad/s2 for rotational axes), uniformly
        sampled.
    fs : float
        Sampling rate [Hz]; at least 2.5 x the weighting's upper frequency
        (200 Hz for the whole-body weightings).
    weighting : str, optional
        ``"Wk"``, ``"Wd"`` ...; default: the one ISO 2631-1 prescribes for
        ``axis`` at ``location``.
    axis : {"x", "y", "z", "rx", "ry", "rz"}
    location : {"seat", "seat-back", "feet", "segment"}
        Where the signal was measured. ``"segment"``: a body segment's own
        acceleration, evaluated by the source study's method (the seat
        surface's weighting and comfort factor); ISO 2631-1 defines no
        health criterion there, so it gets none.
    exposure_hours : float
        Daily exposure for Annex B and the Directive [h].
    tau : float
        Running r.m.s. time constant / window [s] (1 s recommended, 6.3.1).
    fdp_boundary : {"fdp", "exposure_limit", "reduced_comfort"}
        Which old-ISO-2631 boundary the band spectrum is compared with.
    method : {"matched", "bilinear"}
        Digital filter design (see :mod:`ridecomfort_core.iso2631`).
    discard_s : float
        Seconds of the weighted signal (the filter's start-up transient) left
        out of every time-domain metric [s]; the filter still sees them.

    Returns
    -------
    dict
        ``weighting, axis, location, measured_at (what the location is, in
        words), fs_hz, duration_s, aw [m/s2], vdv
        [m/s1.75], mtvv, mtvv_exponential, peak [m/s2], crest_factor,
        mtvv_ratio, vdv_ratio, warnings, k_comfort, k_health, comfort (list of
        Annex C labels for k_comfort a_w), comfort_value, health (Annex B and
        Directive, seat surface only, else ``None`` with ``health_note``
        saying why), one_third_octave
        (unweighted band r.m.s.), fdp_1985 (vertical axis only),
        digital_filter`` and ``units``.
    """
    a = _as_signal(acceleration)
    fs = _check_fs(fs)
    ax = _axis(axis)
    loc = _location(location)
    prescribed = None
    try:
        prescribed = weighting_for(ax, location)
    except ParameterError:
        if weighting is None:
            raise
    w = core.get_weighting(weighting if weighting is not None else prescribed).name
    aw_t, res = _basic(a, fs, w, tau, method, discard_s)
    run_lin = res.pop("_run_lin")
    warnings = res["warnings"]
    if prescribed is not None and w != prescribed:
        warnings.append(
            f"weighting {w} differs from the {prescribed} that ISO 2631-1 prescribes for {ax} at the "
            f"{_criteria_location(loc)}; the k factors assume {prescribed}"
        )
    err = dict(_digital_error(w, fs, method))
    if err["max_magnitude_error"] > 0.02:
        warnings.append(
            f"sampling at {fs:g} Hz: the digital {w} filter deviates from Annex A by up to "
            f"{100 * err['max_magnitude_error']:.1f} % below {err['f_high_hz']:g} Hz"
        )
    k_c = k_factor("comfort", ax, location)
    k_h = k_factor("health", ax, location)
    comfort_value = (k_c if k_c is not None else 1.0) * res["aw"]
    spectrum = one_third_octave_spectrum(a, fs)
    weights = _band_weights(w, tuple(spectrum["center_hz"]))
    aw_bands = [None if r is None else r * g for r, g in zip(spectrum["rms"], weights)]
    spectrum["weighted_rms"] = aw_bands
    spectrum["aw_from_bands"] = float(math.sqrt(sum(v * v for v in aw_bands if v is not None)))
    out = {
        "edition": EDITION,
        "weighting": w,
        "axis": ax,
        "location": loc,
        "measured_at": MEASURED_AT[loc],
        "fs_hz": fs,
        **res,
        "k_comfort": k_c,
        "k_health": k_h,
        "comfort_value": comfort_value,
        "comfort": comfort_reactions(comfort_value),
        "comfort_note": "Annex C (public transport), k_comfort a_w; ranges not verified against the standard text",
        "health": None,
        "health_note": NO_HEALTH_NOTE.get(loc),
        "one_third_octave": spectrum,
        "fdp_1985": None,
        "digital_filter": {"method": method, **err},
        "units": {
            "aw": "m/s2",
            "vdv": "m/s1.75",
            "mtvv": "m/s2",
            "peak": "m/s2",
            "one_third_octave": "m/s2",
            "duration_s": "s",
            "fs_hz": "Hz",
        },
    }
    if ax.startswith("r"):
        out["units"] = {k: v.replace("m/s", "rad/s") for k, v in out["units"].items()}
    if k_h is not None:
        h = health_guidance(k_h * res["aw"], k_h * res["vdv"], res["duration_s"], exposure_hours)
        h["k"] = k_h
        h["directive_2002_44_ec"] = directive_2002_44(
            k_h * res["aw"], k_h * res["vdv"], res["duration_s"], exposure_hours
        )
        warnings.extend(h.pop("warnings"))
        out["health"] = h
    elif out["health_note"] is None:  # a seat-surface axis the standard gives no health factor for
        out["health_note"] = f"ISO 2631-1 gives no health k factor for axis {ax} at the {loc}"
    if ax == "z":
        out["fdp_1985"] = fdp_comparison(spectrum, fdp_boundary)
    if _keep_series:
        out["_series"] = {"aw": aw_t, "running_rms": run_lin}
    return out


def _strip(d):
    d = dict(d)
    d.pop("_series", None)
    return d


def evaluate_axes(
    accelerations: dict,
    fs: float,
    location: str = "seat",
    exposure_hours: float = 8.0,
    weightings: dict | None = None,
    tau: float = 1.0,
    discard_s: float = 0.0,
    _keep_series: bool = False,
) -> dict:
    """Evaluate several axes at one location and combine them.

    accelerations : ``{axis: 1-D array}`` [m/s2], same length and ``fs`` [Hz].
    weightings : optional ``{axis: weighting}`` overrides.

    Returns ``{"axes": {axis: evaluate(...)}, "a_v_comfort", "comfort",
    "a_v_health", "vdv_total_health", "health", "warnings", ...}``: a_v is the
    vibration total value ``sqrt(sum k^2 a_w^2)`` (clause 6.5) with the
    comfort (8.2) and health (7.2.3) k factors; the health zones are applied
    to the axis with the highest k a_w (7.2.3) and the Directive's A(8) uses
    the highest of 1.4 a_wx, 1.4 a_wy, a_wz.
    """
    if not accelerations:
        raise ParameterError("evaluate_axes needs at least one {axis: acceleration} entry")
    weightings = weightings or {}
    lens = {ax: np.asarray(v).shape for ax, v in accelerations.items()}
    if len(set(lens.values())) != 1:
        raise RecordError(f"all axes must have the same number of samples, got {lens}")
    axes = {}
    for ax, acc in accelerations.items():
        axes[_axis(ax)] = evaluate(
            acc,
            fs,
            weightings.get(ax),
            ax,
            location,
            exposure_hours,
            tau,
            discard_s=discard_s,
            _keep_series=_keep_series,
        )
    return _combined(axes, exposure_hours)


def _combined(axes: dict, exposure_hours: float) -> dict:
    """:func:`evaluate_axes`'s combination of the per-axis results ``axes``
    (``{axis: evaluate(...)}`` of one location, one record): what
    :func:`evaluate_record` gives a point from the signals it has evaluated
    already."""
    any_r = next(iter(axes.values()))
    duration = any_r["duration_s"]
    a_v_c = math.sqrt(sum((r["k_comfort"] or 0.0) ** 2 * r["aw"] ** 2 for r in axes.values()))
    out = {
        "edition": EDITION,
        "location": any_r["location"],
        "measured_at": any_r["measured_at"],
        "fs_hz": any_r["fs_hz"],
        "duration_s": duration,
        "axes": axes,
        "a_v_comfort": a_v_c,
        "comfort": comfort_reactions(a_v_c),
        "health": None,
        "health_note": NO_HEALTH_NOTE.get(any_r["location"]),
        "warnings": [f"{ax}: {w}" for ax, r in axes.items() for w in r["warnings"]],
    }
    health_axes = {ax: r for ax, r in axes.items() if r["k_health"] is not None}
    if health_axes:
        kaw = {ax: r["k_health"] * r["aw"] for ax, r in health_axes.items()}
        kvdv = {ax: r["k_health"] * r["vdv"] for ax, r in health_axes.items()}
        gov = max(kaw, key=kaw.get)
        govv = max(kvdv, key=kvdv.get)
        h = health_guidance(kaw[gov], kvdv[govv], duration, exposure_hours)
        h.pop("warnings")
        h["governing_axis_rms"] = gov
        h["governing_axis_vdv"] = govv
        h["a_v_health"] = math.sqrt(sum(v * v for v in kaw.values()))
        h["vdv_total_health"] = sum(v**4 for v in kvdv.values()) ** 0.25
        h["directive_2002_44_ec"] = directive_2002_44(kaw[gov], kvdv[govv], duration, exposure_hours)
        out["health"] = h
        out["health_note"] = None
        out["a_v_health"] = h["a_v_health"]
    return out


def sampling_rate_from_time(time, rtol: float = 0.01) -> float:
    """Sampling rate [Hz] of a uniformly spaced, increasing time vector [s].

    Steps may deviate from the mean step by at most ``rtol`` (relative);
    otherwise :class:`RecordError` names the first offending sample.
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise RecordError(f"time must be a 1-D vector of at least 2 samples, got shape {t.shape}")
    bad = ~np.isfinite(t)
    if bad.any():
        raise RecordError(f"time has a non-finite value (NaN or inf) at sample {int(np.argmax(bad))}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise RecordError(
            f"time is not increasing at sample {i + 1} (t = {t[i]:.9g} s then {t[i + 1]:.9g} s); sort the record"
        )
    mean = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(dt - mean) > rtol * mean
    if dev.any():
        i = int(np.argmax(dev))
        raise RecordError(
            f"time is not uniformly sampled: step {dt[i]:.6g} s at sample {i + 1} (t = {t[i + 1]:.9g} s) differs from "
            f"the mean step {mean:.6g} s by more than {100 * rtol:g} %; resample to a uniform rate first"
        )
    return 1.0 / mean


_NAME_RE = re.compile(r"^(.*?)[._\-\s]a?(rx|ry|rz|x|y|z)$", re.IGNORECASE)
_BARE_RE = re.compile(r"^a?(rx|ry|rz|x|y|z)$", re.IGNORECASE)
_SETTINGS = {
    "exposure_hours",
    "location",
    "weighting_x",
    "weighting_y",
    "weighting_z",
    "weightings",
    "axes",
    "tau",
    "fdp_boundary",
    "locations",
    "discard_s",
}


def _split_name(name: str, axes: dict):
    """``"head.z"`` -> ``("head", "z")``; also ``acc(head.z)``, ``head_az``, ``az``."""
    inner = re.sub(r"^acc\((.*)\)$", r"\1", name.strip())
    if not _NAME_RE.match(inner) and _NAME_RE.match(re.sub(r"_\d+$", "", inner)):
        inner = re.sub(r"_\d+$", "", inner)  # a seat point's suffix: vehicle.seat_az_1
    m = _NAME_RE.match(inner)
    point, ax = (m.group(1), m.group(2)) if m else ("", None)
    if ax is None:
        b = _BARE_RE.match(inner)
        ax = b.group(1) if b else None
    if name in axes:
        ax = axes[name]
    if ax is None:
        raise ParameterError(
            f"cannot tell the axis of signal {name!r}: name it '<point>.<axis>' (e.g. 'head.z') or give "
            f"settings['axes'] = {{{name!r}: 'z'}}"
        )
    return (point or name), _axis(ax)


def evaluate_record(time, accelerations: dict, settings: dict | None = None) -> dict:
    """Evaluate a record of named acceleration signals (simulated or measured).

    Parameters
    ----------
    time : array_like, 1-D
        Sample times [s], increasing and uniform (within 1 % of the mean step).
    accelerations : dict
        ``{name: 1-D array}`` [m/s2], each as long as ``time``. The axis is
        read from the end of the name: ``"head.z"``, ``"pelvis.x"``,
        ``"seat.z"``, ``"acc(head.z)"``, ``"head_az"``... (override with
        ``settings["axes"]``); the part before it groups signals of one
        point (``"head"``), whose axes are combined.
    settings : dict, optional
        ``exposure_hours`` (8) [h]; ``location`` for points of no known
        place (default ``"unknown"``: seat-surface weightings, no health
        verdict); ``locations`` ``{point: location}``. A point named after
        a body segment of the passenger (``head``, ``thorax``, ``pelvis``,
        ``occupant.head`` as in ``results.csv``, ...) is a ``"segment"`` (the
        source study's method, no health verdict), ``backrest``/``seat-back``
        a ``"seat-back"``, ``floor``/``feet`` the ``"feet"``, ``seat``/
        ``seat_pan`` (``vehicle.seat``) the seat surface, unless
        ``locations`` says otherwise. ``weighting_x`` /
        ``weighting_y`` / ``weighting_z`` (defaults from the standard: Wd,
        Wd, Wk); ``weightings`` ``{name: weighting}``; ``axes``
        ``{name: axis}``; ``tau`` (1 s); ``fdp_boundary`` ("fdp");
        ``discard_s`` (0 s): start-up of the weighting filter left out of
        the time-domain metrics.

    Returns
    -------
    dict
        ``{"edition", "fs_hz", "duration_s", "settings", "signals": {name:
        evaluate(...)}, "points": {point: evaluate_axes-style combination}
        (points with two or more axes), "note"}``. Each signal result has
        ``aw, vdv, mtvv, peak, crest_factor, comfort (list), health,
        one_third_octave, fdp_1985 (z only), warnings``.
    """
    settings = dict(settings or {})
    unknown = set(settings) - _SETTINGS
    if unknown:
        raise ParameterError(f"unknown setting(s) {sorted(unknown)}; valid: {', '.join(sorted(_SETTINGS))}")
    if not accelerations:
        raise ParameterError("no acceleration signals given")
    fs = sampling_rate_from_time(time)
    n = np.asarray(time).size
    exposure = settings.get("exposure_hours", 8.0)
    tau = settings.get("tau", 1.0)
    boundary = settings.get("fdp_boundary", "fdp")
    discard = settings.get("discard_s", 0.0)
    loc_default = settings.get("location", "unknown")
    locations = settings.get("locations", {})
    names_w = settings.get("weightings", {})
    axes_map = settings.get("axes", {})
    per_axis_w = {a: settings.get(f"weighting_{a}") for a in ("x", "y", "z")}
    signals, groups = {}, {}
    for name, acc in accelerations.items():
        a = _as_signal(acc, f"signal {name!r}")
        if a.size != n:
            raise RecordError(f"signal {name!r} has {a.size} samples, time has {n}")
        point, ax = _split_name(name, axes_map)
        loc = locations.get(point) or default_location(point, loc_default)
        w = names_w.get(name) or per_axis_w.get(ax)
        signals[name] = evaluate(a, fs, w, ax, loc, exposure, tau, boundary, discard_s=discard)
        groups.setdefault((point, loc), {})[ax] = (name, a, w)
    points = {}
    for (point, loc), members in groups.items():
        if len(members) < 2:
            continue
        # the signals' own results (the same evaluation evaluate_axes would repeat), combined
        comb = _combined({ax: signals[v[0]] for ax, v in members.items()}, exposure)
        comb.pop("axes")
        comb["signals"] = {ax: v[0] for ax, v in members.items()}
        points[point] = comb
    return {
        "edition": EDITION,
        "fs_hz": fs,
        "duration_s": n / fs,
        "settings": {
            "exposure_hours": exposure,
            "location": loc_default,
            "tau": tau,
            "fdp_boundary": boundary,
            "discard_s": discard,
            **{f"weighting_{a}": w for a, w in per_axis_w.items() if w},
        },
        "signals": signals,
        "points": points,
        "note": "Body-segment accelerations are not ISO 2631-1 measuring points: they are evaluated by the source "
        "study's method (seat-surface weightings and comfort factors, location 'body segment') and get no health "
        "or Directive 2002/44/EC verdict, which the standard defines for the seat surface only.",
    }


def signal_location(name: str, fallback: str = "unknown") -> str:
    """Where a signal is measured, from its name alone: the point before the
    axis (``occupant.head_az`` -> ``occupant.head``, ``vehicle.seat_az_1`` ->
    ``vehicle.seat``; a name without an axis is its own point), then
    :func:`default_location` (``fallback`` for a place not recognised)."""
    try:
        point, _ = _split_name(name, {})
    except ParameterError:
        point = name
    return default_location(point, fallback)


def default_location(point: str, fallback: str = "unknown") -> str:
    """Where a signal named ``point`` is measured: a body segment of the
    passenger (:data:`ridecomfort_core.occupant.SEGMENTS`) is ``"segment"``;
    ``seat``, ``backrest``, ``floor`` and the other names of
    :data:`_LOCATIONS` are theirs; anything else ``fallback`` (default
    ``"unknown"``: no health verdict). The part after the last ``.`` counts,
    so the ``results.csv`` names ``occupant.head`` (an instance's segment),
    ``vehicle.seat`` and ``seat.seat_pan`` are recognised, and a seat
    point's suffix ``_<k>`` (``vehicle.seat_1``) is dropped."""
    from ridecomfort_core.occupant import SEGMENTS

    key = str(point).strip().lower()
    for candidate in (key, key.rsplit(".", 1)[-1], re.sub(r"_\d+$", "", key.rsplit(".", 1)[-1])):
        if candidate in SEGMENTS:
            return "segment"
        if candidate in _LOCATIONS and _LOCATIONS[candidate] != UNKNOWN_PLACE:
            return candidate
    return fallback
