"""Road inputs for the vehicle models: ISO 8608 random roads, harmonic and
swept-sine excitation, a half-sine bump and measured profiles.

Conventions
-----------
* Elevation ``z`` [m] is positive up; rate ``v = dz/dt`` [m/s] is the exact
  time derivative of the elevation returned (both come from the same
  analytic formula or the same piecewise polynomial).
* Spatial frequency ``n`` is in cycles/m, temporal frequency ``f`` in Hz.
* The four wheels are ``fl, fr, rl, rr``. Left wheels run on the left track,
  right wheels on the right track. For spatial profiles the front axle is at
  road distance ``x_f(t) = start_position + speed * t`` and the rear axle at
  ``x_f - wheelbase``: the rear wheels see the front profile delayed by
  ``wheelbase / speed``.

Every road is a :class:`RoadInput` with two evaluation paths:

* :meth:`RoadInput.values` -- one time ``t`` [s], returns the eight floats
  ``(z_fl, z_fr, z_rl, z_rr, v_fl, v_fr, v_rl, v_rr)``; pure-Python
  arithmetic on precomputed tables (called once per step inside an FMU).
* :meth:`RoadInput.evaluate` -- an array of times, returns elevation and rate
  arrays of shape ``(nt, 4)`` (used by the monolithic reference).

ISO 8608 (2016), road surface profiles: displacement PSD
``Gd(n) = Gd(n0) (n / n0)^-w`` with ``n0 = 0.1`` cycles/m and ``w = 2``
(clause 5.2, Eq. (5)); the class values ``Gd(n0)`` are the geometric means of
the class limits, as tabulated in the project's reference CSV
``iso8608_road_classes.csv`` (``ridecomfort_analysis/data/``; provenance in its
header and in ``/work/shared/reference/README.md``).
"""

from __future__ import annotations

import inspect
import itertools
import math
from types import MappingProxyType

import numpy as np

from .errors import InputFileError, ParameterError
from .textfiles import parse_csv_text, read_text_file

__all__ = [
    "FMU_ROAD_MODES",
    "ISO8608_CLASS_GD_N0",
    "ISO8608_CLASS_LIMITS",
    "ISO8608_DEFAULT_N_MAX",
    "ISO8608_DEFAULT_N_MIN",
    "ISO8608_N0",
    "ISO8608_WAVINESS",
    "ROAD_MODES",
    "WHEELS",
    "BumpProfile",
    "HarmonicRoad",
    "ProfileRoad",
    "RoadInput",
    "SpatialProfile",
    "SweepRoad",
    "TabulatedProfile",
    "bump_road",
    "harmonic_road",
    "iso8608_band_variance",
    "iso8608_gd_n0",
    "iso8608_profile",
    "iso8608_psd",
    "iso8608_rms",
    "iso8608_road",
    "measured_road",
    "octave_bands",
    "parse_profile_text",
    "read_profile_file",
    "road_from_parameters",
    "road_from_settings",
    "sweep_road",
]

WHEELS = ("fl", "fr", "rl", "rr")

# --- ISO 8608 -----------------------------------------------------------------

#: reference spatial frequency n0 [cycles/m] (ISO 8608:2016, clause 5.2)
ISO8608_N0 = 0.1
#: waviness exponent w [-] of the class PSDs (ISO 8608:2016, clause 5.2)
ISO8608_WAVINESS = 2.0

#: class value Gd(n0) [m^3]: geometric mean of the class limits,
#: from ``iso8608_road_classes.csv`` column ``Gd_n0_geomean_1e-6_m3``.
#: (The upper limit is NOT the class value.)
ISO8608_CLASS_GD_N0 = MappingProxyType(
    {
        "A": 16e-6,
        "B": 64e-6,
        "C": 256e-6,
        "D": 1024e-6,
        "E": 4096e-6,
        "F": 16384e-6,
        "G": 65536e-6,
        "H": 262144e-6,
    }
)

#: class limits (lower, upper) of Gd(n0) [m^3], same CSV; ``None`` = open.
ISO8608_CLASS_LIMITS = MappingProxyType(
    {
        "A": (None, 32e-6),
        "B": (32e-6, 128e-6),
        "C": (128e-6, 512e-6),
        "D": (512e-6, 2048e-6),
        "E": (2048e-6, 8192e-6),
        "F": (8192e-6, 32768e-6),
        "G": (32768e-6, 131072e-6),
        "H": (131072e-6, None),
    }
)

#: default generated spatial-frequency range [cycles/m] (wavelengths 0.35-91 m)
ISO8608_DEFAULT_N_MIN = 0.011
ISO8608_DEFAULT_N_MAX = 2.83


def iso8608_gd_n0(road_class) -> float:
    """Class value ``Gd(n0)`` [m^3] of an ISO 8608 class ``"A"``..``"H"``.

    A positive number is accepted as ``Gd(n0)`` itself [m^3].
    """
    if isinstance(road_class, str):
        key = road_class.strip().upper()
        if key not in ISO8608_CLASS_GD_N0:
            raise ParameterError(
                f"road_class {road_class!r} is not an ISO 8608 class; valid: {', '.join(ISO8608_CLASS_GD_N0)}"
            )
        return ISO8608_CLASS_GD_N0[key]
    try:
        g = float(road_class)
    except (TypeError, ValueError):
        raise ParameterError(
            f"road_class must be one of {', '.join(ISO8608_CLASS_GD_N0)} or a positive Gd(n0) in m^3, "
            f"got {road_class!r}"
        ) from None
    if not (g > 0 and math.isfinite(g)):
        raise ParameterError(f"Gd(n0) must be a positive finite number of m^3, got {road_class!r}")
    return g


def iso8608_psd(n, road_class="C", waviness: float = ISO8608_WAVINESS):
    """One-sided displacement PSD ``Gd(n) = Gd(n0) (n/n0)^-w`` [m^3].

    ``n`` in cycles/m (> 0). ISO 8608:2016 clause 5.2.
    """
    g0 = iso8608_gd_n0(road_class)
    n = np.asarray(n, dtype=float)
    return g0 * (n / ISO8608_N0) ** (-waviness)


