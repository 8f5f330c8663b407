"""Cost of the ISO 2631-1 evaluator FMU per communication step and per
input channel, against an EMPTY pythonfmu FMU measured in the same run.

    .venv/bin/python benchmarks/bench_evaluator.py [--steps N] [--repeats R]

The evaluator is instantiated with 1, 3 and 6 axes weighted (Wk) and
stepped through FMPy at h = 1 ms with every input set and every output read
each step (what a master does), as the pythonfmu FMU and as the standalone
C FMU (exported for 1000 Hz; skipped without a C compiler). Printed per
variant: microseconds per step, the ratio to the empty pythonfmu FMU, and
per build the cost per channel (the slope between 1 and 6 channels). Best
of R round-robin repeats.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

AXES = ("x", "y", "z", "rx", "ry", "rz")


def variants() -> dict:
    out = {}
    for n in (1, 3, 6):
        s = {f"weighting_{ax}": ("Wk" if i < n else "off") for i, ax in enumerate(AXES)}
        s.update({f"k_{ax}": 1.0 for ax in AXES[:n]})
        out[f"iso2631, {n} " + ("axes" if n > 1 else "axis")] = s
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    from bench_fmu_step import build_empty

    from orchestrator.engine.fmuhost import FmuInstance
    from orchestrator.fmubuild import builder

    fmu = builder.fmu_path("iso2631")
    tmp = Path(tempfile.mkdtemp(prefix="rc_bench_ev_"))
    h = 1e-3
    try:
        cases = {"empty pythonfmu FMU": (build_empty(tmp), {})}
        cases.update({k: (fmu, s) for k, s in variants().items()})
        from orchestrator.fmubuild import native_loader, standalone

        if native_loader.find_compiler() is not None:
            jobs = {
                tmp / f"sa_{i}.fmu": ("iso2631", dict(s, sample_rate=1000.0)) for i, s in enumerate(variants().values())
            }
            standalone.build(jobs)
            for (name, _), path in zip(variants().items(), jobs):
                cases[name.replace("iso2631", "standalone")] = (path, {})
        with ExitStack() as stack:
            runs = {}
            for name, (path, settings) in cases.items():
                inst = stack.enter_context(FmuInstance(path, "bench"))
                inst.initialize(**settings)
                runs[name] = {
                    "slave": inst.slave,
                    "in": inst.refs(inst.real_inputs),
                    "out": inst.refs(inst.real_outputs),
                    "k": 0,
                    "best": math.inf,
                    "step": math.inf,
                }
            for _ in range(args.repeats):
                for r in runs.values():
                    slave, ins, outs, k = r["slave"], r["in"], r["out"], r["k"]
                    t0 = time.perf_counter()
                    for _ in range(args.steps):
                        slave.setReal(ins, [math.sin(0.03 * k)] * len(ins))
                        slave.doStep(k * h, h)
                        slave.getReal(outs)
                        k += 1
                    r["best"] = min(r["best"], (time.perf_counter() - t0) / args.steps)
                    t0 = time.perf_counter()
                    for _ in range(args.steps):  # doStep alone (the inputs as last set)
                        slave.doStep(k * h, h)
                        k += 1
                    r["step"] = min(r["step"], (time.perf_counter() - t0) / args.steps)
                    r["k"] = k
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    base = runs["empty pythonfmu FMU"]["best"] * 1e6
    base_step = runs["empty pythonfmu FMU"]["step"] * 1e6
    print(f"FMPy, h = 1 ms, best of {args.repeats} x {args.steps} steps; exchange = every input set, doStep, every")
    print("output read (what a master does each step); doStep = the call alone")
    print(f"{'FMU':24s} {'exchange us':>12s} {'x empty':>8s} {'doStep us':>10s} {'x empty':>8s}")
    for name, r in runs.items():
        us, st = r["best"] * 1e6, r["step"] * 1e6
        print(f"{name:24s} {us:12.1f} {us / base:8.2f} {st:10.2f} {st / base_step:8.2f}")
    for build in ("iso2631", "standalone"):
        if f"{build}, 1 axis" not in runs:
            print(f"{build}: not measured (no C compiler)")
            continue
        one, six = runs[f"{build}, 1 axis"]["step"] * 1e6, runs[f"{build}, 6 axes"]["step"] * 1e6
        print(f"{build}: doStep {(six - one) / 5:.3f} us per input channel (slope 1 -> 6 axes), {one:.2f} us at 1 axis")
    return 0


if __name__ == "__main__":
    sys.exit(main())
