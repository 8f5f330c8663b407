"""Time STHT + apparent mass + every segment's transmissibility at 1000
frequencies (target < 20 ms), against a per-frequency Python loop measured in
the same run as the baseline.

    python benchmarks/bench_response.py
"""

import time

import numpy as np

from ridecomfort_analysis.params import load_parameters
from ridecomfort_core.occupant import OccupantModel


def best_of(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    model = OccupantModel(load_parameters(), backrest_angle=24.0)
    f = np.linspace(0.5, 20.0, 1000)

    def batched():
        r = model.response(f)
        return r["stht"], r["apparent_mass"], r["transmissibility"]

    def looped():
        out = []
        for fi in f:
            w = 2 * np.pi * fi
            Z = model.K - w * w * model.M + 1j * w * model.C
            rhs = -(model.K_qu + 1j * w * model.C_qu) @ model.E[:, 1]
            out.append(np.linalg.solve(Z, rhs))
        return out

    batched()  # warm up
    t_b = best_of(batched, 20)
    t_l = best_of(looped, 3)
    print(f"response at 1000 frequencies (STHT, AM, 16 segments x 2 axes): {t_b * 1e3:.2f} ms (target < 20 ms)")
    print(f"baseline, per-frequency Python loop of the same solve:           {t_l * 1e3:.2f} ms")
    print(f"speed-up over the loop: {t_l / t_b:.1f}x")


if __name__ == "__main__":
    main()
