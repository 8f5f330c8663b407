"""An occupant ensemble end to end from the CLI: the shipped 50-member
ensemble ``identified`` on the default ride (ISO 8608 class C at 72 km/h,
60 s at 1 ms) as standalone C FMUs on the local process pool, against one
single run of the same scenario measured in the same invocation.

    .venv/bin/python benchmarks/bench_ensemble.py [--members 50] [--duration 60] [--workers 2]

Every figure comes from a command a user types: ``python -m orchestrator
run SCENARIO --standalone`` for the single run and the same for the
scenario whose occupant names the ensemble (``ensemble = "identified"``),
with ``--workers N``. Each command runs in a child of this script, which
reports the command's wall time and the peak resident set size of its
processes (``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``: the largest
of the command and every descendant it waited for; the pool's workers
included). The ensemble runs twice: the first exports each member's
standalone occupant FMU that is not cached yet (one export per parameter
set), the second finds them all cached. ``--fresh-cache`` builds into an
empty FMU folder (``RIDECOMFORT_FMU_DIR``), so that the single run builds
and exports its FMUs (measured as ``single run, cold``, then once more
with everything cached: the ``single run`` every ratio is against) and the
first ensemble run exports all 50 members; without it, exports cached by an
earlier invocation are reused. Printed: cases per minute, wall
time, peak RSS, and the ratio of the ensemble's wall time to the single
run's (the ideal on ``W`` free cores is ``members / W``). ``--members``
below 50 takes the shipped ensemble's first members. The machine's load
average is printed before and after. Exit code 1 if a command fails or a
member failed.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _child(argv) -> int:
    """Run ``argv``, print its wall time and its processes' peak RSS as JSON."""
    t0 = time.perf_counter()
    rc = subprocess.run(argv, stdout=subprocess.DEVNULL, check=False).returncode
    wall = time.perf_counter() - t0
    rss_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
    print(json.dumps({"rc": rc, "wall_s": wall, "peak_rss_mib": rss_kib / 1024.0}))
    return 0


def measure(cmd) -> dict:
    """Wall time and peak RSS of the command ``cmd`` (a list), in a child."""
    r = subprocess.run(
        [sys.executable, __file__, "--child", *cmd], capture_output=True, text=True, check=False, cwd=ROOT
    )
    try:
        return json.loads(r.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {"rc": r.returncode, "wall_s": float("nan"), "peak_rss_mib": float("nan"), "stderr": r.stderr}


def scenarios(folder: Path, duration: float, members: int):
    """The default ride cut to ``duration`` [s]: plain, and with the occupant naming the ensemble."""
    from orchestrator.apps import shipped
    from ridecomfort_analysis.ensembles import load_ensemble

    text = shipped.scenario("class_c_72kmh").read_text()
    if duration != 60.0:
        text = text.replace("stop = 60.0", f"stop = {duration!r}")
        text = text.replace("discard_initial = 2.0", f"discard_initial = {min(2.0, duration / 2)!r}")
    plain = folder / "plain.toml"
    plain.write_text(text)
    name = "identified"
    man, paths = load_ensemble(name)
    if members != len(paths):
        if not 2 <= members <= len(paths):
            raise SystemExit(f"--members must be 2..{len(paths)} (the shipped ensemble's), got {members}")
        (folder / "subset").mkdir()
        (folder / "subset" / "manifest.json").write_text(
            json.dumps({**man, "members": [str(p) for p in paths[:members]]})
        )
        name = "subset"
    ens = folder / "ensemble.toml"
    ens.write_text(text.replace('role = "occupant"\n', f'role = "occupant"\nensemble = "{name}"\n', 1))
    return plain, ens


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, default=50, help="members of the shipped ensemble run (default 50)")
    ap.add_argument("--duration", type=float, default=60.0, help="simulated seconds per ride (default 60)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--fresh-cache", action="store_true", help="build and export into an empty FMU folder (the cold-start cost)"
    )
    args = ap.parse_args(argv)
    py = [sys.executable, "-m", "orchestrator", "run"]
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="bench_ensemble_") as tmp:
        tmp = Path(tmp)
        if args.fresh_cache:
            from orchestrator.fmubuild import builder

            os.environ[builder.ENV_OUT] = str(tmp / "fmus")  # the children inherit it
        plain, ens = scenarios(tmp, args.duration, args.members)
        runs = {}
        if args.fresh_cache:  # the cold start: the FMUs built, the road's, vehicle's and occupant's exported
            runs["single run, cold"] = measure([*py, str(plain), "--standalone", "--quiet", "--out", str(tmp / "s0")])
        runs["single run"] = measure([*py, str(plain), "--standalone", "--quiet", "--out", str(tmp / "single")])
        for label, out in (("ensemble, first run", "ens1"), ("ensemble, exports cached", "ens2")):
            runs[label] = measure(
                [*py, str(ens), "--standalone", "--quiet", "--workers", str(args.workers), "--out", str(tmp / out)]
            )
        summary = json.loads((tmp / "ens2" / "ensemble_summary.json").read_text())
    print(
        f"class C at 72 km/h, {args.duration:g} s at 1 ms, standalone C FMUs; ensemble: {args.members} members of "
        f"the shipped 'identified', {args.workers} local workers; "
        + ("FMUs built and exported into an empty folder" if args.fresh_cache else "the FMU cache as found")
    )
    single = runs["single run"]["wall_s"]
    print(f"{'':26s} {'wall [s]':>9s} {'cases/min':>10s} {'peak RSS [MiB]':>15s} {'x single run':>13s}")
    for label, r in runs.items():
        n = 1 if label.startswith("single run") else args.members
        print(
            f"{label:26s} {r['wall_s']:9.1f} {60.0 * n / r['wall_s']:10.2f} {r['peak_rss_mib']:15.1f} "
            f"{r['wall_s'] / single:13.2f}" + ("" if r["rc"] == 0 else f"  FAILED (exit {r['rc']})")
        )
    print(f"ideal on {args.workers} free cores: {args.members / args.workers:.1f} x single run")
    (g,) = summary["groups"]
    for key in ("head.z.aw", "seat.z.aw"):
        m = g["metrics"][key]
        print(f"{key}: median {m['median']:.4f} [{m['p5']:.4f} - {m['p95']:.4f}] m/s2 over {g['members']} members")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    bad = any(r["rc"] != 0 for r in runs.values()) or summary["failed"] or summary["ok"] != args.members
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        sys.exit(_child(sys.argv[2:]))
    sys.exit(main())
