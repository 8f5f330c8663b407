"""Cost of the ISO 2631-1 evaluator FMU per communication step and per
input channel, against an EMPTY pythonfmu FMU measured in the same run.

    .venv/bin/python benchmarks/bench_evaluator.py [--steps N] [--repeats R]

The evaluator is instantiated with 1, 3 and 6 axes weighted (Wk) and
stepped through FMPy at h = 1 ms with every input set and every output read
each step (what a master does). Printed per variant: microseconds per step,
the ratio to the empty FMU, and the cost per channel above the empty FMU's
(the slope between 1 and 6 channels). Best of R round-robin repeats.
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

    from orchestrator import builder
    from orchestrator.fmuhost import FmuInstance

    fmu = builder.fmu_path("iso2631")
    tmp = Path(tempfile.mkdtemp(prefix="rc_bench_ev_"))
    h = 1e-3
    try:
        cases = {"empty pythonfmu FMU": (build_empty(tmp), {})}
        cases.update({k: (fmu, s) for k, s in variants().items()})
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
                    r["k"] = k
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    base = runs["empty pythonfmu FMU"]["best"] * 1e6
    print(f"FMPy, h = 1 ms, every input set and every output read each step, best of {args.repeats} x {args.steps}")
    print(f"{'FMU':24s} {'us/step':>9s} {'x empty':>8s}")
    for name, r in runs.items():
        us = r["best"] * 1e6
        print(f"{name:24s} {us:9.1f} {us / base:8.2f}")
    one, six = runs["iso2631, 1 axis"]["best"] * 1e6, runs["iso2631, 6 axes"]["best"] * 1e6
    print(f"per input channel: {(six - one) / 5:.1f} us per step (slope 1 -> 6 axes); fixed part {one - base:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
