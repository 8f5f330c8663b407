"""Adaptive communication step and iterative coupling against the fixed
step: accuracy against the monolithic reference and cost, side by side in
one run (issue 16).

    python benchmarks/bench_adaptive.py [--tolerance 0.03] [--only speed_bump] [--repeats 3]

For each scenario (speed bump, class C road, harmonic road at 5 Hz) it runs
the fixed 1 ms and 5 ms single pass, the adaptive step and iterative coupling
at 5 ms, and prints per run: communication steps, rejected steps, FMU calls
(fmi2DoStep and FMU-state calls), wall time, and the relative error against
the monolithic reference (exact stepping at 1 ms) of head and pelvis a_w,
VDV and MTVV (ISO 2631-1, Wk, the scenario's discard_initial). Every run
records at the scenario's 1 ms record interval (the adaptive run
interpolates inside steps longer than that: the parabola through the step's
ends and the point before). Wall and CPU time are the least over
``--repeats`` rounds that run every variant in turn (other load on the
machine only ever adds to them, and interleaving spreads it evenly).

Targets: speed bump, adaptive within 1 % on every metric with >= 3x fewer
communication steps and less wall time than fixed 1 ms; class C and
harmonic, adaptive within 0.3 % at a lower cost than fixed 1 ms; iterative
coupling at 5 ms no less accurate than the single pass at 1 ms.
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
from orchestrator.apps.reference import simulate_reference
from orchestrator.apps.run import resolve_fmus, simulate
from ridecomfort_analysis.iso2631 import evaluate

SCENARIOS = {"speed_bump": 8.0, "class_c_72kmh": 20.0, "harmonic_5hz": 10.0}
SEGMENTS = ("head", "pelvis")
METRICS = ("aw", "vdv", "mtvv")


def metrics(t, signals, discard):
    fs = 1.0 / float(np.median(np.diff(t)))
    out = {}
    for seg in SEGMENTS:
        r = evaluate(np.asarray(signals[seg]), fs, "Wk", axis="z", location="seat", discard_s=discard)
        for m in METRICS:
            out[f"{seg} {m}"] = r[m]
    return out


def variants(doc, tol):
    """The runs, each parsed from the scenario's document with its own
    experiment settings (so each gets the defaults a user's scenario would)."""

    def with_experiment(**kw):
        d = copy.deepcopy(doc)
        d["experiment"].update(kw)
        return scn.parse(d)

    yield "fixed 1 ms", with_experiment()
    yield "fixed 5 ms", (with_experiment(step=5e-3, record_interval=5e-3), 5e-3)
    ad = with_experiment(step_control="adaptive", tolerance=tol, min_step=1e-4, max_step=2e-2)
    yield f"adaptive tol {tol:g}", ad
    it = with_experiment(
        step=5e-3, record_interval=5e-3, coupling_iterations=10, coupling_tolerance=1e-4, link_timing="start"
    )
    yield "iterative 5 ms", (it, 5e-3)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tolerance", type=float, default=0.03)
    ap.add_argument("--only", default=None)
    ap.add_argument("--repeats", type=int, default=3, help="runs of each variant; the wall time is their minimum")
    args = ap.parse_args()
    for name, stop in SCENARIOS.items():
        if args.only and name != args.only:
            continue
        doc = copy.deepcopy(scn.load(ROOT / "scenarios" / f"{name}.toml").raw)
        doc["experiment"]["stop"] = stop
        sc = scn.parse(doc)
        paths = resolve_fmus(sc)
        discard = sc.iso2631.get("discard_initial", 0.0)
        t_ref, ref, _ = simulate_reference(sc, paths, segments=SEGMENTS)
        m_ref = metrics(t_ref, {s: ref[f"{s}_az"] for s in SEGMENTS}, discard)
        simulate(sc, paths, echo=False)  # warm-up
        print(f"\n{name} ({stop:g} s): relative error against the monolithic reference")
        cols = [f"{s} {m}" for s in SEGMENTS for m in METRICS]
        print(
            f"{'run':22s} {'steps':>7s} {'rejected':>8s} {'doStep':>7s} {'state':>7s} {'wall s':>7s} "
            + " ".join(f"{c:>11s}" for c in cols)
            + f" {'worst':>7s}"
        )
        runs = [(label, *(v if isinstance(v, tuple) else (v, None))) for label, v in variants(doc, args.tolerance)]
        # timing: rounds over all variants in turn (interleaved, so that a burst of other load hits them alike);
        # each variant's wall and CPU time is its least over the rounds
        wall = {label: [] for label, _, _ in runs}
        cpu = {label: [] for label, _, _ in runs}
        results = {}
        for _ in range(args.repeats):
            for label, vsc, step in runs:
                c0 = time.process_time()
                res = simulate(vsc, paths, echo=False, step=step)
                cpu[label].append(time.process_time() - c0)
                wall[label].append(res.wall_time)
                results[label] = res
        base = None
        for label, vsc, step in runs:
            res = results[label]
            w_min, c_min = min(wall[label]), min(cpu[label])
            occ = sc.role("occupant")[0]
            if step is not None:  # the 5 ms runs are compared on their own grid, the reference resampled
                m_run = metrics(res.time, {s: res.columns[f"{occ}.{s}_az"] for s in SEGMENTS}, discard)
                t_r5, ref5, _ = simulate_reference(vsc, paths, h=step, segments=SEGMENTS)
                m_cmp = metrics(t_r5, {s: ref5[f"{s}_az"] for s in SEGMENTS}, discard)
            else:
                m_run = metrics(res.time, {s: res.columns[f"{occ}.{s}_az"] for s in SEGMENTS}, discard)
                m_cmp = m_ref
            err = {c: (m_run[c] - m_cmp[c]) / m_cmp[c] for c in cols}
            state = sum(res.fmu_calls.get(k, 0) for k in ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate"))
            base = base or (res.steps, w_min, c_min)
            worst = max(abs(e) for e in err.values())
            print(
                f"{label:22s} {res.steps:7d} {res.rejected_steps:8d} {res.fmu_calls['fmi2DoStep']:7d} {state:7d} "
                f"{w_min:7.2f} " + " ".join(f"{100 * err[c]:+10.3f}%" for c in cols) + f" {100 * worst:6.3f}%"
            )
            print(
                f"{'':22s} steps / fixed 1 ms = {res.steps / base[0]:.3f}, wall / fixed 1 ms = "
                f"{w_min / base[1]:.3f}, CPU / fixed 1 ms = {c_min / base[2]:.3f}, step {res.min_step * 1e3:.3g}..{res.max_step * 1e3:.3g} ms, "
                f"passes per step {res.iterations_mean:.2f} (max {res.iterations_max})"
            )


if __name__ == "__main__":
    main()
