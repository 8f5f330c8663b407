"""Coupling error per occupant of a scenario with several occupants against
the extended monolithic reference (every occupant on its seat point in one
linear system, ``orchestrator.apps.reference.coupling_errors``), at 1 and 5 ms.

    python benchmarks/several_occupants_accuracy.py [SCENARIO] [STOP]

Default: ``driver_and_rear_passenger`` over its 60 s. Prints the relative
error of the Wk-weighted r.m.s. of head, thorax, abdomen and pelvis
vertical acceleration per occupant, the reference's head a_w and the wall
times (figures in docs/orchestrator.md, "Several occupants").
"""

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps import scenario as scn
from orchestrator.apps.reference import coupling_errors
from orchestrator.apps.run import resolve_fmus, simulate


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else "driver_and_rear_passenger"
    sc = scn.load(ROOT / "scenarios" / f"{name}.toml")
    if len(sys.argv) > 2:
        sc.stop = float(sys.argv[2])
    paths = resolve_fmus(sc)
    print(f"{sc.title} (to {sc.stop:g} s): relative error of Wk-weighted r.m.s. vs the extended monolithic reference")
    for h in (0.001, 0.005):
        sc.step = h
        sc.record_every = 1
        t0 = time.perf_counter()
        res = simulate(sc, paths, echo=False)
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        errors = coupling_errors(sc, res, paths)
        wall_ref = time.perf_counter() - t0
        for o, e in errors.items():
            errs = "  ".join(f"{k} {100 * v['relative_error']:+.3f} %" for k, v in e.items())
            print(
                f"h = {h * 1e3:g} ms  {o:16s} (seat point {sc.fmus[o].seat_point})  {errs}  "
                f"(reference head a_w {e['head']['reference_aw']:.4f} m/s2)"
            )
        print(f"h = {h * 1e3:g} ms  co-simulation {wall:.1f} s, reference {wall_ref:.1f} s")


if __name__ == "__main__":
    main()
