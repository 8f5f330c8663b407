"""ISO 2631-1 evaluation as a signal flows (numpy only): the evaluator FMU's engine.

The offline evaluation (``ridecomfort_analysis.iso2631.evaluate``) filters a whole
record with the digital weighting filter of :func:`ridecomfort_core.iso2631.design_sos`
at the record's sampling rate and then computes its metrics. This module does
the same sample by sample, so that a co-simulation host can read the verdict
while the simulation runs:

* :class:`SampleClock` turns communication points ``(t, value)`` into samples
  on a uniform grid ``t0 + k / fs``: a sample that falls between two
  communication points is the straight line between them (at ``fs`` = 1 /
  communication step the samples *are* the communication points);
* :class:`ChannelMeter` weights one axis's samples with exactly the digital
  filter the offline evaluation uses at that rate and keeps, from the discard
  time on, the sums behind a_w (Eq. (1)), VDV (Eq. (5)), the peak, and the
  linear running r.m.s. over the integration time (Eq. (2)) with its maximum,
  the MTVV (Eq. (4));
* :func:`comfort_class`, :func:`zone_index`, :func:`daily_exposure`: Annex C,
  Annex B and Directive 2002/44/EC on the accumulated values.

Because the filter and the sums are those of the offline evaluation, the
final values equal ``evaluate`` on the same samples to rounding; what a host
adds is which samples it hands over (see ``fmus/iso2631/README.md``).
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from .errors import ParameterError
from .iso2631 import SosFilter, design_sos, get_weighting

__all__ = [
    "AUTO_K",
    "AXES",
    "B1_ANCHOR",
    "DIRECTIVE",
    "EVALUATOR_WEIGHTINGS",
    "LOCATIONS",
    "VDV_ZONE",
    "ChannelMeter",
    "SampleClock",
    "comfort_class",
    "daily_exposure",
    "evaluation_plan",
    "factor_table",
    "sample_rate_for_step",
    "zone_index",
]

#: Annex B anchors: Eq. (B.1) caution zone 0.45-0.90 m/s2 at 8 h
B1_ANCHOR = (0.45, 0.90, 8.0)
#: Annex B Eq. (B.2): VDV caution zone 8.5-17 m/s1.75
VDV_ZONE = (8.5, 17.0)
#: Directive 2002/44/EC Art. 3: A(8) action/limit [m/s2], VDV action/limit [m/s1.75]
DIRECTIVE = MappingProxyType({"A8_action": 0.5, "A8_limit": 1.15, "VDV_action": 9.1, "VDV_limit": 21.0})


class SampleClock:
    """Samples on the grid ``t0 + k / fs`` [s] from communication points.

    :meth:`feed` takes the values at a communication time ``t`` and returns
    the samples of every grid time in ``(t_last, t]`` (the first call: the
    grid times in ``[t0, t]``), each the straight line between the previous
    communication point and this one (the first communication point's
    values before it). Grid times are computed as ``t0 + k / fs``, never
    accumulated; a grid time within ``1e-9 / fs`` of ``t`` counts as ``t``.
    """

    def __init__(self, fs: float, t0: float = 0.0):
        fs = float(fs)
        if not (math.isfinite(fs) and fs > 0):
            raise ParameterError(f"sample rate must be a positive number of Hz, got {fs!r}")
        self.fs = fs
        self.t0 = float(t0)
        self.k = 0  # next sample index
        self.t_prev = None
        self.v_prev = None

    def feed(self, t: float, values) -> list:
        t = float(t)
        v = [float(x) for x in values]
        last = math.floor((t - self.t0) * self.fs + 1e-9)
        k = self.k
        if last == k and abs(self.t0 + k / self.fs - t) <= 1e-9 / self.fs:  # one sample, at t itself
            self.k, self.t_prev, self.v_prev = k + 1, t, v
            return [v]
        out = []
        if self.t_prev is None:
            self.t_prev, self.v_prev = t, v
        span = t - self.t_prev
        prev = self.v_prev
        while k <= last:
            tk = self.t0 + k / self.fs
            if span > 0:
                w = min(max((tk - self.t_prev) / span, 0.0), 1.0)
                out.append([a + w * (b - a) for a, b in zip(prev, v)])
            else:
                out.append(list(v))
            k += 1
        self.k, self.t_prev, self.v_prev = k, t, v
        return out

    def get_state(self) -> dict:
        return {
            "k": self.k,
            "t_prev": self.t_prev,
            "v_prev": None if self.v_prev is None else list(self.v_prev),
        }

    def set_state(self, state: dict) -> None:
        self.k = int(state["k"])
        self.t_prev = state["t_prev"]
        self.v_prev = None if state["v_prev"] is None else [float(x) for x in state["v_prev"]]


class ChannelMeter:
    """One axis: the weighting filter and the metrics accumulated so far.

    Parameters
    ----------
    weighting : str
        ``"Wk"``, ``"Wd"``, ``"Wc"``, ``"We"``, ``"Wj"``, ``"Wf"``, ``"Wb"`` ...
        (:data:`ridecomfort_core.iso2631.WEIGHTINGS`).
    fs : float
        Sample rate [Hz]; at least the weighting's minimum (2.5 x the upper
        end of its range).
    tau : float
        Integration time of the linear running r.m.s. [s] (1 s for MTVV,
        clause 6.3.1): a window of ``round(tau fs)`` samples.
    discard : int
        Samples filtered but left out of every metric (the filter's start).
    method : str
        Digital design (``"matched"``, as the offline evaluation).
    """

    def __init__(self, weighting, fs: float, tau: float = 1.0, discard: int = 0, method: str = "matched"):
        self.weighting = get_weighting(weighting).name
        self.fs = float(fs)
        if not (math.isfinite(tau) and tau > 0):
            raise ParameterError(f"integration time must be a positive number of seconds, got {tau!r}")
        self.window = max(1, int(round(tau * self.fs)))
        self.discard = int(discard)
        self.filter = SosFilter(design_sos(self.weighting, self.fs, method))
        self.reset()

    def reset(self) -> None:
        self.filter.reset()
        self.seen = 0  # samples filtered
        self.n = 0  # samples counted
        self.s2 = 0.0
        self.s4 = 0.0
        self.peak = 0.0
        self.last = 0.0  # the latest weighted sample
        self.ring = [0.0] * self.window  # squares of the last `window` counted samples
        self.win_sum = 0.0
        self.mtvv = 0.0

    def push(self, x: float) -> float:
        """Weight one sample [m/s2 or rad/s2]; returns the weighted value."""
        y = self.filter.step(x)
        self.last = y
        self.seen += 1
        if self.seen <= self.discard:
            return y
        y2 = y * y
        self.s2 += y2
        self.s4 += y2 * y2
        a = abs(y)
        self.peak = max(self.peak, a)
        i = self.n % self.window
        self.win_sum += y2 - self.ring[i]
        self.ring[i] = y2
        self.n += 1
        if i == self.window - 1:  # once per window: the sum afresh, so that rounding cannot drift
            self.win_sum = math.fsum(self.ring)
        if self.n >= self.window:
            r = math.sqrt(max(self.win_sum, 0.0) / self.window)
            self.mtvv = max(self.mtvv, r)
        return y

    # --- the metrics so far ---------------------------------------------------------

    @property
    def duration(self) -> float:
        """Time counted [s]: samples from the discard on, over ``fs``."""
        return self.n / self.fs

    @property
    def aw(self) -> float:
        """r.m.s. of the weighted signal since the discard [m/s2] (0 before it)."""
        return math.sqrt(self.s2 / self.n) if self.n else 0.0

    @property
    def vdv(self) -> float:
        """Fourth-power vibration dose value so far [m/s1.75]."""
        return (self.s4 / self.fs) ** 0.25

    @property
    def running_rms(self) -> float:
        """r.m.s. over the last integration time (over the samples so far
        until a whole window has been counted) [m/s2]."""
        m = min(self.n, self.window)
        return math.sqrt(max(self.win_sum, 0.0) / m) if m else 0.0

    @property
    def crest_factor(self) -> float:
        """Peak over a_w [-] (0 before any sample counted)."""
        aw = self.aw
        return self.peak / aw if aw > 0 else 0.0

    def get_state(self) -> dict:
        return {
            "z": [list(map(float, z)) for z in self.filter.state],
            "seen": self.seen,
            "n": self.n,
            "s2": self.s2,
            "s4": self.s4,
            "peak": self.peak,
            "last": self.last,
            "ring": list(self.ring),
            "win_sum": self.win_sum,
            "mtvv": self.mtvv,
        }

    def set_state(self, state: dict) -> None:
        self.filter.state = np.asarray(state["z"], dtype=float)
        for key in ("seen", "n"):
            setattr(self, key, int(state[key]))
        for key in ("s2", "s4", "peak", "last", "win_sum", "mtvv"):
            setattr(self, key, float(state[key]))
        ring = [float(v) for v in state["ring"]]
        if len(ring) != self.window:
            raise ParameterError(f"meter state has a window of {len(ring)} samples, this meter {self.window}")
        self.ring = ring


def comfort_class(a_v: float, lower_bounds) -> int:
    """Annex C: the index of the most severe reaction whose range holds
    ``a_v`` [m/s2], for reactions ordered from the mildest with these lower
    bounds (their ranges overlap and leave no gap, so that is the last lower
    bound not above ``a_v``); -1 for a value that is not a number."""
    if not math.isfinite(a_v):
        return -1
    k = 0
    for i, lo in enumerate(lower_bounds):
        if a_v >= lo:
            k = i
    return k


def zone_index(value: float, lower: float, upper: float) -> int:
    """Annex B caution zone: 0 below, 1 in (both ends inclusive), 2 above; -1 for NaN."""
    if not math.isfinite(value):
        return -1
    if value < lower:
        return 0
    return 1 if value <= upper else 2


def daily_exposure(aw_axis: float, vdv_axis: float, duration_s: float, exposure_hours: float) -> dict:
    """Annex B zones and Directive 2002/44/EC for the governing axis (its
    k-weighted a_w [m/s2] and VDV [m/s1.75] over ``duration_s`` [s]) at a
    daily exposure of ``exposure_hours`` [h]: ``{"A8", "daily_vdv",
    "zone_rms", "zone_vdv", "A8_action", "A8_limit", "VDV_action",
    "VDV_limit"}`` (flags: exceeded). Eq. (B.1) zone 0.45-0.90 m/s2 at 8 h
    scaled by (8 h / T)^(1/2); the daily VDV is the record's scaled by
    (T / duration)^(1/4) against 8.5-17 m/s1.75."""
    T = float(exposure_hours)
    lo, hi, t8 = B1_ANCHOR
    s = math.sqrt(t8 / T)
    a8 = aw_axis * math.sqrt(T / 8.0)
    vdv_T = vdv_axis * (T * 3600.0 / duration_s) ** 0.25 if duration_s > 0 else math.nan
    return {
        "A8": a8,
        "daily_vdv": vdv_T,
        "zone_rms": zone_index(aw_axis, lo * s, hi * s),
        "zone_vdv": zone_index(vdv_T, *VDV_ZONE),
        "A8_action": a8 > DIRECTIVE["A8_action"],
        "A8_limit": a8 > DIRECTIVE["A8_limit"],
        "VDV_action": vdv_T > DIRECTIVE["VDV_action"],
        "VDV_limit": vdv_T > DIRECTIVE["VDV_limit"],
    }


#: the axes an evaluator takes, in input order
AXES = ("x", "y", "z", "rx", "ry", "rz")
#: the evaluator's location parameter -> the place the ISO 2631-1 tables name
LOCATIONS = MappingProxyType(
    {"seat": "seat surface", "seat-back": "seat-back", "feet": "feet", "segment": "body segment"}
)
#: weightings an evaluator axis may name
EVALUATOR_WEIGHTINGS = ("Wk", "Wd", "Wc", "We", "Wj", "Wf", "Wb", "Wm")
#: a k factor of this value means "the standard's"
AUTO_K = -1.0


def evaluation_plan(settings: dict, factors: dict) -> dict:
    """What an evaluator with these parameter values (by name, as the FMU's
    variables) evaluates, or :class:`ParameterError` naming the setting
    that cannot be used and what would be right.

    ``factors``: ``{(purpose, location, axis): (weighting, k)}`` from the
    ISO 2631-1 axis-factor table (``purpose`` ``"health"`` or
    ``"comfort"``). Returns ``{"location", "health" (bool), "channels":
    [(axis, weighting, k_comfort, k_health or None)], "integration_time",
    "exposure_duration", "discard_time", "sample_rate", "min_sample_rate"}``.
    A body segment takes the seat surface's weightings and comfort factors
    (the source study's method) and has no health factors."""
    loc_key = settings.get("location", "seat")
    if loc_key not in LOCATIONS:
        raise ParameterError(f"location = {loc_key!r} is not valid; valid: {', '.join(LOCATIONS)}")
    location = LOCATIONS[loc_key]
    crit = "seat surface" if location == "body segment" else location
    health = location == "seat surface"
    channels = []
    for ax in AXES:
        choice = settings.get(f"weighting_{ax}", "auto" if ax in ("x", "y", "z") else "off")
        if choice == "off":
            continue
        entry = factors.get(("comfort", crit, ax))
        if choice == "auto":
            if entry is None:
                raise ParameterError(
                    f"weighting_{ax} = 'auto': ISO 2631-1 prescribes no weighting for axis {ax} at the {crit}; "
                    f"set weighting_{ax} to one of {', '.join(EVALUATOR_WEIGHTINGS)} (and k_{ax}) or to 'off'"
                )
            weighting = entry[0]
        elif choice in EVALUATOR_WEIGHTINGS:
            weighting = choice
        else:
            raise ParameterError(
                f"weighting_{ax} = {choice!r} is not valid; valid: auto, off, {', '.join(EVALUATOR_WEIGHTINGS)}"
            )
        k = float(settings.get(f"k_{ax}", AUTO_K))
        if k == AUTO_K:
            if entry is None:
                raise ParameterError(
                    f"k_{ax} = -1 (the standard's): ISO 2631-1 gives no comfort factor for axis {ax} at the {crit}; "
                    f"set k_{ax} to a factor >= 0"
                )
            k = entry[1]
        elif not k >= 0:
            raise ParameterError(f"k_{ax} = {k!r} is not a factor >= 0 (or -1 for the standard's)")
        kh = None
        if ax in ("x", "y", "z"):
            kh_set = float(settings.get(f"k_health_{ax}", AUTO_K))
            if not health:
                if kh_set != AUTO_K:
                    raise ParameterError(
                        f"k_health_{ax} = {kh_set!r} is set, but ISO 2631-1 gives health guidance at the seat "
                        f"surface only, not at the {location}; leave it at -1 or set location = 'seat'"
                    )
            elif kh_set == AUTO_K:
                kh = factors[("health", "seat surface", ax)][1]
            elif not kh_set >= 0:
                raise ParameterError(f"k_health_{ax} = {kh_set!r} is not a factor >= 0 (or -1 for the standard's)")
            else:
                kh = kh_set
        channels.append((ax, weighting, k, kh))
    tau = float(settings.get("integration_time", 1.0))
    if not (math.isfinite(tau) and tau > 0):
        raise ParameterError(f"integration_time = {tau!r} s must be > 0 (1 s for MTVV, clause 6.3.1)")
    exposure = float(settings.get("exposure_duration", 8.0))
    if not (math.isfinite(exposure) and exposure > 0):
        raise ParameterError(f"exposure_duration = {exposure!r} h must be > 0 (8 h for A(8))")
    discard = float(settings.get("discard_time", 0.0))
    if not (math.isfinite(discard) and discard >= 0):
        raise ParameterError(f"discard_time = {discard!r} s must be >= 0")
    fs = float(settings.get("sample_rate", 0.0))
    fs_min = max((get_weighting(c[1]).min_sampling_rate for c in channels), default=0.0)
    if fs and fs < fs_min:
        raise ParameterError(
            f"sample_rate = {fs:g} Hz is too low for the weightings used: at least {fs_min:g} Hz (2.5 x the upper "
            "end of their range), or 0 to choose it from the communication step"
        )
    if not channels:
        raise ParameterError("every weighting_<axis> is 'off': nothing to evaluate; give at least one axis a weighting")
    return {
        "location": location,
        "health": health,
        "channels": channels,
        "integration_time": tau,
        "exposure_duration": exposure,
        "discard_time": discard,
        "sample_rate": fs,
        "min_sample_rate": fs_min,
    }


def sample_rate_for_step(min_rate: float, h: float) -> float:
    """The evaluator's default sample rate for communication step ``h``
    [s]: 1 / h times the smallest whole number that reaches ``min_rate``
    [Hz] (the weightings' minimum), so that every communication point is a
    sample."""
    return max(1, math.ceil(min_rate * h - 1e-9)) / h


def factor_table(rows) -> dict:
    """``{(purpose, location, axis): (weighting, k)}`` from the rows (dicts
    with ``purpose, location, axis, weighting, k``) of the ISO 2631-1
    axis-factor table (``ridecomfort_analysis/data/iso2631_1_axis_factors.csv``; an
    axis written ``rx (roll)`` is ``rx``)."""
    return {(r["purpose"], r["location"], r["axis"].split()[0]): (r["weighting"], float(r["k"])) for r in rows}
