"""ISO 2631-1 evaluator FMU: accelerations in, weighted r.m.s., VDV, MTVV
and the comfort and health indicators out, updated every communication step
(built by ``build_fmus.py``; engine: ``ridecomfort_core.iso2631_meter``).

Inputs ``a_x, a_y, a_z`` [m/s2] and ``a_rx, a_ry, a_rz`` [rad/s2] at one
place (``location``: the seat surface, the seat-back, the feet or a body
segment). Each axis is weighted with ``weighting_<axis>`` (``auto``: the one
ISO 2631-1 prescribes at that place; ``off``: not evaluated) by the digital
filter the offline evaluation uses (``ridecomfort_analysis.iso2631``) at the FMU's
sample rate, and its metrics accumulate from ``discard_time`` on. The values
set before ``fmi2DoStep(t, h)`` are the sample at ``t``; samples between two
communication points lie on the straight line between them. See
``fmus/iso2631/README.md``.
"""

from __future__ import annotations

import math
import os
from types import MappingProxyType

from pythonfmu import DefaultExperiment
from ridecomfort_fmi import AUTHOR, AdapterSlave, Port, parameter, real_in, real_out

from ridecomfort_core import iso2631_meter as meter
from ridecomfort_core.textfiles import parse_csv_text, read_text_file, split_line

AXES = meter.AXES
AXIS_WORDS = MappingProxyType(
    {
        "x": "fore-aft (x)",
        "y": "lateral (y)",
        "z": "vertical (z)",
        "rx": "roll (rx)",
        "ry": "pitch (ry)",
        "rz": "yaw (rz)",
    }
)
LOCATIONS = meter.LOCATIONS
WEIGHTINGS = meter.EVALUATOR_WEIGHTINGS
AXIS_FACTORS_CSV = "iso2631_1_axis_factors.csv"
COMFORT_CSV = "iso2631_1_annexC_comfort.csv"
#: the Annex C reactions in the order of comfort_class
COMFORT_WORDS = (
    "not uncomfortable",
    "a little uncomfortable",
    "fairly uncomfortable",
    "uncomfortable",
    "very uncomfortable",
    "extremely uncomfortable",
)
AUTO_K = meter.AUTO_K


def _unit(ax):
    return "rad/s2" if ax.startswith("r") else "m/s2"


