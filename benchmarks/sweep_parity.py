"""The same study swept by this checkout and by a baseline checkout: every
case's results must be the same.

    python benchmarks/sweep_parity.py --baseline PATH [--rides 4] [--duration 2] [--workers 2]

``PATH`` is another checkout of the project with its own ``.venv`` (a
``git worktree`` of the commit to compare with). A study of ``--rides``
ISO 8608 rides (one road seed each; every other one with a heavier
occupant, ``occupant_scale.mass``) is run end to end through ``python -m
orchestrator sweep`` by each checkout's interpreter, with pythonfmu FMUs
and with ``--standalone``; then ``cases.csv`` is compared byte for byte,
and every case's record (``cases/<id>.json``) key by key, apart from what
differs from run to run (host, process, times, the FMU snapshot's
hashes; of the standalone FMUs' file names only the model, since a
scaled occupant's export is named after its set's temporary path). Prints what differs; exit code 1 if anything does.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: record keys that differ from run to run by their nature
VOLATILE = {"host", "pid", "started_unix_s", "wall_time_s", "cpu_time_s", "simulation_wall_time_s", "fmus"}
#: the seal of a record (a digest of all of it, the keys above included), where a checkout writes one
VOLATILE |= {"record_sha256"}


def study_text(rides: int, duration: float, first_seed: int = 1) -> str:
    cases = "".join(
        f'[[study.cases]]\n"road.seed" = {first_seed + i}\n"occupant_scale.mass" = {1.0 + 0.1 * (i % 2)!r}\n'
        for i in range(rides)
    )
    return (
        f'[study]\ntitle = "parity: {rides} rides of {duration:g} s"\nbase = "class_c_72kmh"\n'
        f'[study.set]\n"experiment.stop" = {float(duration)!r}\n"iso2631.discard_initial" = {min(1.0, duration / 2)!r}\n'
        + cases
    )


def sweep(checkout: Path, study: Path, out: Path, workers: int, standalone: bool) -> subprocess.CompletedProcess:
    python = checkout / ".venv" / "bin" / "python"
    cmd = [str(python), "-m", "orchestrator", "sweep", str(study), "--out", str(out), "--workers", str(workers)]
    cmd += ["--quiet", "--no-plots"] + (["--standalone"] if standalone else [])
    return subprocess.run(cmd, cwd=checkout, capture_output=True, text=True, check=False)


def differences(a, b, where="") -> list:
    """Paths at which two JSON values differ (floats compared exactly)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'this checkout' if k in a else 'the baseline'}")
            else:
                out += differences(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    both_nan = isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    return [] if a == b or both_nan else [f"{where}: {a!r} here, {b!r} in the baseline"]


def compare(ours: Path, theirs: Path) -> list:
    problems = []
    if (ours / "cases.csv").read_bytes() != (theirs / "cases.csv").read_bytes():
        problems.append("cases.csv differs")
    for p in sorted((theirs / "cases").glob("*.json")):
        q = ours / "cases" / p.name
        if not q.is_file():
            problems.append(f"{p.name}: no record here")
            continue
        a, b = json.loads(q.read_text()), json.loads(p.read_text())
        for rec in (a, b):
            for k in VOLATILE:
                rec.pop(k, None)
            # a scaled occupant's set is written per case into a temporary folder, and its export named by its path
            rec["standalone_fmus"] = {n: f.split("-")[0] for n, f in (rec.get("standalone_fmus") or {}).items()}
        problems += [f"{p.name}{d}" for d in differences(a, b)]
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, type=Path, help="a checkout with its own .venv")
    ap.add_argument("--rides", type=int, default=4)
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per ride")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    base = args.baseline.resolve()
    if not (base / ".venv" / "bin" / "python").is_file():
        print(f"error: --baseline {base}: no .venv/bin/python there", file=sys.stderr)
        return 2
    print(f"load average before: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    failed = False
    with tempfile.TemporaryDirectory(prefix="sweep_parity_") as tmp:
        tmp = Path(tmp)
        study = tmp / "study.toml"
        study.write_text(study_text(args.rides, args.duration))
        for standalone in (False, True):
            label = "standalone" if standalone else "pythonfmu"
            runs, ran = {}, True
            for who, checkout in (("baseline", base), ("this checkout", ROOT)):
                out = tmp / f"{label}-{who.replace(' ', '_')}"
                r = sweep(checkout, study, out, args.workers, standalone)
                if r.returncode != 0:
                    print(f"{label}, {who}: the sweep failed ({r.returncode}):\n{r.stderr[-2000:]}")
                    failed, ran = True, False
                runs[who] = out
            if not ran:
                continue
            problems = compare(runs["this checkout"], runs["baseline"])
            n = len(list((runs["baseline"] / "cases").glob("*.json")))
            print(
                f"{label}: {n} cases, cases.csv and records "
                + ("the same" if not problems else f"DIFFER in {len(problems)} place(s):")
            )
            for p in problems[:20]:
                print(f"  {p}")
            failed = failed or bool(problems)
    print(f"load average after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
