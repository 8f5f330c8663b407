"""``python -m orchestrator response``: STHT, apparent mass and segmental
transmissibility of the seated passenger in the frequency domain."""

from __future__ import annotations

import sys

from orchestrator.apps.common import dumps
from orchestrator.apps.limits import MAX_RESPONSE_POINTS
from orchestrator.cli.options import add_force_argument, check_plot_path
from ridecomfort_analysis.atomic import atomic_savefig

NAME = "response"
HELP = "frequency response of the seated passenger (STHT, apparent mass, segment transmissibility)"

REPORTED_SEGMENTS = ("head", "thorax", "abdomen", "pelvis")


def add_arguments(p):
    p.add_argument("--params", default=None, help="parameter set name or TOML file (default: the shipped default set)")
    p.add_argument(
        "--backrest-angle", type=float, default=None, help="backrest recline from vertical [deg] (default 24)"
    )
    p.add_argument(
        "--posture",
        default=None,
        metavar="TEXT",
        help="the contacts the passenger has, as a target's header states them: 'backrest = none | <angle> deg; "
        "feet = supported | free; hands = lap | free' (default: a backrest at --backrest-angle, feet supported, "
        "hands in the lap)",
    )
    p.add_argument("--exclude-lower-limbs", action="store_true", help="drop thighs, legs and feet (20-DOF model)")
    p.add_argument(
        "--excitation",
        choices=("platform", "seat"),
        default="platform",
        help="platform: seat pan, backrest and floor move together (default); seat: seat pan only",
    )
    p.add_argument("--fmin", type=float, default=0.5, help="lowest frequency [Hz]")
    p.add_argument("--fmax", type=float, default=20.0, help="highest frequency [Hz]")
    p.add_argument("--points", type=int, default=200, help="number of frequencies (linear spacing)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="write a figure")
    add_force_argument(p)


def frequencies(fmin, fmax, points):
    import numpy as np

    if not (np.isfinite(fmin) and np.isfinite(fmax)) or fmin < 0 or fmax < 0:
        raise ValueError(f"--fmin and --fmax must be frequencies >= 0 Hz, got {fmin} and {fmax}")
    if points < 1:
        raise ValueError(f"--points must be >= 1, got {points}")
    if points > MAX_RESPONSE_POINTS:
        raise ValueError(f"--points {points} is more than the {MAX_RESPONSE_POINTS} allowed (MAX_RESPONSE_POINTS)")
    if fmax < fmin:
        raise ValueError(f"--fmax ({fmax}) must be >= --fmin ({fmin})")
    if points == 1 and fmax != fmin:
        raise ValueError("--points 1 needs --fmin equal to --fmax (one frequency)")
    if points > 1 and fmax == fmin:
        raise ValueError("--fmin equals --fmax: use --points 1 for a single frequency")
    return np.linspace(fmin, fmax, points)


def compute(params, backrest_angle, lower_limbs, excitation, f, posture=None):
    import numpy as np

    from ridecomfort_core.occupant import OccupantModel

    model = OccupantModel(
        params, backrest_angle=backrest_angle, lower_limbs=lower_limbs, excitation=excitation, posture=posture
    )
    r = model.response(f)

    def phase(h):
        # unwrapped over the frequencies where the response exists (an apparent
        # mass that does not exist at 0 Hz is nan there, and stays nan)
        out = np.full(len(h), np.nan)
        ok = np.isfinite(h)
        out[ok] = np.degrees(np.unwrap(np.angle(h[ok])))
        return out

    def mp(h):
        return {"magnitude": np.abs(h), "phase_deg": phase(h)}

    out = {
        "model": {
            "dofs": len(model.dof_names),
            "total_mass_kg": model.total_mass,
            "backrest_angle_deg": model.posture.backrest_angle,
            "posture": model.posture.text(),
            "posture_label": model.posture.label,
            "lower_limbs": bool(lower_limbs),
            "excitation": excitation,
            "parameter_set": params.name,
        },
        "frequency_hz": f,
        "stht": mp(r["stht"]),
        "apparent_mass": {
            "magnitude_kg": np.abs(r["apparent_mass"]),
            "phase_deg": phase(r["apparent_mass"]),
        },
        "apparent_mass_total": {
            "magnitude_kg": np.abs(r["apparent_mass_total"]),
            "phase_deg": phase(r["apparent_mass_total"]),
        },
        "transmissibility": {s: mp(r["transmissibility"][s]["z"]) for s in REPORTED_SEGMENTS},
    }
    return out


def plot(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = out["frequency_hz"]
    fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    ax[0, 0].plot(f, out["stht"]["magnitude"], label="STHT")
    for s in REPORTED_SEGMENTS[1:]:
        ax[0, 0].plot(f, out["transmissibility"][s]["magnitude"], label=s, lw=1)
    ax[0, 0].set_ylabel("|z_i / z_seat| [-]")
    ax[0, 0].legend()
    ax[1, 0].plot(f, out["stht"]["phase_deg"])
    ax[1, 0].set_ylabel("STHT phase [deg]")
    ax[0, 1].plot(f, out["apparent_mass"]["magnitude_kg"], label="seat pan")
    ax[0, 1].plot(f, out["apparent_mass_total"]["magnitude_kg"], label="total (seat+backrest+floor)")
    ax[0, 1].set_ylabel("apparent mass [kg]")
    ax[0, 1].legend()
    ax[1, 1].plot(f, out["apparent_mass"]["phase_deg"])
    ax[1, 1].set_ylabel("AM phase [deg]")
    for a in ax[1]:
        a.set_xlabel("frequency [Hz]")
    m = out["model"]
    fig.suptitle(
        f"32-DOF passenger, set '{m['parameter_set']}', {m['posture_label']}, "
        f"lower limbs {'in' if m['lower_limbs'] else 'out'}, {m['excitation']} excitation"
    )
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    import numpy as np

    from ridecomfort_analysis.params import load_parameters

    check_plot_path(args.plot, args.force)
    f = frequencies(args.fmin, args.fmax, args.points)
    params = load_parameters(args.params)
    posture = None
    if args.posture is not None:
        from ridecomfort_core.occupant import parse_posture

        posture = parse_posture(args.posture, "--posture")
    out = compute(params, args.backrest_angle, not args.exclude_lower_limbs, args.excitation, f, posture)
    if args.plot:
        plot(out, args.plot)
    if args.json:
        print(dumps(out))
    else:
        s = out["stht"]["magnitude"]
        am = out["apparent_mass"]["magnitude_kg"]
        m = out["model"]
        print(
            f"model: {m['dofs']} DOF, {m['total_mass_kg']:.3f} kg, {m['posture_label']}, "
            f"lower limbs {'included' if m['lower_limbs'] else 'excluded'}, set '{m['parameter_set']}'"
        )
        i = int(np.argmax(s))
        print(f"STHT peak {s[i]:.3f} at {f[i]:.2f} Hz")
        if m["excitation"] == "seat":
            # against a fixed backrest and floor the seat pan holds a spring, not a mass:
            # its apparent mass grows like 1/f^2 and has no peak to report
            t = out["apparent_mass_total"]["magnitude_kg"]
            j = int(np.argmax(t))
            print(
                f"seat excitation: seat-pan apparent mass grows like 1/f^2 at low frequency (no peak); "
                f"total apparent mass peak {t[j]:.1f} kg at {f[j]:.2f} Hz"
            )
        else:
            j = int(np.argmax(am))
            print(f"seat-pan apparent mass peak {am[j]:.1f} kg at {f[j]:.2f} Hz")
        for seg in REPORTED_SEGMENTS:
            t = out["transmissibility"][seg]["magnitude"]
            k = int(np.argmax(t))
            print(f"  {seg:8s} transmissibility peak {t[k]:.3f} at {f[k]:.2f} Hz")
        if args.plot:
            print(f"figure: {args.plot}")
    sys.stdout.flush()
    return 0
