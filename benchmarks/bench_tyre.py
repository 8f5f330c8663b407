"""Cost of the unilateral tyre: the full car's stepper (the vehicle FMUs'
engine, without FMI) on ISO 8608 roads, the linear tyre against the
unilateral one, interleaved rounds, least wall time of each; and the same
for the standalone C export of the full car (``--standalone``, or
``--standalone-only``), its ``fmi2DoStep`` called from a C loop.

    .venv/bin/python benchmarks/bench_tyre.py [--seconds S] [--repeats R] [--standalone | --standalone-only]

Per road (class and speed, seed 1, the 77.3 kg passenger's weight on the
seat point, h = 1 ms, S simulated seconds): microseconds per step of each
stepper (one ``step`` and one ``outputs`` call), their ratio, the
lift-offs and touch-downs and each wheel's time in the air. Standalone:
nanoseconds per step of the ``tyre = "linear"`` and the default
(unilateral) export (``fmi2SetReal`` of the 8 road inputs, ``fmi2DoStep``,
``fmi2GetReal`` of every output), their ratio and each wheel's time in the
air the C FMU reports.
"""

from __future__ import annotations

import argparse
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

from bench_standalone import C_HOST_HEAD

from ridecomfort_core.road import iso8608_road
from ridecomfort_core.stepping import ExactLinearStepper, InputExtension
from ridecomfort_core.tyre import UnilateralTyreStepper
from ridecomfort_core.vehicle import FullCar

ROADS = (("C", 72.0), ("D", 72.0), ("E", 100.0))


def extension():
    """The full-car FMU's hermite3 road extension, seat forces held."""
    return InputExtension(
        10,
        [(i, 4 + i) for i in range(4)],
        [(i, 0) for i in range(4)] + [(i, 1) for i in range(4)] + [("held", 8), ("held", 9)],
        True,
    )


def once(make, Z, V, h):
    st = make()
    u = np.zeros(10)
    t0 = time.perf_counter()
    for k in range(len(Z)):
        u[:4], u[4:8] = Z[k], V[k]
        st.step(k * h, h, u)
        st.outputs(u)
    return time.perf_counter() - t0, st


# a C host that times one vehicle FMU on recorded road inputs: argv = library, GUID, resource URI, input file
# (steps x 8 doubles: zr, vr per wheel), steps, repeats, then the value references of the 8 inputs, of the
# outputs and of the 4 airborne_time_<w>; prints the least seconds per step and the final times in the air
C_HOST = (
    C_HOST_HEAD
    + r"""
    long n = atol(argv[5]), reps = atol(argv[6]), k, r, i, nout = argc - 7 - 8 - 4;
    unsigned in[8], *out = malloc(sizeof(unsigned) * nout), air[4];
    double *u = malloc(sizeof(double) * 8 * n), *y = malloc(sizeof(double) * nout), h = 1e-3, best = 1e30, a[4];
    FILE *fh = fopen(argv[4], "rb");
    if (fread(u, sizeof(double), 8 * n, fh) != (size_t)(8 * n)) return 2;
    fclose(fh);
    for (i = 0; i < 8; i++) in[i] = (unsigned)atol(argv[7 + i]);
    for (i = 0; i < nout; i++) out[i] = (unsigned)atol(argv[15 + i]);
    for (i = 0; i < 4; i++) air[i] = (unsigned)atol(argv[15 + nout + i]);
    for (r = 0; r < reps; r++) {
        C c = inst("bench", 1, argv[2], argv[3], &f, 0, 0);
        double t0, t1;
        setup(c, 0, 0, 0, 0, 0); enter(c); leave(c);
        t0 = now();
        for (k = 0; k < n; k++) {
            setreal(c, in, 8, u + 8 * k);
            if (dostep(c, k * h, h, 1) != 0) return 1;
            getreal(c, out, nout, y);
        }
        t1 = now();
        if ((t1 - t0) / n < best) best = (t1 - t0) / n;
        getreal(c, air, 4, a);
        freeinst(c);
    }
    printf("%.6g %.17g %.17g %.17g %.17g\n", best, a[0], a[1], a[2], a[3]);
    return 0;
}
"""
)


