"""60 s of the class C road ride (three FMUs, 1 ms communication step):
wall time of the orchestrator, with ratios measured in the same run against
(a) the monolithic reference (the same coupled system stepped exactly in
numpy) and (b) OSP libcosim running the same FMUs, exported as SSP, with the
same step. Also the coupling error against the reference.

    python benchmarks/bench_cosim.py [--stop 60]

Targets (issue 5): >= 3x faster than libcosim, within 20x of the reference.
"""

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps import scenario as scn
from orchestrator.apps.libcosim import available, run_ssp
from orchestrator.apps.reference import compare, simulate_reference, weighted_rms
from orchestrator.apps.run import resolve_fmus, simulate
from orchestrator.apps.ssp import export_ssp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=60.0)
    args = ap.parse_args()
    sc = scn.load(ROOT / "scenarios" / "class_c_72kmh.toml")
    sc.stop = args.stop
    paths = resolve_fmus(sc)
    simulate(sc, paths, echo=False, step=sc.step)  # warm-up (extraction, imports)
    res = simulate(sc, paths, echo=False)
    t_ref, ref, wall_ref = simulate_reference(sc, paths)
    c = compare(sc, res, t_ref, ref)
    print(
        f"orchestrator (FMPy, 3 FMUs, {sc.step * 1e3:g} ms, {sc.stop:g} s): {res.wall_time:.2f} s wall "
        f"({res.wall_time / res.steps * 1e6:.0f} us per communication step)"
    )
    print(
        f"monolithic reference (numpy, exact stepping):       {wall_ref:.2f} s wall; "
        f"orchestrator / reference = {res.wall_time / wall_ref:.1f}x (target <= 20x)"
    )
    if available():
        with tempfile.TemporaryDirectory() as d:
            ssp = export_ssp(sc, paths, Path(d) / "ride.ssp")
            t_lc, lc, wall_lc = run_ssp(ssp, sc.stop, sc.step, ["occupant.head_az"])
        print(
            f"libcosim (same FMUs via SSP, same step):            {wall_lc:.2f} s wall; "
            f"libcosim / orchestrator = {wall_lc / res.wall_time:.2f}x (target >= 3x)"
        )
        a_lc = weighted_rms(t_lc, lc["occupant.head_az"], sc.iso2631["discard_initial"])
        a_o = weighted_rms(res.time, res.columns["occupant.head_az"], sc.iso2631["discard_initial"])
        print(f"head a_w: libcosim {a_lc:.4f}, orchestrator {a_o:.4f} m/s2 ({100 * (a_lc - a_o) / a_o:+.3f} %)")
    else:
        print("libcosim: libcosimpy is not installed; no comparison")
    print("coupling error of Wk-weighted r.m.s. against the reference:")
    for seg, v in c.items():
        print(f"  {seg:8s} {v['cosim_aw']:.5f} vs {v['reference_aw']:.5f} m/s2: {100 * v['relative_error']:+.4f} %")


if __name__ == "__main__":
    main()
