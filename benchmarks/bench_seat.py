"""The seat runs' cost against the run without a seat, end to end from the CLI.

    python benchmarks/bench_seat.py [--baseline /work/baseline] [--stop 60] [--scenarios cushion_seat,suspension_seat]

Runs ``python -m orchestrator run SCENARIO --stop S --quiet`` for each seat
scenario and for ``class_c_72kmh`` (the same ride, no seat), in this checkout
and, with ``--baseline PATH``, in the checkout at PATH (with its own
``PATH/.venv``), interleaved, and prints per run the wall time, the CPU time
of the child process (user + system; on a loaded machine the steadier
figure), the coupling passes per step (``summary.json``), the ratio of each
seat run to the no-seat run of the same checkout, and the ratio of this
checkout to the baseline, with the load average before and after. The
FMUs are built (cached) by a first untimed 3 s run of each scenario.
"""

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NO_SEAT = "class_c_72kmh"


def _python(checkout: Path) -> str:
    venv = checkout / ".venv" / "bin" / "python"
    return str(venv) if venv.exists() else sys.executable


def _scenario(checkout: Path, scenario: str, stop: float, out: Path) -> Path:
    """The checkout's shipped scenario with its stop time set to ``stop`` [s]."""
    text = (checkout / "scenarios" / f"{scenario}.toml").read_text()
    text, n = re.subn(r"(?m)^stop\s*=\s*[0-9.eE+-]+", f"stop = {stop!r}", text, count=1)
    if n != 1:
        raise SystemExit(f"{checkout}: scenarios/{scenario}.toml has no 'stop = ...' line in [experiment]")
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{scenario}.toml"
    path.write_text(text)
    return path


def _run(checkout: Path, scenario: str, stop: float, out: Path) -> dict:
    """One CLI run: wall and CPU time [s], passes per step."""
    path = _scenario(checkout, scenario, stop, out.with_name(out.name + "_scenario"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(
        [_python(checkout), "-m", "orchestrator", "run", str(path), "--out", str(out), "--quiet"],
        cwd=checkout,
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{checkout}: run {scenario} failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    passes = json.loads((out / "summary.json").read_text()).get("iterations_per_step", {}).get("mean")
    return {"wall": wall, "cpu": cpu, "passes": passes}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout to compare with (its own .venv)")
    ap.add_argument("--stop", type=float, default=60.0, help="stop time of every run [s] (shipped: 60)")
    ap.add_argument("--scenarios", default="cushion_seat,suspension_seat", help="comma-separated seat scenarios")
    args = ap.parse_args()
    checkouts = {"this": ROOT}
    if args.baseline is not None:
        checkouts["baseline"] = args.baseline.resolve()
    scenarios = [NO_SEAT] + args.scenarios.split(",")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    got = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, co in checkouts.items():  # build the FMUs (cached) outside the timing
            for s in scenarios:
                _run(co, s, 3.0, Path(tmp) / f"warm_{label}_{s}")
        for s in scenarios:  # interleaved: each scenario in every checkout before the next
            for label, co in checkouts.items():
                got[(label, s)] = _run(co, s, args.stop, Path(tmp) / f"{label}_{s}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"\n{args.stop:g} s rides, end to end from the CLI")
    print(
        f"{'checkout':9s} {'scenario':16s} {'wall':>8s} {'CPU':>8s} {'passes':>6s}  vs no seat (wall / CPU)  vs baseline"
    )
    for label in checkouts:
        ref = got[(label, NO_SEAT)]
        for s in scenarios:
            r = got[(label, s)]
            vs = f"{r['wall'] / ref['wall']:5.2f}x / {r['cpu'] / ref['cpu']:5.2f}x"
            base = got.get(("baseline", s))
            vb = (
                f"{r['wall'] / base['wall']:5.2f}x / {r['cpu'] / base['cpu']:5.2f}x"
                if base and label != "baseline"
                else ""
            )
            passes = "" if r["passes"] is None else f"{r['passes']:.2f}"
            print(f"{label:9s} {s:16s} {r['wall']:7.1f}s {r['cpu']:7.1f}s {passes:>6s}  {vs:23s}  {vb}")


if __name__ == "__main__":
    main()