def standalone_rounds(a, car, h) -> None:
    """The standalone full car, linear and unilateral exports, from the C host (see the module docstring)."""
    from orchestrator.engine.fmuhost import read_variables
    from orchestrator.fmubuild import standalone
    from orchestrator.fmubuild.native_loader import find_compiler

    cc = find_compiler()
    if cc is None:
        print("standalone: no C compiler")
        return
    fmus = {t: standalone.fmu_path("full_car", {"seat_static_mass": 77.3, "tyre": t}) for t in ("linear", "unilateral")}
    with tempfile.TemporaryDirectory(prefix="bench_tyre_") as d:
        d = Path(d)
        (d / "host.c").write_text(C_HOST)
        subprocess.run([cc, "-O2", "-o", str(d / "host"), str(d / "host.c"), "-ldl"], check=True)
        hosts = {}
        for t, path in fmus.items():
            with zipfile.ZipFile(path) as zf:
                zf.extractall(d / t)
            md, variables = read_variables(path)
            so = next((d / t / "binaries" / "linux64").glob("*.so"))
            guid = md.guid
            ins = [variables[f"{q}_{w}"].vr for q in ("zr", "vr") for w in ("fl", "fr", "rl", "rr")]
            outs = [v.vr for v in variables.values() if v.causality == "output" and v.type == "Real"]
            air = [variables[f"airborne_time_{w}"].vr for w in ("fl", "fr", "rl", "rr")]
            hosts[t] = [str(so), guid, (d / t / "resources").as_uri(), *map(str, (*ins, *outs, *air))]
        print(
            f"standalone full car (C loop: setReal 8, doStep, getReal of every output), {a.seconds:g} s at h = 1 ms, "
            f"least of {a.repeats} rounds"
        )
        print(
            f"{'road':>14} {'linear ns/step':>15} {'unilateral ns/step':>19} {'ratio':>6}  time in the air fl fr rl rr [s]"
        )
        for cls, kmh in ROADS:
            road = iso8608_road(cls, speed=kmh / 3.6, wheelbase=car.params.wheelbase, seed=1, fade_in=10.0)
            Z, V = road.evaluate(h * np.arange(int(round(a.seconds / h))))
            data = d / f"road_{cls}.bin"
            np.ascontiguousarray(np.hstack([Z, V]), dtype="<f8").tofile(data)
            got = {}
            for t, args in hosts.items():
                cmd = [str(d / "host"), *args[:3], str(data), str(len(Z)), str(a.repeats), *args[3:]]
                out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.split()
                got[t] = (float(out[0]), [float(x) for x in out[1:]])
            lin, uni = 1e9 * got["linear"][0], 1e9 * got["unilateral"][0]
            air = " ".join(f"{x:.4f}" for x in got["unilateral"][1])
            print(f"{cls + ' ' + format(kmh, 'g') + ' km/h':>14} {lin:15.0f} {uni:19.0f} {uni / lin:6.2f}  {air}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated time per road [s]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--standalone", action="store_true", help="also the standalone C export of the full car")
    ap.add_argument("--standalone-only", action="store_true", help="only the standalone C export")
    a = ap.parse_args(argv)
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} CPUs)")
    car = FullCar()
    h = 1e-3
    if a.standalone_only:
        standalone_rounds(a, car, h)
        return 0
    ss = car.state_space()
    rows = list(range(len(ss.output_names)))
    contacts = car.tyre_contacts(car.static_wheel_loads(77.3))
    print(f"full car, {a.seconds:g} s at h = 1 ms, least of {a.repeats} interleaved rounds")
    print(
        f"{'road':>14} {'linear us/step':>15} {'unilateral us/step':>19} {'ratio':>6} {'events':>7}  time in the air fl fr rl rr [s]"
    )
    for cls, kmh in ROADS:
        road = iso8608_road(cls, speed=kmh / 3.6, wheelbase=car.params.wheelbase, seed=1, fade_in=10.0)
        Z, V = road.evaluate(h * np.arange(int(round(a.seconds / h))))
        best = {"linear": np.inf, "unilateral": np.inf}
        st = None
        for _ in range(a.repeats):
            w, _lin = once(lambda: ExactLinearStepper(ss, extension(), rows), Z, V, h)
            best["linear"] = min(best["linear"], w)
            w, st = once(lambda: UnilateralTyreStepper(ss, extension(), rows, contacts), Z, V, h)
            best["unilateral"] = min(best["unilateral"], w)
        n = len(Z)
        lin, uni = 1e6 * best["linear"] / n, 1e6 * best["unilateral"] / n
        air = " ".join(f"{t:.4f}" for t in st.airborne_time)
        print(
            f"{cls + ' ' + format(kmh, 'g') + ' km/h':>14} {lin:15.1f} {uni:19.1f} {uni / lin:6.2f} {st.events:7d}  {air}"
        )
    if a.standalone:
        standalone_rounds(a, car, h)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
