"""Cost of the unilateral tyre: the full car's stepper (the vehicle FMUs'
engine, without FMI) on ISO 8608 roads, the linear tyre against the
unilateral one, interleaved rounds, least wall time of each.

    .venv/bin/python benchmarks/bench_tyre.py [--seconds S] [--repeats R]

Per road (class and speed, seed 1, the 77.3 kg passenger's weight on the
seat point, h = 1 ms, S simulated seconds): microseconds per step of each
stepper (one ``step`` and one ``outputs`` call), their ratio, the
lift-offs and touch-downs and each wheel's time in the air.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated time per road [s]")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    car = FullCar()
    ss = car.state_space()
    rows = list(range(len(ss.output_names)))
    contacts = car.tyre_contacts(car.static_wheel_loads(77.3))
    h = 1e-3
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
