"""``python -m orchestrator fit``: identify the passenger's parameters with the
firefly algorithm against a target (default: the shipped SYNTHETIC one)."""

from __future__ import annotations

import json
import sys

from orchestrator.cli.options import add_force_argument

NAME = "fit"
HELP = "identify the 32-DOF passenger's parameters (firefly algorithm, Eqs. (8)-(10))"
DESCRIPTION = (
    "Identify masses, stiffness and damping of the 32-DOF passenger by a multi-objective firefly algorithm "
    "against STHT and apparent-mass data (Eq. (8), constraints Eq. (9) enforced by construction), starting "
    "from the shipped 'initial' set, in the posture the target states (its '# Posture:' header line; a target "
    "without one is refused). Several --target: one set fitted to all, each in its own posture. Reports the "
    "Eq. (10) goodness of fit per target in its posture, what no target sees (held at the 'initial' values), "
    "and, for comparison only, the GOF at backrest angles 0/18/21/24 deg. The default target is SYNTHETIC."
)


def add_arguments(p):
    p.add_argument(
        "--target",
        metavar="CSV|NAME",
        action="append",
        default=None,
        help="target CSV (frequency_hz, stht_magnitude, stht_phase_deg, apparent_mass_kg, "
        "apparent_mass_phase_deg; either response may be absent; a '# Posture: ...' header line saying how it "
        "was measured) or a shipped target: br1998 (default, SYNTHETIC, STHT and apparent mass) or iso5982 "
        "(ISO 5982:2001 Annex C mean STHT, trust medium; STHT only); both without a backrest. Give it several "
        "times for a joint fit: one parameter set, each target in its own posture",
    )
    p.add_argument(
        "--backrest-angle",
        type=float,
        default=None,
        metavar="DEG",
        help="only checked: the model is built in each target's own posture, and an angle that is not the "
        "target's (or any angle for a target without a backrest) is refused",
    )
    p.add_argument(
        "--prior-weight",
        type=float,
        default=0.0,
        metavar="W",
        help="weight of a prior term W mean (x - x0)^2 toward the 'initial' set in normalised coordinates, "
        "which keeps the parameters the data do not determine at their prior; followed by a Gauss-Newton "
        "polish (default 0: no prior, the study's objective)",
    )
    p.add_argument(
        "--polish",
        action="store_true",
        help="finish with the Gauss-Newton polish also without a prior (to separate its effect from the prior's)",
    )
    p.add_argument(
        "--polish-evaluations",
        type=int,
        default=30,
        metavar="N",
        help="most Gauss-Newton steps of the polish, each one batched solve of 2 x 112 + 1 sets (default 30)",
    )
    p.add_argument("--swarm", type=int, default=100, help="number of fireflies (default 100)")
    p.add_argument("--iterations", type=int, default=50, help="firefly iterations (default 50)")
    p.add_argument("--seed", type=int, default=0, help="random seed; the run is deterministic for a seed (default 0)")
    p.add_argument(
        "--out",
        metavar="PARAMS_FILE",
        default=None,
        help="write the identified set (TOML, with its GOF in [fit]) to this file",
    )
    p.add_argument(
        "--name",
        default="identified",
        metavar="NAME",
        help="the name recorded in the written set (default identified)",
    )
    p.add_argument(
        "--ensemble",
        type=int,
        default=None,
        metavar="N",
        help="also write N parameter sets the data leave open (samples of the linearised posterior in normalised "
        "coordinates, misfit-scaled, a prior holding what the data do not see) and their manifest.json, to "
        "--ensemble-dir (default: beside --out, <out>_ensemble/)",
    )
    p.add_argument("--ensemble-dir", default=None, metavar="DIR", help="folder for the ensemble's sets and manifest")
    p.add_argument(
        "--ensemble-seed", type=int, default=0, metavar="S", help="random seed of the ensemble's samples (default 0)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    add_force_argument(p)
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        default=None,
        help="write the Fig. 4 analogue (target vs model at four backrest angles, with/without lower "
        "limbs) to FILE.png and the Fig. 6 analogue (segmental transmissibility) to FILE_segmental.png",
    )


GOF_KEYS = ("overall", "stht_magnitude", "stht_phase", "apparent_mass_magnitude", "apparent_mass_phase")


