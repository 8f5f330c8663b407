"""Coupling error of the seat scenarios (``cushion_seat``,
``suspension_seat``) against the extended monolithic reference
(:func:`orchestrator.apps.reference.simulate_reference`: road, vehicle, seat and
occupant in one linear system, stepped exactly), for the shipped settings
and the single pass they replaced (issue 22, item 5).

    python benchmarks/seat_accuracy.py [--stop 20] [--only cushion_seat] [--no-adaptive] [--no-one-pass]
    python benchmarks/seat_accuracy.py --stht [--stop 60] [--only suspension_seat]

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

``--stht``: instead, per scenario as shipped (60 s unless ``--stop``), the
run's STHT check (``summary.json`` ``transmissibility``,
:func:`orchestrator.apps.run.run_transmissibility`): the largest and the r.m.s.
``||H_run| / |H_model| - 1|`` over 1-10 Hz of head over the seat-pan
surface and head over the floor, each against its model (the core's seat
with this occupant), from the check's estimator (the local polynomial
method) and, as the baseline in the same run, from the Welch H1 estimate
the check used before (8 s segments; ``transmissibility_estimate``). Target:
both seats within 5 % over 1-10 Hz.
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
from orchestrator.apps.run import resolve_fmus, run_transmissibility, simulate
from ridecomfort_analysis.iso2631 import seat_value
from ridecomfort_analysis.spectral import transmissibility_estimate

SCENARIOS = ("cushion_seat", "suspension_seat")
#: the band of the STHT check's target [Hz]
STHT_CHECK_HZ = (1.0, 10.0)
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


def band_error(f, H, model) -> tuple:
    """Largest and r.m.s. ``||H| / |model| - 1|`` [%] within :data:`STHT_CHECK_HZ`."""
    b = (f >= STHT_CHECK_HZ[0]) & (f <= STHT_CHECK_HZ[1])
    r = np.abs(np.abs(H[b]) / np.abs(model[b]) - 1.0)
    return 100 * float(r.max()), 100 * float(np.sqrt(np.mean(r**2)))


def stht_checks(sc, res):
    """Per check of :func:`run_transmissibility` (head over the seat pan, head
    over the floor): its estimator's errors against its model and the Welch
    H1 baseline's on the same records."""
    st = run_transmissibility(sc, res)
    keep = res.time >= sc.start + sc.iso2631["discard_initial"] - 1e-12
    fs = 1.0 / float(np.median(np.diff(res.time)))
    rows = []
    for label, check, (z, x) in (
        ("head over seat pan", st, ("seat.seat_pan_az", "seat.seat_pan_ax")),
        ("head over floor", st["floor"], ("vehicle.seat_az", "vehicle.seat_ax")),
    ):
        e = check["estimate"]
        welch = transmissibility_estimate(
            res.columns["occupant.head_az"][keep], {"z": res.columns[z][keep], "x": res.columns[x][keep]}, fs
        )
        model_at_welch = check["model_response"](welch["f"])
        rows.append(
            (label, band_error(e["f"], e["H"]["z"], check["model_at_estimate"]))
            + (band_error(welch["f"], welch["H"]["z"], model_at_welch), e["label"], welch["label"])
        )
    return rows


def main_stht(args):
    for name in SCENARIOS if args.only is None else (args.only,):
        doc = copy.deepcopy(scn.load(shipped.scenario(name)).raw)
        if args.stop is not None:
            doc["experiment"]["stop"] = args.stop
        sc = scn.parse(doc)
        t0 = time.perf_counter()
        res = simulate(sc, resolve_fmus(sc), echo=False)
        wall = time.perf_counter() - t0
        if not res.complete:
            print(f"{name}: incomplete: {res.error}")
            continue
        lo, hi = STHT_CHECK_HZ
        print(
            f"\n{name}, {sc.stop:g} s at {1e3 * sc.step:g} ms ({wall:.0f} s wall): STHT check against its model, "
            f"||H_run| / |H_model| - 1| over {lo:g}-{hi:g} Hz, max / rms"
        )
        for label, (mx, rms), (wmx, wrms), how, welch in stht_checks(sc, res):
            print(f"  {label:20s} check {mx:7.3f} / {rms:6.3f} %   Welch H1 baseline {wmx:6.2f} / {wrms:5.2f} %")
        print(f"  (check: {how}; baseline: {welch})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=None, help="stop time of every run [s] (default 20; --stht: 60)")
    ap.add_argument("--only", default=None, help="one of " + ", ".join(SCENARIOS))
    ap.add_argument("--no-adaptive", action="store_true", help="leave out the adaptive variants")
    ap.add_argument("--no-one-pass", action="store_true", help="leave out the one-pass variants")
    ap.add_argument("--stht", action="store_true", help="the shipped runs' STHT check instead (see the docstring)")
    args = ap.parse_args()
    if args.stht:
        return main_stht(args)
    args.stop = 20.0 if args.stop is None else args.stop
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
