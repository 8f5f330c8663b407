"""The whole job, end to end through the CLI (issue 26): what a user waits
for, not only the stepping, side by side with a baseline checkout.

    python benchmarks/bench_job.py [--baseline PATH] [--rounds 3] [--quick]

Each command runs in a new interpreter, as a user runs it, into a fresh
temporary folder (all outputs written: results.csv, units.json,
summary.json and the figures unless said):

* ``run --standalone class_c_72kmh`` (the 60 s class C ride, standalone C
  FMUs); beside it the run's own simulation time (``wall_time_s`` of its
  summary.json) and the interpreter's start (``python -c pass``).
  Targets: at most 1.5 s; at most 1.5 x (simulation + interpreter start);
* ``run class_c_72kmh`` (pythonfmu FMUs). Target: at most its simulation
  time + 1 s;
* ``sweep --standalone`` of 10 s rides on 2 local workers (a grid over road
  seeds and speeds written into the temporary folder; ``--no-plots``, the
  table and every case's record written): cases per minute, target at least
  1000; the same with pythonfmu FMUs (fewer cases), target at least 100;
* a 50-member occupant ensemble on the class C ride (10 s) through
  ``sweep --standalone`` on 2 workers; the ensemble is written once, not
  timed, by ``fit --ensemble 50`` (a short fit: its members are what the
  timing needs, not a good identification) unless ``--ensemble MANIFEST``
  names one;
* CPU time: user + system seconds of the command and every descendant it
  waited for (``RUSAGE_CHILDREN`` in the same wrapper): on a machine shared
  with other work, the figure least moved by it; that leaves out a sweep's
  workers (children of its fork server), whose CPU time is the sum of the
  cases' ``cpu_time_s`` (each record's, measured in the worker), printed
  beside it in total and per case;
* peak memory, two ways: the largest resident set of any process of the
  command (``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` in a small
  wrapper process that starts the command and waits for it: the maximum
  over the command and every descendant waited for, which leaves out a
  sweep's workers, children of its fork server), and the largest sum of
  the resident sets of the command's whole process tree, sampled from
  ``/proc`` every 100 ms (Linux; shared pages counted in each process).

With ``--baseline PATH`` every command runs with that checkout too
(``PATH/.venv/bin/python`` if it exists, else this interpreter with
``PYTHONPATH=PATH``), the two interleaved round by round after one untimed
warm-up round each (FMU builds, standalone export caches, the OS's file
cache); each figure is the least of ``--rounds`` rounds, printed with its
ratio new / baseline. The machine is shared: the load average is printed
before and after. ``--quick``: 2 rounds, fewer cases. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: runs argv[1:] and prints {"wall_s", "cpu_s", "maxrss_kb", "tree_kb", "code"}: the wrapper's own start is not
#: timed; its sampling of /proc every 100 ms is (a few ms of CPU each)
WRAPPER = r"""
import json, os, resource, subprocess, sys, time

def tree_rss_kb(root):
    # resident set [kB] of root and every descendant now alive, from /proc (Linux)
    kids, rss = {}, {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/status") as fh:
                    st = dict(line.split(":", 1) for line in fh if ":" in line)
                kids.setdefault(int(st["PPid"]), []).append(int(d))
                rss[int(d)] = int(st.get("VmRSS", "0 kB").split()[0])
            except (OSError, ValueError, KeyError):
                pass
    total, todo = 0, [root]
    while todo:
        p = todo.pop()
        total += rss.get(p, 0)
        todo += kids.get(p, [])
    return total

t0 = time.perf_counter()
p = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
peak = 0
while p.poll() is None:
    peak = max(peak, tree_rss_kb(p.pid))
    time.sleep(0.1)
wall = time.perf_counter() - t0
err = p.stderr.read()
u = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"wall_s": wall, "cpu_s": u.ru_utime + u.ru_stime, "maxrss_kb": u.ru_maxrss, "tree_kb": peak,
                  "code": p.returncode, "stderr": err[-1500:]}))