def fit_table(res, args_line: str) -> dict:
    """The [fit] table recorded beside an identified set: the target(s), the
    posture each was fitted in, the GOF per target, what was not identified
    and the command that reproduces it."""
    table = {
        "method": "multi-objective firefly algorithm (ridecomfort_analysis.identification.fit), weighted-sum pick",
    }
    if len(res.per_target) == 1:
        (row,) = res.per_target
        t = res.target
        table.update(
            {
                "target": t.name,
                "target_synthetic": "yes" if t.synthetic else "no",
                "target_responses": ", ".join(t.responses),
                "posture": row["posture"],
            }
        )
    else:
        table["joint_fit"] = f"{len(res.per_target)} targets, each in its own posture, one parameter set"
        for i, (t, row) in enumerate(zip(res.targets, res.per_target), 1):
            table[f"target_{i}"] = t.name
            table[f"target_{i}_synthetic"] = "yes" if t.synthetic else "no"
            table[f"target_{i}_posture"] = row["posture"]
            for k in GOF_KEYS:
                if k in row["gof"]:
                    table[f"target_{i}_gof_{k}"] = float(row["gof"][k])
    table.update(
        {
            "lower_limbs": "included" if res.lower_limbs else "excluded",
            "normalisation": "gof",
            "prior_weight": float(res.prior["weight"]) if res.prior else 0.0,
            "polished": "yes" if res.prior and res.prior["polish"] else "no",
            "swarm": int(res.settings.swarm),
            "iterations": int(res.iterations),
            "seed": int(res.seed),
            "evaluations": int(res.evaluations),
            "objective": float(res.objective),
            # a response absent from the target has no GOF; a joint fit's overall is the targets' mean
            **{f"gof_{k}": float(res.gof[k]) for k in GOF_KEYS if k in res.gof},
            "deviation_percent": float(res.gof["deviation_percent"]),
        }
    )
    held = res.not_identified or {}
    if held.get("labels"):
        table["not_identified"] = ", ".join(held["labels"])
        table["not_identified_reason"] = held["reason"]
    table["command"] = args_line
    return table


