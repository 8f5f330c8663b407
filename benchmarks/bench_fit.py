"""Identification in the study's configuration (swarm 100, 50 iterations,
target < 60 s on the 2-core machine): seconds, model evaluations and Eq. (10)
GOF of the firefly algorithm, and scipy's differential evolution on the same
objective, decision box, initial population and number of evaluations.

Baseline, measured in the same run: the same number of single-model
``OccupantModel(params).response(f)`` calls in a Python loop (what an
unbatched firefly would spend on its model evaluations alone).

    python benchmarks/bench_fit.py            # full baseline loop
    python benchmarks/bench_fit.py --quick    # baseline loop on 1/10 of the calls, scaled
"""

import argparse
import time

import numpy as np

from ridecomfort_analysis.identification import FireflySettings, compare_with_differential_evolution, fit
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import load_target
from ridecomfort_core.occupant import OccupantModel, OccupantParameters


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="time 1/10 of the baseline loop and scale it")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    target = load_target()
    start = load_parameters("initial")
    settings = FireflySettings(swarm=100, iterations=50)
    print(
        f"target: {target.label}; start: {start.name}; in the target's posture ({target.posture.label}), lower limbs included"
    )

    c0 = time.process_time()
    fa = fit(target, start, settings=settings, seed=args.seed)
    fa_cpu = time.process_time() - c0
    g = fa.gof
    print(
        f"firefly   swarm 100 x 50 iterations: {fa.seconds:6.1f} s wall, {fa_cpu:6.1f} s CPU (target < 60 s), "
        f"{fa.evaluations} evaluations, "
        f"GOF overall {g['overall']:.4f} (STHT mag {g['stht_magnitude']:.4f}, phase {g['stht_phase']:.4f}; "
        f"AM mag {g['apparent_mass_magnitude']:.4f}, phase {g['apparent_mass_phase']:.4f}), "
        f"objective {fa.objective:.3e}"
    )

    c0 = time.process_time()
    de = compare_with_differential_evolution(target, start, settings=settings, seed=args.seed)
    de_cpu = time.process_time() - c0
    g = de.gof
    print(
        f"diff. ev. population 100, 50 gen.:  {de.seconds:6.1f} s wall, {de_cpu:6.1f} s CPU,                 "
        f"{de.evaluations} evaluations, "
        f"GOF overall {g['overall']:.4f} (STHT mag {g['stht_magnitude']:.4f}, phase {g['stht_phase']:.4f}; "
        f"AM mag {g['apparent_mass_magnitude']:.4f}, phase {g['apparent_mass_phase']:.4f}), "
        f"objective {de.objective:.3e}"
    )

    # baseline: single-model responses in a Python loop, perturbed sets as a swarm would give
    n = fa.evaluations // (10 if args.quick else 1)
    rng = np.random.default_rng(1)
    v0 = start.to_vector()
    sets = []
    for _ in range(min(n, 50)):
        v = v0.copy()
        v[10:] *= np.exp(0.1 * rng.standard_normal(v.size - 10))
        sets.append(OccupantParameters.from_vector(v))
    f = target.frequency_hz
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n):
        r = OccupantModel(sets[k % len(sets)], posture=target.posture).response(f)
        _ = (r["stht"], r["apparent_mass"])
    t_loop = (time.perf_counter() - t0) * (fa.evaluations / n)
    c_loop = (time.process_time() - c0) * (fa.evaluations / n)
    note = " (1/10 timed, scaled)" if args.quick else ""
    print(
        f"baseline: {fa.evaluations} single-model OccupantModel.response calls in a loop: {t_loop:6.1f} s wall, "
        f"{c_loop:6.1f} s CPU{note}"
    )
    print(
        f"ratio baseline loop / whole firefly run: {t_loop / fa.seconds:.2f}x wall, {c_loop / fa_cpu:.2f}x CPU "
        "(CPU time is the steadier figure on a shared machine)"
    )
    print(
        f"firefly vs differential evolution at {fa.evaluations} evaluations: objective "
        f"{fa.objective:.3e} vs {de.objective:.3e}, GOF {fa.gof['overall']:.4f} vs {de.gof['overall']:.4f}"
    )


if __name__ == "__main__":
    main()