"""


class Checkout:
    """A checkout whose code the commands run (its venv, or this interpreter with PYTHONPATH)."""

    def __init__(self, label: str, path: Path):
        self.label, self.path = label, Path(path).resolve()
        venv = self.path / ".venv" / "bin" / "python"
        self.env = dict(os.environ)
        if venv.exists():
            self.python = str(venv)
        else:
            self.python = sys.executable
            self.env["PYTHONPATH"] = str(self.path) + os.pathsep + self.env.get("PYTHONPATH", "")

    def measure(self, args: list, cwd) -> dict:
        """Wall time [s], peak RSS [kB] and exit code of ``python -m orchestrator ARGS``
        (``args[0] == "-c"``: ``python -c ...``)."""
        cmd = [self.python, *(args if args[0] == "-c" else ["-m", "orchestrator", *args])]
        out = subprocess.run(
            [sys.executable, "-c", WRAPPER, *cmd], capture_output=True, text=True, env=self.env, cwd=cwd, check=False
        )
        try:
            got = json.loads(out.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            raise SystemExit(f"the timing wrapper failed: {out.stderr.strip()[-1500:]}") from None
        if got["code"] != 0:
            raise SystemExit(f"{self.label}: {' '.join(cmd)} failed ({got['code']}): {got['stderr'].strip()}")
        return got


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + f" ({os.cpu_count()} CPUs)"


def _toml_list(values) -> str:
    return "[" + ", ".join(repr(v) for v in values) + "]"


def write_study(path: Path, seeds, speeds, duration: float, ensemble=None) -> int:
    """A sweep of ``duration`` s class C rides over road seeds and speeds (or,
    with ``ensemble``, its members on one ride); returns the number of cases."""
    text = (
        "[study]\n"
        f'title = "bench_job: {duration:g} s class C rides"\n'
        'base = "class_c_72kmh"\n'
        "[study.set]\n"
        f'"experiment.stop" = {float(duration)!r}\n'
        f'"iso2631.discard_initial" = {min(2.0, duration / 2)!r}\n'
    )
    if ensemble is None:
        text += f'[study.grid]\n"road.seed" = {_toml_list(seeds)}\n"road.speed_kmh" = {_toml_list(speeds)}\n'
        cases = len(seeds) * len(speeds)
    else:
        text += f"[study.ensemble]\nmanifest = {json.dumps(str(ensemble))}\n"
        manifest = Path(ensemble) / "manifest.json" if Path(ensemble).is_dir() else Path(ensemble)
        cases = len(json.loads(manifest.read_text())["members"])
    path.write_text(text)
    return cases


def make_ensemble(checkout: Checkout, folder: Path, members: int) -> Path:
    """``fit --ensemble N`` with a short firefly run (not timed): an ensemble manifest."""
    args = ["fit", "--swarm", "8", "--iterations", "2", "--ensemble", str(members), "--ensemble-dir", str(folder)]
    r = subprocess.run(
        [checkout.python, "-m", "orchestrator", *args],
        capture_output=True,
        text=True,
        env=checkout.env,
        cwd=folder.parent,
        check=False,
    )
    if r.returncode != 0:
        raise SystemExit(f"fit --ensemble {members} failed ({r.returncode}): {r.stderr.strip()[-1500:]}")
    return folder / "manifest.json"


def _row(label: str, new: dict, base, key: str, unit: str, scale: float, fmt: str) -> None:
    """One indented line: ``new[key] / scale`` in ``unit``, and beside it the baseline's and the ratio."""
    line = f"  {label:46s} {format(new[key] / scale, fmt)} {unit}"
    if base:
        line += f" {format(base[key] / scale, fmt)} {unit} {new[key] / base[key]:8.2f}x"
    print(line)


def _figure(best: dict, kind) -> str:
    """A sweep's cases per minute (``kind``: its cases), else the wall time."""
    return f"{kind / best['wall_s'] * 60:7.0f}/min" if isinstance(kind, int) else f"{best['wall_s']:8.2f} s"


