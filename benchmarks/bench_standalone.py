"""Standalone C FMUs against the pythonfmu FMUs, side by side in one run:
the 60 s class C ride (three FMUs, 1 ms step) through the orchestrator with
standalone FMUs and with pythonfmu FMUs, in OSP libcosim with standalone
FMUs (SSP), and the monolithic reference (numpy, exact stepping); the
standalone occupant's ``fmi2DoStep`` alone, called from a C loop (the FMU's
own cost) and through ctypes (what the orchestrator pays); and the parity of
the two builds (relative r.m.s. of head, pelvis and seat accelerations).

    python benchmarks/bench_standalone.py [--stop 60] [--steps 200000] [--sweep-only]

With ``--sweep-rides N`` (default 12; 0 skips it) also the sweep
throughput on 2 local workers: N rides of ``--sweep-duration`` s, each on
its own road realisation (seed), with pythonfmu FMUs and with standalone
FMUs, the latter once with an empty export cache (every case exports its
road, its table compiled) and with the exports cached; each the median of
``--sweep-repeats`` interleaved runs, in this process (the fork server
started before any timed sweep) and end to end through ``python -m
orchestrator sweep`` in a new interpreter. ``--sweep-only``: just that.

With ``--baseline PATH`` (a checkout of another commit with its own
``.venv``, e.g. a ``git worktree``) the sweeps are instead measured end to
end through the CLI for this checkout and the baseline side by side:
``--cli-rides`` rides (default 12 and 96; fixed seeds, exports cached by
an untimed first run), pythonfmu and ``--standalone``, the best of
``--rounds`` interleaved rounds and the ratio (targets, issue 26:
``--standalone`` >= 1000 cases/min, pythonfmu >= 100 cases/min on 2
workers).

Targets (issue 18): orchestrator with standalone FMUs within 1.5x of the
monolithic reference; doStep of the standalone occupant under 1 us; sweep
throughput with standalone FMUs at least 4x that with pythonfmu FMUs on 2
workers. Prints figures and ratios; asserts nothing.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps import scenario as scn
from orchestrator.apps import shipped
from orchestrator.apps.libcosim import available, run_ssp
from orchestrator.apps.reference import simulate_reference
from orchestrator.apps.run import resolve_fmus, simulate
from orchestrator.apps.ssp import export_ssp

# the start of a C host timing an FMU's calls (bench_tyre.py's too): the FMI 2.0 functions from the library
# argv[1], a logger and a clock
C_HOST_HEAD = r"""
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
typedef void *C;
typedef struct { void (*logger)(void *, const char *, int, const char *, const char *, ...);
                 void *(*alloc)(size_t, size_t); void (*free)(void *); void *step; void *env; } F;
