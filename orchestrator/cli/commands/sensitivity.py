"""``python -m orchestrator sensitivity``: one-at-a-time sensitivity of the
STHT peak to every parameter (the source study's Eq. (11), Fig. 5)."""

from __future__ import annotations

import json

NAME = "sensitivity"
HELP = "one-at-a-time +/-delta sensitivity of the STHT peak to every parameter (Eq. (11))"
DESCRIPTION = (
    "Change each of the 112 parameters (masses; direct and cross-coupled stiffness and damping, left/right "
    "together) by +/-delta with the others held, and rank the relative change of the STHT peak value "
    "(backrest 24 deg, lower limbs included). Compares the ranking with the study's "
    "(m4, m3, kzz4, kzz11, kzz12, czz4)."
)


def add_arguments(p):
    p.add_argument(
        "--params",
        metavar="FILE",
        default=None,
        help="parameter set name or TOML file (default: the shipped default set)",
    )
    p.add_argument("--delta", type=float, default=0.2, help="relative change, 0.2 = +/-20 %% (default 0.2)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument("--plot", metavar="FILE.png", default=None, help="write the Fig. 5 analogue (one panel per group)")


def run(args) -> int:
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_analysis.sensitivity import sensitivity

    params = load_parameters(args.params)
    res = sensitivity(params, delta=args.delta)
    if args.plot:
        from ridecomfort_analysis.figures import plot_sensitivity

        res["plot"] = str(plot_sensitivity(res, args.plot))
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"parameter set: {params.name}; backrest {res['backrest_angle_deg']:g} deg, lower limbs included")
    print(
        f"baseline STHT peak {res['baseline_peak']:.4f} at {res['baseline_peak_hz']:.2f} Hz; "
        f"delta +/-{100 * res['delta']:g} %"
    )
    by = {r["label"]: r for r in res["parameters"]}
    print("rank  parameter    +delta [%]  -delta [%]")

    def pct(x):
        return "      n/a" if x is None else f"{100 * x:+9.2f}"

    for lab in res["ranking"][:15]:
        r = by[lab]
        print(f"{r['rank']:4d}  {lab:<10s} {pct(r['plus'])}   {pct(r['minus'])}")
    c = res["study_comparison"]
    print(
        "study's most influential: "
        + ", ".join(
            f"{lab} (our rank {c['our_ranks_of_study_parameters'][lab]})" for lab in c["study_most_influential"]
        )
    )
    print("our top 6: " + ", ".join(c["our_top"]))
    if "plot" in res:
        print(f"wrote {res['plot']}")
    return 0