def _members(manifest: Path) -> int:
    doc = json.loads(manifest.read_text())
    return len(doc.get("members") or [])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout to measure beside this one")
    ap.add_argument("--rounds", type=int, default=None, help="timed rounds, least taken (default 3; --quick 2)")
    ap.add_argument("--quick", action="store_true", help="2 rounds, fewer sweep cases, a 20-member ensemble")
    ap.add_argument(
        "--ensemble", type=Path, default=None, help="an ensemble manifest or its folder (default: one fitted here)"
    )
    ap.add_argument("--workers", type=int, default=2, help="sweep workers (default 2)")
    ap.add_argument(
        "--only", default=None, metavar="WORD", help="only the commands whose label starts with WORD (run, sweep)"
    )
    args = ap.parse_args(argv)
    rounds = args.rounds or (2 if args.quick else 3)
    checkouts = [Checkout("new", ROOT)] + ([Checkout("baseline", args.baseline)] if args.baseline else [])
    seeds_sa = list(range(1, 5 if args.quick else 21))  # x 3 speeds: 12 or 60 cases
    seeds_py = list(range(1, 3 if args.quick else 4))  # x 3 speeds: 6 or 9 cases
    speeds = [54.0, 72.0, 90.0]
    members = 20 if args.quick else 50
    print(f"bench_job: {rounds} timed rounds after one warm-up, interleaved; {_load()}")
    for c in checkouts:
        print(f"  {c.label}: {c.path} ({c.python}{', PYTHONPATH' if 'PYTHONPATH' in c.env else ''})")
    results: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_job_") as tmp:
        tmp = Path(tmp)
        manifest = args.ensemble
        sweeps = not args.only or "sweep".startswith(args.only) or args.only.startswith("sweep")
        if manifest is None and sweeps:
            t0 = time.perf_counter()
            manifest = make_ensemble(checkouts[0], tmp / "ensemble", members)
            print(
                f"  ensemble: {_members(manifest)} members written by a short 'fit --ensemble' in "
                f"{time.perf_counter() - t0:.1f} s (not timed)"
            )
        n_sa = write_study(tmp / "sweep_sa.toml", seeds_sa, speeds, 10.0)
        n_py = write_study(tmp / "sweep_py.toml", seeds_py, speeds, 10.0)
        n_ens = write_study(tmp / "sweep_ens.toml", None, None, 10.0, ensemble=manifest) if manifest else members
        w = ["--workers", str(args.workers), "--quiet", "--no-plots"]
        jobs = {
            "python -c pass": (["-c", "pass"], None),
            "run --standalone (60 s class C)": (["run", "--standalone", "class_c_72kmh", "--quiet"], "run"),
            "run, pythonfmu (60 s class C)": (["run", "class_c_72kmh", "--quiet"], "run"),
            f"sweep --standalone, {n_sa} x 10 s": (["sweep", str(tmp / "sweep_sa.toml"), "--standalone", *w], n_sa),
            f"sweep, pythonfmu, {n_py} x 10 s": (["sweep", str(tmp / "sweep_py.toml"), *w], n_py),
            f"sweep --standalone, {n_ens}-member ensemble x 10 s": (
                ["sweep", str(tmp / "sweep_ens.toml"), "--standalone", *w],
                n_ens,
            ),
        }
        if args.only:  # the interpreter start stays: the targets need it
            jobs = {k: v for k, v in jobs.items() if k.startswith(args.only) or k == "python -c pass"}
        for r in range(rounds + 1):  # round 0: the warm-up, not counted
            for name, (cmd, kind) in jobs.items():
                for c in checkouts:
                    out = tmp / "out" / f"{c.label}{r}{abs(hash(name))}"
                    full = cmd if kind is None else [*cmd, "--out", str(out)]
                    got = c.measure(full, cwd=tmp)
                    if kind == "run":
                        got["sim_s"] = json.loads((out / "summary.json").read_text())["wall_time_s"]
                    elif isinstance(kind, int):  # the workers' CPU, which RUSAGE_CHILDREN leaves out
                        got["case_cpu_s"] = sum(
                            json.loads(f.read_text()).get("cpu_time_s") or 0.0 for f in (out / "cases").glob("*.json")
                        )
                    if r:
                        results.setdefault((name, c.label), []).append(got)
            print(f"  round {r}{' (warm-up)' if r == 0 else ''} done; {_load()}")
    best = {
        k: {
            "wall_s": min(g["wall_s"] for g in v),
            "cpu_s": min(g["cpu_s"] for g in v),
            "maxrss_kb": max(g["maxrss_kb"] for g in v),
            "tree_kb": max(g["tree_kb"] for g in v),
            "sim_s": min((g["sim_s"] for g in v if "sim_s" in g), default=None),
            "case_cpu_s": min((g["case_cpu_s"] for g in v if "case_cpu_s" in g), default=None),
        }
        for k, v in results.items()
    }
    print(f"\nleast of {rounds} rounds (peak RSS: the largest of the rounds); {_load()}")
    head = f"{'':48s} {'new':>10s}" + (f" {'baseline':>10s} {'new/base':>9s}" if args.baseline else "")
    print(head)
    for name, (_cmd, kind) in jobs.items():
        n = best[(name, "new")]
        b = best.get((name, "baseline"))
        ratio = None
        if b:  # of the figure printed: a sweep's rate, else a time
            ratio = b["wall_s"] / n["wall_s"] if isinstance(kind, int) else n["wall_s"] / b["wall_s"]
        line = f"{name:48s} {_figure(n, kind):>10s}" + (f" {_figure(b, kind):>10s} {ratio:8.2f}x" if b else "")
        print(line)
        if kind == "run":
            _row("of which simulation (summary wall_time_s)", n, b, "sim_s", "s", 1.0, "8.2f")
        _row("CPU time (user + system, all processes)", n, b, "cpu_s", "s", 1.0, "8.2f")
        if isinstance(kind, int):
            _row("CPU time of the cases (records' cpu_time_s)", n, b, "case_cpu_s", "s", 1.0, "8.2f")
            _row("  per case", n, b, "case_cpu_s", "ms", kind / 1000.0, "8.1f")
        _row("peak RSS", n, b, "maxrss_kb", "MB", 1024.0, "7.0f")
        _row("peak RSS of the process tree (sum, sampled)", n, b, "tree_kb", "MB", 1024.0, "7.0f")
    print("\ntargets (new):")
    if ("run --standalone (60 s class C)", "new") in best:
        _run_targets(best)
    for name, target in ((f"sweep --standalone, {n_sa} x 10 s", 1000), (f"sweep, pythonfmu, {n_py} x 10 s", 100)):
        if (name, "new") in best:
            rate = jobs[name][1] / best[(name, "new")]["wall_s"] * 60
            print(f"  {name}: {rate:.0f} cases/min >= {target}: {'met' if rate >= target else 'NOT met'}")
    return 0


def _run_targets(best: dict) -> None:
    """The issue's targets for the two runs, from the least figures ``best``."""
    start = best[("python -c pass", "new")]["wall_s"]
    sa = best[("run --standalone (60 s class C)", "new")]
    py = best.get(("run, pythonfmu (60 s class C)", "new"))
    print(f"  run --standalone {sa['wall_s']:.2f} s <= 1.5 s: {'met' if sa['wall_s'] <= 1.5 else 'NOT met'}")
    lim = 1.5 * (sa["sim_s"] + start)
    print(
        f"  run --standalone {sa['wall_s']:.2f} s <= 1.5 x (simulation {sa['sim_s']:.2f} s + interpreter start "
        f"{start:.2f} s) = {lim:.2f} s: {'met' if sa['wall_s'] <= lim else 'NOT met'}"
    )
    if py is None:
        return
    lim = py["sim_s"] + 1.0
    print(
        f"  run (pythonfmu) {py['wall_s']:.2f} s <= simulation {py['sim_s']:.2f} s + 1 s = {lim:.2f} s: "
        f"{'met' if py['wall_s'] <= lim else 'NOT met'}"
    )


if __name__ == "__main__":
    sys.exit(main())