def _ports():
    ports = [
        parameter(
            "location",
            "String",
            "where the inputs are measured: seat (seat surface), seat-back, feet, or segment (a body "
            "segment's own acceleration: the seat surface's weightings and comfort factors, no health outputs)",
            "seat",
            choices=tuple(LOCATIONS),
        ),
    ]
    for ax in AXES:
        ports.append(
            parameter(
                f"weighting_{ax}",
                "String",
                f"frequency weighting of the {AXIS_WORDS[ax]} input: auto = the one ISO 2631-1 prescribes at "
                "location, off = not evaluated, or Wk, Wd, Wc, We, Wj, Wf, Wb (ISO 2631-4), Wm (ISO 2631-2)",
                "auto" if ax in ("x", "y", "z") else "off",
                choices=("auto", "off", *WEIGHTINGS),
            )
        )
    for ax in AXES:
        ports.append(
            parameter(
                f"k_{ax}",
                "Real",
                f"comfort multiplying factor of the {AXIS_WORDS[ax]} axis in a_v (clause 8.2); -1 = the "
                "ISO 2631-1 factor at location",
                AUTO_K,
                "1",
                minimum=AUTO_K,
            )
        )
    for ax in ("x", "y", "z"):
        ports.append(
            parameter(
                f"k_health_{ax}",
                "Real",
                f"health multiplying factor of the {AXIS_WORDS[ax]} axis (clause 7.2.3, seat surface only); "
                "-1 = the ISO 2631-1 factor (1.4, 1.4, 1.0)",
                AUTO_K,
                "1",
                minimum=AUTO_K,
            )
        )
    ports += [
        parameter(
            "discard_time",
            "Real",
            "time from the start left out of every metric (the weighting filters' start-up); the filters still see it",
            0.0,
            "s",
            minimum=0.0,
        ),
        parameter(
            "integration_time",
            "Real",
            "integration time of the running r.m.s. (clause 6.3.1: 1 s for MTVV)",
            1.0,
            "s",
            minimum=0.0,
        ),
        parameter(
            "exposure_duration",
            "Real",
            "daily exposure for Annex B and the Directive 2002/44/EC A(8) and daily VDV",
            8.0,
            "h",
            minimum=0.0,
        ),
        parameter(
            "sample_rate",
            "Real",
            "rate of the samples the filters see; 0 = 1 / the first communication step, times the smallest "
            "whole number that reaches 2.5 x the upper frequency of every weighting used (samples between "
            "communication points on the straight line between them)",
            0.0,
            "Hz",
            minimum=0.0,
        ),
    ]
    for ax in AXES:
        ports.append(real_in(f"a_{ax}", _unit(ax), f"unweighted {AXIS_WORDS[ax]} acceleration at location"))
    for ax in AXES:
        u = _unit(ax)
        words = AXIS_WORDS[ax]
        ports += [
            real_out(f"weighted_{ax}", u, f"frequency-weighted {words} acceleration, the latest sample"),
            real_out(f"aw_{ax}", u, f"{words}: r.m.s. of the weighted acceleration since discard_time (a_w)"),
            real_out(f"running_rms_{ax}", u, f"{words}: r.m.s. of the weighted acceleration over integration_time"),
            real_out(f"mtvv_{ax}", u, f"{words}: maximum transient vibration value so far (0 until one window)"),
            real_out(f"vdv_{ax}", "m/s1.75" if u == "m/s2" else "rad/s1.75", f"{words}: vibration dose value so far"),
            real_out(f"crest_factor_{ax}", "1", f"{words}: peak over a_w of the weighted acceleration"),
        ]
    ports += [
        real_out("a_v", "m/s2", "vibration total value sqrt(sum k^2 a_w^2) with the comfort factors (clause 6.5)"),
        Port(
            "comfort_class",
            "Integer",
            "output",
            "Annex C reaction to a_v, the most severe whose range holds it: 0 not uncomfortable, 1 a little, "
            "2 fairly, 3 uncomfortable, 4 very, 5 extremely uncomfortable",
        ),
        real_out("evaluated_time", "s", "time counted in the metrics (from discard_time on)"),
        Port(
            "health_applicable",
            "Boolean",
            "output",
            "true at the seat surface, the only place ISO 2631-1 gives health guidance; false: every health "
            "output below is 0 (-1 for the zones)",
        ),
        real_out("a_v_health", "m/s2", "vibration total value with the health factors (seat surface)"),
        Port(
            "health_zone",
            "Integer",
            "output",
            "Annex B Eq. (B.1) for the axis of highest k a_w at exposure_duration: 0 below, 1 in, 2 above the "
            "caution zone; -1 not applicable",
        ),
        Port(
            "health_zone_vdv",
            "Integer",
            "output",
            "Annex B VDV zone (8.5-17 m/s1.75) of the daily VDV: 0 below, 1 in, 2 above; -1 not applicable",
        ),
        real_out("A8", "m/s2", "Directive 2002/44/EC daily exposure A(8) of the highest k a_w at exposure_duration"),
        real_out("daily_vdv", "m/s1.75", "highest k VDV scaled to exposure_duration (Directive 2002/44/EC)"),
        Port("A8_action_exceeded", "Boolean", "output", "A(8) above the exposure action value 0.5 m/s2"),
        Port("A8_limit_exceeded", "Boolean", "output", "A(8) above the exposure limit value 1.15 m/s2"),
        Port("vdv_action_exceeded", "Boolean", "output", "daily VDV above the exposure action value 9.1 m/s1.75"),
        Port("vdv_limit_exceeded", "Boolean", "output", "daily VDV above the exposure limit value 21 m/s1.75"),
    ]
    return tuple(ports)


#: the FMU's variables, value reference = position
PORTS = _ports()


def _rows(text, source):
    table = parse_csv_text(text, source)
    return [dict(zip(table.columns, split_line(raw, table.delimiter))) for _, raw in table.lines]


def read_tables(resources):
    """``(factors, comfort_lower_bounds)`` from the ISO 2631-1 tables the FMU carries:
    ``factors[(purpose, location, axis)] = (weighting, k)``."""
    folder = str(resources or "")
    path = os.path.join(folder, AXIS_FACTORS_CSV)
    factors = meter.factor_table(_rows(read_text_file(path, "ISO 2631-1 axis factor table"), path))
    path = os.path.join(folder, COMFORT_CSV)
    lower = tuple(float(r["a_v_lower_m_s2"]) for r in _rows(read_text_file(path, "Annex C comfort table"), path))
    if len(lower) != len(COMFORT_WORDS):
        raise ValueError(f"{path}: {len(lower)} comfort reactions, expected {len(COMFORT_WORDS)}")
    return factors, lower