def iso8608_band_variance(n_low: float, n_high: float, road_class="C", waviness: float = ISO8608_WAVINESS) -> float:
    """Closed-form ``integral of Gd(n) dn`` from ``n_low`` to ``n_high`` [m^2]
    (cycles/m limits)."""
    g0 = iso8608_gd_n0(road_class)
    if not (0 < n_low <= n_high):
        raise ParameterError(f"band limits must satisfy 0 < n_low <= n_high, got {n_low!r}, {n_high!r}")
    w = waviness
    if abs(w - 1.0) < 1e-12:
        return g0 * ISO8608_N0 * math.log(n_high / n_low)
    return g0 * ISO8608_N0**w * (n_high ** (1 - w) - n_low ** (1 - w)) / (1 - w)


def iso8608_rms(road_class="C", n_min: float = ISO8608_DEFAULT_N_MIN, n_max: float = ISO8608_DEFAULT_N_MAX) -> float:
    """R.m.s. elevation [m] of a class over ``[n_min, n_max]`` cycles/m
    (class C over 0.011-2.83 c/m: 15.2 mm, reference CSV header)."""
    return math.sqrt(iso8608_band_variance(n_min, n_max, road_class))


def octave_bands(n_min: float, n_max: float) -> list:
    """Octave bands ``[(lo, hi), ...]`` tiling ``[n_min, n_max]``: edges
    ``n_min * 2^k``; a last fragment narrower than half an octave is merged
    into the band before it."""
    if not (0 < n_min < n_max):
        raise ParameterError(f"need 0 < n_min < n_max, got {n_min!r}, {n_max!r}")
    edges = [n_min]
    while edges[-1] * 2 < n_max:
        edges.append(edges[-1] * 2)
    if len(edges) > 1 and n_max / edges[-1] < math.sqrt(2):
        edges.pop()
    edges.append(n_max)
    return list(itertools.pairwise(edges))


# --- spatial profiles -----------------------------------------------------------


class SpatialProfile:
    """Elevation of one track as a function of road distance ``x`` [m].

    Subclasses give ``at(x) -> (z, dz/dx)`` for a Python float and
    ``evaluate(x) -> (z, dz/dx)`` for arrays.
    """

    #: highest spatial frequency the profile contains [cycles/m] (set by each subclass)
    max_spatial_frequency = 0.0

    def at(self, x: float):  # pragma: no cover - interface
        raise NotImplementedError

    def evaluate(self, x):  # pragma: no cover - interface
        raise NotImplementedError


