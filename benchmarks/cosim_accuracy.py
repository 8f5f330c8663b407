"""Coupling error of the co-simulation against the monolithic reference as
the communication step grows (1, 2, 5, 10 ms), for both schemes with the
vehicle holding the seat force over a step, and for Jacobi with the force
extended linearly (``seat_force_extension = "linear"``).

    python benchmarks/cosim_accuracy.py [SCENARIO] [STOP]

Prints the relative error of the Wk-weighted r.m.s. of head, thorax,
abdomen and pelvis vertical acceleration.
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps import scenario as scn
from orchestrator.apps.reference import compare, simulate_reference
from orchestrator.apps.run import resolve_fmus, simulate


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else "harmonic_5hz"
    sc = scn.load(ROOT / "scenarios" / f"{name}.toml")
    if len(sys.argv) > 2:
        sc.stop = float(sys.argv[2])
    paths = resolve_fmus(sc)
    print(f"{sc.title}, {sc.stop:g} s; relative error of Wk-weighted r.m.s. vs the monolithic reference")
    vehicle = sc.role("vehicle")[0]
    for scheme, force in (("gauss-seidel", "hold"), ("jacobi", "hold"), ("jacobi", "linear")):
        sc.fmus[vehicle].parameters["seat_force_extension"] = force
        for h in (0.001, 0.002, 0.005, 0.01):
            res = simulate(sc, paths, echo=False, step=h, scheme=scheme)
            t, ref, _ = simulate_reference(sc, paths, h=h)
            c = compare(sc, res, t, ref)
            errs = "  ".join(f"{k} {100 * v['relative_error']:+.3f} %" for k, v in c.items())
            print(f"{scheme:12s} force {force:6s} h = {h * 1e3:4.0f} ms  {errs}")


if __name__ == "__main__":
    main()
