"""``python -m orchestrator modes``: natural frequencies, damping and mode
shapes of the seated passenger (seat, backrest and floor held fixed)."""

from __future__ import annotations

from orchestrator.apps.common import dumps

NAME = "modes"
HELP = "modes of the seated passenger: undamped and damped frequencies, damping ratios, shapes"


def add_arguments(p):
    p.add_argument("--params", default=None, help="parameter set name or TOML file")
    p.add_argument("--backrest-angle", type=float, default=24.0, help="backrest recline from vertical [deg]")
    p.add_argument("--exclude-lower-limbs", action="store_true", help="drop thighs, legs and feet")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def compute(params, backrest_angle=24.0, lower_limbs=True):
    import numpy as np

    from ridecomfort_core.occupant import OccupantModel

    model = OccupantModel(params, backrest_angle=backrest_angle, lower_limbs=lower_limbs)
    md = model.modes()
    names = md["dof_names"]
    modes = []
    for k in range(len(md["damped_hz"])):
        shape = md["damped_shapes"][:, k]
        i = int(np.argmax(np.abs(shape)))
        shape = shape / shape[i]  # normalise: dominant DOF = 1, phase 0
        dom = sorted(range(len(names)), key=lambda j: -abs(shape[j]))[:3]
        modes.append(
            {
                "natural_hz": md["natural_hz"][k],
                "damped_hz": md["damped_hz"][k],
                "damping_ratio": md["damping_ratio"][k],
                "dominant": [{"dof": names[j], "amplitude": float(abs(shape[j]))} for j in dom],
                "shape": {
                    names[j]: {"magnitude": float(abs(shape[j])), "phase_deg": float(np.degrees(np.angle(shape[j])))}
                    for j in range(len(names))
                },
            }
        )
    undamped = []
    for k, fk in enumerate(md["undamped_hz"]):
        v = md["undamped_shapes"][:, k]
        v = v / v[np.argmax(np.abs(v))]
        undamped.append({"frequency_hz": fk, "shape": dict(zip(names, v))})
    return {
        "model": {
            "dofs": len(names),
            "backrest_angle_deg": backrest_angle,
            "lower_limbs": lower_limbs,
            "parameter_set": params.name,
        },
        "undamped": undamped,
        "damped": modes,
        "overdamped_count": md["overdamped_count"],
    }


def run(args) -> int:
    from ridecomfort_analysis.params import load_parameters

    params = load_parameters(args.params)
    out = compute(params, args.backrest_angle, not args.exclude_lower_limbs)
    if args.json:
        print(dumps(out))
        return 0
    m = out["model"]
    print(
        f"{m['dofs']}-DOF passenger, set '{m['parameter_set']}', backrest {m['backrest_angle_deg']:g} deg; bases fixed"
    )
    print("undamped natural frequencies [Hz]: " + ", ".join(f"{u['frequency_hz']:.2f}" for u in out["undamped"]))
    print(f"{'#':>3} {'damped Hz':>10} {'natural Hz':>10} {'zeta':>6}  dominant DOFs (|shape|, dominant = 1)")
    for k, d in enumerate(out["damped"]):
        dom = ", ".join(f"{x['dof']} {x['amplitude']:.2f}" for x in d["dominant"])
        print(f"{k + 1:>3} {d['damped_hz']:10.3f} {d['natural_hz']:10.3f} {d['damping_ratio']:6.3f}  {dom}")
    if out["overdamped_count"]:
        print(f"({out['overdamped_count']} overdamped real eigenvalues not listed)")
    return 0
