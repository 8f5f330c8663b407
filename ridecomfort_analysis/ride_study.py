"""Harmonic ride study: the source study's "Ride comfort analysis" and Fig. 7.

The passenger (a parameter set, default the identified one, backrest 24 deg,
lower limbs included) sits in the 7-DOF full car (or the quarter car, or an
external vehicle FMU); the road moves every wheel harmonically,
``z = Z sin(2 pi f t)`` with ``Z = 0.025 m`` (the study's amplitude), all four
wheels in phase as the study does, or the rear delayed by
``wheelbase / speed``. Frequencies 0.5-20 Hz.

Two independent ways to the same numbers
----------------------------------------
* **Monolithic frequency response** (:func:`monolithic_response`): the
  coupled occupant + vehicle state space of
  :func:`ridecomfort_core.coupled.couple`, complex response of every segment
  acceleration to the harmonic road, on a fine logarithmic grid. For a sine
  of amplitude ``Z`` the steady-state r.m.s. acceleration is
  ``|H(f)| Z / sqrt(2)``.
* **Stepped-sine co-simulation** (:func:`cosim_stepped_sine`): at no fewer
  than 8 frequencies a scenario dict is built (road FMU in harmonic mode,
  vehicle FMU, occupant FMU with the same parameter set), run through
  :func:`orchestrator.apps.run.simulate`, and the steady-state amplitude is the
  least-squares fit of ``a sin + b cos`` at the known frequency over a whole
  number of periods after a settling time (:func:`stepped_sine_plan`). The two
  must agree within 2 %.

Evaluation
----------
* Against the old ISO 2631 (1978/1985) "fatigue-decreased proficiency"
  boundaries (4 h, 8 h, 16 h: the curves the study draws), which are
  unweighted r.m.s. vertical acceleration limits per one-third-octave band.
  A harmonic input puts all of its r.m.s. in the band containing ``f``; we
  compare ``a_rms(f)`` with the boundary at ``f`` (log-log interpolation of
  the tabulated band values, which reproduces the boundary's piecewise
  power-law shape exactly). The curves are defined for 1-80 Hz only; below
  1 Hz nothing is assessed. The table per segment gives, for each curve, the
  frequency band(s) in which it is exceeded and, over the whole range, the
  shortest allowed exposure and where it occurs. The curve data are NOT
  verified against the withdrawn standard (see the CSV header) and are
  labelled so wherever shown.
* Against ISO 2631-1:1997 for the Wk-weighted values ``a_w(f) = |Wk(f)|
  a_rms(f)``: the Annex C comfort reactions and the Annex B health guidance
  caution zone (Eq. (B.1)). Strictly the standard evaluates the seat
  interface, not body segments; the study applies it to segments and so do
  we, and we add the seat point (the standard's measuring point) beside them.

Everything here is SI: frequency [Hz], acceleration [m/s2], time [h].
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ridecomfort_analysis.atomic import atomic_savefig
from ridecomfort_analysis.iso2631 import (
    B1_ANCHOR,
    FDP_LABEL,
    MEASURED_AT,
    NO_HEALTH_NOTE,
    allowed_exposure_hours,
    comfort_reactions,
    default_location,
    fdp_comparison,
    fdp_curves,
    fdp_limit,
    k_factor,
)
from ridecomfort_analysis.iso2631 import location_name as loc_name
from ridecomfort_analysis.params import load_parameters, resolve
from ridecomfort_core.coupled import couple
from ridecomfort_core.errors import ParameterError
from ridecomfort_core.iso2631 import magnitude as weighting_magnitude
from ridecomfort_core.iso2631 import one_third_octave_bands
from ridecomfort_core.linear import frequency_response as _ss_frequency_response
from ridecomfort_core.occupant import OccupantModel
from ridecomfort_core.vehicle import SET_A, FullCar, QuarterCar

__all__ = [
    "DEFAULT_COSIM_FREQUENCIES",
    "FDP_CURVES",
    "SEGMENTS",
    "STUDY_CLAIMS",
    "RideStudySettings",
    "coupled_system",
    "fdp_assessment",
    "iso1997_assessment",
    "lift_off_assessment",
    "monolithic_response",
    "parameter_set_path",
    "plot_ride_study",
    "plot_weighted",
    "run_ride_study",
    "stepped_sine_amplitude",
    "stepped_sine_plan",
    "study_comparison",
]

#: the segments of the study's Fig. 7, in its panel order
SEGMENTS = ("head", "thorax", "abdomen", "pelvis")
#: the old-standard curves the study draws
FDP_CURVES = ("4h", "8h", "16h")
#: the three boundaries of the old standard, all one shape: what each means, as labelled wherever shown
FDP_BOUNDARIES = {
    "reduced_comfort": "reduced-comfort boundary (FDP / 3.15)",
    "fdp": "fatigue-decreased proficiency (FDP)",
    "exposure_limit": "exposure limit (2 x FDP)",
}
#: co-simulation frequencies [Hz]: ten, spread over the study's range (>= 8 required)
DEFAULT_COSIM_FREQUENCIES = (1.0, 2.0, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0)
#: vehicles known by name (anything else must be a path to a vehicle FMU)
VEHICLES = ("full-car", "quarter-car")
#: tolerance the co-simulation must meet against the monolithic reference [-]
AGREEMENT_TOLERANCE = 0.02

#: the study's own conclusions on the ride (text of "Ride comfort analysis"
#: and conclusion 6 of ../shared/source-study)
STUDY_CLAIMS = {
    "sensitive_band_hz": (5.0, 10.0),
    "discomfort_after_h": {"head": 8.0, "thorax": 8.0, "abdomen": 8.0, "pelvis": 4.0},
    "pelvis_highest": True,
    "amplitude_m": 0.025,
}

# ISO 2631-1:1997 Annex C comfort reactions and Annex B (Eq. (B.1)) caution zone at 8 h,
# the anchors of ridecomfort_analysis/data/iso2631_1_annexC_comfort.csv and ..._annexB_health_zones.csv
_COMFORT_NOT_UNCOMFORTABLE = 0.315  # [m/s2] upper end of "not uncomfortable"


# --- settings -------------------------------------------------------------------------


@dataclass(frozen=True)
class RideStudySettings:
    """What to study.

    Parameters
    ----------
    params : str or Path
        Occupant parameter set: a shipped name or a TOML file (default: the
        shipped default, the identified set).
    backrest_angle : float
        Backrest recline from vertical [deg] (the study's 24).
    vehicle : str
        ``"full-car"`` (SET_A 7-DOF), ``"quarter-car"`` or a path to a
        vehicle FMU (co-simulation only: no monolithic reference then).
    amplitude : float
        Road elevation amplitude at every wheel [m] (the study's 0.025).
    fmin, fmax : float
        Frequency range [Hz].
    n_frequencies : int
        Points of the logarithmic grid of the monolithic response.
    rear_delayed : bool
        Delay the rear wheels by ``wheelbase / speed`` (default: in phase).
    speed : float
        Vehicle speed for the rear delay [m/s] (default 20 m/s = 72 km/h).
    cosim : bool
        Run the stepped-sine co-simulation.
    cosim_frequencies : tuple of float
        Its frequencies [Hz] (those outside ``fmin..fmax`` are dropped).
    step : float or None
        Communication step [s]; default per frequency (:func:`stepped_sine_plan`).
    exposure_hours : float
        Daily exposure for the health assessment [h].
    """

    params: str | None = None
    backrest_angle: float = 24.0
    vehicle: str = "full-car"
    amplitude: float = 0.025
    fmin: float = 0.5
    fmax: float = 20.0
    n_frequencies: int = 300
    rear_delayed: bool = False
    speed: float = 20.0
    cosim: bool = True
    cosim_frequencies: tuple = DEFAULT_COSIM_FREQUENCIES
    step: float | None = None
    exposure_hours: float = 8.0

    def problems(self) -> list:
        P = []

        def num(name, lo=None, lo_strict=True):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                P.append(f"{name} must be a finite number, got {v!r}")
                return False
            if lo is not None and (v <= lo if lo_strict else v < lo):
                P.append(f"{name} must be {'>' if lo_strict else '>='} {lo}, got {v!r}")
                return False
            return True

        num("backrest_angle")
        num("amplitude", 0.0)
        ok_f = num("fmin", 0.0) & num("fmax", 0.0)
        if ok_f and self.fmax <= self.fmin:
            P.append(f"fmax ({self.fmax} Hz) must be greater than fmin ({self.fmin} Hz)")
        num("speed", 0.0)
        num("exposure_hours", 0.0)
        if self.step is not None:
            num("step", 0.0)
        if not isinstance(self.n_frequencies, int) or self.n_frequencies < 10:
            P.append(f"n_frequencies must be an integer >= 10, got {self.n_frequencies!r}")
        if not isinstance(self.vehicle, str) or not (self.vehicle in VEHICLES or str(self.vehicle).endswith(".fmu")):
            P.append(f"vehicle must be one of {', '.join(VEHICLES)} or a path to a vehicle .fmu, got {self.vehicle!r}")
        elif self.vehicle not in VEHICLES and not Path(self.vehicle).is_file():
            P.append(f"vehicle FMU {self.vehicle} does not exist")
        elif self.vehicle not in VEHICLES and not self.cosim:
            P.append("an external vehicle FMU can only be studied by co-simulation (cosim must be true)")
        try:
            fs = [float(x) for x in self.cosim_frequencies]
        except (TypeError, ValueError):
            P.append(f"cosim_frequencies must be numbers [Hz], got {self.cosim_frequencies!r}")
            fs = []
        if any(not math.isfinite(x) or x <= 0 for x in fs):
            P.append(f"cosim_frequencies must be positive [Hz], got {self.cosim_frequencies!r}")
        return P

    def check(self) -> RideStudySettings:
        P = self.problems()
        if P:
            raise ParameterError("ride study settings: " + "; ".join(P))
        return self

    @property
    def wheelbase(self) -> float:
        """SET_A's wheelbase ``a + b`` [m] (the car of the study here)."""
        return SET_A.cg_to_front_axle + SET_A.cg_to_rear_axle

    @property
    def rear_delay(self) -> float:
        """Delay of the rear wheels [s] (0 when in phase)."""
        return self.wheelbase / self.speed if self.rear_delayed else 0.0

    def frequencies(self) -> np.ndarray:
        """The monolithic grid [Hz]: logarithmic, ``fmin..fmax``, with the
        co-simulation frequencies added so that both are compared at the
        same points."""
        f = np.geomspace(self.fmin, self.fmax, self.n_frequencies)
        return np.unique(np.concatenate([f, self.selected_cosim_frequencies()]))

    def selected_cosim_frequencies(self) -> np.ndarray:
        fs = np.array(sorted(float(x) for x in self.cosim_frequencies), dtype=float)
        return fs[(fs >= self.fmin - 1e-12) & (fs <= self.fmax + 1e-12)]


def _load_params(name):
    return load_parameters(name)


def parameter_set_path(name) -> str:
    """The file of the occupant parameter set ``name`` (``None``: the default set)."""
    return str(resolve(name))


# --- monolithic reference -------------------------------------------------------------


def _vehicle(settings: RideStudySettings):
    if settings.vehicle == "full-car":
        return FullCar()
    if settings.vehicle == "quarter-car":
        return QuarterCar()
    raise ParameterError(f"no monolithic model of vehicle {settings.vehicle!r}; valid: {', '.join(VEHICLES)}")


def coupled_system(settings: RideStudySettings, params=None):
    """The monolithic occupant + vehicle system for ``settings``."""
    params = _load_params(settings.params) if params is None else params
    occupant = OccupantModel(params, backrest_angle=settings.backrest_angle, lower_limbs=True)
    return couple(occupant, _vehicle(settings))


def lift_off_assessment(settings: RideStudySettings, f=None, cs=None, params=None) -> dict:
    """Where the harmonic road lifts a wheel: per frequency [Hz], the dynamic
    tyre force amplitude ``|(k_t + j omega c_t)(z_road - z_wheel)|`` [N] of
    each wheel (from the coupled frequency response) against its static load
    (vehicle weight plus the passenger's at the seat point,
    :meth:`~ridecomfort_core.vehicle.VehicleModel.static_wheel_loads`). Where
    the amplitude exceeds the static load the linear tyre pulls on the road
    for part of each cycle: a real wheel would leave the road, so the linear
    accelerations and the verdicts at those frequencies are not physical.

    Returns ``{"frequency_hz", "static_load_n": {wheel}, "dynamic_amplitude_n":
    {wheel: array}, "lifted": bool array, "lifted_wheels": {wheel: bool
    array}, "first_hz" (lowest lifted frequency or None), "note"}``.
    """
    params = _load_params(settings.params) if params is None else params
    cs = coupled_system(settings, params) if cs is None else cs
    vehicle = _vehicle(settings)
    f = settings.frequencies() if f is None else np.atleast_1d(np.asarray(f, dtype=float))
    H = _ss_frequency_response(cs.ss, f)
    nr = cs.n_road
    w = 2 * np.pi * f
    z = np.exp(-1j * w[:, None] * _wheel_delays(settings, nr)[None, :])  # road phasor per wheel, per m
    U = np.concatenate([z, 1j * w[:, None] * z], axis=1)
    static = vehicle.static_wheel_loads(seat_mass=params.total_mass)
    dyn, lifted_w = {}, {}
    for i, wh in enumerate(vehicle.wheels):
        zw = np.einsum("fm,fm->f", H[:, cs.ss.output_index(f"vehicle.wheel_{wh}.z"), :], U)
        F = (vehicle.tyre_stiffness[i] + 1j * w * vehicle.tyre_damping[i]) * (z[:, i] - zw) * settings.amplitude
        dyn[wh] = np.abs(F)
        lifted_w[wh] = dyn[wh] > static[i]
    lifted = np.any(np.array(list(lifted_w.values())), axis=0)
    return {
        "frequency_hz": f,
        "static_load_n": {wh: float(static[i]) for i, wh in enumerate(vehicle.wheels)},
        "dynamic_amplitude_n": dyn,
        "lifted": lifted,
        "lifted_wheels": lifted_w,
        "first_hz": float(f[np.argmax(lifted)]) if lifted.any() else None,
        "note": (
            f"a {1e3 * settings.amplitude:g} mm road sine lifts a wheel where the dynamic tyre force amplitude "
            "exceeds the static wheel load: the linear tyre then pulls on the road for part of each cycle, so the "
            "accelerations and the comfort verdicts at those frequencies are those of a wheel glued to the road, "
            "not physical (a real wheel would leave the road and land again: larger, impulsive accelerations; "
            "the vehicle FMUs' default unilateral tyre does, in a time-domain run of the same road)"
        ),
    }


def _wheel_delays(settings: RideStudySettings, n_road: int) -> np.ndarray:
    """Delay of each road input [s]: wheels fl, fr, rl, rr (one for the quarter car)."""
    d = np.zeros(n_road)
    if n_road == 4:
        d[2:] = settings.rear_delay
    return d


def monolithic_response(settings: RideStudySettings, f=None, cs=None, params=None) -> dict:
    """Steady-state r.m.s. vertical accelerations [m/s2] per segment (and
    the seat point) for the harmonic road, from the coupled frequency
    response.

    Returns ``{"frequency_hz": f, "rms": {name: array}, "complex": {name: array}}``
    where ``complex`` is the acceleration phasor per metre of road amplitude
    [1/s2] and ``rms = |complex| * amplitude / sqrt(2)``.
    """
    cs = coupled_system(settings, params) if cs is None else cs
    f = settings.frequencies() if f is None else np.atleast_1d(np.asarray(f, dtype=float))
    H = _ss_frequency_response(cs.ss, f)  # (nf, p, 2 n_road): elevation then rate inputs
    nr = cs.n_road
    w = 2 * np.pi * f
    z = np.exp(-1j * w[:, None] * _wheel_delays(settings, nr)[None, :])  # (nf, nr)
    U = np.concatenate([z, 1j * w[:, None] * z], axis=1)
    names = {s: f"acc({s}.z)" for s in SEGMENTS}
    names["seat"] = "seat.az"
    out_c, out_r = {}, {}
    for key, name in names.items():
        i = cs.ss.output_index(name)
        c = np.einsum("fm,fm->f", H[:, i, :], U)
        out_c[key] = c
        out_r[key] = np.abs(c) * settings.amplitude / math.sqrt(2.0)
    return {"frequency_hz": f, "rms": out_r, "complex": out_c}


# --- stepped-sine co-simulation -------------------------------------------------------


def stepped_sine_plan(f: float, step: float | None = None) -> dict:
    """Communication step, settling time and fitting window for one
    frequency ``f`` [Hz].

    * settling: 8 s below 2 Hz, 5 s above (the slowest coupled mode, about
      0.9 Hz, decays at about 0.8 1/s; checked against the exact monolithic
      time response, the residual transient is then below 0.03 %);
    * window: a whole number of periods, at least 2 s and at least 2 periods;
    * step, unless given: 5 ms below 2.5 Hz, 2 ms below 5 Hz, 1 ms above
      (at least 50 steps per period at 20 Hz). The coupling error grows
      about as ``f h``: measured against the monolithic reference it is
      0.13 % at 1 Hz / 5 ms, 0.09 % at 4 Hz / 2 ms and 0.22 % at 20 Hz / 1 ms
      (pelvis, the worst segment), against 7.7 % at 20 Hz / 5 ms;
      the stop time is rounded to a whole number of steps.
    """
    if not (isinstance(f, (int, float)) and math.isfinite(f) and f > 0):
        raise ParameterError(f"stepped sine frequency must be a positive number [Hz], got {f!r}")
    h = (5e-3 if f < 2.5 else 2e-3 if f < 5.0 else 1e-3) if step is None else float(step)
    period = 1.0 / f
    settle = 8.0 if f < 2.0 else 5.0
    n_periods = max(2, math.ceil(2.0 / period - 1e-9))
    window = n_periods * period
    n_steps = math.ceil((settle + window) / h - 1e-9)
    return {
        "frequency_hz": float(f),
        "step_s": h,
        "settle_s": settle,
        "window_s": window,
        "periods": n_periods,
        "stop_s": n_steps * h,
        "steps": n_steps,
    }


def stepped_sine_amplitude(t, y, f: float, t_from: float) -> float:
    """Amplitude of the component at ``f`` [Hz] of ``y(t)`` for ``t >= t_from``:
    least-squares fit of ``a sin(2 pi f t) + b cos(2 pi f t) + c``,
    returns ``hypot(a, b)``."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    k = t >= t_from - 1e-9
    if k.sum() < 8:
        raise ValueError(f"too few samples ({int(k.sum())}) after t = {t_from} s to fit a sine")
    w = 2 * np.pi * f
    X = np.column_stack([np.sin(w * t[k]), np.cos(w * t[k]), np.ones(int(k.sum()))])
    c, *_ = np.linalg.lstsq(X, y[k], rcond=None)
    return float(math.hypot(c[0], c[1]))


# --- the old standard's FDP curves ----------------------------------------------------


def _bands(f, exceed) -> list:
    """Contiguous frequency intervals [Hz] where the boolean ``exceed`` holds,
    ends placed at the grid points (caller interpolates the crossings)."""
    out, start = [], None
    for i, e in enumerate(exceed):
        if e and start is None:
            start = i
        if start is not None and (not e or i == len(exceed) - 1):
            end = i if e else i - 1
            out.append((start, end))
            start = None
    return out


def _crossing(f, r, i, j):
    """Frequency between grid points i, j where log ratio r crosses 0 (log f linear)."""
    if not (np.isfinite(r[i]) and np.isfinite(r[j])) or r[i] == r[j]:
        return float(f[i])
    s = r[i] / (r[i] - r[j])
    return float(np.exp(np.log(f[i]) + s * (np.log(f[j]) - np.log(f[i]))))


def _exceedance_bands(f, a, limit) -> list:
    r = np.log(a / limit)
    ok = np.isfinite(r)
    ex = ok & (r > 0)
    out = []
    for i0, i1 in _bands(f, ex):
        lo = _crossing(f, r, i0 - 1, i0) if i0 > 0 and ok[i0 - 1] else float(f[i0])
        hi = _crossing(f, r, i1, i1 + 1) if i1 < len(f) - 1 and ok[i1 + 1] else float(f[i1])
        out.append([lo, hi])
    return out


def _fmt_hours(h) -> str:
    if h is None or not np.isfinite(h):
        return "> 24 h" if h is not None and h == np.inf else "n/a"
    if h <= 0:
        return "< 1 min"
    if h < 1:
        return f"{60 * h:.0f} min"
    return f"{h:.1f} h"


def _per_band(f, a) -> dict:
    """Allowed exposure per one-third-octave band by the ISO 2631 module's
    :func:`ridecomfort_analysis.iso2631.fdp_comparison`: a harmonic input at a band's
    exact centre puts all its r.m.s. into that band, so the band spectrum of
    the stepped sine at ``f_m`` is ``a_rms(f_m)`` in that band."""

    f = np.asarray(f, dtype=float)
    b = one_third_octave_bands(max(1.0, float(f[0])), float(f[-1]))
    keep = (b.center_hz >= f[0]) & (b.center_hz <= f[-1])
    if not keep.any():
        return {"nominal_hz": [], "rms": [], "allowed_exposure": []}
    centres = b.center_hz[keep]
    rms = np.exp(np.interp(np.log(centres), np.log(f), np.log(a)))
    r = fdp_comparison({"nominal_hz": list(b.nominal_hz[keep]), "rms": [float(x) for x in rms]})
    return {
        "nominal_hz": r["nominal_hz"],
        "rms": r["rms"],
        "allowed_exposure": r["allowed_exposure"],
        "allowed_exposure_h": r["allowed_exposure_h"],
        "governing": r["governing"],
    }


def fdp_assessment(f, rms: dict) -> dict:
    """Per segment: the bands where each FDP curve (4 h, 8 h, 16 h) is
    exceeded and the shortest allowed exposure over ``f`` [Hz].

    ``rms``: segment -> r.m.s. acceleration [m/s2] on the grid ``f``.
    """
    f = np.asarray(f, dtype=float)
    out = {}
    for seg, a in rms.items():
        a = np.asarray(a, dtype=float)
        row = {"exceeded": {}}
        for lab in FDP_CURVES:
            lim = fdp_limit(f, lab)
            row["exceeded"][lab] = _exceedance_bands(f, a, lim)
        lim8 = fdp_limit(f, "8h")
        ratio = a / lim8
        if np.isfinite(ratio).any():
            # every FDP curve has the same shape (the durations scale it), so the
            # frequency closest to (or furthest beyond) the 8 h curve is also
            # where the allowed exposure is shortest: the 'most sensitive' one
            j = int(np.nanargmax(ratio))
            row["max_ratio_to_8h"] = float(ratio[j])
            row["max_ratio_to_8h_hz"] = float(f[j])
            T = float(allowed_exposure_hours(f[j], a[j])[0])
            row["allowed_exposure_h"] = T
            row["allowed_exposure_text"] = _fmt_hours(T)
            row["worst_frequency_hz"] = float(f[j])
            # the same curves scaled: reduced comfort (FDP / 3.15), FDP, exposure limit (2 x FDP)
            row["boundaries"] = {}
            for b in FDP_BOUNDARIES:
                Tb = float(allowed_exposure_hours(f[j], a[j], b)[0])
                row["boundaries"][b] = {"allowed_exposure_h": Tb, "allowed_exposure_text": _fmt_hours(Tb)}
            # amplitude scale at which the segment would just reach each curve
            row["amplitude_factor_to_reach"] = {
                lab: float(1.0 / np.nanmax(a / fdp_limit(f, lab))) for lab in FDP_CURVES
            }
        row["per_band"] = _per_band(f, a)
        out[seg] = row
    return {
        "label": FDP_LABEL,
        "curves": list(FDP_CURVES),
        "boundaries": dict(FDP_BOUNDARIES),
        "segments": out,
        "note": "assessed only where the old boundaries are defined, 1-80 Hz",
    }


# --- ISO 2631-1:1997 ------------------------------------------------------------------


def _comfort_labels(av: float) -> list:
    return comfort_reactions(av)


def iso1997_assessment(f, rms: dict, exposure_hours: float = 8.0) -> dict:
    """Wk-weighted r.m.s. ``a_w(f) = |Wk(f)| a_rms(f)`` [m/s2] per segment
    with the Annex C comfort reactions at the worst frequency, the bands above
    the "not uncomfortable" limit (0.315 m/s2), and the Annex B Eq. (B.1)
    health guidance: the exposure at which ``a_w`` enters the caution zone,
    ``T = 8 h (0.45 / a_w)^2``, and at which it leaves it (likely health
    risk), ``8 h (0.90 / a_w)^2``, and the zone at ``exposure_hours``: for
    the seat point only. A body segment (the study's method) gets the comfort
    values and ``None`` for the health ones, with ``health_note`` saying why."""
    f = np.asarray(f, dtype=float)
    W = weighting_magnitude("Wk", f)

    lo8, hi8, _ = B1_ANCHOR
    lo_T = lo8 * math.sqrt(8.0 / exposure_hours)
    hi_T = hi8 * math.sqrt(8.0 / exposure_hours)
    out = {}
    for seg, a in rms.items():
        aw = W * np.asarray(a, dtype=float)
        i = int(np.argmax(aw))
        awm = float(aw[i])
        loc = default_location(seg)
        row = {
            "aw": aw,
            "aw_max": awm,
            "aw_max_hz": float(f[i]),
            "measured_at": MEASURED_AT[loc_name(loc)],
            "comfort_at_max": _comfort_labels(awm),
            "uncomfortable_bands_hz": _exceedance_bands(f, aw, np.full_like(aw, _COMFORT_NOT_UNCOMFORTABLE)),
            "health_caution_from_h": None,
            "health_risk_from_h": None,
            "health_zone_at_exposure": None,
            "health_note": NO_HEALTH_NOTE.get(loc_name(loc)),
        }
        if k_factor("health", "z", loc) is not None:  # the seat surface: the standard's health criteria apply
            row["health_caution_from_h"] = 8.0 * (lo8 / awm) ** 2
            row["health_risk_from_h"] = 8.0 * (hi8 / awm) ** 2
            row["health_zone_at_exposure"] = (
                "below the caution zone"
                if awm < lo_T
                else ("in the caution zone" if awm <= hi_T else "above the caution zone (health risk likely)")
            )
        out[seg] = row
    return {
        "weighting": "Wk",
        "exposure_hours": float(exposure_hours),
        "caution_zone_at_exposure_m_s2": [lo_T, hi_T],
        "comfort_limit_m_s2": _COMFORT_NOT_UNCOMFORTABLE,
        "segments": out,
        "note": (
            "ISO 2631-1:1997 evaluates the seat interface: the seat point gets the Annex C comfort reactions and "
            "the Annex B health zone; the body segments are evaluated by the study's method (Wk and the Annex C "
            "comfort ranges applied to a segment's own acceleration) and get no health verdict, which the "
            "standard defines for the seat surface only. Eq. (B.1) caution zone anchored at 0.45-0.90 m/s2 for "
            "8 h (Annex B, see data header)."
        ),
    }


# --- the study ------------------------------------------------------------------------


def run_ride_study(settings: RideStudySettings | None = None, progress=None, cosim=None) -> dict:
    """The whole harmonic ride study. ``progress``: callable taking a message.

    ``cosim(settings, frequencies, progress) -> dict`` runs the stepped-sine
    co-simulation (``{"frequency_hz", "rms": {segment: ...}, "runs",
    "seconds"}``); the co-simulation layer provides it
    (:func:`orchestrator.apps.ride_study.run_ride_study` calls this with its own).
    It is needed only when ``settings.cosim`` is true.

    Returns a dict (numpy arrays inside; JSON via ``orchestrator.apps.common.to_jsonable``)
    with ``settings``, ``monolithic`` (grid and r.m.s. per segment),
    ``cosim`` (if run), ``agreement`` (max relative difference per segment
    and overall), ``fdp`` (:func:`fdp_assessment`), ``iso1997``
    (:func:`iso1997_assessment`), ``comparison`` (:func:`study_comparison`)
    and ``seconds``.
    """
    settings = (settings or RideStudySettings()).check()
    say = progress or (lambda msg: None)
    t0 = time.perf_counter()
    params = _load_params(settings.params)
    out = {"settings": asdict(settings), "parameter_set": params.name, "rear_delay_s": settings.rear_delay}
    basis = None
    if settings.vehicle in VEHICLES:
        say(f"ride study: monolithic frequency response ({settings.vehicle}, {settings.n_frequencies} frequencies)")
        mono = monolithic_response(settings, params=params)
        mono.pop("complex")
        out["monolithic"] = mono
        basis = mono
    if settings.cosim:
        fs = settings.selected_cosim_frequencies()
        say(
            f"ride study: stepped-sine co-simulation through the road, vehicle and occupant FMUs at {len(fs)} frequencies"
        )
        if cosim is None:
            raise ValueError(
                "the ride study's co-simulation needs the co-simulation layer: call "
                "orchestrator.apps.ride_study.run_ride_study, or set cosim=False"
            )
        cos = cosim(settings, fs, progress=say)
        out["cosim"] = cos
        if basis is not None:
            ref = monolithic_response(settings, f=fs, params=params)
            agree = {}
            for k in cos["rms"]:
                rel = cos["rms"][k] / ref["rms"][k] - 1.0
                agree[k] = {"relative_difference": rel, "max_abs": float(np.max(np.abs(rel)))}
            worst = max(v["max_abs"] for v in agree.values())
            out["agreement"] = {
                "segments": agree,
                "max_abs": worst,
                "tolerance": AGREEMENT_TOLERANCE,
                "within_tolerance": bool(worst <= AGREEMENT_TOLERANCE),
                "reference_rms": ref["rms"],
            }
            say(f"ride study: co-simulation vs monolithic, largest difference {100 * worst:.3f} %")
        else:
            basis = {"frequency_hz": cos["frequency_hz"], "rms": cos["rms"]}
    f = basis["frequency_hz"]
    rms = {k: basis["rms"][k] for k in list(SEGMENTS) + ["seat"]}
    out["fdp"] = fdp_assessment(f, rms)
    out["iso1997"] = iso1997_assessment(f, rms, settings.exposure_hours)
    out["peaks"] = {k: {"rms_max": float(np.max(v)), "rms_max_hz": float(f[int(np.argmax(v))])} for k, v in rms.items()}
    if settings.vehicle in VEHICLES:
        out["lift_off"] = lift_off_assessment(settings, f, params=params)
    out["comparison"] = study_comparison(out)
    out["seconds"] = time.perf_counter() - t0
    return out


def _in_band(x, band, tol=0.0) -> bool:
    return band[0] - tol <= x <= band[1] + tol


def study_comparison(result: dict) -> list:
    """The study's ride conclusions against ours, one row per claim:
    ``{"claim", "study", "ours", "agrees", "difference"}``."""
    rows = []
    fdp = result["fdp"]["segments"]
    peaks = result["peaks"]
    band = STUDY_CLAIMS["sensitive_band_hz"]
    worst = {s: fdp[s].get("max_ratio_to_8h_hz", float("nan")) for s in SEGMENTS}
    pk = {s: peaks[s]["rms_max_hz"] for s in SEGMENTS}
    ok = all(_in_band(worst[s], band) for s in SEGMENTS)
    rows.append(
        {
            "claim": "segment accelerations most sensitive in 5-10 Hz",
            "study": "5-10 Hz",
            "ours": (
                "closest approach to the 8 h curve at "
                + ", ".join(f"{s} {worst[s]:.1f} Hz" for s in SEGMENTS)
                + "; r.m.s. maximum at "
                + ", ".join(f"{s} {pk[s]:.1f} Hz" for s in SEGMENTS)
            ),
            "agrees": ok,
            "difference": ""
            if ok
            else (
                "outside 5-10 Hz for "
                + ", ".join(f"{s} ({worst[s]:.1f} Hz)" for s in SEGMENTS if not _in_band(worst[s], band))
                + ": a constant 0.025 m amplitude makes the wheel input acceleration grow as f^2, so the response "
                "stays large up to the wheel-hop resonance (about 11-12 Hz in SET_A)"
            ),
        }
    )
    lo = result.get("lift_off") or {}
    first_lift = lo.get("first_hz")

    def lifted_note(f_hz):
        if first_lift is None or not np.isfinite(f_hz) or f_hz < first_lift:
            return ""
        return (
            f" At {f_hz:.1f} Hz the {1e3 * STUDY_CLAIMS['amplitude_m']:g} mm input lifts a wheel (from "
            f"{first_lift:.1f} Hz): this verdict rests on a linear tyre pulling on the road, not physical."
        )

    for s in SEGMENTS:
        claim_h = STUDY_CLAIMS["discomfort_after_h"][s]
        # "discomfort" is the old standard's reduced-comfort boundary (FDP / 3.15), not the FDP curve
        rc = fdp[s].get("boundaries", {}).get("reduced_comfort", {})
        T = rc.get("allowed_exposure_h", float("nan"))
        agrees = bool(np.isfinite(T) and 0.5 * claim_h <= T <= 2.0 * claim_h)
        fac = fdp[s].get("amplitude_factor_to_reach", {}).get(f"{claim_h:g}h")
        diff = ""
        if not agrees and fac is not None:
            diff = (
                f"our {s} exceeds the {claim_h:g} h FDP curve by a factor {1 / fac:.1f} "
                f"(the {claim_h:g} h reduced-comfort boundary by {3.15 / fac:.1f}) at "
                f"{fdp[s]['max_ratio_to_8h_hz']:.1f} Hz; the study's verdict would need a road amplitude of "
                f"{1e3 * STUDY_CLAIMS['amplitude_m'] * fac:.1f} mm instead of 25 mm in our car. A 25 mm sine "
                "at 5-10 Hz is a wheel input of 25-99 m/s2 amplitude; SET_A's suspension passes several m/s2 to "
                "the body. The study's car (its Table A1) is not available, and its Fig. 7 levels cannot be "
                "read from the text, so the cause (car, input definition or plotted quantity) cannot be "
                "pinned down"
            )
        rows.append(
            {
                "claim": f"{s}: discomfort after {claim_h:g} h (old ISO 2631 reduced-comfort boundary, FDP / 3.15)",
                "study": f"{claim_h:g} h",
                "ours": (
                    f"reduced comfort after {rc.get('allowed_exposure_text', 'n/a')}, FDP after "
                    f"{fdp[s].get('allowed_exposure_text', 'n/a')} "
                    f"(worst at {fdp[s].get('worst_frequency_hz', float('nan')):.1f} Hz)"
                ),
                "agrees": agrees,
                "difference": (diff + lifted_note(fdp[s].get("worst_frequency_hz", float("nan")))).strip(),
            }
        )
    crit = max(SEGMENTS, key=lambda s: fdp[s].get("max_ratio_to_8h", 0.0))
    agrees = crit == "pelvis"
    rows.append(
        {
            "claim": "pelvis the most critical segment (shortest allowed exposure)",
            "study": "pelvis (4 h against 8 h for the others)",
            "ours": f"{crit} (largest ratio to the FDP curves: "
            + ", ".join(f"{s} {fdp[s].get('max_ratio_to_8h', float('nan')):.1f}x the 8 h curve" for s in SEGMENTS)
            + ")",
            "agrees": agrees,
            "difference": ""
            if agrees
            else (
                f"ours ranks the {crit} first: its acceleration peaks in the 4-8 Hz flat (most sensitive) part of the "
                "curves, where the occupant's own resonance amplifies it above the pelvis; the pelvis's largest "
                "values lie near wheel hop (about 11 Hz) where the curves allow more"
            ),
        }
    )
    top = max(SEGMENTS, key=lambda s: peaks[s]["rms_max"])
    agrees = top == "pelvis"
    rows.append(
        {
            "claim": "pelvis vibration magnitude highest of the four segments",
            "study": "pelvis",
            "ours": f"{top} highest (max r.m.s. "
            + ", ".join(f"{s} {peaks[s]['rms_max']:.2f}" for s in SEGMENTS)
            + " m/s2)",
            "agrees": agrees,
            "difference": (
                f"agrees only narrowly, at {peaks['pelvis']['rms_max_hz']:.1f} Hz (wheel hop); in 4-8 Hz "
                "the head is higher (the occupant's resonance)"
            )
            if agrees
            else (f"in our model the {top} is highest; the pelvis leads only near wheel hop, above about 10 Hz"),
        }
    )
    return rows


# --- figures --------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _shade_lift_off(ax, result):
    """Grey band over the frequencies where the road lifts a wheel."""
    lo = result.get("lift_off") or {}
    if lo.get("first_hz") is None:
        return
    f = np.asarray(lo["frequency_hz"])
    lifted = np.asarray(lo["lifted"], bool)
    ax.axvspan(
        f[lifted].min(), f[lifted].max(), color="0.5", alpha=0.15, lw=0, label="a wheel lifts off (not physical)"
    )


def plot_ride_study(result: dict, path):
    """Fig. 7 analogue: r.m.s. vertical acceleration of head, thorax, abdomen
    and pelvis against frequency (monolithic line, co-simulation markers)
    with the old standard's 4 h, 8 h and 16 h FDP curves and, for each, its
    reduced-comfort boundary (FDP / 3.15) and exposure limit (2 x FDP)."""
    plt = _plt()
    c = fdp_curves()
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True, sharey=True)
    st = result["settings"]
    for ax, s, tag in zip(axes.flat, SEGMENTS, "abcd"):
        if "monolithic" in result:
            m = result["monolithic"]
            ax.loglog(m["frequency_hz"], m["rms"][s], "k-", lw=1.5, label="monolithic (coupled FRF)")
        if "cosim" in result:
            cs = result["cosim"]
            ax.loglog(
                cs["frequency_hz"],
                cs["rms"][s],
                "o",
                mfc="none",
                mec="tab:red",
                ms=7,
                label="co-simulation (3 FMUs, stepped sine)",
            )
        for lab, col in zip(FDP_CURVES, ("tab:orange", "tab:green", "tab:blue")):
            lv = c["levels"][lab]
            ax.loglog(c["frequency_hz"], lv, "--", color=col, lw=1.2, label=f"{lab} FDP (old ISO 2631)")
            # the same duration's reduced-comfort boundary (FDP / 3.15) and exposure limit (2 x FDP)
            ax.loglog(c["frequency_hz"], lv / 3.15, ":", color=col, lw=1.0, label=f"{lab} reduced comfort (FDP / 3.15)")
            ax.loglog(c["frequency_hz"], 2.0 * lv, "-.", color=col, lw=0.8, label=f"{lab} exposure limit (2 x FDP)")
        _shade_lift_off(ax, result)
        ax.set_xlim(st["fmin"], st["fmax"])
        ax.set_title(f"({tag}) {s}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        seg = result["fdp"]["segments"][s]
        ax.text(
            0.02,
            0.03,
            "allowed exposure: "
            + ", ".join(
                f"{name} {seg.get('boundaries', {}).get(b, {}).get('allowed_exposure_text', 'n/a')}"
                for b, name in (("reduced_comfort", "reduced comfort"), ("fdp", "FDP"), ("exposure_limit", "limit"))
            ),
            transform=ax.transAxes,
            fontsize=8,
            bbox={"fc": "white", "alpha": 0.8, "lw": 0},
        )
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    for ax in axes[:, 0]:
        ax.set_ylabel("r.m.s. vertical acceleration [m/s2]")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    delay = "rear delayed by wheelbase/speed" if st["rear_delayed"] else "four wheels in phase"
    fig.suptitle(
        f"Harmonic ride: {result['parameter_set']} occupant, {st['backrest_angle']:g} deg, {st['vehicle']}, "
        f"road {1e3 * st['amplitude']:g} mm ({delay})\nFDP curves: old ISO 2631 (1978/1985), "
        "not verified against the withdrawn text",
        fontsize=9,
    )
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_weighted(result: dict, path):
    """Wk-weighted r.m.s. of the segments and the seat against the ISO
    2631-1:1997 comfort limit (Annex C) and the Eq. (B.1) health caution
    zone at the study's exposure."""
    plt = _plt()
    iso = result["iso1997"]
    basis = result.get("monolithic") or result["cosim"]
    f = basis["frequency_hz"]
    fig, ax = plt.subplots(figsize=(9, 5))
    for s in list(SEGMENTS) + ["seat"]:
        ax.loglog(f, iso["segments"][s]["aw"], "-" if s != "seat" else "k:", lw=1.4, label=f"{s} (Wk)")
    lo, hi = iso["caution_zone_at_exposure_m_s2"]
    ax.axhspan(
        lo,
        hi,
        color="tab:orange",
        alpha=0.2,
        label=f"health caution zone, {iso['exposure_hours']:g} h (Annex B, Eq. B.1)",
    )
    ax.axhline(
        iso["comfort_limit_m_s2"], color="tab:green", ls="--", label="comfort: 'not uncomfortable' < 0.315 (Annex C)"
    )
    ax.axhline(1.0, color="tab:red", ls="--", lw=0.8, label="comfort: 'fairly uncomfortable' up to 1.0 (Annex C)")
    _shade_lift_off(ax, result)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("Wk-weighted r.m.s. acceleration a_w [m/s2]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Harmonic ride against ISO 2631-1:1997 (weighted values)", fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return Path(path)
