"""Cost of one ``doStep`` of each ridecomfort FMU through FMPy, against an
EMPTY pythonfmu FMU built and measured in the same run as the baseline.

    .venv/bin/python benchmarks/bench_fmu_step.py [--steps N] [--repeats R]

Two figures per FMU, in microseconds per communication step (best of R
repeats of N steps, h = 1 ms; the repeats go round-robin over the FMUs so
that every FMU and the baseline see the same machine conditions):

* ``doStep``: the ``fmi2DoStep`` call alone (inputs set once before);
* ``exchange``: what a master does every step: ``fmi2SetReal`` of every
  Real input, ``fmi2DoStep``, ``fmi2GetReal`` of every Real output.

The empty FMU has one Real input and one Real output and does nothing in
``do_step``; its cost is pythonfmu's and FMPy's fixed overhead (ctypes, the
C++ wrapper, the GIL, a Python method call). Target: the occupant FMU's
``doStep`` within 2x of the empty FMU's.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EMPTY = """
from pythonfmu import Fmi2Slave, Fmi2Causality, Real


class BenchEmpty(Fmi2Slave):
    description = "does nothing: benchmark baseline"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
"""


def build_empty(tmp: Path) -> Path:
    script = tmp / "bench_empty_fmu.py"
    script.write_text(EMPTY)
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(tmp)],
        check=True,
        capture_output=True,
        cwd=tmp,
    )
    return tmp / "BenchEmpty.fmu"


def measure(paths: dict, steps: int, repeats: int, h: float = 1e-3) -> dict:
    """Best-of-``repeats`` figures for every FMU of ``paths`` (name -> path).

    All FMUs are instantiated at once and the repeats go round-robin over
    them, so a noisy spell of the machine hits every FMU (and the baseline)
    alike instead of flattering or penalising one ratio."""
    from contextlib import ExitStack

    from orchestrator.engine.fmuhost import FmuInstance

    with ExitStack() as stack:
        runs = {}
        for name, path in paths.items():
            inst = stack.enter_context(FmuInstance(path, "bench"))
            inst.initialize()
            ins, outs = inst.real_inputs, inst.real_outputs
            in_refs, out_refs = inst.refs(ins), inst.refs(outs)
            values = [1e-3] * len(in_refs)
            if in_refs:
                inst.slave.setReal(in_refs, values)
            runs[name] = {
                "slave": inst.slave,
                "in": in_refs,
                "out": out_refs,
                "values": values,
                "k": 0,
                "step": math.inf,
                "exchange": math.inf,
                "inputs": len(ins),
                "outputs": len(outs),
            }
        for _ in range(repeats):
            for r in runs.values():
                slave, in_refs, out_refs, values, k = r["slave"], r["in"], r["out"], r["values"], r["k"]
                do_step = slave.doStep
                t0 = time.perf_counter()
                for _ in range(steps):
                    do_step(k * h, h)
                    k += 1
                r["step"] = min(r["step"], (time.perf_counter() - t0) / steps)
                t0 = time.perf_counter()
                for _ in range(steps):
                    if in_refs:
                        slave.setReal(in_refs, values)
                    do_step(k * h, h)
                    slave.getReal(out_refs)
                    k += 1
                r["exchange"] = min(r["exchange"], (time.perf_counter() - t0) / steps)
                r["k"] = k
    return {
        name: {
            "do_step_us": r["step"] * 1e6,
            "exchange_us": r["exchange"] * 1e6,
            "inputs": r["inputs"],
            "outputs": r["outputs"],
        }
        for name, r in runs.items()
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-loader-row", action="store_true", help="skip the occupant without the native loader")
    args = ap.parse_args(argv)
    from orchestrator.fmubuild import builder as build_fmus

    t0 = time.perf_counter()
    paths = build_fmus.build()
    t_build = time.perf_counter() - t0
    tmp = Path(tempfile.mkdtemp(prefix="rc_bench_"))
    try:
        empty = build_empty(tmp)
        extra = {}
        if not args.no_loader_row:  # the occupant with pythonfmu's binary alone: the native loader's cost
            from orchestrator.fmubuild.native_loader import remove_from

            with contextlib.suppress(ValueError):  # built without the loader: no such row
                extra["occupant, no loader"] = remove_from(paths["occupant"], tmp / "occupant_no_loader.fmu")
        rows = measure({"empty pythonfmu FMU": empty, **paths, **extra}, args.steps, args.repeats)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    base = rows["empty pythonfmu FMU"]
    print(f"FMPy, h = 1 ms, best of {args.repeats} x {args.steps} steps (FMUs ready in {t_build:.2f} s)")
    print(f"{'FMU':22s} {'in':>3s} {'out':>4s} {'doStep us':>10s} {'x empty':>8s} {'exchange us':>12s} {'x empty':>8s}")
    for name, r in rows.items():
        print(
            f"{name:22s} {r['inputs']:3d} {r['outputs']:4d} {r['do_step_us']:10.1f} "
            f"{r['do_step_us'] / base['do_step_us']:8.2f} {r['exchange_us']:12.1f} "
            f"{r['exchange_us'] / base['exchange_us']:8.2f}"
        )
    if "occupant, no loader" in rows:
        a, b = rows["occupant"], rows["occupant, no loader"]
        print(
            f"native loader: doStep {a['do_step_us'] - b['do_step_us']:+.2f} us, "
            f"exchange {a['exchange_us'] - b['exchange_us']:+.2f} us per step (occupant with minus without)"
        )
    ratio = rows["occupant"]["do_step_us"] / base["do_step_us"]
    print(f"occupant doStep / empty doStep = {ratio:.2f} (target <= 2): {'met' if ratio <= 2 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