def write_ensemble(res, start, folder, members: int, seed: int, table: dict) -> dict:
    """``members`` parameter sets sampled from the fit's linearised posterior
    (:func:`ridecomfort_analysis.identification.linearised_ensemble`) about the
    identified set (its coordinates, :meth:`Parametrisation.encode`) as
    ``member_000.toml`` ... and ``manifest.json`` in ``folder``; returns the
    manifest (without the vectors)."""
    from pathlib import Path

    from orchestrator.apps.ensemble import ENSEMBLE_KIND
    from ridecomfort_analysis.atomic import atomic_write_text
    from ridecomfort_analysis.identification import Parametrisation, linearised_ensemble, make_objective
    from ridecomfort_analysis.params import save_parameters
    from ridecomfort_core.occupant import OccupantParameters

    obj = make_objective(res.targets if len(res.targets) > 1 else res.target, lower_limbs=res.lower_limbs)
    par = Parametrisation(start, models=[o.model for o in getattr(obj, "parts", [obj])])
    # about the set as written (its coordinates, not the fit's own point: the masses' coordinates are one
    # scale away from it), so that the set file alone regenerates the ensemble
    ens = linearised_ensemble(obj, par, par.encode(res.params), members, seed=seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    for k, v in enumerate(ens["vectors"]):
        name = f"member_{k:03d}.toml"
        p = OccupantParameters.from_vector(
            v,
            name=f"{res.params.name}_member_{k:03d}",
            source=f"member {k} of {members} of the linearised-posterior ensemble about {res.params.name!r}",
        )
        rec = {
            "ensemble_member": k,
            "ensemble_members": members,
            "ensemble_seed": seed,
            "ensemble_of": res.params.name,
            "command": table.get("command", "") + f" --ensemble {members} --ensemble-seed {seed}",
        }
        save_parameters(p, folder / name, description=f"ensemble member {k} of {members}; see manifest.json", fit=rec)
        names.append(name)
    manifest = {
        "kind": ENSEMBLE_KIND,
        "of": res.params.name,
        "members": names,
        "folder": str(folder),
        "method": ens["method"],
        "sigma2": ens["sigma2"],
        "identifiable_directions": ens["identifiable_directions"],
        "prior_sd": ens["prior_sd"],
        "seed": seed,
        "fit": table,
        "intervals": ens["intervals"],
    }
    atomic_write_text(folder / "manifest.json", json.dumps(manifest, indent=1))
    return manifest


def run(args) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from orchestrator.apps.common import PLOT_SUFFIXES
    from orchestrator.cli.options import check_output_path, check_plot_path
    from ridecomfort_analysis.identification import FireflySettings, evaluate_configurations, fit, target_posture
    from ridecomfort_analysis.params import load_parameters, save_parameters
    from ridecomfort_analysis.targets import load_target

    # every output is checked before the fit, not after it
    check_output_path(args.out, "--out", (".toml",), args.force)
    check_plot_path(args.plot, args.force)
    if args.plot:
        p = Path(args.plot)
        check_output_path(
            p.with_name(f"{p.stem}_segmental.png"), "--plot (its _segmental.png)", PLOT_SUFFIXES, args.force
        )
    ens_dir = None
    if args.ensemble is not None:
        if args.ensemble < 2:
            raise ValueError(f"--ensemble must be at least 2 members, got {args.ensemble}")
        if args.ensemble_dir is None and args.out is None:
            raise ValueError("--ensemble needs --ensemble-dir DIR (or --out, beside which <out>_ensemble/ is written)")
        ens_dir = (
            Path(args.ensemble_dir)
            if args.ensemble_dir
            else Path(args.out).with_name(Path(args.out).stem + "_ensemble")
        )
        from ridecomfort_analysis.outputs import writable_folder

        writable_folder(ens_dir, "--ensemble-dir")
    targets = [load_target(t) for t in (args.target or [None])]
    for t in targets:  # before the fit: a target without a posture, or an angle it was not measured at
        target_posture(t, args.backrest_angle)
    target = targets[0]
    start = load_parameters("initial")
    settings = FireflySettings(swarm=args.swarm, iterations=args.iterations)
    settings.check()
    bars = []  # created at the first report, so that input errors print no bar

    def callback(it, best, evaluations):
        if not bars:
            bars.append(tqdm(total=settings.iterations, desc="firefly", unit="it", file=sys.stderr, leave=False))
        bar = bars[0]
        bar.n = it
        bar.set_postfix(objective=f"{best:.3e}", evaluations=evaluations, refresh=False)
        bar.refresh()

    try:
        res = fit(
            targets if len(targets) > 1 else target,
            start,
            backrest_angle=args.backrest_angle,
            settings=settings,
            seed=args.seed,
            callback=callback,
            prior_weight=args.prior_weight,
            polish=True if args.polish else None,
            polish_evaluations=args.polish_evaluations,
            name=args.name,
        )
    finally:
        for bar in bars:
            bar.close()
    line = (
        "python -m orchestrator fit"
        + "".join(
            f" {flag} {val}"
            for flag, val in (
                *(("--target", t) for t in (args.target or ())),
                ("--backrest-angle", f"{args.backrest_angle:g}" if args.backrest_angle is not None else None),
                ("--swarm", args.swarm),
                ("--iterations", args.iterations),
                ("--seed", args.seed),
                ("--prior-weight", f"{args.prior_weight:g}" if args.prior_weight else None),
                ("--name", args.name if args.name != "identified" else None),
            )
            if val is not None
        )
        + (" --polish" if args.polish else "")
    )
    table = fit_table(res, line)
    from ridecomfort_analysis.figures import FIGURE_ANGLES, segmental_peaks

    # the first target in its own posture (the first row) and at the study's backrest angles (not its posture)
    configs = evaluate_configurations(res.params, target, angles=FIGURE_ANGLES)
    out_path = None
    if args.out:
        labels = " + ".join(t.label for t in targets)
        out_path = str(
            save_parameters(
                res.params,
                args.out,
                description=(
                    f"identified against {labels} in its posture; GOF in [fit]"
                    if len(targets) == 1
                    else f"identified jointly against {labels}, each in its own posture; GOF per target in [fit]"
                ),
                fit=table,
            )
        )
    ensemble = None
    if ens_dir is not None:
        ensemble = write_ensemble(res, start, ens_dir, args.ensemble, args.ensemble_seed, table)
    own = target.posture
    peaks = {
        s: {"peak_hz": d["peak_hz"], "peak_value": d["peak_value"]}
        for s, d in segmental_peaks(res.params, posture=own).items()
    }
    plot_path = segmental_path = None
    if args.plot:
        from ridecomfort_analysis.figures import plot_biodynamic_responses, plot_segmental_transmissibility

        plot_path = str(plot_biodynamic_responses(res.params, target, args.plot))
        p = Path(args.plot)
        segmental_path = str(
            plot_segmental_transmissibility(res.params, p.with_name(f"{p.stem}_segmental.png"), posture=own)
        )
    result = {
        "gof": {k: res.gof.get(k) for k in GOF_KEYS},  # None for a response the target lacks
        "deviation_percent": res.gof["deviation_percent"],
        "per_target": res.per_target,
        "not_identified": res.not_identified,
        "evaluations": res.evaluations,
        "seconds": res.seconds,
        "target": target.path,
        "target_name": target.name,
        "target_synthetic": target.synthetic,
        "target_trust": target.trust,
        "target_responses": list(target.responses),
        "targets": [t.path for t in targets],
        "posture": own.text(),
        "backrest_angle_deg": own.backrest_angle,
        "swarm": settings.swarm,
        "iterations": res.iterations,
        "seed": args.seed,
        "stopped": res.stopped,
        "objective": res.objective,
        "terms": res.terms,
        "pareto": res.pareto,
        "configurations": configs,
        "identifiability": res.identifiability,
        "prior": res.prior,
        "moves": res.moves,
        "segmental_peaks": peaks,
        "out": out_path,
        "ensemble": ensemble,
        "plot": plot_path,
        "plot_segmental": segmental_path,
    }
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print("target: " + " + ".join(t.label for t in targets) + (" (joint fit)" if len(targets) > 1 else ""))
        print(
            f"firefly: swarm {settings.swarm}, {res.iterations} iterations, {res.evaluations} evaluations, "
            f"{res.seconds:.1f} s, stopped by {res.stopped}"
        )
        for row in res.per_target:
            g = row["gof"]
            print(
                f"GOF against {row['label']} in its posture ({row['posture_label']}, lower limbs): overall "
                f"{g['overall']:.4f} (deviation {g['deviation_percent']:.2f} %)"
            )
            for k in GOF_KEYS[1:]:
                print(f"  {k:<26s} " + (f"{g[k]:.4f}" if k in g else "(not in the target)"))
        if len(res.per_target) > 1:
            print(f"joint GOF (mean overall of the targets): {res.gof['overall']:.4f}")
        held = res.not_identified
        if held["labels"]:
            print(f"not identified ({len(held['labels'])} entries of {', '.join(held['groups'])}): {held['reason']}")
        m = res.moves
        print(
            f"prior weight {res.prior['weight']:g}{', polished' if res.prior['polish'] else ''}: moved from the "
            f"'initial' set by {m['rms_coordinate_move']:.3f} r.m.s. in normalised coordinates "
            f"({m['rms_coordinate_move_not_seen'] or 0:.3f} over the {len(res.identifiability['not_seen'])} "
            f"parameters the fit does not see); {m['changed_by_factor_over_2']} of {m['ratio_parameters']} "
            "masses, stiffnesses and dampings changed by more than a factor 2"
        )
        print(f"non-dominated (STHT error, AM error) set: {len(res.pareto)} point(s)")
        print(f"GOF overall against {target.name} by posture (only its own posture compares like with like):")
        for row in configs:
            a = row["backrest_angle_deg"]
            where = "no backrest" if a is None else f"backrest {a:4.0f} deg"
            mark = "  <- the target's posture" if row["in_target_posture"] else "  (not the target's posture)"
            print(
                f"  {where:<17s} lower limbs {'in' if row['lower_limbs'] else 'ex'}: "
                f"{row['overall']:.4f} (deviation {row['deviation_percent']:.2f} %){mark}"
            )
        print(
            "segmental transmissibility peaks (z): "
            + ", ".join(f"{s} {d['peak_value']:.2f} at {d['peak_hz']:.2f} Hz" for s, d in peaks.items())
        )
        if ensemble:
            rows = {r["label"]: r for r in ensemble["intervals"]}
            print(
                f"ensemble: {len(ensemble['members'])} sets in {ensemble['folder']} (manifest.json; linearised posterior, "
                f"misfit-scaled, prior sd {ensemble['prior_sd']:g} in normalised coordinates); 90 % intervals, e.g. "
                + ", ".join(
                    f"{lab} {rows[lab]['interval90_linearised'][0]:.4g}-{rows[lab]['interval90_linearised'][1]:.4g} "
                    f"{rows[lab]['unit']}"
                    for lab in ("kzz4", "czz4", "m1")
                    if lab in rows
                )
            )
        for path in (out_path, plot_path, segmental_path):
            if path:
                print(f"wrote {path}")
    return 0
