"""The Python API's costs (issue 28): what ``import ridecomfort`` takes, and
what ``rc.run`` adds to the command line's run of the same scenario.

* import: the wall time of a fresh ``python -c "import ridecomfort"`` against
  ``python -c "pass"`` (the interpreter alone, the baseline) and against
  ``python -c "import orchestrator.apps.run"`` (what a script would import
  without the API), median of ``--repeat`` runs each; and the modules that
  ``import ridecomfort`` loaded of FMPy, matplotlib, scipy, pandas and numpy
  (none: the API loads them on first use).
* run: ``rc.run(scenario, standalone=True)`` (in memory, nothing written)
  against ``python -m orchestrator run --standalone --no-plots`` in a
  subprocess on the same scenario (the default ride cut to ``--duration``
  seconds), after one warm-up of each (the standalone FMUs exported and
  cached). The subprocess pays its interpreter's start and imports, the API
  call does not: the ratio is what a notebook user sees, not the cost of one
  simulation.

    python benchmarks/bench_api.py [--repeat 7] [--duration 10]

The machine's load average is printed beside the figures (a shared machine
makes every figure noisy).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _wall(argv, repeat: int) -> float:
    """Median wall time [s] of ``argv`` run ``repeat`` times."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs of each measurement (median)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds of the run comparison")
    args = ap.parse_args()
    py = sys.executable
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    base = _wall([py, "-c", "pass"], args.repeat)
    api = _wall([py, "-c", "import ridecomfort"], args.repeat)
    apps = _wall([py, "-c", "import orchestrator.apps.run"], args.repeat)
    probe = (
        "import sys, ridecomfort; print(','.join(m for m in ('fmpy', 'matplotlib', 'scipy', 'pandas', 'numpy') "
        "if m in sys.modules) or 'none')"
    )
    loaded = subprocess.run([py, "-c", probe], check=True, capture_output=True, text=True).stdout.strip()
    print(f"python -c pass:                          {1e3 * base:8.1f} ms (baseline)")
    print(
        f"python -c 'import ridecomfort':          {1e3 * api:8.1f} ms ({1e3 * (api - base):+.1f} ms over the baseline)"
    )
    print(
        f"python -c 'import orchestrator.apps.run': {1e3 * apps:8.1f} ms ({(apps - base) / max(api - base, 1e-4):.0f}x the API's import cost)"
    )
    print(f"heavy modules loaded by import ridecomfort: {loaded}")

    import ridecomfort as rc

    with tempfile.TemporaryDirectory(prefix="bench_api_") as tmp:
        path = rc.scenario(stop_time=args.duration).save(Path(tmp) / "ride.toml")
        sc = rc.scenario(path)
        cli = [py, "-m", "orchestrator", "run", str(path), "--standalone", "--no-plots", "--quiet"]
        rc.run(sc, standalone=True, progress=False)  # warm-up: the exports cached, the libraries loaded
        subprocess.run([*cli, "--out", str(Path(tmp) / "warm")], check=True, capture_output=True)
        api_runs, cli_runs = [], []
        for k in range(max(1, args.repeat // 2)):
            t0 = time.perf_counter()
            rc.run(sc, standalone=True, progress=False)
            api_runs.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            subprocess.run([*cli, "--out", str(Path(tmp) / f"cli{k}")], check=True, capture_output=True)
            cli_runs.append(time.perf_counter() - t0)
    a, c = statistics.median(api_runs), statistics.median(cli_runs)
    print(f"rc.run, {args.duration:g} s ride, standalone, in memory: {a:6.2f} s")
    print(f"python -m orchestrator run --standalone --no-plots:   {c:6.2f} s (ratio API / CLI {a / c:.2f})")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