static void logger(void *e, const char *n, int s, const char *c, const char *m, ...) { fprintf(stderr, "%s\n", m); }
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char **argv) {
    void *so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    C (*inst)(const char *, int, const char *, const char *, const F *, int, int) = dlsym(so, "fmi2Instantiate");
    int (*setup)(C, int, double, double, int, double) = dlsym(so, "fmi2SetupExperiment");
    int (*enter)(C) = dlsym(so, "fmi2EnterInitializationMode"), (*leave)(C) = dlsym(so, "fmi2ExitInitializationMode");
    int (*dostep)(C, double, double, int) = dlsym(so, "fmi2DoStep");
    int (*setreal)(C, const unsigned *, size_t, const double *) = dlsym(so, "fmi2SetReal");
    int (*getreal)(C, const unsigned *, size_t, double *) = dlsym(so, "fmi2GetReal");
    void (*freeinst)(C) = dlsym(so, "fmi2FreeInstance");
    F f = {logger, calloc, free, 0, 0};
"""

# a C host that times fmi2DoStep of one FMU: argv = library, GUID, resource URI, steps
C_HOST = (
    C_HOST_HEAD
    + r"""
    long n = atol(argv[4]), k;
    unsigned in[6] = {0, 1, 2, 3, 4, 5}, out[72];
    double u[6], y[72], h = 1e-3, t0, t1, t2, sink = 0;
    C c = inst("bench", 1, argv[2], argv[3], &f, 0, 0);
    for (k = 0; k < 72; k++) out[k] = 12 + k;
    setup(c, 0, 0, 0, 0, 0); enter(c); leave(c);
    t0 = now();
    for (k = 0; k < n; k++) {
        double t = k * h, w = 2 * M_PI * 4.0;
        u[0] = u[2] = u[4] = 0; u[1] = 1e-3 * sin(w * t); u[3] = 1e-3 * w * cos(w * t); u[5] = -w * w * u[1];
        setreal(c, in, 6, u);
        if (dostep(c, t, h, 1) != 0) return 1;
    }
    t1 = now();
    for (k = 0; k < n; k++) {
        double t = (n + k) * h;
        setreal(c, in, 6, u);
        dostep(c, t, h, 1);
        getreal(c, out, 72, y);
        sink += y[0];
    }
    t2 = now();
    printf("%.6g %.6g %g\n", (t1 - t0) / n, (t2 - t1) / n, sink);
    return 0;
}
"""
)


def c_dostep(path: Path, steps: int):
    """``(setReal + doStep, setReal + doStep + getReal of 72 outputs)`` per
    call [s] from the C host, or ``None`` without a C compiler."""
    from orchestrator.fmubuild.native_loader import find_compiler

    cc = find_compiler()
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "host.c").write_text(C_HOST)
        subprocess.run([cc, "-O2", "-o", str(d / "host"), str(d / "host.c"), "-ldl", "-lm"], check=True)
        with zipfile.ZipFile(path) as zf:
            zf.extractall(d / "fmu")
            import xml.etree.ElementTree as ET

            root = ET.fromstring(zf.read("modelDescription.xml"))
        so = next((d / "fmu" / "binaries" / "linux64").glob("*.so"))
        r = subprocess.run(
            [str(d / "host"), str(so), root.get("guid"), (d / "fmu" / "resources").as_uri(), str(steps)],
            capture_output=True,
            text=True,
            check=True,
        )
        a, b, _ = r.stdout.split()
        return float(a), float(b)


def ctypes_dostep(path: Path, steps: int) -> float:
    """``fmi2DoStep`` through FMPy's ctypes function [s per call]."""
    from orchestrator.engine.fmuhost import FmuInstance

    with FmuInstance(path, "bench") as inst:
        inst.initialize()
        fn, comp = inst.slave.fmi2DoStep, inst.slave.component
        best = float("inf")
        for rep in range(5):
            t0 = time.perf_counter()
            for k in range(steps // 5):
                fn(comp, (rep * steps + k) * 1e-3, 1e-3, 1)
            best = min(best, (time.perf_counter() - t0) / (steps // 5))
        return best


def _sweep_study(rides: int, duration: float, first_seed: int) -> dict:
    return {
        "study": {
            "title": f"bench: {rides} rides of {duration:g} s",
            "base": "class_c_72kmh",
            "set": {"experiment.stop": float(duration), "iso2631.discard_initial": min(2.0, duration / 2)},
            "grid": {"road.seed": list(range(first_seed, first_seed + rides))},
        }
    }


def sweep_rates(rides: int, duration: float, workers: int = 2, repeats: int = 3) -> dict:
    """Cases per minute of the same study (one road seed per ride) on
    ``workers`` local workers, per variant the median of ``repeats`` runs,
    the variants interleaved: pythonfmu FMUs, standalone FMUs with a cold
    export cache (first run only: new seeds) and with a warm one, each run
    in this process (the fork server started before any of them, so no
    variant pays for it) and end to end as ``python -m orchestrator sweep``
    in a new interpreter (its start, the fork server's and the study's setup
    included). ``{label: (median cases/min, [each run], ok, failed)}``."""
    from orchestrator.apps import study as S
    from orchestrator.apps.executors import LocalExecutor, run_study

    base = 100000 + int(time.time()) % 100000  # seeds no earlier run exported: a cold cache
    warm = S.parse(_sweep_study(2, 0.5, base + rides + 1))
    runs: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_sa_sweep_") as tmp:
        tmp = Path(tmp)
        # warm-up, not timed: the fork server, the pythonfmu builds, the native loop's library
        for flag in (False, True):
            run_study(warm, tmp / f"warm{flag}", LocalExecutor(workers), progress=False, plots=False, standalone=flag)
        study_file = tmp / "study.toml"
        study_file.write_text(_study_toml(rides, duration, base))
        st = S.parse(_sweep_study(rides, duration, base))
        variants = [("pythonfmu", False), ("standalone, cold cache", True), ("standalone, warm cache", True)]
        for rep in range(repeats):
            for label, flag in variants:
                if label.endswith("cold cache") and rep:
                    continue
                t0 = time.perf_counter()
                s = run_study(
                    st, tmp / f"{rep}{label[:14]}", LocalExecutor(workers), progress=False, plots=False, standalone=flag
                )
                wall = time.perf_counter() - t0
                runs.setdefault(label, []).append((s["ok"] / wall * 60, s["ok"], s["failed"]))
            for label, flag in (("pythonfmu, CLI", False), ("standalone, warm cache, CLI", True)):
                cmd = [sys.executable, "-m", "orchestrator", "sweep", str(study_file), "--workers", str(workers)]
                cmd += ["--out", str(tmp / f"cli{rep}{flag}"), "--quiet", "--no-plots"] + (
                    ["--standalone"] if flag else []
                )
                t0 = time.perf_counter()
                r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, check=False)
                wall = time.perf_counter() - t0
                ok = rides if r.returncode == 0 else 0
                runs.setdefault(label, []).append((ok / wall * 60, ok, rides - ok))
    return {
        label: (float(np.median([r[0] for r in rs])), [r[0] for r in rs], rs[-1][1], rs[-1][2])
        for label, rs in runs.items()
    }


def _study_toml(rides: int, duration: float, first_seed: int) -> str:
    doc = _sweep_study(rides, duration, first_seed)["study"]
    return (
        "[study]\n"
        f'title = "{doc["title"]}"\nbase = "{doc["base"]}"\n[study.set]\n'
        + "".join(f'"{k}" = {v!r}\n' for k, v in doc["set"].items())
        + f'[study.grid]\n"road.seed" = {doc["grid"]["road.seed"]!r}\n'
    )


def _cli_sweep(checkout: Path, study: Path, out: Path, workers: int, standalone: bool) -> tuple:
    """``(wall time [s], cases ok, CPU time [s])`` of ``python -m
    orchestrator sweep`` run by the interpreter of ``checkout`` (its
    ``.venv``, or this one for this checkout) in a new process: its start,
    the fork server's, the study's setup and the table included. The CPU
    time is the command's own (``RUSAGE_CHILDREN``: the driver; the fork
    server's case processes are not its children) plus each case's in its
    worker (the records' ``cpu_time_s``): on a shared machine it stays put
    where the wall time grows with the load."""
    import resource

    python = sys.executable if checkout == ROOT else str(checkout / ".venv" / "bin" / "python")
    cmd = [python, "-m", "orchestrator", "sweep", str(study), "--workers", str(workers), "--out", str(out)]
    cmd += ["--quiet", "--no-plots"] + (["--standalone"] if standalone else [])
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=checkout, check=False)
    wall = time.perf_counter() - t0
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    ok = 0
    summary = out / "sweep_summary.json"
    if summary.is_file():
        import json

        ok = json.loads(summary.read_text()).get("ok_this_run", 0)
        cpu += sum(json.loads(p.read_text()).get("cpu_time_s", 0.0) for p in (out / "cases").glob("*.json"))
    if r.returncode != 0:
        print(f"    ({checkout}: exit {r.returncode}: {r.stderr.strip()[-300:]})")
    return wall, ok, cpu


def cli_rates(
    rides_list, duration: float, baseline: Path, workers: int = 2, rounds: int = 3, variants=("pythonfmu", "standalone")
) -> None:
    """Cases per minute end to end through ``python -m orchestrator sweep``
    on ``workers`` local workers, this checkout against ``baseline`` (a
    checkout with its own ``.venv``) in the same run: per number of rides
    (one road seed each, fixed seeds so that the exports are cached) and per
    variant (pythonfmu FMUs, ``--standalone``), one untimed run of each
    checkout first (exports, the FMU builds, the file cache), then
    ``rounds`` interleaved rounds; the best of each (least wall time: the
    machine is shared) and the ratio, with the load average of each round."""
    checkouts = (("this checkout", ROOT), ("baseline", baseline))
    with tempfile.TemporaryDirectory(prefix="bench_sa_cli_") as tmp:
        tmp = Path(tmp)
        for rides in rides_list:
            study = tmp / f"study{rides}.toml"
            study.write_text(_study_toml(rides, duration, 1))
            print(f"sweep end to end through the CLI, {rides} rides of {duration:g} s, {workers} local workers:")
            for label, flag in (("pythonfmu", False), ("standalone", True)):
                if label not in variants:
                    continue
                for _who, checkout in checkouts:  # warm-up, not timed
                    _cli_sweep(checkout, study, tmp / f"warm{rides}{flag}{checkout.name}", workers, flag)
                best, cpu_best = {}, {}
                for rnd in range(rounds):
                    load = os.getloadavg()[0]
                    got = []
                    for who, checkout in checkouts if rnd % 2 == 0 else checkouts[::-1]:
                        out = tmp / f"r{rides}{flag}{rnd}{checkout.name}"
                        wall, ok, cpu = _cli_sweep(checkout, study, out, workers, flag)
                        rate = ok / wall * 60 if ok == rides else 0.0
                        best[who] = max(best.get(who, 0.0), rate)
                        cpu_best[who] = min(cpu_best.get(who, math.inf), cpu / rides)
                        got.append(f"{who} {rate:.0f} ({wall:.2f} s, CPU {cpu / rides:.3f} s/case)")
                    print(f"  {label:10s} round {rnd + 1}: {'; '.join(got)} cases/min; load average {load:.2f}")
                ratio = best["this checkout"] / best["baseline"] if best.get("baseline") else float("nan")
                print(
                    f"  {label:10s} best of {rounds}: this checkout {best['this checkout']:.0f}, baseline "
                    f"{best['baseline']:.0f} cases/min: {ratio:.2f}x; CPU per case (the driver's and the cases' "
                    f"CPU time / cases) {cpu_best['this checkout']:.3f} s and {cpu_best['baseline']:.3f} s: "
                    f"{cpu_best['baseline'] / cpu_best['this checkout']:.2f}x less; {workers} cores of it: "
                    f"{workers * 60 / cpu_best['this checkout']:.0f} and {workers * 60 / cpu_best['baseline']:.0f} "
                    "cases/min (an estimate for an otherwise idle machine, not a measurement)"
                )


def rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a**2)))


