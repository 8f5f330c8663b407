"""ISO 2631-1:1997 frequency weightings as a module (numpy only).

Edition
    ISO 2631-1:1997 *Mechanical vibration and shock -- Evaluation of human
    exposure to whole-body vibration -- Part 1: General requirements*
    (with Amendment 1:2010), Annex A (normative) "Definition of frequency
    weightings". The same filter definitions are repeated in ISO 8041-1:2017,
    whose Annex B tabulates the weighting factors used as the test oracle.
    Wb is from ISO 2631-4:2001, Wh from ISO 5349-1:2001 and Wm from
    ISO 2631-2:2003; they share the Annex A filter structure.

What is here
    * :data:`WEIGHTINGS` -- the Annex A parameters as documented constants.
    * :func:`frequency_response`, :func:`magnitude`, :func:`phase_deg` -- the
      analog weighting ``W(f)``; ``f`` in Hz everywhere.
    * :func:`design_sos` -- the digital filter as cascaded second-order
      sections in the ``scipy.signal.sosfilt`` layout
      ``[b0, b1, b2, 1, a1, a2]`` per row.
    * :class:`SosFilter` / :class:`WeightingFilter` -- a small numpy filter
      usable sample by sample or block-wise (for FMUs), with the same state
      layout as ``sosfilt``'s ``zi``.
    * :class:`WeightedMetricsAccumulator` -- running a_w, VDV, peak and
      exponential running r.m.s. for streaming use.
    * :func:`one_third_octave_bands` -- base-10 one-third-octave bands
      (IEC 61260-1), nominal 0.5-80 Hz by default.

Analog definition (Annex A.2; parameters in the table of A.2, reproduced in
``ridecomfort_analysis/data/iso2631_1_weighting_filter_parameters.csv``), with
``s = j 2 pi f`` and ``w_i = 2 pi f_i``::

    high-pass   Hh = 1 / (1 + w1/(Q1 s) + (w1/s)^2),          Q1 = 1/sqrt(2)
    low-pass    Hl = 1 / (1 + s/(Q2 w2) + (s/w2)^2),          Q2 = 1/sqrt(2)
    a-v trans.  Ht = (1 + s/w3) / (1 + s/(Q4 w4) + (s/w4)^2)
    upward step Hs = (1 + s/(Q5 w5) + (s/w5)^2) / (1 + s/(Q6 w6) + (s/w6)^2) * (w5/w6)^2
    W(s) = K Hh Hl Ht Hs

A stage whose frequency is ``inf`` in the table is absent (factor 1).

Digital design (documented choice, see ``docs/iso2631.md``)
    ``method="matched"`` (default): the poles of every analog section are
    mapped exactly, ``z = exp(p T)`` (matched z-transform); the numerator of
    the whole cascade is then fitted by linear least squares to the complex
    analog response (relative error, magnitude *and* phase) on a logarithmic
    grid over the weighting's fitting range, with the double zero at DC of the
    band-limiting high-pass kept exact. The numerator is expanded in powers of
    ``w = 1 - z^-1`` (a delta-operator basis) rather than ``z^-1``: with poles
    close to ``z = 1`` at high sampling rates the monomial basis is
    numerically singular, the delta basis is not. The fitted numerator is
    factored into quadratics and paired with the pole sections.
    ``method="bilinear"`` is the bilinear transform with each section
    prewarped at its own natural frequency, kept for comparison: it is
    accurate at high sampling rates but under-estimates the weighting near
    80 Hz by several per cent at 500 Hz sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

__all__ = [
    "EDITION",
    "FILTER_STANDARD",
    "WEIGHTINGS",
    "SosFilter",
    "ThirdOctaveBands",
    "WeightedMetricsAccumulator",
    "WeightingFilter",
    "WeightingParameters",
    "analog_sections",
    "design_sos",
    "digital_error",
    "frequency_response",
    "get_weighting",
    "magnitude",
    "one_third_octave_bands",
    "phase_deg",
    "sos_frequency_response",
    "weighting_names",
]

EDITION = "ISO 2631-1:1997 (incl. Amd 1:2010)"
FILTER_STANDARD = "ISO 8041-1:2017 Annex B (same weighting definitions)"

#: quality factor of the band-limiting high- and low-pass (Annex A.2)
Q1 = Q2 = 1.0 / math.sqrt(2.0)

_INF = math.inf


@dataclass(frozen=True)
class WeightingParameters:
    """One frequency weighting of Annex A.

    Attributes
    ----------
    name : str
        ``"Wk"``, ``"Wd"`` ...
    f1, f2 : float
        Band-limiting high-pass and low-pass corner frequencies [Hz].
    f3, f4, Q4 : float
        Acceleration-velocity transition: zero [Hz], pole [Hz], quality
        factor [-]; ``inf`` = stage or term absent.
    f5, Q5, f6, Q6 : float
        Upward step: numerator and denominator frequencies [Hz] and quality
        factors [-]; ``inf`` = stage absent.
    K : float
        Gain [-].
    use : str
        Where the weighting applies.
    source : str
        Standard and table the numbers come from.
    frequency_range : tuple of float
        Nominal frequency range of application [Hz]; the digital filter's
        stated error is evaluated over it.
    fit_range : tuple of float
        Range [Hz] over which the digital numerator is fitted (capped at
        0.45 fs).
    min_sampling_rate : float
        Lowest sampling rate [Hz] accepted by :func:`design_sos`: 2.5 times
        the upper end of ``frequency_range``.
    """

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    Q4: float
    f5: float
    Q5: float
    f6: float
    Q6: float
    K: float
    use: str
    source: str
    frequency_range: tuple
    fit_range: tuple
    min_sampling_rate: float


def _w(name, f1, f2, f3, f4, Q4, f5, Q5, f6, Q6, K, use, source, frange, fit):
    return WeightingParameters(name, f1, f2, f3, f4, Q4, f5, Q5, f6, Q6, K, use, source, frange, fit, 2.5 * frange[1])


_A2 = "ISO 2631-1:1997 Annex A.2 parameter table (= ISO 8041-1:2017)"
_WB = (0.5, 80.0)  # whole-body range of application, clause 1 / Annex A [Hz]
_WB_FIT = (0.1, 100.0)

#: Annex A parameters, copied from
#: ``ridecomfort_analysis/data/iso2631_1_weighting_filter_parameters.csv`` (whose
#: header gives the provenance); the core reads no files, so they are
#: constants here and a test checks them against the CSV.
WEIGHTINGS = {
    w.name: w
    for w in (
        _w(
            "Wk",
            0.4,
            100.0,
            12.5,
            12.5,
            0.63,
            2.37,
            0.91,
            3.35,
            0.91,
            1.0,
            "vertical z: seat surface, standing, recumbent (not head), feet z",
            _A2,
            _WB,
            _WB_FIT,
        ),
        _w(
            "Wd",
            0.4,
            100.0,
            2.0,
            2.0,
            0.63,
            _INF,
            1.0,
            _INF,
            1.0,
            1.0,
            "horizontal x, y: seat surface; seat-back y, z",
            _A2,
            _WB,
            _WB_FIT,
        ),
        # motion sickness, clause 9 / Annex D: range 0.1-0.5 Hz
        _w(
            "Wf",
            0.08,
            0.63,
            _INF,
            0.25,
            0.86,
            0.0625,
            0.80,
            0.1,
            0.80,
            1.0,
            "motion sickness z",
            _A2,
            (0.1, 0.5),
            (0.005, 4.0),
        ),
        _w("Wc", 0.4, 100.0, 8.0, 8.0, 0.63, _INF, 1.0, _INF, 1.0, 1.0, "seat-back x (seated)", _A2, _WB, _WB_FIT),
        _w(
            "We",
            0.4,
            100.0,
            1.0,
            1.0,
            0.63,
            _INF,
            1.0,
            _INF,
            1.0,
            1.0,
            "rotational rx, ry, rz: seat surface",
            _A2,
            _WB,
            _WB_FIT,
        ),
        _w(
            "Wj",
            0.4,
            100.0,
            _INF,
            _INF,
            1.0,
            3.75,
            0.91,
            5.32,
            0.91,
            1.0,
            "vertical, head of recumbent person",
            _A2,
            _WB,
            _WB_FIT,
        ),
        _w(
            "Wb",
            0.4,
            100.0,
            16.0,
            16.0,
            0.55,
            2.5,
            0.90,
            4.0,
            0.95,
            1.024,
            "vertical, rail vehicles (ISO 2631-4, BS 6841)",
            "ISO 2631-4:2001 / ISO 8041-1:2017",
            _WB,
            _WB_FIT,
        ),
        _w(
            "Wh",
            6.30957,
            1258.93,
            15.9155,
            15.9155,
            0.64,
            _INF,
            1.0,
            _INF,
            1.0,
            1.0,
            "hand-arm (ISO 5349-1)",
            "ISO 5349-1:2001 / ISO 8041-1:2017",
            (6.3, 1250.0),
            (1.0, 1500.0),
        ),
        _w(
            "Wm",
            0.794328,
            100.0,
            5.68411,
            5.68411,
            0.50,
            _INF,
            1.0,
            _INF,
            1.0,
            1.0,
            "buildings, all axes (ISO 2631-2)",
            "ISO 2631-2:2003 / ISO 8041-1:2017",
            (1.0, 80.0),
            _WB_FIT,
        ),
    )
}


def weighting_names() -> list:
    """Names of the weightings known to this module."""
    return list(WEIGHTINGS)


def get_weighting(name) -> WeightingParameters:
    """The :class:`WeightingParameters` called ``name`` (case-insensitive
    ``"wk"`` accepted); :class:`ParameterError` lists the valid names."""
    if isinstance(name, WeightingParameters):
        return name
    key = str(name).strip()
    for k, w in WEIGHTINGS.items():
        if k.lower() == key.lower():
            return w
    raise ParameterError(f"unknown frequency weighting {name!r}; known: {', '.join(WEIGHTINGS)}")


# --- analog ------------------------------------------------------------------


def analog_sections(name) -> list:
    """The analog stages of ``name`` as ``(num, den)`` polynomials in ``s``
    [rad/s], highest power first, each of length 3.

    Order: high-pass, low-pass, a-v transition (if present, carrying the gain
    K), upward step (if present). If there is no a-v transition the gain K is
    carried by the low-pass.
    """
    p = get_weighting(name)
    w = lambda f: 2.0 * math.pi * f
    secs = []
    w1 = w(p.f1)
    secs.append((np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / Q1, w1 * w1])))
    w2 = w(p.f2)
    secs.append((np.array([0.0, 0.0, w2 * w2]), np.array([1.0, w2 / Q2, w2 * w2])))
    if math.isfinite(p.f4):
        w4 = w(p.f4)
        num = np.array([0.0, 1.0 / w(p.f3), 1.0]) if math.isfinite(p.f3) else np.array([0.0, 0.0, 1.0])
        secs.append((num * p.K * w4 * w4, np.array([1.0, w4 / p.Q4, w4 * w4])))
    elif p.K != 1.0:
        secs[1] = (secs[1][0] * p.K, secs[1][1])
    if math.isfinite(p.f5):
        w5, w6 = w(p.f5), w(p.f6)
        secs.append((np.array([1.0, w5 / p.Q5, w5 * w5]), np.array([1.0, w6 / p.Q6, w6 * w6])))
    return secs


def _section_response(secs, f):
    s = 2j * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
    return [np.polyval(b, s) / np.polyval(a, s) for b, a in secs]


def frequency_response(name, f) -> np.ndarray:
    """Complex analog weighting ``W(j 2 pi f)`` [-] at ``f`` [Hz] (Annex A.2)."""
    out = np.ones(np.shape(np.atleast_1d(f)), dtype=complex)
    for h in _section_response(analog_sections(name), f):
        out = out * h
    return out


def magnitude(name, f) -> np.ndarray:
    """Weighting factor ``|W(f)|`` [-] at ``f`` [Hz]."""
    return np.abs(frequency_response(name, f))


def phase_deg(name, f) -> np.ndarray:
    """Phase of ``W(f)`` [deg], continuous in ``f`` [Hz] (sum of the stage
    phases, each continuous), in the convention of ISO 8041-1 Annex B."""
    total = np.zeros(np.shape(np.atleast_1d(f)))
    for h in _section_response(analog_sections(name), f):
        total = total + np.degrees(np.angle(h))
    return total


# --- digital -----------------------------------------------------------------


def _check_fs(p: WeightingParameters, fs: float) -> float:
    try:
        fs = float(fs)
    except (TypeError, ValueError):
        raise ParameterError(f"sampling rate must be a number in Hz, got {fs!r}") from None
    if not (math.isfinite(fs) and fs > 0):
        raise ParameterError(f"sampling rate must be a positive finite number in Hz, got {fs!r}")
    if fs < p.min_sampling_rate:
        raise ParameterError(
            f"sampling rate {fs:g} Hz is too low for {p.name}: it needs at least "
            f"{p.min_sampling_rate:g} Hz (2.5 x the {p.frequency_range[1]:g} Hz upper end of its range)"
        )
    return fs


def _bilinear(secs, fs):
    rows = []
    for b, a in secs:
        wn = math.sqrt(a[2] / a[0])
        x = wn / (2.0 * fs)
        c = wn / math.tan(x) if x < 0.49 * math.pi else 2.0 * fs
        c2 = c * c
        B = np.array([b[0] * c2 + b[1] * c + b[2], 2 * (b[2] - b[0] * c2), b[0] * c2 - b[1] * c + b[2]])
        A = np.array([a[0] * c2 + a[1] * c + a[2], 2 * (a[2] - a[0] * c2), a[0] * c2 - a[1] * c + a[2]])
        rows.append(np.r_[B / A[0], A / A[0]])
    return np.array(rows)


def _matched(p, secs, fs, n_grid=600):
    T = 1.0 / fs
    dens = []
    for _, a in secs:
        poles = np.roots(a)
        zp = np.exp(poles * T)
        d = np.real(np.poly(zp))
        dens.append(d / d[0])
    lo, hi = p.fit_range
    hi = min(hi, 0.45 * fs)
    f = np.geomspace(lo, hi, n_grid)
    zinv = np.exp(-2j * np.pi * f / fs)
    H = np.ones_like(zinv)
    for h in _section_response(secs, f):
        H = H * h
    Az = np.ones_like(zinv)
    for d in dens:
        Az = Az * (d[0] + d[1] * zinv + d[2] * zinv * zinv)
    w = 1.0 - zinv
    m = 2 * len(secs) - 1  # free coefficients; numerator = w^2 * sum c_k w^k
    basis = np.stack([w**2 * w**k for k in range(m)], axis=1)
    weight = 1.0 / (np.abs(H) * np.abs(Az))  # relative error of B/A - H
    M = basis * weight[:, None]
    r = H * Az * weight
    MM = np.vstack([M.real, M.imag])
    rr = np.concatenate([r.real, r.imag])
    scale = np.linalg.norm(MM, axis=0)
    c = np.linalg.lstsq(MM / scale, rr, rcond=None)[0] / scale
    # factor: sum c_k w^k = c_{m-1} prod (w - w_i); (w - w_i) = (1 - w_i) - z^-1
    lead = c[-1]
    roots = np.roots(c[::-1]) if m > 1 else np.array([])
    quads, reals = [], []
    cplx = [r_ for r_ in roots if r_.imag > 1e-12 * max(1.0, abs(r_))]
    for r_ in cplx:
        q = 1.0 - r_
        quads.append(np.array([abs(q) ** 2, -2.0 * q.real, 1.0]))
    reals = sorted([r_.real for r_ in roots if abs(r_.imag) <= 1e-12 * max(1.0, abs(r_))], key=lambda v: abs(1 - v))
    while len(reals) >= 2:
        q1, q2 = 1.0 - reals.pop(), 1.0 - reals.pop()
        quads.append(np.array([q1 * q2, -(q1 + q2), 1.0]))
    if reals:
        quads.append(np.array([1.0 - reals.pop(), -1.0, 0.0]))
    # pair: the DC double zero with the high-pass poles, the others greedily by
    # proximity of zeros to poles
    nums = [None] * len(secs)
    nums[0] = np.array([1.0, -2.0, 1.0])
    free = list(range(1, len(secs)))
    pool = list(quads)
    while len(pool) < len(free):
        pool.append(np.array([1.0, 0.0, 0.0]))
    # sections with poles nearest the unit circle choose first (as zpk2sos)
    for i in sorted(free, key=lambda k: -np.abs(np.roots(dens[k])).max()):
        pz = np.roots(dens[i])

        def dist(q, pz=pz):
            zz = np.roots(q)  # q0 z^2 + q1 z + q2
            return min((abs(a - b) for a in pz for b in zz), default=1e9)

        j = min(range(len(pool)), key=lambda k: dist(pool[k]))
        nums[i] = pool.pop(j)
    # gain: total = lead; distribute so that each section matches its analog
    # stage in magnitude at a reference frequency inside the range
    fref = math.sqrt(p.frequency_range[0] * p.frequency_range[1])
    zr = np.exp(-2j * np.pi * fref / fs)
    ana = _section_response(secs, fref)
    gains = []
    for i in range(len(secs)):
        n_, d_ = nums[i], dens[i]
        dig = (n_[0] + n_[1] * zr + n_[2] * zr * zr) / (d_[0] + d_[1] * zr + d_[2] * zr * zr)
        gains.append(abs(ana[i][0]) / abs(dig))
    gains[0] *= lead / np.prod(gains)
    return np.array([np.r_[g * n_, d_] for g, n_, d_ in zip(gains, nums, dens)])


def design_sos(name, fs: float, method: str = "matched") -> np.ndarray:
    """Digital weighting filter as second-order sections.

    Parameters
    ----------
    name : str
        Weighting (``"Wk"``, ``"Wd"`` ...).
    fs : float
        Sampling rate [Hz]; at least the weighting's ``min_sampling_rate``.
    method : {"matched", "bilinear"}
        See the module docstring.

    Returns
    -------
    ndarray, shape (n_sections, 6)
        Rows ``[b0, b1, b2, 1, a1, a2]`` (``scipy.signal.sosfilt`` layout).
    """
    p = get_weighting(name)
    fs = _check_fs(p, fs)
    secs = analog_sections(p)
    if method == "matched":
        return _matched(p, secs, fs)
    if method == "bilinear":
        return _bilinear(secs, fs)
    raise ParameterError(f"unknown design method {method!r}; known: matched, bilinear")


def sos_frequency_response(sos, f, fs: float) -> np.ndarray:
    """Complex response of a digital SOS cascade at ``f`` [Hz] for sampling
    rate ``fs`` [Hz] (numpy equivalent of ``scipy.signal.sosfreqz``)."""
    sos = np.atleast_2d(np.asarray(sos, dtype=float))
    zinv = np.exp(-2j * np.pi * np.atleast_1d(np.asarray(f, dtype=float)) / float(fs))
    H = np.ones_like(zinv)
    for b0, b1, b2, a0, a1, a2 in sos:
        H = H * (b0 + b1 * zinv + b2 * zinv**2) / (a0 + a1 * zinv + a2 * zinv**2)
    return H


def digital_error(name, fs: float, method: str = "matched", f_range=None, n: int = 400) -> dict:
    """Largest deviation of the digital filter from the analog weighting.

    Over ``f_range`` [Hz] (default the weighting's range of application,
    capped at 0.45 fs), on ``n`` logarithmically spaced frequencies.

    Returns ``{"max_magnitude_error": relative [-], "max_phase_error_deg":
    [deg], "f_low_hz", "f_high_hz", "f_worst_hz"}``.
    """
    p = get_weighting(name)
    sos = design_sos(p, fs, method)
    lo, hi = f_range if f_range is not None else p.frequency_range
    hi = min(hi, 0.45 * float(fs))
    f = np.geomspace(lo, hi, n)
    Ha = frequency_response(p, f)
    Hd = sos_frequency_response(sos, f, fs)
    e = np.abs(np.abs(Hd) / np.abs(Ha) - 1.0)
    ph = np.abs(np.degrees(np.angle(Hd / Ha)))
    k = int(np.argmax(e))
    return {
        "max_magnitude_error": float(e.max()),
        "max_phase_error_deg": float(ph.max()),
        "f_low_hz": float(lo),
        "f_high_hz": float(hi),
        "f_worst_hz": float(f[k]),
    }


class SosFilter:
    """Cascade of second-order sections, transposed direct form II.

    Same coefficient layout and state layout as ``scipy.signal.sosfilt``
    (``zi`` of shape ``(n_sections, 2)``), so results agree with it to
    rounding. Usable one sample at a time (:meth:`step`) or block-wise
    (:meth:`process`); the state survives between calls. Pure Python loops:
    meant for FMU communication steps and short blocks; for long records use
    ``scipy.signal.sosfilt`` with the same ``sos`` and :attr:`state`.

    Parameters
    ----------
    sos : array_like, shape (n_sections, 6)
    """

    def __init__(self, sos):
        sos = np.atleast_2d(np.asarray(sos, dtype=float))
        if sos.ndim != 2 or sos.shape[1] != 6:
            raise ParameterError(f"sos must have shape (n_sections, 6), got {sos.shape}")
        if np.any(sos[:, 3] == 0):
            raise ParameterError("sos: a0 (column 3) must be non-zero")
        self.sos = sos / sos[:, 3:4]
        self._coef = [tuple(float(v) for v in row) for row in self.sos]
        self.reset()

    def reset(self) -> None:
        """Zero the state (filter at rest)."""
        self._z = [[0.0, 0.0] for _ in self._coef]

    @property
    def state(self) -> np.ndarray:
        """Copy of the state, shape ``(n_sections, 2)`` (``sosfilt`` ``zi``)."""
        return np.array(self._z, dtype=float)

    @state.setter
    def state(self, zi) -> None:
        zi = np.asarray(zi, dtype=float)
        if zi.shape != (len(self._coef), 2):
            raise ParameterError(f"state must have shape ({len(self._coef)}, 2), got {zi.shape}")
        self._z = [[float(a), float(b)] for a, b in zi]

    def step(self, x: float) -> float:
        """Filter one sample; returns the output sample."""
        y = float(x)
        for (b0, b1, b2, _, a1, a2), z in zip(self._coef, self._z):
            xin = y
            y = b0 * xin + z[0]
            z[0] = b1 * xin - a1 * y + z[1]
            z[1] = b2 * xin - a2 * y
        return y

    def process(self, block) -> np.ndarray:
        """Filter a block of samples (1-D); returns the output block."""
        x = np.asarray(block, dtype=float).ravel()
        out = np.empty_like(x)
        step = self.step
        for i in range(x.size):
            out[i] = step(x[i])
        return out


class WeightingFilter(SosFilter):
    """:class:`SosFilter` for a named weighting at sampling rate ``fs`` [Hz]."""

    def __init__(self, name, fs: float, method: str = "matched"):
        self.weighting = get_weighting(name)
        self.fs = float(fs)
        super().__init__(design_sos(self.weighting, fs, method))


class WeightedMetricsAccumulator:
    """Streaming frequency-weighted metrics (clause 6), for FMUs.

    Feed the unweighted acceleration [m/s2] sample by sample or in blocks;
    read :attr:`aw` (Eq. (1) over all samples so far), :attr:`vdv`
    (Eq. (5)) [m/s1.75], :attr:`peak` [m/s2], :attr:`running_rms`
    (exponential running r.m.s., Eq. (3), time constant ``tau`` [s]) and
    :attr:`mtvv_exponential` (its maximum). The linear-integration MTVV
    needs the whole record and is in ``ridecomfort_analysis.iso2631``.
    """

    def __init__(self, name, fs: float, tau: float = 1.0, method: str = "matched"):
        if not (tau > 0):
            raise ParameterError(f"tau must be > 0 s, got {tau!r}")
        self.filter = WeightingFilter(name, fs, method)
        self.fs = float(fs)
        self.tau = float(tau)
        self._alpha = math.exp(-1.0 / (self.fs * self.tau))
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self.n = 0
        self._s2 = 0.0
        self._s4 = 0.0
        self.peak = 0.0
        self._ms_exp = 0.0
        self.mtvv_exponential = 0.0

    def push(self, acceleration) -> None:
        """Add samples (scalar or 1-D block) [m/s2]."""
        a = self._alpha
        for x in np.atleast_1d(np.asarray(acceleration, dtype=float)).ravel():
            y = self.filter.step(x)
            y2 = y * y
            self._s2 += y2
            self._s4 += y2 * y2
            self.peak = max(self.peak, abs(y))
            self._ms_exp = a * self._ms_exp + (1.0 - a) * y2
            self.mtvv_exponential = max(self.mtvv_exponential, math.sqrt(self._ms_exp))
            self.n += 1

    @property
    def aw(self) -> float:
        return math.sqrt(self._s2 / self.n) if self.n else 0.0

    @property
    def vdv(self) -> float:
        return (self._s4 / self.fs) ** 0.25

    @property
    def running_rms(self) -> float:
        return math.sqrt(self._ms_exp)


# --- one-third-octave bands ----------------------------------------------------

_NOMINAL_MANTISSA = (1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0)


@dataclass(frozen=True)
class ThirdOctaveBands:
    """Base-10 one-third-octave bands (IEC 61260-1:2014, 5.2 and 5.4):
    exact mid-band ``f_m = 10^(n/10)`` [Hz], edges ``f_m 10^(-+1/20)`` [Hz]
    and the nominal (preferred-number) label [Hz]."""

    index: np.ndarray
    center_hz: np.ndarray
    nominal_hz: np.ndarray
    lower_hz: np.ndarray
    upper_hz: np.ndarray

    def __len__(self) -> int:
        return len(self.index)


def _nominal(n: int) -> float:
    decade, k = divmod(n, 10)
    return round(_NOMINAL_MANTISSA[k] * 10.0**decade, 6)


def one_third_octave_bands(f_low: float = 0.5, f_high: float = 80.0) -> ThirdOctaveBands:
    """Bands whose nominal mid-band frequency lies in ``[f_low, f_high]`` [Hz]
    (default 0.5-80 Hz: 23 bands, ISO 2631-1 Tables 3 and 4)."""
    if not (f_low > 0 and f_high >= f_low):
        raise ParameterError(f"need 0 < f_low <= f_high, got f_low={f_low!r}, f_high={f_high!r}")
    n0 = int(math.floor(10 * math.log10(f_low))) - 1
    n1 = int(math.ceil(10 * math.log10(f_high))) + 1
    idx = [n for n in range(n0, n1 + 1) if f_low * (1 - 1e-9) <= _nominal(n) <= f_high * (1 + 1e-9)]
    idx = np.array(idx, dtype=int)
    fm = 10.0 ** (idx / 10.0)
    g = 10.0 ** (1.0 / 20.0)
    return ThirdOctaveBands(idx, fm, np.array([_nominal(n) for n in idx]), fm / g, fm * g)
