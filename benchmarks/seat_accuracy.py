"""Coupling error of the seat scenarios (``cushion_seat``,
``suspension_seat``) against the extended monolithic reference
(:func:`orchestrator.apps.reference.simulate_reference`: road, vehicle, seat and
occupant in one linear system, stepped exactly), for the shipped settings
and the single pass they replaced (issue 22, item 5).

    python benchmarks/seat_accuracy.py [--stop 20] [--only cushion_seat] [--no-adaptive] [--no-one-pass]

Per scenario and variant it prints the relative error of the a_w of head
and pelvis, vertical (Wk) and fore-aft (Wd), computed identically on both
sides (analog weighting in the frequency domain,
:func:`orchestrator.apps.reference.weighted_rms`, after the scenario's
``discard_initial``), the SEAT value (r.m.s., ISO 10326-1) of run and
reference, the coupling passes per step, the communication steps and the
wall time. Each fixed-step variant is compared with the reference at its own
step; the adaptive ones with the reference at 1 ms (they record on the 1 ms
grid). Variants:

* ``shipped 1 ms`` and ``shipped 5 ms``: the scenario as shipped (iterative
  coupling with end-of-step inputs), at its 1 ms step and at 5 ms;
* ``one pass 1 ms`` and ``one pass 5 ms``: ``coupling_iterations = 1`` (the
  seat and occupant then step with the quadratic Taylor extension and held
  forces: the scheme shipped before);
* ``adaptive iterated`` and ``adaptive one pass``: ``step_control =
  "adaptive"``, tolerance 0.03, min_step 0.1 ms, max_step 20 ms.

Targets (class C, 72 km/h): shipped, head and pelvis a_w within 0.3 % of
the reference at 1 ms and within 1 % at 5 ms.
"""

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps import scenario as scn
from orchestrator.apps import shipped
from orchestrator.apps.reference import simulate_reference, weighted_rms
from orchestrator.apps.run import resolve_fmus, simulate
from ridecomfort_analysis.iso2631 import seat_value

SCENARIOS = ("cushion_seat", "suspension_seat")
SIGNALS = (("head", "z", "Wk"), ("pelvis", "z", "Wk"), ("head", "x", "Wd"), ("pelvis", "x", "Wd"))


def variants(doc, adaptive=True, one_pass=True):
    def with_experiment(**kw):
        d = copy.deepcopy(doc)
        d["experiment"].update(kw)
        return scn.parse(d)

    yield "shipped 1 ms", with_experiment()
    yield "shipped 5 ms", with_experiment(step=5e-3, record_interval=5e-3)
    if one_pass:
        yield "one pass 1 ms", with_experiment(coupling_iterations=1)
        yield "one pass 5 ms", with_experiment(coupling_iterations=1, step=5e-3, record_interval=5e-3)
    if adaptive:
        ad = {"step_control": "adaptive", "tolerance": 0.03, "min_step": 1e-4, "max_step": 2e-2}
        yield "adaptive iterated", with_experiment(**ad)
        yield "adaptive one pass", with_experiment(coupling_iterations=1, **ad)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=20.0, help="stop time of every run [s] (shipped: 60)")
    ap.add_argument("--only", default=None, help="one of " + ", ".join(SCENARIOS))
    ap.add_argument("--no-adaptive", action="store_true", help="leave out the adaptive variants")
    ap.add_argument("--no-one-pass", action="store_true", help="leave out the one-pass variants")
    args = ap.parse_args()
    refs = {}
    for name in SCENARIOS if args.only is None else (args.only,):
        doc = copy.deepcopy(scn.load(shipped.scenario(name)).raw)
        doc["experiment"]["stop"] = args.stop
        print(f"\n{name}, {args.stop:g} s, relative error of a_w against the extended monolithic reference")
        head = "  ".join(f"{s}.{ax} ({w})" for s, ax, w in SIGNALS)
        print(f"{'variant':18s}  {head}   SEAT run / reference       passes  steps   wall")
        for label, sc in variants(doc, not args.no_adaptive, not args.no_one_pass):
            paths = resolve_fmus(sc)
            t0 = time.perf_counter()
            res = simulate(sc, paths, echo=False)
            wall = time.perf_counter() - t0
            if not res.complete:
                print(f"{label:18s}  incomplete: {res.error}")
                continue
            h = sc.step if sc.step_control == "fixed" else 1e-3
            key = (name, h)
            if key not in refs:
                refs[key] = simulate_reference(sc, paths, h=h)[:2]
            t, ref = refs[key]
            n = min(len(t), len(res.time))
            discard = sc.iso2631.get("discard_initial", 0.0)
            errs = []
            for s, ax, w in SIGNALS:
                a = weighted_rms(res.time[:n], res.columns[f"occupant.{s}_a{ax}"][:n], discard, w)
                b = weighted_rms(t[:n], ref[f"{s}_a{ax}"][:n], discard, w)
                errs.append(100 * (a - b) / b)
            keep = t[:n] >= sc.start + discard - 1e-12
            fs = 1.0 / float(np.median(np.diff(t)))
            seat_run = seat_value(
                res.columns["seat.seat_pan_az"][:n][keep], res.columns["vehicle.seat_az"][:n][keep], fs
            )
            seat_ref = seat_value(ref["seat_pan_az"][:n][keep], ref["seat_az"][:n][keep], fs)
            cols = "  ".join(f"{e:+9.3f} %" for e in errs)
            print(
                f"{label:18s}  {cols}   {seat_run:6.2f} / {seat_ref:6.2f} % ({100 * (seat_run / seat_ref - 1):+.2f} %)"
                f"  {res.iterations_mean:5.2f}  {res.steps:6d}  {wall:5.1f} s"
                + (f"  events {len(res.events)}" if res.events else "")
            )


if __name__ == "__main__":
    main()
