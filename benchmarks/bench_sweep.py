"""Sweep throughput: 40 rides of 10 s (class C road at 72 km/h, 40 road
realisations) with 1 and 2 workers on the local process pool and on a Dask
LocalCluster. Prints cases per minute and the speed-ups against the
1-worker runs measured in the same invocation (target: >= 1.7x with 2
workers on a 2-core machine), and checks that the four tables agree.

    .venv/bin/python benchmarks/bench_sweep.py [--rides 40] [--duration 10] [--workers 1 2]

Wall time is from submitting the first case to the table being written;
the Dask cluster's start-up is measured separately and not counted (it is
paid once per session, not per study). Beside it each configuration prints
the CPU time per case (of the case's process, in the worker) and the share
of the cores the cases got: when other processes load the machine (load
average printed before and after) that share falls, and the speed-up with
it, while the CPU time per case stays put. Exit code 1 if a case failed or
the tables differ.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def make_study(rides: int, duration: float):
    from orchestrator.apps import study as S

    return S.parse(
        {
            "study": {
                "title": f"bench: {rides} rides of {duration:g} s",
                "base": "class_c_72kmh",
                "set": {"experiment.stop": float(duration), "iso2631.discard_initial": min(2.0, duration / 2)},
                "grid": {"road.seed": list(range(1, rides + 1))},
            }
        }
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rides", type=int, default=40)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per ride")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--executors", nargs="+", default=["local", "dask"], choices=["local", "dask"])
    args = ap.parse_args(argv)

    from orchestrator.apps.executors import (
        DaskExecutor,
        LocalExecutor,
        load_records,
        resolve_study_fmus,
        run_study,
        snapshot_fmus,
    )

    st = make_study(args.rides, args.duration)
    keep = tempfile.TemporaryDirectory(prefix="bench_sweep_fmus_")
    # build once, outside the timings, and keep one copy: all four runs use the same files
    # even if build/fmus is rebuilt meanwhile
    fmu_files, digests = snapshot_fmus(resolve_study_fmus(st, st.cases), keep.name)
    print(
        f"{args.rides} rides of {args.duration:g} s simulated (1 ms step, 3 FMUs), "
        f"{os.cpu_count()} CPUs, load average before: {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    results = {}
    tables = {}
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        for kind in args.executors:
            for w in args.workers:
                ex = LocalExecutor(w) if kind == "local" else DaskExecutor(w)
                startup = 0.0
                if kind == "dask":
                    t0 = time.perf_counter()
                    ex.client().wait_for_workers(w)
                    startup = time.perf_counter() - t0
                out = Path(tmp) / f"{kind}{w}"
                t0 = time.perf_counter()
                s = run_study(st, out, ex, progress=False, fmu_files=fmu_files, plots=False)
                wall = time.perf_counter() - t0
                recs = load_records(out).values()
                sim = sum(r.get("simulation_wall_time_s", 0.0) for r in recs)
                case = sum(r.get("wall_time_s", 0.0) for r in recs)
                cpu = sum(r.get("cpu_time_s", 0.0) for r in recs)
                results[(kind, w)] = wall
                tables[(kind, w)] = (out / "cases.csv").read_text()
                rate = s["ran"] / wall * 60
                print(
                    f"{kind:5s} {w} worker(s): {s['ok']:3d} ok {s['failed']:2d} failed in {wall:7.2f} s = "
                    f"{rate:6.1f} cases/min  (per case: {case / max(1, s['ran']):.2f} s in the worker, "
                    f"{sim / max(1, s['ran']):.2f} s co-simulating, {cpu / max(1, s['ran']):.2f} s CPU; "
                    f"CPU share of {w} core(s) over the run: {cpu / (wall * w):.0%}"
                    + (f"; cluster start-up {startup:.1f} s, not counted" if kind == "dask" else "")
                    + ")"
                )
    print()
    for kind in args.executors:
        base = results.get((kind, min(args.workers)))
        for w in args.workers:
            if w != min(args.workers) and base:
                sp = base / results[(kind, w)]
                print(
                    f"speed-up {kind} {w} vs {min(args.workers)} worker(s): {sp:.2f}x"
                    + ("  (target >= 1.7x)" if w == 2 and min(args.workers) == 1 else "")
                )
    if ("local", 1) in results and ("dask", 1) in results:
        print(f"dask / local, 1 worker: {results[('local', 1)] / results[('dask', 1)]:.2f}x")
    same = len(set(tables.values())) == 1
    if not same:
        import csv
        import io

        ref_key = next(iter(tables))
        ref = list(csv.reader(io.StringIO(tables[ref_key])))
        for key, t in tables.items():
            rows = list(csv.reader(io.StringIO(t)))
            diff = sorted(
                {
                    ref[0][j]
                    for i in range(1, min(len(ref), len(rows)))
                    for j in range(len(ref[0]))
                    if ref[i][j] != rows[i][j]
                }
            )
            if diff:
                print(f"{key} differs from {ref_key} in {len(diff)} column(s), e.g. {', '.join(diff[:5])}")
    any_failed = any(",failed," in t for t in tables.values())
    print(f"tables identical across {len(tables)} runs: {'yes' if same else 'NO'}")
    keep.cleanup()
    print(f"FMUs: {', '.join(f'{k} {v}' for k, v in sorted(digests.items()))} (SHA-256 prefixes)")
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if same and not any_failed else 1


if __name__ == "__main__":
    sys.exit(main())
