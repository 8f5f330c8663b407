"""``python -m orchestrator ride-study``: the source study's harmonic ride
study (its "Ride comfort analysis" and Fig. 7), monolithic and co-simulated."""

from __future__ import annotations

import sys

NAME = "ride-study"
HELP = "harmonic ride study (Fig. 7): segment accelerations vs frequency against the old ISO 2631 curves"
DESCRIPTION = (
    "Passenger (default: the identified set, backrest 24 deg) in the 7-DOF car, harmonic road of amplitude "
    "0.025 m at the four wheels (in phase unless --rear-delayed), 0.5-20 Hz. Head, thorax, abdomen and pelvis "
    "vertical r.m.s. acceleration from the coupled frequency response and from a stepped-sine co-simulation "
    "of the road, vehicle and occupant FMUs (which must agree within 2 %%), compared with the old ISO 2631 "
    "4 h / 8 h / 16 h fatigue-decreased-proficiency curves and the ISO 2631-1:1997 comfort and health "
    "criteria, and with the study's conclusions."
)


def add_arguments(p):
    p.add_argument(
        "--params",
        metavar="FILE",
        default=None,
        help="occupant parameter set name or TOML file (default: the shipped identified set)",
    )
    p.add_argument(
        "--vehicle",
        default="full-car",
        metavar="full-car|quarter-car|FMU",
        help="full-car (SET_A, default), quarter-car, or a path to a vehicle FMU (co-simulation only)",
    )
    p.add_argument("--amplitude", type=float, default=0.025, help="road amplitude at every wheel [m] (default 0.025)")
    p.add_argument("--fmin", type=float, default=0.5, help="lowest frequency [Hz] (default 0.5)")
    p.add_argument("--fmax", type=float, default=20.0, help="highest frequency [Hz] (default 20)")
    p.add_argument(
        "--backrest-angle", type=float, default=24.0, metavar="DEG", help="backrest angle [deg] (default 24)"
    )
    p.add_argument(
        "--rear-delayed",
        action="store_true",
        help="delay the rear wheels by wheelbase / speed (default: all four in phase, as the study)",
    )
    p.add_argument("--speed", type=float, default=20.0, help="speed for --rear-delayed [m/s] (default 20 = 72 km/h)")
    p.add_argument(
        "--cosim-frequencies",
        metavar="F1,F2,...",
        default=None,
        help="co-simulation frequencies [Hz], at least 8 (default 1,2,4,5,6.3,8,10,12.5,16,20)",
    )
    p.add_argument("--step", type=float, default=None, help="co-simulation communication step [s] (default 1 ms)")
    p.add_argument("--no-cosim", action="store_true", help="monolithic frequency response only (fast)")
    p.add_argument(
        "--exposure-hours", type=float, default=8.0, help="daily exposure for the health zone [h] (default 8)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="write ride_study.json, fig7_ride_study.png and fig7_weighted.png into DIR",
    )


def _frequencies(text):
    from ridecomfort_analysis.ride_study import DEFAULT_COSIM_FREQUENCIES

    if text is None:
        return DEFAULT_COSIM_FREQUENCIES
    try:
        fs = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"--cosim-frequencies {text!r}: expected comma-separated numbers in Hz") from None
    return fs


def _bands(bands) -> str:
    return ", ".join(f"{lo:.2f}-{hi:.2f} Hz" for lo, hi in bands) if bands else "not exceeded"