def rides_and_steps(args):
    """The ride side by side, parity and the occupant's doStep."""
    sc = scn.load(shipped.scenario("class_c_72kmh"))
    sc.stop = args.stop
    py_paths = resolve_fmus(sc)
    sa_paths = resolve_fmus(sc, standalone=True)
    warm = copy.copy(sc)
    warm.stop = 0.5
    for paths in (py_paths, sa_paths):  # warm-up (extraction, imports, step matrices)
        simulate(warm, paths, echo=False)
    sa = simulate(sc, sa_paths, echo=False)
    py = simulate(sc, py_paths, echo=False)
    _t_ref, _ref, wall_ref = simulate_reference(sc, py_paths)
    n = sa.steps
    print(f"60 s class C ride scaled to --stop {sc.stop:g} s, {sc.step * 1e3:g} ms, {n} communication steps:")
    print(f"  orchestrator, standalone FMUs: {sa.wall_time:6.2f} s ({sa.wall_time / n * 1e6:5.1f} us/step)")
    print(f"  orchestrator, pythonfmu FMUs:  {py.wall_time:6.2f} s ({py.wall_time / n * 1e6:5.1f} us/step)")
    if available():
        with tempfile.TemporaryDirectory() as d:
            ssp = export_ssp(sc, sa_paths, Path(d) / "ride.ssp")
            _t, _lc, wall_lc = run_ssp(ssp, sc.stop, sc.step, ["occupant.head_az"])
        print(f"  libcosim, standalone FMUs:     {wall_lc:6.2f} s ({wall_lc / n * 1e6:5.1f} us/step)")
    else:
        wall_lc = None
        print("  libcosim: libcosimpy is not installed")
    print(f"  monolithic reference (numpy):  {wall_ref:6.2f} s ({wall_ref / n * 1e6:5.1f} us/step)")
    print(
        f"  ratios: standalone / reference = {sa.wall_time / wall_ref:.2f}x (target <= 1.5x); "
        f"pythonfmu / standalone = {py.wall_time / sa.wall_time:.2f}x"
        + (f"; libcosim standalone / reference = {wall_lc / wall_ref:.2f}x" if wall_lc else "")
    )
    print("parity, standalone against pythonfmu (relative r.m.s. of the difference):")
    for col in ("occupant.head_az", "occupant.pelvis_az", "vehicle.seat_az"):
        print(f"  {col:20s} {rel_rms(py[col], sa[col]):.3g}")
    occ = sa_paths["occupant"]
    got = c_dostep(occ, args.steps)
    if got:
        print(
            f"standalone occupant from a C loop: setReal(6) + doStep {got[0] * 1e9:.0f} ns; "
            f"+ getReal(72) {got[1] * 1e9:.0f} ns (target doStep < 1 us)"
        )
    else:
        print("standalone occupant from a C loop: no C compiler")
    print(f"standalone occupant doStep through ctypes (FMPy): {ctypes_dostep(occ, args.steps // 4) * 1e9:.0f} ns")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=60.0)
    ap.add_argument("--steps", type=int, default=200000, help="doStep calls for the occupant timing")
    ap.add_argument("--sweep-rides", type=int, default=12, help="rides of the sweep throughput (0: skip it)")
    ap.add_argument("--sweep-duration", type=float, default=10.0, help="simulated seconds per ride of the sweep")
    ap.add_argument("--sweep-repeats", type=int, default=3, help="interleaved repeats of each sweep variant")
    ap.add_argument("--sweep-only", action="store_true", help="only the sweep throughput")
    ap.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="a checkout with its own .venv: the sweeps end to end through the CLI against it, instead of the above",
    )
    ap.add_argument("--cli-rides", type=int, nargs="+", default=[12, 96], help="rides of the --baseline sweeps")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the --baseline sweeps")
    ap.add_argument(
        "--cli-variants", nargs="+", default=["pythonfmu", "standalone"], choices=["pythonfmu", "standalone"]
    )
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} CPUs)")
    if not args.sweep_only:
        rides_and_steps(args)
    if args.baseline is not None:
        cli_rates(
            args.cli_rides, args.sweep_duration, args.baseline.resolve(), rounds=args.rounds, variants=args.cli_variants
        )
    elif args.sweep_rides > 0:
        rates = sweep_rates(args.sweep_rides, args.sweep_duration, repeats=args.sweep_repeats)
        print(
            f"sweep, {args.sweep_rides} rides of {args.sweep_duration:g} s (one road seed each), 2 local workers, "
            f"median of {args.sweep_repeats} interleaved runs (cases/min):"
        )
        for label, (rate, each, ok, failed) in rates.items():
            ref = rates["pythonfmu, CLI" if label.endswith("CLI") else "pythonfmu"][0]
            print(
                f"  {label:28s} {rate:6.1f} ({', '.join(f'{x:.0f}' for x in each)}; {ok} ok, {failed} failed); "
                f"{rate / ref:.2f}x pythonfmu"
            )
        print("  (target: standalone >= 4x pythonfmu)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
