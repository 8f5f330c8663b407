"""Time to build the whole HTML report (target < 2 min on this 2-core
machine), per section, against a baseline measured in the same run: the
same code in fast mode (10 s random ride instead of 60 s, 8 co-simulation
frequencies instead of 10, coarser frequency grid).

    python benchmarks/bench_report.py [--out DIR]

FMUs are built (if missing or stale) before timing starts.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="keep the full report in this folder (default: a temporary one)")
    args = ap.parse_args(argv)

    from orchestrator.apps.report import build_report
    from orchestrator.fmubuild import builder as build_fmus

    t0 = time.perf_counter()
    build_fmus.build()
    print(f"FMUs ready in {time.perf_counter() - t0:.1f} s (not counted)")
    with tempfile.TemporaryDirectory(prefix="bench_report_") as tmp:
        quiet = None
        fast = build_report(Path(tmp) / "fast", fast=True, progress=quiet)
        full = build_report(Path(args.out) if args.out else Path(tmp) / "full", fast=False, progress=quiet)
        size = full.path.stat().st_size
    print(f"{'section':34s} {'full [s]':>9s} {'fast [s]':>9s}")
    for k in full.timings:
        print(f"{k:34s} {full.timings[k]:9.1f} {fast.timings.get(k, float('nan')):9.1f}")
    print(f"{'total':34s} {full.seconds:9.1f} {fast.seconds:9.1f}")
    print(
        f"whole report (full): {full.seconds:.1f} s, {size / 1e6:.1f} MB (target < 120 s: "
        f"{'met' if full.seconds < 120 else 'NOT met'}, {full.seconds / 120:.2f} of the budget)"
    )
    print(
        f"baseline, fast mode in the same run: {fast.seconds:.1f} s; full / fast = {full.seconds / fast.seconds:.2f}x"
    )
    cosim = full.timings.get("harmonic ride study", 0) + full.timings.get("random-road ride", 0)
    print(f"co-simulated sections: {cosim:.1f} s = {100 * cosim / full.seconds:.0f} % of the full build")


if __name__ == "__main__":
    main()