def print_table(res, out=None):
    """The per-segment table: where each FDP curve is exceeded, allowed exposure, ISO 2631-1:1997.
    ``out``: a text stream (default: ``sys.stdout`` at the time of the call)."""
    w = (out or sys.stdout).write
    st = res["settings"]
    phase = f"rear delayed {res['rear_delay_s']:.3f} s" if st["rear_delayed"] else "four wheels in phase"
    w(
        f"harmonic ride study: {res['parameter_set']} occupant, backrest {st['backrest_angle']:g} deg, "
        f"{st['vehicle']}, road {1e3 * st['amplitude']:g} mm "
        f"({phase}), "
        f"{st['fmin']:g}-{st['fmax']:g} Hz\n"
    )
    if "agreement" in res:
        a = res["agreement"]
        w(
            f"co-simulation vs monolithic at {len(res['cosim']['frequency_hz'])} frequencies: largest difference "
            f"{100 * a['max_abs']:.3f} % (tolerance {100 * a['tolerance']:g} %) "
            f"-> {'OK' if a['within_tolerance'] else 'FAILED'}\n"
        )
        w("  f [Hz]   " + "  ".join(f"{s:>8s}" for s in a["segments"]) + "   (difference %)\n")
        for i, f in enumerate(res["cosim"]["frequency_hz"]):
            w(
                f"  {f:6.2f}   "
                + "  ".join(f"{100 * a['segments'][s]['relative_difference'][i]:+8.3f}" for s in a["segments"])
                + "\n"
            )
    fdp = res["fdp"]
    w(f"\nagainst the {fdp['label']}:\n")
    w(
        f"  {'segment':8s} {'max rms':>9s} {'at':>7s}  {'4h curve exceeded':24s} {'8h curve exceeded':24s} "
        f"{'16h curve exceeded':24s} allowed exposure\n"
    )
    for s, row in fdp["segments"].items():
        pk = res["peaks"][s]
        ex = row["exceeded"]
        w(
            f"  {s:8s} {pk['rms_max']:7.3f}   {pk['rms_max_hz']:5.2f}Hz  {_bands(ex['4h']):24s} {_bands(ex['8h']):24s} "
            f"{_bands(ex['16h']):24s} {row.get('allowed_exposure_text', 'n/a')} (at {row.get('worst_frequency_hz', 0):.2f} Hz, "
            f"{row.get('max_ratio_to_8h', float('nan')):.2f} x the 8 h curve)\n"
        )
    iso = res["iso1997"]
    w(
        f"\nISO 2631-1:1997, Wk-weighted (exposure {iso['exposure_hours']:g} h, caution zone "
        f"{iso['caution_zone_at_exposure_m_s2'][0]:.2f}-{iso['caution_zone_at_exposure_m_s2'][1]:.2f} m/s2):\n"
    )
    for s, row in iso["segments"].items():
        if row["health_zone_at_exposure"] is None:
            health = "health: no verdict (body segment, the study's method)"
        else:
            health = (
                f"health: {row['health_zone_at_exposure']}, "
                f"caution zone reached after {60 * row['health_caution_from_h']:.1f} min"
            )
        w(
            f"  {s:8s} max a_w {row['aw_max']:.3f} m/s2 at {row['aw_max_hz']:.2f} Hz: {', '.join(row['comfort_at_max'])}; "
            f"above 0.315 m/s2 in {_bands(row['uncomfortable_bands_hz'])}; {health}\n"
        )
    w(f"  ({iso['note']})\n")
    lo = res.get("lift_off") or {}
    if lo.get("first_hz") is not None:
        w(
            f"\ntyre lift-off from {lo['first_hz']:.2f} Hz (static loads "
            + ", ".join(f"{k} {v:.0f} N" for k, v in lo["static_load_n"].items())
            + f"): {lo['note']}\n"
        )
    w("\nthe study's conclusions against ours:\n")
    for r in res["comparison"]:
        w(f"  [{'agrees' if r['agrees'] else 'DIFFERS'}] {r['claim']}: study {r['study']}; ours {r['ours']}\n")
        if r["difference"]:
            w(f"      {r['difference']}\n")


#: what ``--out`` receives
OUT_FILES = ("fig7_ride_study.png", "fig7_weighted.png", "ride_study.json")


def run(args) -> int:
    import contextlib

    from ridecomfort_analysis.outputs import OutputFolder

    with contextlib.ExitStack() as stack:
        folder = None
        if args.out:
            # claimed before the study runs (ridecomfort_analysis.outputs.OutputFolder): not a folder, not writable,
            # in use by another run, or holding files ridecomfort did not write is refused now, not after it
            folder = stack.enter_context(OutputFolder(args.out, "ride-study", "--out folder"))
            folder.check_writable(OUT_FILES)
        return _run(args, folder)


def _run(args, folder) -> int:
    from orchestrator.apps.common import dumps
    from orchestrator.apps.ride_study import run_ride_study
    from ridecomfort_analysis.atomic import atomic_write_text
    from ridecomfort_analysis.ride_study import RideStudySettings, plot_ride_study, plot_weighted

    out_dir = None if folder is None else folder.path
    fs = _frequencies(args.cosim_frequencies)
    settings = RideStudySettings(
        params=args.params,
        backrest_angle=args.backrest_angle,
        vehicle=args.vehicle,
        amplitude=args.amplitude,
        fmin=args.fmin,
        fmax=args.fmax,
        rear_delayed=args.rear_delayed,
        speed=args.speed,
        cosim=not args.no_cosim,
        cosim_frequencies=fs,
        step=args.step,
        exposure_hours=args.exposure_hours,
    )
    settings.check()
    if settings.cosim and len(settings.selected_cosim_frequencies()) < 8:
        raise ValueError(
            f"the co-simulation needs at least 8 frequencies within {settings.fmin:g}-{settings.fmax:g} Hz, "
            f"got {len(settings.selected_cosim_frequencies())} (--cosim-frequencies)"
        )
    log = (lambda m: print(m, file=sys.stderr)) if args.json else print
    res = run_ride_study(settings, progress=log)
    if out_dir is not None:
        fig7, weighted, js = OUT_FILES
        folder.expect(*OUT_FILES)
        res["files"] = {
            "fig7": str(plot_ride_study(res, out_dir / fig7)),
            "weighted": str(plot_weighted(res, out_dir / weighted)),
        }
        atomic_write_text(out_dir / js, dumps(res, indent=1))
        res["files"]["json"] = str(out_dir / js)
        folder.record(*OUT_FILES)
    if args.json:
        print(dumps(res, indent=1))
    else:
        print_table(res)
        for v in res.get("files", {}).values():
            print(f"wrote {v}")
        print(f"ride study took {res['seconds']:.1f} s")
    if "agreement" in res and not res["agreement"]["within_tolerance"]:
        print(
            f"error: co-simulation and monolithic reference differ by {100 * res['agreement']['max_abs']:.2f} % "
            f"(> {100 * res['agreement']['tolerance']:g} %)",
            file=sys.stderr,
        )
        return 1
    return 0