class EvaluatorEngine:
    """The channels chosen by the parameters, built at the first step (the
    sample rate may come from its size)."""

    def __init__(self, settings, resources, warn):
        self.factors, self.comfort_lower = read_tables(resources)
        plan = meter.evaluation_plan(settings, self.factors)
        self.location = plan["location"]
        self.health = plan["health"]
        self.channels = [(AXES.index(ax), ax, w, k, kh) for ax, w, k, kh in plan["channels"]]
        self.tau = plan["integration_time"]
        self.exposure = plan["exposure_duration"]
        self.discard_time = plan["discard_time"]
        self.fs_setting = plan["sample_rate"]
        self.fs_min = plan["min_sample_rate"]
        self.meters = None
        self.clock = None
        self.idx = [c[0] for c in self.channels]

    def _build(self, fs, t0):
        """The meters and the sample clock at sample rate ``fs`` from ``t0``."""
        discard = int(round(self.discard_time * fs))
        self.meters = [meter.ChannelMeter(c[2], fs, self.tau, discard) for c in self.channels]
        self.clock = meter.SampleClock(fs, t0)

    def _start(self, t, h):
        self._build(self.fs_setting or meter.sample_rate_for_step(self.fs_min, h), t)

    def step(self, t, h, u):
        if self.clock is None:
            self._start(t, h)
        meters = self.meters
        for sample in self.clock.feed(t, [u[i] for i in self.idx]):
            for m, x in zip(meters, sample):
                m.push(x)
        return u

    def outputs(self, t, u):
        per_axis = {ax: [0.0] * 6 for ax in AXES}
        a_v2 = 0.0
        kaw, kvdv = [], []
        duration = 0.0
        for (_, ax, _, k, kh), m in zip(self.channels, self.meters or ()):
            aw, vdv = m.aw, m.vdv
            per_axis[ax] = [m.last, aw, m.running_rms, m.mtvv, vdv, m.crest_factor]
            a_v2 += (k * aw) ** 2
            if kh is not None:
                kaw.append(kh * aw)
                kvdv.append(kh * vdv)
            duration = m.duration
        a_v = math.sqrt(a_v2)
        y = [v for ax in AXES for v in per_axis[ax]]
        y += [a_v, meter.comfort_class(a_v, self.comfort_lower), duration]
        if self.health and kaw and duration > 0:
            d = meter.daily_exposure(max(kaw), max(kvdv), duration, self.exposure)
            y += [True, math.sqrt(sum(v * v for v in kaw)), d["zone_rms"], d["zone_vdv"], d["A8"], d["daily_vdv"]]
            y += [d["A8_action"], d["A8_limit"], d["VDV_action"], d["VDV_limit"]]
        else:
            y += [self.health, 0.0, -1, -1, 0.0, 0.0, False, False, False, False]
        return y

    def get_state(self):
        return {
            "clock": None if self.clock is None else self.clock.get_state(),
            "fs": None if self.clock is None else self.clock.fs,
            "t0": None if self.clock is None else self.clock.t0,
            "meters": None if self.meters is None else [m.get_state() for m in self.meters],
        }

    def set_state(self, state):
        if state["clock"] is None:
            self.clock = self.meters = None
            return
        self._build(float(state["fs"]), float(state["t0"]))
        self.clock.set_state(state["clock"])
        for m, s in zip(self.meters, state["meters"]):
            m.set_state(s)
        return


class RidecomfortIso2631(AdapterSlave):
    """ISO 2631-1 whole-body vibration evaluation as the simulation runs."""

    author = AUTHOR
    description = (
        "ISO 2631-1:1997 evaluator: frequency-weighted r.m.s. (a_w), running r.m.s., MTVV, VDV, crest factor "
        "per axis, the vibration total value and Annex C comfort class, and at the seat surface the Annex B "
        "health zones and the Directive 2002/44/EC A(8) with its action and limit flags, updated every step"
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.001)

    PORTS = PORTS
    ENGINE = EvaluatorEngine
