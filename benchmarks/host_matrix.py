"""The host matrix: each scenario, exported as an SSP archive, run in every
FMI host installable from the package registries, and its head and pelvis
Wk-weighted a_w compared with the orchestrator's run of the same scenario
(its own scheme, and Jacobi, the scheme libcosim, Ecos and the container
apply). See :mod:`orchestrator.apps.hosts`.

    python benchmarks/host_matrix.py [SCENARIO ...] [--stop S] [--hosts fmpy,libcosim,ecos,fmu-container]

Default scenarios: ``class_c_72kmh`` (road, full car, occupant),
``class_c_72kmh_quarter_car`` (the quarter car) and ``harmonic_5hz``: the
four FMUs. Prints one Markdown table row per scenario and host.
"""

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.apps import hosts, shipped
from orchestrator.apps import scenario as scn
from orchestrator.apps.run import resolve_fmus


def _pct(x):
    return f"{100 * x:+.5f} %"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", default=["class_c_72kmh", "class_c_72kmh_quarter_car", "harmonic_5hz"])
    ap.add_argument("--stop", type=float, default=None, help="stop time [s] instead of the scenario's")
    ap.add_argument("--hosts", default=",".join(hosts.HOSTS), help="comma-separated hosts")
    ap.add_argument(
        "--standalone", action="store_true", help="the standalone C FMUs (docs/standalone.md) instead of pythonfmu's"
    )
    args = ap.parse_args(argv)
    chosen = [h.strip() for h in args.hosts.split(",") if h.strip()]
    unknown = sorted(set(chosen) - set(hosts.HOSTS))
    if unknown:
        print(f"error: unknown host(s) {unknown}; known: {', '.join(hosts.HOSTS)}", file=sys.stderr)
        return 2
    print(hosts.environment_note())
    print()
    print(
        "| scenario | host | how it was started | head a_w [m/s2] | pelvis a_w [m/s2] | vs orchestrator "
        "(scenario's scheme) head / pelvis | vs orchestrator Jacobi head / pelvis | road zr_fl max diff [m] | "
        "wall [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.scenarios:
        sc = scn.load(shipped.scenario(name))
        if args.stop is not None:
            sc.stop = args.stop
            sc.iso2631["discard_initial"] = min(sc.iso2631["discard_initial"], sc.stop / 2)
        with tempfile.TemporaryDirectory(prefix="rc_host_matrix_") as tmp:
            rows = hosts.host_matrix(sc, resolve_fmus(sc, standalone=args.standalone), tmp, chosen)
        label = f"{name} ({sc.stop:g} s, {sc.scheme}{', standalone' if args.standalone else ''})"
        for r in rows:
            if "unavailable" in r:
                print(f"| {label} | {r['host']} | not run: {r['unavailable']} | | | | | | |")
                continue
            aw, a, b = r["a_w"], r["vs_scenario"], r["vs_jacobi"]
            road = "" if r.get("road") is None else f"{r['road']:.1e}"
            print(
                f"| {label} | {r['host']} ({r['scheme']}) | `{r['started']}` | {aw['head']:.6f} | {aw['pelvis']:.6f} | "
                f"{_pct(a['head'])} / {_pct(a['pelvis'])} | {_pct(b['head'])} / {_pct(b['pelvis'])} | {road} | "
                f"{r['wall_time']:.1f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