class TabulatedProfile(SpatialProfile):
    """Piecewise-polynomial profile on knots ``x`` [m] with values ``z`` [m].

    ``kind="hermite"`` uses the given knot slopes ``slope`` [m/m] (cubic
    Hermite, C1); ``kind="cubic"`` computes slopes by three-point finite
    differences (C1, passes through the data); ``kind="linear"`` joins the
    points by straight lines. The slope returned is the exact derivative of
    the elevation returned.

    ``periodic=True`` (uniform knots only; ``z[0]`` must equal ``z[-1]``)
    repeats the profile with period ``x[-1] - x[0]``; otherwise the end
    values are held outside ``[x[0], x[-1]]`` with zero slope.
    """

    def __init__(self, x, z, slope=None, kind: str = "linear", periodic: bool = False, name: str = "profile"):
        try:
            x = np.asarray(x, dtype=float)
            z = np.asarray(z, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{name}: distance and elevation must be arrays of numbers ({exc})") from None
        _check_profile_arrays(x, z, name)
        if kind not in ("linear", "cubic", "hermite"):
            raise ParameterError(f"{name}: interpolation {kind!r} unknown; valid: linear, cubic, hermite")
        if kind == "hermite":
            if slope is None:
                raise ParameterError(f"{name}: kind='hermite' needs the knot slopes")
            slope = np.asarray(slope, dtype=float)
            if slope.shape != x.shape or not np.all(np.isfinite(slope)):
                raise ParameterError(f"{name}: slopes must be finite and have the shape of the distances {x.shape}")
        elif kind == "cubic":
            slope = _three_point_slopes(x, z)
        self.kind = kind
        self.periodic = bool(periodic)
        self.x = x
        self.z = z
        self.slope = slope
        self.x0 = float(x[0])
        self.x1 = float(x[-1])
        steps = np.diff(x)
        self.uniform = bool(np.allclose(steps, steps[0], rtol=1e-9, atol=0.0))
        self.dx = float(steps[0]) if self.uniform else None
        self.n_intervals = len(x) - 1
        if self.periodic:
            if not self.uniform:
                raise ParameterError(f"{name}: a periodic profile needs uniformly spaced distances")
            if abs(z[0] - z[-1]) > 1e-12 * max(1.0, float(np.abs(z).max())):
                raise ParameterError(f"{name}: a periodic profile needs z[0] == z[-1]")
        self.period = self.x1 - self.x0
        # sampled data: up to the Nyquist frequency of its finest spacing (a generated profile sets its own)
        self.max_spatial_frequency = float(0.5 / np.min(steps))
        # pure-Python lists would double memory; .item() on arrays is fast enough
        self._z = z
        self._m = slope

    # scalar path ---------------------------------------------------------------
    def at(self, x: float):
        x0 = self.x0
        if self.periodic:
            u = ((x - x0) % self.period) / self.dx
        else:
            if x <= x0:
                return self._z.item(0), 0.0
            if x >= self.x1:
                return self._z.item(self.n_intervals), 0.0
            if self.uniform:
                u = (x - x0) / self.dx
            else:
                j = int(np.searchsorted(self.x, x, side="right")) - 1
                h = self.x.item(j + 1) - self.x.item(j)
                return self._piece(j, (x - self.x.item(j)) / h, h)
        i = int(u)
        if i >= self.n_intervals:
            i = self.n_intervals - 1
        return self._piece(i, u - i, self.dx)

    def _piece(self, i: int, s: float, h: float):
        z0 = self._z.item(i)
        z1 = self._z.item(i + 1)
        if self.kind == "linear":
            return z0 + (z1 - z0) * s, (z1 - z0) / h
        m0 = self._m.item(i) * h
        m1 = self._m.item(i + 1) * h
        s2 = s * s
        s3 = s2 * s
        z = (2 * s3 - 3 * s2 + 1) * z0 + (s3 - 2 * s2 + s) * m0 + (3 * s2 - 2 * s3) * z1 + (s3 - s2) * m1
        dz = ((6 * s2 - 6 * s) * (z0 - z1) + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1) / h
        return z, dz

    # vector path -----------------------------------------------------------------
    def evaluate(self, x):
        x = np.asarray(x, dtype=float)
        if self.periodic:
            u = np.mod(x - self.x0, self.period) / self.dx
            i = np.minimum(u.astype(np.int64), self.n_intervals - 1)
            s = u - i
            h = self.dx
            outside = None
        else:
            xc = np.clip(x, self.x0, self.x1)
            if self.uniform:
                u = (xc - self.x0) / self.dx
                i = np.minimum(u.astype(np.int64), self.n_intervals - 1)
                s = u - i
                h = self.dx
            else:
                i = np.clip(np.searchsorted(self.x, xc, side="right") - 1, 0, self.n_intervals - 1)
                h = self.x[i + 1] - self.x[i]
                s = (xc - self.x[i]) / h
            outside = (x <= self.x0) | (x >= self.x1)
        z0 = self.z[i]
        z1 = self.z[i + 1]
        if self.kind == "linear":
            z = z0 + (z1 - z0) * s
            dz = (z1 - z0) / h
        else:
            m0 = self.slope[i] * h
            m1 = self.slope[i + 1] * h
            s2 = s * s
            s3 = s2 * s
            z = (2 * s3 - 3 * s2 + 1) * z0 + (s3 - 2 * s2 + s) * m0 + (3 * s2 - 2 * s3) * z1 + (s3 - s2) * m1
            dz = ((6 * s2 - 6 * s) * (z0 - z1) + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1) / h
        dz = np.broadcast_to(dz, z.shape).copy()
        if outside is not None and np.any(outside):
            dz[outside] = 0.0
        return z, dz


def _cubic_coefficients(p: TabulatedProfile) -> np.ndarray:
    """``(n_intervals, 4)`` coefficients ``c`` of ``z = c0 + c1 s + c2 s^2 + c3 s^3``
    on each interval of a uniform Hermite profile, ``s`` in [0, 1]."""
    h = p.dx
    z0, z1 = p.z[:-1], p.z[1:]
    m0, m1 = p.slope[:-1] * h, p.slope[1:] * h
    return np.column_stack([z0, m0, 3 * (z1 - z0) - 2 * m0 - m1, 2 * (z0 - z1) + m0 + m1])


def _check_profile_arrays(x, z, name):
    if x.ndim != 1 or z.ndim != 1:
        raise ParameterError(f"{name}: distance and elevation must be 1-D arrays, got shapes {x.shape} and {z.shape}")
    if x.shape != z.shape:
        raise ParameterError(f"{name}: distance has {x.size} points but elevation has {z.size}; they must match")
    if x.size < 2:
        raise ParameterError(f"{name}: a profile needs at least 2 points, got {x.size}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise ParameterError(f"{name}: distance is not finite at index {int(bad[0])} (value {x[bad[0]]!r})")
    bad = np.flatnonzero(~np.isfinite(z))
    if bad.size:
        raise ParameterError(f"{name}: elevation is not finite at index {int(bad[0])} (value {z[bad[0]]!r})")
    bad = np.flatnonzero(np.diff(x) <= 0)
    if bad.size:
        j = int(bad[0])
        raise ParameterError(
            f"{name}: distance must be strictly increasing; x[{j + 1}] = {x[j + 1]!r} m "
            f"does not exceed x[{j}] = {x[j]!r} m"
        )


def _three_point_slopes(x, z):
    """Slopes of the parabola through each point and its neighbours
    (one-sided at the ends)."""
    n = x.size
    m = np.empty(n)
    if n == 2:
        m[:] = (z[1] - z[0]) / (x[1] - x[0])
        return m
    h = np.diff(x)
    d = np.diff(z) / h
    h0, h1 = h[:-1], h[1:]
    m[1:-1] = (h1 * d[:-1] + h0 * d[1:]) / (h0 + h1)
    m[0] = d[0]
    m[-1] = d[-1]
    return m


class BumpProfile(SpatialProfile):
    """Half-sine bump ``z = height * sin(pi (x - position) / length)`` for
    ``position <= x <= position + length``, zero elsewhere.

    Parameters
    ----------
    height : float
        Bump height [m] (negative for a pothole).
    length : float
        Bump length along the road [m], > 0.
    position : float
        Road distance where the bump starts [m].
    """

    def __init__(self, height: float, length: float, position: float):
        for key, val in (("height", height), ("length", length), ("position", position)):
            if not _finite(val):
                raise ParameterError(f"bump {key} must be a finite number, got {val!r}")
        if not length > 0:
            raise ParameterError(f"bump length must be > 0 m, got {length!r}")
        self.height = float(height)
        self.length = float(length)
        self.position = float(position)
        self._k = math.pi / self.length
        self.max_spatial_frequency = 0.5 / self.length if self.height else 0.0  # a half sine over length

    def at(self, x: float):
        s = x - self.position
        if s < 0.0 or s > self.length:
            return 0.0, 0.0
        a = self._k * s
        return self.height * math.sin(a), self.height * self._k * math.cos(a)

    def evaluate(self, x):
        x = np.asarray(x, dtype=float)
        s = x - self.position
        inside = (s >= 0) & (s <= self.length)
        a = self._k * s
        z = np.where(inside, self.height * np.sin(a), 0.0)
        dz = np.where(inside, self.height * self._k * np.cos(a), 0.0)
        return z, dz


#: largest number of knots of a generated profile (~100 km at dx = 0.05 m; ~200 MB of tables)
_MAX_PROFILE_POINTS = 2**21


def iso8608_profile(
    road_class="C",
    length: float | None = None,
    seed: int = 0,
    n_min: float = ISO8608_DEFAULT_N_MIN,
    n_max: float = ISO8608_DEFAULT_N_MAX,
    dx: float = 0.05,
    min_lines_per_octave: int = 32,
    tracks: int = 2,
):
    """Periodic random profiles with the ISO 8608 PSD of a class.

    Sum of cosines on the uniform grid of spatial frequencies ``n_k = k / L``
    (``L`` the period): ``z(x) = sum_k A_k cos(2 pi n_k x + phi_k)`` with
    deterministic amplitudes ``A_k = sqrt(2 * integral of Gd over the bin of
    n_k clipped to [n_min, n_max])`` and phases uniform in ``[0, 2 pi)``
    drawn from ``numpy.random.default_rng`` (one independent stream per
    track, spawned from ``seed``). The variance over one period is therefore
    exactly the closed-form integral of ``Gd`` over ``[n_min, n_max]``. The
    sum is evaluated by an inverse FFT on the grid ``x = j dx`` together with
    its exact slope; between knots the profile is the cubic Hermite
    interpolant of these values and slopes.

    Parameters
    ----------
    road_class : str or float
        ISO 8608 class ``"A"``..``"H"`` or ``Gd(n0)`` [m^3].
    length : float, optional
        Road length needed [m]; the period is at least this and at least
        ``min_lines_per_octave / n_min`` (so the lowest octave holds that
        many spectral lines). The profile repeats beyond one period.
    seed : int
        Seed of the phases [-]; same seed, same profile.
    n_min, n_max : float
        Generated spatial-frequency range [cycles/m].
    dx : float
        Knot spacing [m]; must satisfy ``n_max * dx <= 0.25`` (at least four
        knots per shortest wavelength).
    tracks : int
        Number of independent tracks (2 = left, right).

    Returns
    -------
    list of TabulatedProfile
        One periodic profile per track.
    """
    g0 = iso8608_gd_n0(road_class)
    for key, val in (("n_min", n_min), ("n_max", n_max), ("dx", dx)):
        if not (_finite(val) and val > 0):
            raise ParameterError(f"{key} must be a positive finite number, got {val!r}")
    if not n_min < n_max:
        raise ParameterError(f"n_min ({n_min} cycles/m) must be below n_max ({n_max} cycles/m)")
    if n_max * dx > 0.25:
        raise ParameterError(f"dx = {dx} m is too coarse for n_max = {n_max} cycles/m; use dx <= {0.25 / n_max:.4g} m")
    if length is not None and not (_finite(length) and length > 0):
        raise ParameterError(f"length must be a positive finite number of metres, got {length!r}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    period = max(float(length or 0.0), min_lines_per_octave / n_min)
    n_points = math.ceil(period / dx)
    if n_points > _MAX_PROFILE_POINTS:
        raise ParameterError(
            f"an ISO 8608 profile of {period:.0f} m at dx = {dx} m needs {n_points} knots, more than "
            f"{_MAX_PROFILE_POINTS}; use a shorter length (the profile repeats after one period) or a larger dx"
        )
    n_points += n_points % 2
    period = n_points * dx
    dn = 1.0 / period
    k = np.arange(n_points // 2 + 1)
    n = k * dn
    # bin [n - dn/2, n + dn/2] clipped to [n_min, n_max]; integral of Gd in closed form
    lo = np.clip(n - dn / 2, n_min, n_max)
    hi = np.clip(n + dn / 2, n_min, n_max)
    w = ISO8608_WAVINESS
    var = np.zeros_like(n)
    ok = hi > lo
    var[ok] = g0 * ISO8608_N0**w * (hi[ok] ** (1 - w) - lo[ok] ** (1 - w)) / (1 - w)
    amp = np.sqrt(2.0 * var)
    amp[-1] = 0.0  # keep the Nyquist line out (it is far above n_max anyway)
    x = np.arange(n_points + 1) * dx
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(tracks)]
    profiles = []
    for t, rng in enumerate(rngs):
        phase = rng.uniform(0.0, 2.0 * np.pi, size=n.size)
        spec = 0.5 * n_points * amp * np.exp(1j * phase)
        z = np.fft.irfft(spec, n=n_points)
        slope = np.fft.irfft(2j * np.pi * n * spec, n=n_points)
        z = np.append(z, z[0])
        slope = np.append(slope, slope[0])
        track = TabulatedProfile(x, z, slope, kind="hermite", periodic=True, name=f"ISO 8608 track {t}")
        track.max_spatial_frequency = float(n_max)  # the spectrum ends there
        profiles.append(track)
    return profiles


# --- road inputs at the four wheels ------------------------------------------------


def _finite(v) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def _check_number(key, value, minimum=None, strict=True):
    if not _finite(value) or isinstance(value, bool):
        raise ParameterError(f"{key} must be a finite number, got {value!r}")
    value = float(value)
    if minimum is not None:
        if strict and not value > minimum:
            raise ParameterError(f"{key} must be > {minimum}, got {value!r}")
        if not strict and not value >= minimum:
            raise ParameterError(f"{key} must be >= {minimum}, got {value!r}")
    return value


class RoadInput:
    """Road elevation [m] and rate [m/s] at the wheels fl, fr, rl, rr."""

    wheels = WHEELS
    mode = "none"

    def values(self, t: float) -> tuple:
        """``(z_fl, z_fr, z_rl, z_rr, v_fl, v_fr, v_rl, v_rr)`` at time ``t`` [s]
        as Python floats: elevation [m] then rate [m/s]."""
        raise NotImplementedError  # pragma: no cover

    def evaluate(self, t):
        """Elevation [m] and rate [m/s] at times ``t`` [s]: two arrays of
        shape ``(nt, 4)``, columns fl, fr, rl, rr."""
        raise NotImplementedError  # pragma: no cover

    def elevation(self, t):
        return self.evaluate(t)[0]

    def rate(self, t):
        return self.evaluate(t)[1]

    def highest_frequency(self) -> float:
        """Highest frequency [Hz] the road excites the wheels with (a
        communication step must resolve it)."""
        raise NotImplementedError  # pragma: no cover - interface

    def excitation_note(self) -> str:
        """Where :meth:`highest_frequency` comes from, in a few words."""
        return ""


class _TimeSignalRoad(RoadInput):
    """A signal of time, the same on both tracks (right optionally shifted
    in phase), rear optionally delayed by ``wheelbase / speed``."""

    def __init__(self, rear_delay: float):
        self.rear_delay = float(rear_delay)

    def _signal(self, t: float, right: bool):  # (z, v) for a float
        raise NotImplementedError  # pragma: no cover

    def _signal_array(self, t, right: bool):
        raise NotImplementedError  # pragma: no cover

    def values(self, t: float) -> tuple:
        t = float(t)
        tr = t - self.rear_delay
        zfl, vfl = self._signal(t, False)
        zfr, vfr = self._signal(t, True)
        zrl, vrl = self._signal(tr, False)
        zrr, vrr = self._signal(tr, True)
        return zfl, zfr, zrl, zrr, vfl, vfr, vrl, vrr

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        cols = [
            self._signal_array(t, False),
            self._signal_array(t, True),
            self._signal_array(t - self.rear_delay, False),
            self._signal_array(t - self.rear_delay, True),
        ]
        return np.stack([c[0] for c in cols], axis=1), np.stack([c[1] for c in cols], axis=1)


class HarmonicRoad(_TimeSignalRoad):
    """``z = amplitude * sin(2 pi f t + phase)`` at every wheel.

    Parameters
    ----------
    amplitude : float
        Elevation amplitude [m] (the study uses 0.025 m).
    frequency : float
        Frequency [Hz], > 0.
    rear_delay : float
        Delay of the rear wheels [s] (0 = all four in phase).
    right_phase : float
        Phase of the right wheels relative to the left [deg] (180 = roll).
    """

    mode = "harmonic"

    def __init__(self, amplitude: float, frequency: float, rear_delay: float = 0.0, right_phase: float = 0.0):
        self.amplitude = _check_number("amplitude", amplitude)
        self.frequency = _check_number("frequency", frequency, 0.0)
        super().__init__(_check_number("rear_delay", rear_delay, 0.0, strict=False))
        self.right_phase = _check_number("right_phase", right_phase)
        self._w = 2.0 * math.pi * self.frequency
        self._pr = math.radians(self.right_phase)

    def highest_frequency(self) -> float:
        return self.frequency

    def excitation_note(self) -> str:
        return f"harmonic at {self.frequency:g} Hz"

    def _signal(self, t, right):
        a = self._w * t + (self._pr if right else 0.0)
        return self.amplitude * math.sin(a), self.amplitude * self._w * math.cos(a)

    def _signal_array(self, t, right):
        a = self._w * t + (self._pr if right else 0.0)
        return self.amplitude * np.sin(a), self.amplitude * self._w * np.cos(a)


class SweepRoad(_TimeSignalRoad):
    """Swept sine ``z = amplitude * sin(phi(t))`` from ``f0`` to ``f1`` [Hz]
    over ``duration`` [s], starting at ``t = 0`` (zero before).

    ``law="linear"``: ``f(t) = f0 + (f1 - f0) t / T``;
    ``law="log"``: ``f(t) = f0 (f1/f0)^(t/T)``; ``phi' = 2 pi f(t)``,
    ``phi(0) = 0``. After ``duration`` the sine continues at ``f1`` with
    continuous phase. Rate is ``amplitude * cos(phi) * 2 pi f(t)``.
    """

    mode = "sweep"

    def __init__(
        self, amplitude: float, f0: float, f1: float, duration: float, law: str = "linear", rear_delay: float = 0.0
    ):
        self.amplitude = _check_number("amplitude", amplitude)
        self.f0 = _check_number("f0", f0, 0.0)
        self.f1 = _check_number("f1", f1, 0.0)
        self.duration = _check_number("duration", duration, 0.0)
        if law not in ("linear", "log"):
            raise ParameterError(f"sweep law {law!r} unknown; valid: linear, log")
        if law == "log" and self.f0 == self.f1:
            law = "linear"  # constant frequency: identical, and avoids log(1) = 0
        self.law = law
        super().__init__(_check_number("rear_delay", rear_delay, 0.0, strict=False))
        T = self.duration
        if law == "linear":
            self._phi_end = 2 * math.pi * (self.f0 * T + 0.5 * (self.f1 - self.f0) * T)
        else:
            self._r = math.log(self.f1 / self.f0)
            self._phi_end = 2 * math.pi * self.f0 * T / self._r * (self.f1 / self.f0 - 1.0)

    def highest_frequency(self) -> float:
        return max(self.f0, self.f1)

    def excitation_note(self) -> str:
        return f"sweep {self.f0:g} to {self.f1:g} Hz"

    def frequency(self, t):
        """Instantaneous frequency [Hz] at time ``t`` [s] (array or float)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        if self.law == "linear":
            return self.f0 + (self.f1 - self.f0) * t / self.duration
        return self.f0 * np.exp(self._r * t / self.duration)

    def _signal(self, t, right):
        if t < 0.0:
            return 0.0, 0.0
        T = self.duration
        if t >= T:
            phi = self._phi_end + 2 * math.pi * self.f1 * (t - T)
            f = self.f1
        elif self.law == "linear":
            phi = 2 * math.pi * (self.f0 * t + 0.5 * (self.f1 - self.f0) * t * t / T)
            f = self.f0 + (self.f1 - self.f0) * t / T
        else:
            e = math.exp(self._r * t / T)
            phi = 2 * math.pi * self.f0 * T / self._r * (e - 1.0)
            f = self.f0 * e
        return self.amplitude * math.sin(phi), self.amplitude * 2 * math.pi * f * math.cos(phi)

    def _signal_array(self, t, right):
        T = self.duration
        tc = np.clip(t, 0.0, T)
        if self.law == "linear":
            phi = 2 * np.pi * (self.f0 * tc + 0.5 * (self.f1 - self.f0) * tc * tc / T)
            f = self.f0 + (self.f1 - self.f0) * tc / T
        else:
            e = np.exp(self._r * tc / T)
            phi = 2 * np.pi * self.f0 * T / self._r * (e - 1.0)
            f = self.f0 * e
        after = t > T
        phi = np.where(after, self._phi_end + 2 * np.pi * self.f1 * (t - T), phi)
        f = np.where(after, self.f1, f)
        before = t < 0
        z = np.where(before, 0.0, self.amplitude * np.sin(phi))
        v = np.where(before, 0.0, self.amplitude * 2 * np.pi * f * np.cos(phi))
        return z, v


class ProfileRoad(RoadInput):
    """Spatial profiles for the left and right tracks driven over at constant
    speed.

    Parameters
    ----------
    left, right : SpatialProfile
        Track profiles (elevation [m] against road distance [m]).
    speed : float
        Vehicle speed [m/s], >= 0.
    wheelbase : float
        Front-to-rear axle distance [m], > 0.
    start_position : float
        Road distance of the front axle at ``t = 0`` [m].
    fade_in : float
        Length [m] over which the profile is faded in, so that every wheel
        starts on zero elevation: the elevation is multiplied by the C1
        smoothstep ``w(u) = 3u^2 - 2u^3``, ``u = (x - start_position) /
        fade_in`` clipped to [0, 1] (0 = no fade). The rate includes the
        window's derivative, and the rear still sees the front delayed.
    """

    def __init__(
        self,
        left: SpatialProfile,
        right: SpatialProfile,
        speed: float,
        wheelbase: float,
        start_position: float = 0.0,
        mode: str = "profile",
        fade_in: float = 0.0,
    ):
        self.left = left
        self.right = right
        self.speed = _check_number("speed", speed, 0.0, strict=False)
        self.wheelbase = _check_number("wheelbase", wheelbase, 0.0)
        self.start_position = _check_number("start_position", start_position)
        self.mode = mode
        self.fade_in = _check_number("fade_in", fade_in, 0.0, strict=False)
        self._fused = None
        if (
            isinstance(left, TabulatedProfile)
            and isinstance(right, TabulatedProfile)
            and left.periodic
            and right.periodic
            and left.kind != "linear"
            and right.kind != "linear"
            and left.x.shape == right.x.shape
            and left.x0 == right.x0
            and left.dx == right.dx
        ):
            # scalar fast path: one row of per-interval cubic coefficients for both tracks
            # (a numpy row's .tolist() costs ~0.2 us; a list of lists would cost ~5x the memory)
            self._fused = np.ascontiguousarray(np.hstack([_cubic_coefficients(left), _cubic_coefficients(right)]))
            self._x0, self._dx, self._period, self._nint = left.x0, left.dx, left.period, left.n_intervals

    def highest_frequency(self) -> float:
        """``speed`` times the profiles' highest spatial frequency [Hz]."""
        return self.speed * max(self.left.max_spatial_frequency, self.right.max_spatial_frequency)

    def excitation_note(self) -> str:
        n = max(self.left.max_spatial_frequency, self.right.max_spatial_frequency)
        return f"{n:.4g} cycles/m of profile at {self.speed:.6g} m/s"

    def profile_extent(self):
        """``(first, last)`` road distance [m] both tracks are given on, or
        None for profiles without ends (periodic, analytic); outside it a
        measured profile's end values are held."""
        ends = []
        for p in (self.left, self.right):
            if not isinstance(p, TabulatedProfile) or p.periodic:
                return None
            ends.append((p.x0, p.x1))
        return max(a for a, _ in ends), min(b for _, b in ends)

    @property
    def rear_delay(self) -> float:
        """``wheelbase / speed`` [s] (infinite at zero speed)."""
        return self.wheelbase / self.speed if self.speed > 0 else math.inf

    def front_position(self, t):
        """Road distance of the front axle [m] at time ``t`` [s]."""
        return self.start_position + self.speed * np.asarray(t, dtype=float)

    def _window(self, x: float):
        u = (x - self.start_position) / self.fade_in
        if u <= 0.0:
            return 0.0, 0.0
        if u >= 1.0:
            return 1.0, 0.0
        return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / self.fade_in

    def _window_array(self, x):
        u = np.clip((x - self.start_position) / self.fade_in, 0.0, 1.0)
        return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / self.fade_in

    def values(self, t: float) -> tuple:
        zfl, zfr, zrl, zrr, vfl, vfr, vrl, vrr = self._raw_values(t)
        if self.fade_in == 0.0:
            return zfl, zfr, zrl, zrr, vfl, vfr, vrl, vrr
        v = self.speed
        xf = self.start_position + v * float(t)
        wf, dwf = self._window(xf)
        wr, dwr = self._window(xf - self.wheelbase)
        return (
            wf * zfl,
            wf * zfr,
            wr * zrl,
            wr * zrr,
            wf * vfl + v * dwf * zfl,
            wf * vfr + v * dwf * zfr,
            wr * vrl + v * dwr * zrl,
            wr * vrr + v * dwr * zrr,
        )

    def _raw_values(self, t: float) -> tuple:
        v = self.speed
        xf = self.start_position + v * float(t)
        xr = xf - self.wheelbase
        if self._fused is not None:
            out = []
            dx = self._dx
            for x in (xf, xr):
                u = ((x - self._x0) % self._period) / dx
                i = int(u)
                if i >= self._nint:
                    i = self._nint - 1
                s = u - i
                a0, a1, a2, a3, b0, b1, b2, b3 = self._fused[i].tolist()
                out.append(
                    (
                        a0 + s * (a1 + s * (a2 + s * a3)),
                        b0 + s * (b1 + s * (b2 + s * b3)),
                        v * (a1 + s * (2 * a2 + 3 * s * a3)) / dx,
                        v * (b1 + s * (2 * b2 + 3 * s * b3)) / dx,
                    )
                )
            (zfl, zfr, vfl, vfr), (zrl, zrr, vrl, vrr) = out
            return zfl, zfr, zrl, zrr, vfl, vfr, vrl, vrr
        zfl, sfl = self.left.at(xf)
        zfr, sfr = self.right.at(xf)
        zrl, srl = self.left.at(xr)
        zrr, srr = self.right.at(xr)
        return zfl, zfr, zrl, zrr, v * sfl, v * sfr, v * srl, v * srr

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        xf = self.start_position + self.speed * t
        xr = xf - self.wheelbase
        cols = [self.left.evaluate(xf), self.right.evaluate(xf), self.left.evaluate(xr), self.right.evaluate(xr)]
        Z = np.stack([c[0] for c in cols], axis=1)
        V = self.speed * np.stack([c[1] for c in cols], axis=1)
        if self.fade_in > 0.0:
            wf, dwf = self._window_array(xf)
            wr, dwr = self._window_array(xr)
            W = np.stack([wf, wf, wr, wr], axis=1)
            dW = np.stack([dwf, dwf, dwr, dwr], axis=1)
            V = W * V + self.speed * dW * Z
            Z = W * Z
        return Z, V


# --- factories (one place that validates settings) -----------------------------------


def _rear_delay(rear_delayed, speed, wheelbase):
    if not rear_delayed:
        return 0.0
    speed = _check_number("speed", speed, 0.0)
    wheelbase = _check_number("wheelbase", wheelbase, 0.0)
    return wheelbase / speed


def harmonic_road(
    amplitude: float = 0.025,
    frequency: float = 5.0,
    rear_delayed: bool = False,
    speed: float | None = None,
    wheelbase: float | None = None,
    right_phase: float = 0.0,
) -> HarmonicRoad:
    """Harmonic excitation [m, Hz]; ``rear_delayed=True`` delays the rear by
    ``wheelbase / speed`` [s] (both then required, > 0)."""
    return HarmonicRoad(amplitude, frequency, _rear_delay(rear_delayed, speed, wheelbase), right_phase)


def sweep_road(
    amplitude: float = 0.01,
    f0: float = 0.5,
    f1: float = 20.0,
    duration: float = 60.0,
    law: str = "log",
    rear_delayed: bool = False,
    speed: float | None = None,
    wheelbase: float | None = None,
) -> SweepRoad:
    """Swept sine [m, Hz, Hz, s]; see :class:`SweepRoad`."""
    return SweepRoad(amplitude, f0, f1, duration, law, _rear_delay(rear_delayed, speed, wheelbase))


def iso8608_road(
    road_class="C",
    speed: float = 20.0,
    wheelbase: float = 2.885,
    seed: int = 0,
    length: float | None = None,
    n_min: float = ISO8608_DEFAULT_N_MIN,
    n_max: float = ISO8608_DEFAULT_N_MAX,
    dx: float = 0.05,
    start_position: float = 0.0,
    fade_in: float = 0.0,
) -> ProfileRoad:
    """ISO 8608 random road: independent left and right tracks (see
    :func:`iso8608_profile`), speed [m/s], wheelbase [m], seed.

    The default wheelbase is SET_A's ``a + b`` (1.189 + 1.696 m).
    ``fade_in`` [m]: see :class:`ProfileRoad` (0 = the profile starts at
    full height under every wheel).
    """
    left, right = iso8608_profile(road_class, length, seed, n_min, n_max, dx)
    road = ProfileRoad(left, right, speed, wheelbase, start_position, mode="iso8608", fade_in=fade_in)
    road.road_class = road_class
    road.seed = seed
    return road


def bump_road(
    height: float = 0.08,
    length: float = 0.5,
    position: float = 5.0,
    speed: float = 5.0,
    wheelbase: float = 2.885,
    tracks: str = "both",
    start_position: float = 0.0,
) -> ProfileRoad:
    """Half-sine bump of ``height`` [m] and ``length`` [m] starting at road
    distance ``position`` [m]; ``tracks`` = ``"both"``, ``"left"`` or
    ``"right"``."""
    bump = BumpProfile(height, length, position)
    flat = BumpProfile(0.0, 1.0, 0.0)
    if tracks not in ("both", "left", "right"):
        raise ParameterError(f"bump tracks {tracks!r} unknown; valid: both, left, right")
    left = bump if tracks in ("both", "left") else flat
    right = bump if tracks in ("both", "right") else flat
    return ProfileRoad(left, right, speed, wheelbase, start_position, mode="bump")


def measured_road(
    distance,
    left,
    right=None,
    speed: float = 20.0,
    wheelbase: float = 2.885,
    interpolation: str = "linear",
    start_position: float | None = None,
    fade_in: float = 0.0,
) -> ProfileRoad:
    """Measured profile from arrays: ``distance`` [m] strictly increasing,
    ``left`` and ``right`` elevation [m] (``right=None``: same as left).

    ``interpolation`` is ``"linear"`` or ``"cubic"`` (C1, through the data).
    ``start_position`` defaults to ``distance[0] + wheelbase`` so that every
    wheel starts on the profile; outside the profile the end values are held.
    """
    try:
        x = np.asarray(distance, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"measured profile: distance must be an array of numbers ({exc})") from None
    lp = TabulatedProfile(x, left, kind=interpolation, name="measured profile (left)")
    rp = lp if right is None else TabulatedProfile(x, right, kind=interpolation, name="measured profile (right)")
    wheelbase = _check_number("wheelbase", wheelbase, 0.0)
    if start_position is None:
        start_position = float(x[0]) + wheelbase
    return ProfileRoad(lp, rp, speed, wheelbase, start_position, mode="measured", fade_in=fade_in)


#: modes accepted by :func:`road_from_settings`
ROAD_MODES = MappingProxyType(
    {
        "harmonic": harmonic_road,
        "sweep": sweep_road,
        "iso8608": iso8608_road,
        "bump": bump_road,
        "measured": measured_road,
    }
)


def road_from_settings(mode: str, **settings) -> RoadInput:
    """Build a road from a mode name and keyword settings (as in a scenario
    file); unknown modes or keys raise :class:`ParameterError` listing the
    valid ones."""
    if mode not in ROAD_MODES:
        raise ParameterError(f"road mode {mode!r} unknown; valid: {', '.join(ROAD_MODES)}")
    factory = ROAD_MODES[mode]
    valid = [p for p in inspect.signature(factory).parameters]
    unknown = sorted(set(settings) - set(valid))
    if unknown:
        raise ParameterError(f"road mode {mode!r}: unknown setting(s) {', '.join(unknown)}; valid: {', '.join(valid)}")
    return factory(**settings)


def parse_profile_text(text: str, source: str = "profile") -> tuple:
    """Parse a measured profile given as CSV text (the caller reads the file).

    Format: ``#`` comment lines anywhere; a header row naming the columns
    ``distance`` [m], ``left`` [m] and optionally ``right`` [m] (any order,
    case-insensitive, a unit suffix like ``distance_m`` or ``left [m]`` is
    ignored; ``elevation`` is accepted for a single track); or no header and
    two or three numeric columns in that order. Returns
    ``(distance, left, right)`` arrays (``right`` is ``left`` for one track)
    checked as :func:`measured_road` would check them.

    Errors are :class:`ParameterError` naming ``source`` and the line.
    """
    try:
        table = parse_csv_text(text, source, header=False)
    except InputFileError:
        raise ParameterError(f"{source}: no data rows (expected columns distance, left[, right])") from None
    rows = list(table.rows())

    def is_number(c):
        try:
            float(c)
            return True
        except ValueError:
            return False

    first_line, first = rows[0]
    if all(is_number(c) for c in first):
        ncol = len(first)
        if ncol not in (2, 3):
            raise ParameterError(
                f"{source}, line {first_line}: {ncol} columns without a header; expected distance, left[, right]"
            )
        columns = {"distance": 0, "left": 1}
        if ncol == 3:
            columns["right"] = 2
        data = rows
    else:
        columns = {}
        for j, name in enumerate(first):
            key = name.lower().split("[")[0].split("(")[0].strip()
            for suffix in ("_m", " m"):
                key = key.removesuffix(suffix)
            key = {"elevation": "left", "x": "distance", "z_left": "left", "z_right": "right"}.get(key, key)
            if key in ("distance", "left", "right"):
                if key in columns:
                    raise ParameterError(f"{source}, line {first_line}: column {key!r} appears twice")
                columns[key] = j
        missing = [k for k in ("distance", "left") if k not in columns]
        if missing:
            raise ParameterError(
                f"{source}, line {first_line}: header {first!r} lacks {', '.join(missing)}; "
                "expected columns distance, left[, right] in metres"
            )
        data = rows[1:]
        ncol = len(first)
    if len(data) < 2:
        raise ParameterError(f"{source}: a profile needs at least 2 data rows, got {len(data)}")
    out = {k: np.empty(len(data)) for k in columns}
    for r, (lineno, cells) in enumerate(data):
        if len(cells) != ncol:
            raise ParameterError(f"{source}, line {lineno}: {len(cells)} values, expected {ncol}")
        for key, j in columns.items():
            try:
                out[key][r] = float(cells[j])
            except ValueError:
                raise ParameterError(f"{source}, line {lineno}: {key} value {cells[j]!r} is not a number") from None
    x, left = out["distance"], out["left"]
    right = out.get("right", left)
    _check_profile_arrays(x, left, f"{source} (left)")
    _check_profile_arrays(x, right, f"{source} (right)")
    for track, z in (("left", left), ("right", right)):
        top = float(np.max(np.abs(z)))
        if top > MAX_PROFILE_ELEVATION:
            raise ParameterError(
                f"{source}: {track} elevation reaches {top:g} m, beyond the +/- {MAX_PROFILE_ELEVATION:g} m a "
                "measured road profile stays within about its reference (MAX_PROFILE_ELEVATION); elevations "
                "must be in metres: a file in millimetres must be divided by 1000, an altitude profile detrended"
            )
    return x, left, right


#: the road FMU's ``mode`` values (:func:`road_from_parameters`)
FMU_ROAD_MODES = ("harmonic", "sweep", "iso8608", "bump", "csv")


#: largest |elevation| [m] a measured profile may have (from its reference): beyond it the
#: file is taken to be in other units (millimetres) or an undetrended altitude
MAX_PROFILE_ELEVATION = 1.0


def read_profile_file(path, what: str = "road profile file") -> tuple:
    """``(distance, left, right)`` [m] from a measured-profile CSV file
    (format: :func:`parse_profile_text`). The core's one file read: an FMU
    carrying only the core must read a profile exactly as the host does.
    Errors are :class:`ParameterError` naming ``what`` and the file."""
    name = str(path)
    try:
        text = read_text_file(name, what)
    except FileNotFoundError:
        raise ParameterError(f"{what} {name!r} does not exist") from None
    except InputFileError as exc:
        raise ParameterError(str(exc)) from None
    return parse_profile_text(text, source=f"{what} {name!r}")


def road_from_parameters(s) -> RoadInput:
    """The road for the road FMU's parameter values ``s`` (a mapping by FMU
    parameter name; ``mode`` one of :data:`FMU_ROAD_MODES`): the one mapping
    for the road FMU and the monolithic reference. Mode ``csv`` reads
    ``profile_file`` (:func:`read_profile_file`)."""
    mode = s["mode"]
    if mode == "harmonic":
        return harmonic_road(
            s["amplitude"], s["frequency"], s["rear_delayed"], s["speed"], s["wheelbase"], s["right_phase"]
        )
    if mode == "sweep":
        road = sweep_road(
            s["amplitude"],
            s["sweep_f0"],
            s["sweep_f1"],
            s["sweep_duration"],
            s["sweep_law"],
            s["rear_delayed"],
            s["speed"],
            s["wheelbase"],
        )
        if s["right_phase"]:
            raise ParameterError("right_phase is not supported in sweep mode; set it to 0")
        return road
    if mode == "iso8608":
        return iso8608_road(
            s["road_class"],
            speed=s["speed"],
            wheelbase=s["wheelbase"],
            seed=int(s["seed"]),
            length=s["length"] or None,
            start_position=s["start_position"],
            fade_in=s["fade_in"],
        )
    if mode == "bump":
        return bump_road(
            s["bump_height"],
            s["bump_length"],
            s["bump_position"],
            speed=s["speed"],
            wheelbase=s["wheelbase"],
            tracks=s["bump_tracks"],
            start_position=s["start_position"],
        )
    if mode == "csv":
        name = str(s["profile_file"]).strip()
        if not name:
            raise ParameterError(
                "mode csv needs profile_file: the path of a CSV with columns distance, left[, right] [m]"
            )
        x, left, right = read_profile_file(name, what="profile_file")
        start = s["start_position"] if s["start_position"] != 0 else None
        return measured_road(
            x,
            left,
            right,
            speed=s["speed"],
            wheelbase=s["wheelbase"],
            interpolation=s["interpolation"],
            start_position=start,
            fade_in=s["fade_in"],
        )
    raise ParameterError(f"mode {mode!r} unknown; valid: {', '.join(FMU_ROAD_MODES)}")
