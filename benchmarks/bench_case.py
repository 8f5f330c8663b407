"""A standalone sweep case's own cost, in one process as a sweep's worker
runs it (issue 26): ``executors.run_case`` case after case on a study of
class C rides of 10 s over road seeds and speeds, exports and unpacked
folders cached on disk, the process's own caches emptied before each round
so that every case's road is new to it (as in a sweep, where each case has
its own seed). Wall and CPU time per case, the least of ``--rounds``.

    python benchmarks/bench_case.py [--baseline PATH] [--rounds 3]

With ``--baseline PATH`` (a checkout with its own ``.venv``) the same loop
runs in that checkout's interpreter, interleaved round by round, and the
ratio is printed. The machine is shared: the load average is printed with
each figure; the CPU time is the figure least moved by it. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the loop, run by each checkout's interpreter (either package layout)
LOOP = r"""
import json, sys, time
try:
    from orchestrator.apps import executors as ex, study as st
except ImportError:
    from orchestrator import executors as ex, study as st
s = st.load(sys.argv[1])
files = ex.resolve_study_fmus(s, s.cases)
specs = [{**ex.case_spec(s, c), "standalone": True, "reuse_process": True} for c in s.cases]
for sp in specs:  # the disk caches: exports, unpacked folders
    ex.run_case(sp, files)
ex._EXPORTS.clear(); ex._UNPACKED.clear()
ex.run_case(specs[0], files)
t0, c0 = time.perf_counter(), time.process_time()
recs = [ex.run_case(sp, files) for sp in specs[1:]]
bad = [r["error"] for r in recs if r["status"] != "ok"]
print(json.dumps({"wall": (time.perf_counter() - t0) / len(recs), "cpu": (time.process_time() - c0) / len(recs),
                  "cases": len(recs), "bad": bad[:1]}))
"""


def _python(checkout: Path) -> str:
    venv = checkout / ".venv" / "bin" / "python"
    return str(venv) if venv.exists() else sys.executable


def _load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout to measure beside this one")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds, least taken (default 3)")
    args = ap.parse_args(argv)
    checkouts = {"new": ROOT, **({"baseline": args.baseline.resolve()} if args.baseline else {})}
    with tempfile.TemporaryDirectory(prefix="bench_case_") as tmp:
        study = Path(tmp) / "study.toml"
        study.write_text(
            '[study]\ntitle = "bench_case"\nbase = "class_c_72kmh"\n[study.set]\n"experiment.stop" = 10.0\n'
            '"iso2631.discard_initial" = 2.0\n[study.grid]\n"road.seed" = [1, 2, 3, 4]\n'
            '"road.speed_kmh" = [54.0, 72.0, 90.0]\n'
        )
        best: dict = {}
        for r in range(args.rounds):
            for label, path in checkouts.items():
                out = subprocess.run(
                    [_python(path), "-c", LOOP, str(study)], capture_output=True, text=True, cwd=path, check=False
                )
                try:
                    got = json.loads(out.stdout.strip().splitlines()[-1])
                except (IndexError, json.JSONDecodeError):
                    raise SystemExit(f"{label}: the case loop failed: {out.stderr.strip()[-1500:]}") from None
                if got["bad"]:
                    raise SystemExit(f"{label}: a case failed: {got['bad'][0]}")
                old = best.get(label)
                best[label] = {k: min(got[k], old[k]) if old else got[k] for k in ("wall", "cpu")}
            print(f"round {r + 1} done; load average {_load()}")
    print(f"\nper case, least of {args.rounds} rounds of {got['cases']} cases; load average {_load()}")
    for key, what in (("wall", "wall time"), ("cpu", "CPU time")):
        line = f"  {what:10s} new {best['new'][key] * 1e3:7.1f} ms"
        if "baseline" in best:
            b = best["baseline"][key]
            line += f"  baseline {b * 1e3:7.1f} ms  new/base {best['new'][key] / b:5.2f}x"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
