"""One self-contained HTML report of the whole study, for a vehicle engineer.

:func:`build_report` computes every section, prints progress, embeds every
figure as a base64 PNG (no network, no side files needed to view it) and
writes ``report.html`` atomically. Sections:

1. the model and its topology (occupant, car, coupling);
2. the identified parameters and their fit (Fig. 4 analogue), target named
   and flagged when synthetic, and the set fitted against the second target
   (ISO 5982:2001 Annex C mean STHT) beside it;
3. the sensitivity ranking (Fig. 5);
4. segmental transmissibility (Fig. 6);
5. the harmonic ride study (Fig. 7; :mod:`ridecomfort_analysis.ride_study`, co-simulated by
   :mod:`orchestrator.apps.ride_study`);
6. a random-road ride (ISO 8608 class C, 72 km/h) through the co-simulation
   with every ISO 2631-1 result; with an occupant ensemble (``ensemble=``,
   ``report --ensemble identified``), 6b: the same ride and the cushion
   seat's once per member, every metric, SEAT and exposure time as median
   and 5/95 % band, the figures with the bands;
7. seats between car and passenger (rigid, cushion, suspension): the
   floor-to-seat-surface transmissibility from the core and SEAT
   (ISO 10326-1) on the class C road from the monolithic reference;
8. the study's claims against ours, point by point, each of our numbers
   with the target it comes from.

``fast=True`` runs the same code with a shorter random ride (10 s instead
of 60 s), the minimum 8 co-simulation frequencies and a coarser grid; it is
meant for tests.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import math
import os
import subprocess
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.apps.ride_study import run_ride_study
from orchestrator.apps.run import evaluate_iso, resolve_fmus, simulate
from orchestrator.apps.scenario import parse
from orchestrator.fmubuild.builder import source_checkout
from ridecomfort_analysis.atomic import atomic_savefig, atomic_write_text
from ridecomfort_analysis.figures import (
    FIGURE_ANGLES,
    peak,
    plot_biodynamic_responses,
    plot_segmental_transmissibility,
    plot_sensitivity,
    segmental_peaks,
)
from ridecomfort_analysis.identification import (
    STUDY_ANGLES,
    evaluate_configurations,
    evaluate_in_posture,
    not_identified,
)
from ridecomfort_analysis.iso2631 import fdp_curves
from ridecomfort_analysis.outputs import OutputFolder
from ridecomfort_analysis.params import load_parameters, resolve
from ridecomfort_analysis.ride_study import SEGMENTS, RideStudySettings, plot_ride_study, plot_weighted
from ridecomfort_analysis.sensitivity import sensitivity
from ridecomfort_analysis.targets import load_target
from ridecomfort_core.batch import BatchOccupant
from ridecomfort_core.coupled import couple
from ridecomfort_core.occupant import BASES, CONNECTIONS, CONTACT_FIELDS, CONTACT_UNITS, MASS_GROUPS, OccupantModel
from ridecomfort_core.occupant import SEGMENTS as ALL
from ridecomfort_core.vehicle import SET_A, FullCar

__all__ = ["STUDY_FIGURES", "ReportResult", "build_report", "random_ride_scenario"]

#: the source study's own figures (../shared/reference/README.md)
STUDY_FIGURES = {
    "dof": 32,
    "decision_variables": 224,
    "gof_24deg": 0.9510,
    "deviation_percent": {0.0: 8.14, 18.0: 5.62, 21.0: 4.68, 24.0: 4.90},
    "stht_resonance_hz": {"excluded": 4.0, "included": 5.0},
    "most_influential": ("m4", "m3", "kzz4", "kzz11", "kzz12", "czz4"),
    "svt_band_hz": (4.0, 6.0),
    "firefly": {"swarm": 100, "iterations": 50},
}
FAST_COSIM_FREQUENCIES = (1.0, 2.0, 4.0, 5.0, 6.3, 8.0, 12.5, 20.0)


@dataclass
class ReportResult:
    path: Path
    seconds: float
    timings: dict = field(default_factory=dict)
    claims: list = field(default_factory=list)
    ride: dict = field(default_factory=dict)
    random_ride: dict = field(default_factory=dict)
    seats: dict = field(default_factory=dict)
    occupants: dict = field(default_factory=dict)
    #: section 6b with an ensemble: members, ok, failed, metrics (median, p5, p95), seat_metrics, wall_s
    ensemble: dict = field(default_factory=dict)


# --- small HTML helpers ----------------------------------------------------------------

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;max-width:1150px;margin:auto;padding:1em 2em;
color:#222;line-height:1.45}
h1{border-bottom:3px solid #345}h2{border-bottom:1px solid #aaa;margin-top:2em}
table{border-collapse:collapse;margin:0.6em 0;font-size:0.88em}td,th{border:1px solid #bbb;padding:3px 7px;
vertical-align:top}th{background:#eef}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.synthetic{background:#fdd;border:2px solid #c00;padding:0.4em 0.8em;font-weight:bold;display:inline-block}
.agree{background:#dfd}.differ{background:#fde3c8}.nocompare{background:#eee}.note{color:#555;font-size:0.9em}
img{max-width:100%;border:1px solid #ddd;margin:0.4em 0}figure{margin:0.5em 0}figcaption{font-size:0.9em;color:#444}
code{background:#f4f4f4;padding:0 3px}
"""


def _e(x) -> str:
    return html.escape(str(x))


def _num(x, fmt="{:.3g}") -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and not math.isfinite(x):
        return "n/a" if math.isnan(x) else ("&infin;" if x > 0 else "-&infin;")
    return fmt.format(x)


def _table(header, rows, num_cols=()) -> str:
    out = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"]
    for r in rows:
        cells = []
        for j, c in enumerate(r):
            cls = ' class="num"' if j in num_cols else ""
            cells.append(f"<td{cls}>{c if isinstance(c, _Raw) else _e(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


class _Raw(str):
    """Already-escaped HTML for a table cell."""


def _img(path, caption, alt) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return (
        f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{_e(caption)}</figcaption></figure>"
    )


def _git_commit() -> str:
    root = source_checkout()
    if root is None:
        return "none (an installed package)"
    try:
        r = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, check=False, capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            check=False,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return r.stdout.strip() + (" (with uncommitted changes)" if dirty else "") if r.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _savefig(fig, path):

    atomic_savefig(fig, path, dpi=100)
    _plt().close(fig)
    return Path(path)


# --- 1. model and topology ---------------------------------------------------------------

# side-view sketch positions (x forward, z up) [m] of segments and bases; left and
# right limbs drawn slightly apart so that both are visible
_POS = {
    "head": (-0.05, 0.98),
    "thorax": (-0.10, 0.70),
    "abdomen": (-0.08, 0.45),
    "pelvis": (-0.02, 0.22),
    "upper_arm": (0.02, 0.55),
    "forearm": (0.18, 0.40),
    "hand": (0.30, 0.28),
    "thigh": (0.25, 0.20),
    "leg": (0.48, -0.05),
    "foot": (0.62, -0.30),
    "seat_pan": (0.10, 0.05),
    "backrest": (-0.30, 0.50),
    "floor": (0.62, -0.45),
}


def _segment_xy(name):
    if name.startswith(("left_", "right_")):
        side, g = name.split("_", 1)
        x, z = _POS[g]
        return (x + (0.025 if side == "left" else -0.025), z + (0.02 if side == "left" else -0.02))
    return _POS[name]


def plot_topology(path):
    """Sketch of the 16 segments, 3 bases and 26 connections (study numbering)."""

    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 7))
    for c in CONNECTIONS:
        (x1, z1), (x2, z2) = _segment_xy(c.a), _segment_xy(c.b)
        col = "tab:red" if c.to_base else "0.4"
        ax.plot([x1, x2], [z1, z2], "-", color=col, lw=1.2, zorder=1)
        ax.text(
            (x1 + x2) / 2,
            (z1 + z2) / 2,
            str(c.number),
            fontsize=7,
            color=col,
            bbox={"fc": "white", "lw": 0, "alpha": 0.7, "pad": 0.5},
        )
    for i, s in enumerate(ALL, 1):
        x, z = _segment_xy(s)
        ax.plot(x, z, "o", ms=9, color="tab:blue", zorder=2)
        if not s.startswith("right_"):
            ax.annotate(
                f"{i} {s.replace('left_', '')}" + (" (x2)" if s.startswith("left_") else ""),
                (x, z),
                xytext=(7, 4),
                textcoords="offset points",
                fontsize=8,
            )
    for b in BASES:
        x, z = _POS[b]
        ax.plot(x, z, "s", ms=12, color="tab:red", zorder=2)
        ax.annotate(
            b.replace("_", " "), (x, z), xytext=(7, -12), textcoords="offset points", fontsize=8, color="tab:red"
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x forward [m] (sketch, not to scale)")
    ax.set_ylabel("z up [m]")
    ax.set_title(
        "32-DOF passenger: 16 segments x (x, z), 26 connections (2x2 stiffness and damping each);\n"
        "red: contacts with the vehicle (seat pan, backrest, floor) moving with the car's seat point",
        fontsize=9,
    )
    ax.grid(True, alpha=0.2)
    fig.tight_layout()
    return _savefig(fig, path)


def _section_model(params, tmp) -> tuple:

    occ = OccupantModel(params, backrest_angle=24.0, lower_limbs=True)
    modes = occ.modes()
    car = FullCar()
    cm = car.modes()
    cs = couple(occ, car)
    lam = cs.ss.poles() if hasattr(cs.ss, "poles") else np.linalg.eigvals(cs.ss.A)
    lam = lam[np.imag(lam) > 1e-9]
    lam = lam[np.argsort(np.abs(lam))]
    h = [
        "<h2 id='model'>1. The model and its topology</h2>",
        f"<p>The passenger is the source study's multi-body model: 16 rigid segments, each moving fore-aft (x) "
        f"and vertically (z), {occ.n} degrees of freedom in all, joined by 26 connections, each a 2x2 stiffness "
        "and a 2x2 damping matrix (direct and cross-coupled terms; left and right limbs share values). The "
        "pelvis and thighs rest on the seat pan, thorax, lumbar region and pelvis on the backrest (inclined "
        "24 deg; its contacts act normal and along the backrest), the feet on the floor. In the car all three "
        "move with the seat point of the body. The car is a 7-DOF full car (body heave, pitch, roll, four "
        "wheels); the occupant's force acts back on the body at the seat point. Road, car and occupant are "
        "three FMUs (FMI 2.0 co-simulation) coupled by the project's master (Gauss-Seidel, road -&gt; "
        "vehicle -&gt; occupant); the same physics is also assembled into one linear state space "
        "(the monolithic reference) to check the co-simulation.</p>",
        _img(plot_topology(tmp / "topology.png"), "Topology of the passenger model (sketch).", "topology"),
    ]
    rows = [(c.number, c.a, c.b, c.group) for c in CONNECTIONS]
    h.append(
        "<details><summary>The 26 connections</summary>"
        + _table(("no.", "from", "to", "parameter group"), rows, (0,))
        + "</details>"
    )
    nf = modes["natural_hz"][:8]
    zr = modes["damping_ratio"][:8]
    h.append("<p>Occupant modes with the seat, backrest and floor held fixed (first eight):</p>")
    h.append(
        _table(
            ("mode", "natural frequency [Hz]", "damping ratio [-]"),
            [(i + 1, f"{a:.2f}", f"{b:.3f}") for i, (a, b) in enumerate(zip(nf, zr))],
            (0, 1, 2),
        )
    )
    p = SET_A
    vrows = [
        ("sprung mass", f"{p.sprung_mass:.1f}", "kg"),
        ("pitch / roll inertia", f"{p.pitch_inertia:.0f} / {p.roll_inertia:.0f}", "kg.m2"),
        ("unsprung mass front / rear", f"{p.unsprung_mass_front:g} / {p.unsprung_mass_rear:g}", "kg"),
        (
            "suspension stiffness front / rear",
            f"{p.suspension_stiffness_front:g} / {p.suspension_stiffness_rear:g}",
            "N/m",
        ),
        ("suspension damping front / rear", f"{p.suspension_damping_front:g} / {p.suspension_damping_rear:g}", "N.s/m"),
        ("tyre stiffness", f"{p.tyre_stiffness_front:g}", "N/m"),
        ("CG to front / rear axle", f"{p.cg_to_front_axle:g} / {p.cg_to_rear_axle:g}", "m"),
        ("track front / rear", f"{p.front_track:g} / {p.rear_track:g}", "m"),
        ("seat point from CG (x, y, h)", f"{p.seat_x:g}, {p.seat_y:g}, {p.seat_h:g}", "m"),
    ]
    h.append(f"<p>Car: {_e(p.name)} &mdash; {_e(p.source)}. The study's own car (its Table A1) is not available.</p>")
    h.append(_table(("quantity", "value", "unit"), vrows, (1,)))
    h.append(
        "<p>Car modes (alone): "
        + ", ".join(f"{a:.2f} Hz (&zeta; {b:.2f})" for a, b in zip(cm["frequency"], cm["damping_ratio"]))
        + ".</p>"
    )
    h.append(
        "<p>Coupled occupant + car, lowest modes: "
        + ", ".join(f"{abs(x) / (2 * np.pi):.2f} Hz (&zeta; {-x.real / abs(x):.2f})" for x in lam[:8])
        + ".</p>"
    )
    info = {"occupant_dof": occ.n, "occupant_modes_hz": nf, "car_modes_hz": cm["frequency"]}
    return "\n".join(h), info


# --- 2. identification -----------------------------------------------------------------


def _fit_table(params_path) -> dict:
    try:
        with open(params_path, "rb") as fh:
            return dict(tomllib.load(fh).get("fit", {}))
    except (OSError, tomllib.TOMLDecodeError):
        return {}


def _stht_resonances(params) -> dict:

    f = np.linspace(0.5, 20.0, 1951)
    out = {}
    for ll, key in ((False, "excluded"), (True, "included")):
        r = BatchOccupant(24.0, ll).response(params.to_vector(), f)
        out[key] = peak(f, np.abs(r["stht"][0]))[0]
    return out


def _section_fit(params, params_path, target, tmp) -> tuple:

    fit = _fit_table(params_path)
    # the target's own posture first, then the study's backrest angles (postures the target was not measured in)
    conf = evaluate_configurations(params, target, angles=FIGURE_ANGLES)
    res = _stht_resonances(params)
    h = ["<h2 id='fit'>2. Identified parameters and their fit (Fig. 4)</h2>"]
    if target.synthetic:
        h.append(
            f"<p class='synthetic'>Target: {_e(target.name)} &mdash; SYNTHETIC (responses of a published "
            "4-DOF model), not the measured curves the study fitted (those are not public). Every goodness of "
            "fit below is against this synthetic target.</p>"
        )
    else:
        h.append(f"<p>Target: {_e(target.name)} (measured data supplied by the user).</p>")
    h.append(
        f"<p>Parameter set <code>{_e(params.name)}</code>: {_e(params.source)}. Total mass "
        f"{params.total_mass:.2f} kg.</p>"
    )
    if fit:
        rows = [(k, _num(v, "{:.4g}") if isinstance(v, float) else v) for k, v in fit.items()]
        h.append(
            "<details open><summary>How it was identified (the set's [fit] record)</summary>"
            + _table(("item", "value"), rows)
            + "</details>"
        )
    from ridecomfort_analysis.identification import Objective, Parametrisation, identifiability

    obj = Objective(target)
    # the fit's own parametrisation: started from 'initial', whose values it holds for what no target sees
    par = Parametrisation(load_parameters("initial"), models=[obj.model])
    ident = identifiability(obj, par, par.encode(params))
    sv = np.asarray(ident["singular_values"])
    held = not_identified(par, [obj.model])
    if held["labels"]:
        h.append(
            f"<p><b>Not identified:</b> {_e(', '.join(held['groups']))} ({len(held['labels'])} entries): "
            f"{_e(held['reason'])}. The target was measured with {_e(obj.posture.label)}, so the fit builds the "
            "model without these contacts and no data can move them.</p>"
        )
    h.append(
        f"<p><b>Identifiability</b> (in the target's posture: {_e(obj.posture.label)}, lower limbs; "
        f"{_e(ident['method'])}): of "
        f"{ident['free_parameters']} free parameters, <b>{ident['identifiable_directions']}</b> directions exceed "
        f"{100 * ident['relative_tolerance']:g} % of the largest singular value "
        f"(singular values / largest: {', '.join(f'{v:.2g}' for v in sv[:16] / sv[0])}, ...); "
        f"{len(ident['not_seen'])} parameters are not seen by the fit (they stay where the search left them); "
        f"at a bound: {', '.join(ident['at_bounds']) or 'none'}; within 10 % of an Eq. (9) bound: "
        f"{', '.join(ident['near_bounds']) or 'none'}. Quote the responses, not the individual parameters.</p>"
    )
    rows = [
        (
            q["label"],
            f"{q['value']:.4g} {q['unit']}",
            f"{q['sensitivity']:.3f}",
            f"{q['ci95'][0]:.4g} - {q['ci95'][1]:.4g}",
        )
        for q in sorted(ident["parameters"], key=lambda q: -q["sensitivity"])
        if q["ci95"] is not None
    ]
    h.append(
        "<details><summary>Parameters the fit determines, with approximate 95 % intervals</summary>"
        + _table(("parameter", "value", "relative sensitivity", "95 % interval"), rows, (2,))
        + "</details>"
    )
    h.append(
        _img(
            plot_biodynamic_responses(params, target, tmp / "fig4.png"),
            f"Fig. 4 analogue: STHT and apparent mass, model in the target's posture (thick) and, for comparison, "
            f"at backrest 0/18/21/24 deg, with and without lower limbs, against the target {target.label}.",
            "Fig. 4",
        )
    )
    rows = [
        (
            ("none" if r["backrest_angle_deg"] is None else f"{r['backrest_angle_deg']:g}")
            + (" (the target's posture)" if r["in_target_posture"] else ""),
            "included" if r["lower_limbs"] else "excluded",
            f"{100 * r['stht_magnitude']:.1f}",
            f"{100 * r['stht_phase']:.1f}",
            f"{100 * r['apparent_mass_magnitude']:.1f}",
            f"{100 * r['apparent_mass_phase']:.1f}",
            f"{100 * r['overall']:.2f}",
            f"{r['deviation_percent']:.2f}",
            _num(
                STUDY_FIGURES["deviation_percent"].get(r["backrest_angle_deg"]) if r["lower_limbs"] else None, "{:.2f}"
            ),
        )
        for r in conf
    ]
    h.append(
        "<p>Goodness of fit, Eq. (10), per response and overall [%], and the deviation 100 - GOF beside the "
        "study's. Only the rows in the target's posture compare the model with data of the same posture; the "
        "rows with a backrest put contacts on the model that the target never had. The study's values are "
        "against its measured data with a backrest at each angle, ours against the synthetic no-backrest "
        "target: the two deviation columns are not comparable.</p>"
    )
    h.append(
        _table(
            (
                "backrest [deg]",
                "lower limbs",
                "STHT mag",
                "STHT phase",
                "AM mag",
                "AM phase",
                "overall",
                "deviation (ours)",
                "deviation (study)",
            ),
            rows,
            (2, 3, 4, 5, 6, 7, 8),
        )
    )
    h.append(
        f"<p>Primary STHT resonance at 24 deg: {res['excluded']:.2f} Hz without and {res['included']:.2f} Hz "
        "with lower limbs (study: about 4 and 5 Hz).</p>"
    )
    second_html, second = _second_target(params, tmp)
    h.append(second_html)
    mrows = [(g, f"{params.masses[g]:.3f}") for g in MASS_GROUPS]
    crow = [[g] + [f"{getattr(c, k):.4g}" for k in CONTACT_FIELDS] for g, c in params.contacts.items()]
    h.append(
        "<details><summary>The identified masses [kg] and connection parameters</summary>"
        + _table(("segment (left = right)", "mass [kg]"), mrows, (1,))
        + _table(["connection group"] + [f"{k} [{CONTACT_UNITS[k]}]" for k in CONTACT_FIELDS], crow, tuple(range(1, 7)))
        + "</details>"
    )
    return "\n".join(h), {"fit": fit, "configurations": conf, "stht_resonance_hz": res, "second_target": second}


#: the shipped set identified against the second target (in the target's own posture)
SECOND_TARGET = {"target": "iso5982", "params": "identified_iso5982"}


def _second_target(params, tmp) -> tuple:
    """The second documented target (ISO 5982:2001 Annex C mean STHT, no AM):
    the GOF of the report's set and of the set fitted against it, side by side."""
    iso = load_target(SECOND_TARGET["target"])
    p2 = load_parameters(SECOND_TARGET["params"])
    f = np.linspace(0.5, 20.0, 1951)
    rows, out = [], {"target": iso.name, "trust": iso.trust, "posture": iso.posture.text(), "sets": {}}
    for ps in (params, p2):
        g = evaluate_in_posture(ps, iso)
        fpk, vpk = peak(f, np.abs(BatchOccupant(posture=iso.posture).response(ps.to_vector(), f)["stht"][0]))
        out["sets"][ps.name] = {**g, "stht_peak_hz": fpk, "stht_peak": vpk}
        rows.append(
            (
                ps.name,
                f"{100 * g['stht_magnitude']:.1f}",
                f"{100 * g['stht_phase']:.1f}",
                f"{100 * g['overall']:.2f}",
                f"{g['deviation_percent']:.2f}",
                f"{vpk:.3f} at {fpk:.2f} Hz",
            )
        )
    ft = iso.frequency_hz
    i = int(np.argmax(iso.magnitude["stht"]))
    h = [
        f"<h3>Second target: {_e(iso.name)}</h3>",
        "<p>The ISO 5982:2001 Annex C mean seat-to-head transmissibility (the standard's rational-function fit of "
        "its idealised values; seated erect without backrest, 0.5-20 Hz; coefficients from a third-party "
        f"transcription, trust <b>{_e(iso.trust or 'not stated')}</b>, see the file's header). Not synthetic model "
        "output, but not the study's measured data either. It has no apparent mass: the fit against it drops the "
        "two apparent-mass terms of Eq. (8) and its GOF is the mean of STHT magnitude and phase. Target peak "
        f"{iso.magnitude['stht'][i]:.2f} at {ft[i]:.2f} Hz (on its grid). Set <code>{_e(p2.name)}</code> was "
        f"fitted against it in its posture, {_e(iso.posture.label)} (<code>python -m orchestrator fit --target "
        f"iso5982</code>); set <code>{_e(params.name)}</code> is the one above, fitted against the synthetic "
        "target, evaluated here against ISO 5982 in the same posture.</p>",
        _table(
            ("parameter set", "STHT mag [%]", "STHT phase [%]", "overall [%]", "deviation [%]", "model STHT peak"),
            rows,
            (1, 2, 3, 4),
        ),
        _img(
            plot_biodynamic_responses(p2, iso, tmp / "fig4_iso5982.png"),
            f"Set {p2.name} against {iso.label} (ISO 5982:2001 Annex C mean STHT, trust {iso.trust}); the right "
            "panels show the model's apparent mass, which this target does not constrain.",
            "Fig. 4, ISO 5982 target",
        ),
    ]
    return "\n".join(h), out


# --- 3-4. sensitivity and transmissibility --------------------------------------------------


def _section_sensitivity(params, tmp) -> tuple:

    res = sensitivity(params)
    by = {r["label"]: r for r in res["parameters"]}
    h = [
        "<h2 id='sensitivity'>3. Sensitivity ranking (Fig. 5)</h2>",
        f"<p>One-at-a-time &plusmn;{100 * res['delta']:g} % on every parameter, effect on the STHT peak value "
        f"(Eq. (11)); baseline peak {res['baseline_peak']:.3f} at {res['baseline_peak_hz']:.2f} Hz.</p>",
    ]
    rows = [
        (
            by[lab]["rank"],
            lab,
            _num(100 * by[lab]["plus"] if by[lab]["plus"] is not None else None, "{:+.2f}"),
            _num(100 * by[lab]["minus"] if by[lab]["minus"] is not None else None, "{:+.2f}"),
        )
        for lab in res["ranking"][:12]
    ]
    h.append(_table(("rank", "parameter", "+20 % [%]", "-20 % [%]"), rows, (0, 2, 3)))
    c = res["study_comparison"]
    h.append(
        "<p>The study's most influential parameters and their rank here: "
        + ", ".join(f"{_e(lab)} ({c['our_ranks_of_study_parameters'][lab]})" for lab in c["study_most_influential"])
        + ".</p>"
    )
    h.append(
        _img(
            plot_sensitivity(res, tmp / "fig5.png"),
            "Fig. 5 analogue: change of the STHT peak per parameter group.",
            "Fig. 5",
        )
    )
    return "\n".join(h), res


def _section_svt(params, tmp) -> tuple:

    pk = segmental_peaks(params)
    h = [
        "<h2 id='svt'>4. Segmental transmissibility (Fig. 6)</h2>",
        "<p>Vertical seat-to-segment transmissibility, Eq. (12), backrest 24 deg, lower limbs included.</p>",
        _table(
            ("segment", "peak frequency [Hz]", "peak value [-]"),
            [(s, f"{pk[s]['peak_hz']:.2f}", f"{pk[s]['peak_value']:.3f}") for s in SEGMENTS],
            (1, 2),
        ),
        _img(plot_segmental_transmissibility(params, tmp / "fig6.png"), "Fig. 6 analogue.", "Fig. 6"),
    ]
    return "\n".join(h), {s: {"peak_hz": pk[s]["peak_hz"], "peak_value": pk[s]["peak_value"]} for s in SEGMENTS}


# --- 5. harmonic ride ----------------------------------------------------------------------


def _bands(b) -> str:
    return ", ".join(f"{lo:.2f}-{hi:.2f} Hz" for lo, hi in b) if b else "not exceeded"


def _section_ride(params_name, tmp, fast, say, fmu_paths) -> tuple:
    settings = RideStudySettings(
        params=params_name,
        n_frequencies=150 if fast else 300,
        cosim_frequencies=FAST_COSIM_FREQUENCIES if fast else RideStudySettings.cosim_frequencies,
    )
    res = run_ride_study(settings, progress=lambda m: say("  " + m), fmu_paths=fmu_paths)
    st = res["settings"]
    h = [
        "<h2 id='ride'>5. Harmonic ride study (Fig. 7)</h2>",
        f"<p>Passenger <code>{_e(res['parameter_set'])}</code> at {st['backrest_angle']:g} deg in the 7-DOF car "
        f"(SET_A), harmonic road of amplitude {1e3 * st['amplitude']:g} mm at the four wheels in phase (as the "
        f"study), {st['fmin']:g}-{st['fmax']:g} Hz. Lines: the monolithic coupled frequency response; markers: "
        "stepped-sine co-simulation through the road, vehicle and occupant FMUs (steady-state amplitude, "
        "least-squares sine fit over whole periods after the transient).</p>",
    ]
    if "agreement" in res:
        a = res["agreement"]
        rows = []
        for i, f in enumerate(res["cosim"]["frequency_hz"]):
            run = res["cosim"]["runs"][i]
            rows.append(
                [f"{f:g}", f"{1e3 * run['step_s']:g}", f"{run['stop_s']:.1f}"]
                + [f"{100 * a['segments'][s]['relative_difference'][i]:+.3f}" for s in a["segments"]]
            )
        h.append(
            f"<p>Co-simulation against the monolithic reference: largest difference "
            f"<b>{100 * a['max_abs']:.3f} %</b> (tolerance {100 * a['tolerance']:g} %, "
            f"{'met' if a['within_tolerance'] else 'NOT met'}).</p>"
        )
        h.append(
            _table(
                ["f [Hz]", "step [ms]", "simulated [s]"] + [f"{s} [%]" for s in a["segments"]],
                rows,
                tuple(range(3 + len(a["segments"]))),
            )
        )
    lo = res.get("lift_off") or {}
    if lo.get("first_hz") is not None:
        f_l = np.asarray(lo["frequency_hz"])[np.asarray(lo["lifted"], bool)]
        h.append(
            f"<p class='note'><b>Tyre lift-off.</b> From {lo['first_hz']:.2f} Hz ({f_l.min():.2f}-{f_l.max():.2f} Hz, "
            f"shaded in the figures) the {1e3 * st['amplitude']:g} mm input lifts a wheel: its dynamic tyre force "
            "amplitude exceeds the static wheel load (static loads "
            + ", ".join(f"{w} {v:.0f} N" for w, v in lo["static_load_n"].items())
            + f"). {_e(lo['note'])}.</p>"
        )
    h.append(
        _img(
            plot_ride_study(res, tmp / "fig7.png"),
            "Fig. 7 analogue: r.m.s. vertical acceleration of head, thorax, abdomen and pelvis against the old "
            "ISO 2631 4 h, 8 h and 16 h fatigue-decreased-proficiency curves (labelled as their data header "
            "asks: not verified against the withdrawn text).",
            "Fig. 7",
        )
    )
    fdp = res["fdp"]
    rows = []
    for s, row in fdp["segments"].items():
        pk = res["peaks"][s]
        rows.append(
            (
                s,
                f"{pk['rms_max']:.3f} at {pk['rms_max_hz']:.2f} Hz",
                _bands(row["exceeded"]["4h"]),
                _bands(row["exceeded"]["8h"]),
                _bands(row["exceeded"]["16h"]),
                row.get("allowed_exposure_text", "n/a"),
                f"{row.get('worst_frequency_hz', float('nan')):.2f}",
                f"{row.get('max_ratio_to_8h', float('nan')):.2f}",
            )
        )
    h.append(
        f"<p>Per segment: where each curve is exceeded, and the shortest allowed exposure ({_e(fdp['label'])}; "
        f"{_e(fdp['note'])}):</p>"
    )
    h.append(
        _table(
            (
                "segment",
                "max r.m.s. [m/s2]",
                "4 h curve exceeded",
                "8 h curve exceeded",
                "16 h curve exceeded",
                "allowed exposure",
                "at [Hz]",
                "ratio to 8 h curve",
            ),
            rows,
            (6, 7),
        )
    )
    pb = {s: row["per_band"] for s, row in fdp["segments"].items()}
    first = next(iter(pb.values()))
    if first["nominal_hz"]:
        rows = [[f"{fn:g}"] + [pb[s]["allowed_exposure"][i] for s in pb] for i, fn in enumerate(first["nominal_hz"])]
        h.append(
            "<details><summary>Allowed exposure per one-third-octave band (the harmonic input at each band "
            "centre; ISO 2631 module's <code>fdp_comparison</code>)</summary>"
            + _table(["band [Hz]"] + list(pb), rows, (0,))
            + "</details>"
        )
    iso = res["iso1997"]
    h.append(
        _img(
            plot_weighted(res, tmp / "fig7w.png"),
            "Wk-weighted r.m.s. against the ISO 2631-1:1997 comfort reactions (Annex C) and the health guidance "
            "caution zone (Annex B, Eq. (B.1)).",
            "weighted",
        )
    )
    rows = [
        (
            s,
            r["measured_at"].split(" (")[0],
            f"{r['aw_max']:.3f}",
            f"{r['aw_max_hz']:.2f}",
            ", ".join(r["comfort_at_max"]),
            _bands(r["uncomfortable_bands_hz"]),
            r["health_zone_at_exposure"] or "none: not a measuring point of the standard",
            "-" if r["health_caution_from_h"] is None else f"{60 * r['health_caution_from_h']:.1f} min",
        )
        for s, r in iso["segments"].items()
    ]
    h.append(
        _table(
            (
                "signal",
                "measured at",
                "max a_w [m/s2]",
                "at [Hz]",
                "comfort (Annex C)",
                "above 0.315 m/s2",
                f"health at {iso['exposure_hours']:g} h (B.1)",
                "caution zone from",
            ),
            rows,
            (2, 3),
        )
    )
    h.append(
        f"<p class='note'>{_e(iso['note'])} Exposure times below 10 min are outside Annex B's range and only "
        "indicate how far beyond the zone the harmonic input is.</p>"
    )
    return "\n".join(h), res


# --- 6. random road -----------------------------------------------------------------------


def random_ride_scenario(params_name=None, duration: float = 60.0) -> dict:
    """Scenario document of the random-road ride: ISO 8608 class C, 72 km/h,
    full car, the passenger at 24 deg, 1 ms step, 2 s discarded."""

    return {
        "title": "ISO 8608 class C road at 72 km/h",
        "experiment": {"start": 0.0, "stop": float(duration), "step": 0.001, "scheme": "gauss-seidel"},
        "fmus": {
            "road": {"fmu": "road", "role": "road"},
            "vehicle": {"fmu": "full_car", "role": "vehicle"},
            "occupant": {
                "fmu": "occupant",
                "role": "occupant",
                "parameters": {"parameter_set": str(resolve(params_name or "identified")), "backrest_angle": 24.0},
            },
        },
        "road": {"mode": "iso8608", "road_class": "C", "speed_kmh": 72.0, "seed": 0, "fade_in": 5.0},
        "iso2631": {"exposure_hours": 8.0, "discard_initial": 2.0},
    }


def _plot_random(res, iso, path):

    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    t = res.time
    k = t <= min(t[-1], 10.0)
    for s in SEGMENTS:
        ax[0].plot(t[k], res.columns[f"occupant.{s}_az"][k], lw=0.7, label=s)
    ax[0].plot(t[k], res.columns["vehicle.seat_az"][k], "k", lw=0.6, alpha=0.5, label="seat")
    ax[0].set_xlabel("time [s]")
    ax[0].set_ylabel("vertical acceleration [m/s2]")
    ax[0].set_title("first 10 s", fontsize=9)
    ax[0].legend(fontsize=7, ncol=5)
    ax[0].grid(alpha=0.3)
    c = fdp_curves()
    for s in list(SEGMENTS) + ["seat"]:
        sig = iso["signals"].get(f"{s}.z")
        if sig:
            b = sig["one_third_octave"]
            ax[1].loglog(b["nominal_hz"], b["rms"], "o-" if s != "seat" else "k.:", ms=3, lw=1, label=s)
    for lab, col in (("4h", "tab:orange"), ("8h", "tab:green"), ("16h", "tab:blue")):
        lv = c["levels"][lab]
        ax[1].loglog(c["frequency_hz"], lv, "--", color=col, lw=1, label=f"{lab} FDP (old ISO 2631)")
        ax[1].loglog(c["frequency_hz"], lv / 3.15, ":", color=col, lw=0.9, label=f"{lab} reduced comfort (FDP / 3.15)")
        ax[1].loglog(c["frequency_hz"], 2.0 * lv, "-.", color=col, lw=0.7, label=f"{lab} exposure limit (2 x FDP)")
    ax[1].set_xlim(0.5, 80)
    ax[1].set_xlabel("one-third-octave band [Hz]")
    ax[1].set_ylabel("band r.m.s., unweighted [m/s2]")
    ax[1].grid(True, which="both", alpha=0.3)
    ax[1].legend(fontsize=7, ncol=2)
    ax[1].set_title("band spectra against the old FDP curves (not verified data)", fontsize=9)
    fig.suptitle("Random road: ISO 8608 class C, 72 km/h, co-simulation of the three FMUs", fontsize=10)
    fig.tight_layout()
    return _savefig(fig, path)


def _section_random(params_name, tmp, fast, say, fmu_paths) -> tuple:

    duration = 10.0 if fast else 60.0
    sc = parse(random_ride_scenario(params_name, duration))
    fmu_paths = fmu_paths or resolve_fmus(sc)
    t0 = time.perf_counter()
    res = simulate(sc, fmu_paths=fmu_paths, progress=False, echo=False)
    wall = time.perf_counter() - t0
    if not res.complete:
        raise RuntimeError(f"random-road co-simulation did not complete: {res.error}")
    say(f"  random road: {res.steps} steps in {wall:.1f} s; evaluating ISO 2631-1")
    iso = evaluate_iso(sc, res)
    h = [
        "<h2 id='random'>6. Random-road ride: ISO 8608 class C at 72 km/h</h2>",
        f"<p>Co-simulation of the road (class C, seed 0, independent left and right tracks, fade-in over 5 m), "
        f"the full car and the passenger: {duration:g} s at a 1 ms communication step ({res.steps} steps, "
        f"{wall:.1f} s wall time); the first {sc.iso2631['discard_initial']:g} s are left out of the evaluation. "
        f"ISO 2631-1:1997, exposure {sc.iso2631['exposure_hours']:g} h: the seat signal is measured at the seat "
        f"surface, the standard's measuring point, and gets the comfort, health (Annex B) and Directive "
        f"2002/44/EC verdicts; the segments are evaluated by the study's method (the seat-surface weightings "
        f"and comfort factors applied to a segment's own acceleration), comfort only: the standard defines no "
        f"health criterion at a body segment.</p>",
    ]
    rows = []
    for name, r in iso["signals"].items():
        hl = r["health"] or {}
        d = hl.get("directive_2002_44_ec") or {}
        none = "-" if hl else "n/a (body segment)" if r["location"] == "body segment" else "n/a"
        rows.append(
            (
                name,
                r["measured_at"].split(" (")[0],
                r["weighting"],
                f"{r['aw']:.3f}",
                f"{r['vdv']:.3f}",
                f"{r['mtvv']:.3f}",
                f"{r['peak']:.2f}",
                f"{r['crest_factor']:.2f}",
                f"{r['mtvv_ratio']:.2f}",
                f"{r['vdv_ratio']:.2f}",
                ", ".join(r["comfort"]),
                hl["eq_B1"]["zone_code"] if hl else none,
                hl["eq_B2"]["zone_code"] if hl else none,
                f"{hl['vdv']['value']:.2f}: " + hl["vdv"]["zone_code"] if hl else none,
                f"{d['A8']:.3f}: {d['A8_status']}" if d else none,
                (r.get("fdp_1985") or {}).get("governing", {}).get("allowed_exposure", "-"),
                "; ".join(r.get("warnings", [])) or "none",
            )
        )
    h.append(
        "<div style='overflow-x:auto'>"
        + _table(
            (
                "signal",
                "measured at",
                "weighting",
                "a_w [m/s2]",
                "VDV [m/s1.75]",
                "MTVV [m/s2]",
                "peak [m/s2]",
                "crest factor",
                "MTVV/a_w",
                "VDV/(a_w T^1/4)",
                "comfort (Annex C)",
                "health B.1 zone",
                "health B.2 zone",
                "VDV at 8 h, zone",
                "Directive A(8)",
                "old FDP allowed",
                "warnings",
            ),
            rows,
            tuple(range(3, 10)),
        )
        + "</div>"
    )
    pts = iso.get("points", {})
    if pts:
        prow = []
        for p, r in pts.items():
            hl = r.get("health") or {}
            d = hl.get("directive_2002_44_ec") or {}
            prow.append(
                (
                    p,
                    _num(r.get("a_v_comfort"), "{:.3f}"),
                    ", ".join(r.get("comfort", [])),
                    _num(hl.get("a_v_health"), "{:.3f}"),
                    hl.get("governing_axis_rms", "-"),
                    (hl.get("eq_B1") or {}).get("zone_code", "-"),
                    (hl.get("eq_B2") or {}).get("zone_code", "-"),
                    (hl.get("vdv") or {}).get("zone_code", "-"),
                    f"{_num(d.get('A8'), '{:.3f}')}: {d.get('A8_status', '-')}",
                    "; ".join(r.get("warnings", [])) or "none",
                )
            )
        h.append(
            "<p>Per point, x and z combined: vibration total value a_v = sqrt(sum k^2 a_w^2) (clause 6.5) with "
            "the comfort and the health k factors; the health zones use the axis with the highest k a_w "
            "(7.2.3):</p>"
        )
        h.append(
            _table(
                (
                    "point",
                    "a_v comfort [m/s2]",
                    "comfort (Annex C)",
                    "a_v health [m/s2]",
                    "governing axis",
                    "health B.1",
                    "health B.2",
                    "VDV",
                    "Directive A(8) [m/s2]",
                    "warnings",
                ),
                prow,
                (1, 3),
            )
        )
    h.append(
        _img(
            _plot_random(res, iso, tmp / "random.png"),
            "Random road: vertical accelerations and their one-third-octave spectra against the old FDP curves.",
            "random road",
        )
    )
    zsig = {
        n: r["one_third_octave"] for n, r in iso["signals"].items() if n.endswith(".z") and r.get("one_third_octave")
    }
    if zsig:
        first = next(iter(zsig.values()))
        brows = [
            [f"{fn:g}"] + [f"{zsig[n]['rms'][i]:.4f}" if zsig[n]["rms"][i] is not None else "-" for n in zsig]
            for i, fn in enumerate(first["nominal_hz"])
        ]
        h.append(
            "<details><summary>One-third-octave band r.m.s., unweighted vertical [m/s2]</summary>"
            + _table(["band [Hz]"] + list(zsig), brows, tuple(range(len(zsig) + 1)))
            + "</details>"
        )
    h.append(f"<p class='note'>{_e(iso.get('note', ''))}</p>")
    summary = {
        name: {k: r[k] for k in ("aw", "vdv", "mtvv", "peak", "crest_factor")}
        | {
            "comfort": r["comfort"],
            "fdp_allowed": ((r.get("fdp_1985") or {}).get("governing") or {}).get("allowed_exposure"),
        }
        for name, r in iso["signals"].items()
    }
    return "\n".join(h), {"duration_s": duration, "steps": res.steps, "wall_s": wall, "signals": summary}


# --- 6b. the random ride and SEAT over an occupant ensemble ------------------------------------------------

#: the headline metrics of every signal in the ensemble section, with their units
_ENSEMBLE_SIGNAL_METRICS = (
    ("aw", "a_w", "m/s2"),
    ("vdv", "VDV", "m/s1.75"),
    ("mtvv", "MTVV", "m/s2"),
    ("peak", "peak", "m/s2"),
    ("crest_factor", "crest factor", "-"),
    ("comfort_value", "comfort k a_w", "m/s2"),
)


def _band_cell(m, fmt="{:.4g}") -> str:
    """``median [p5 - p95]`` of one summary metric."""
    return f"{fmt.format(m['median'])} [{fmt.format(m['p5'])} - {fmt.format(m['p95'])}]"


def _ensemble_run(doc, title, ensemble, tmp, workers, standalone, name, say):
    """Run the scenario document ``doc`` once per member of ``ensemble``
    through the sweep machinery (:func:`orchestrator.apps.ensemble.run_ensemble_study`)
    in ``tmp/name``; returns the ensemble summary."""
    from orchestrator.apps.ensemble import run_ensemble_study
    from orchestrator.apps.executors import make_executor
    from orchestrator.apps.study import parse as parse_study
    from ridecomfort_analysis.ensembles import resolve_ensemble

    st = parse_study(
        {"study": {"title": title, "ensemble": {"manifest": str(resolve_ensemble(ensemble).resolve())}}, "base": doc}
    )
    ex = make_executor("local", workers, None)
    say(f"  {title}: {len(st.cases)} members on {ex.describe()}")
    return run_ensemble_study(st, tmp / name, ex, progress=False, standalone=standalone)


def _section_ensemble(params_name, ensemble, tmp, fast, say, workers=None, standalone=False, duration=None) -> tuple:
    """Section 6b: the random-road ride (section 6) and the cushion seat's
    ride (section 7) once per member of an occupant ensemble, every ISO
    2631-1 metric, SEAT and exposure time as the median and the 5/95 % band,
    and the figures with the bands."""
    from orchestrator.apps import shipped

    duration = duration or (10.0 if fast else 60.0)
    ride = random_ride_scenario(params_name, duration)
    ride["iso2631"]["discard_initial"] = min(float(ride["iso2631"]["discard_initial"]), duration / 2)
    d = _ensemble_run(ride, "random road over the ensemble", ensemble, tmp, workers, standalone, "ens_ride", say)
    seat_doc = tomllib.loads(shipped.scenario("cushion_seat").read_text())
    seat_doc["experiment"]["stop"] = float(duration)
    seat_doc["iso2631"]["discard_initial"] = min(float(seat_doc["iso2631"]["discard_initial"]), duration / 2)
    # the seat has no standalone export: its ride runs the pythonfmu FMUs
    ds = _ensemble_run(seat_doc, "cushion seat over the ensemble", ensemble, tmp, workers, False, "ens_seat", say)
    return _ensemble_html(d, ds, ensemble, duration)


def _ensemble_html(d, ds, ensemble, duration) -> tuple:
    """Section 6b's HTML and numbers from the ride's ensemble summary ``d``
    and the cushion seat's ``ds`` (:func:`orchestrator.apps.ensemble.summarise_study`)."""
    (g,) = d["groups"]
    m = g["metrics"]
    signals = sorted(
        {c.rsplit(".", 1)[0] for c in m if c.count(".") == 2 and c.endswith(".aw")},
        key=lambda n: (n.startswith("seat"), n),
    )
    rows = [
        [sig, *(_band_cell(m[f"{sig}.{k}"]) if f"{sig}.{k}" in m else "-" for k, _l, _u in _ENSEMBLE_SIGNAL_METRICS)]
        for sig in signals
    ]
    health = [(c, _band_cell(v)) for c, v in m.items() if ".health." in c or c.endswith(("a_v_comfort", "a_v_health"))]
    exposure = [
        (c, _band_cell(v)) for c, v in m.items() if c.endswith(("_h", "hours_to_A8_action", "hours_to_A8_limit"))
    ]
    (gs,) = ds["groups"]
    seat_rows = [(c, _band_cell(v, "{:.2f}")) for c, v in gs["metrics"].items() if c.endswith("_percent")]
    figures = {os.path.basename(p): p for p in d.get("plots", [])}
    h = [
        "<h2 id='ensemble'>6b. The ride over an occupant ensemble: median and 5/95 % band</h2>",
        f"<p>The random-road ride of section 6 ({duration:g} s) and the cushion seat's ride of section 7 "
        f"(<code>cushion_seat</code>, {duration:g} s) run once per member of the ensemble "
        f"<code>{_e(str(ensemble))}</code> ({g['members']} parameter sets of the occupant, about "
        f"<code>{_e(str(d.get('of')))}</code>; {d['ok']} + {ds['ok']} runs ok, {d['failed'] + ds['failed']} failed) "
        f"through the sweep machinery; every number is the median over the members and, in brackets, "
        f"their 5 % and 95 % values. The band is {_e(d['what_the_band_is'])}. Method: {_e(d['method'])}.</p>",
        "<h3>ISO 2631-1, every evaluated signal</h3>",
        _table(["signal", *(f"{lab} [{u}]" for _k, lab, u in _ENSEMBLE_SIGNAL_METRICS)], rows),
        "<h3>SEAT (ISO 10326-1), cushion seat</h3>",
        _table(("metric", "median [5 % - 95 %] [%]"), seat_rows) if seat_rows else "<p>no SEAT result</p>",
        "<h3>Exposure times</h3>",
        "<p>Hours to the Directive 2002/44/EC action and limit values at the seat surface "
        "(<code>A(8) = a sqrt(T / 8 h)</code> solved for T) and the old FDP allowed exposure (withdrawn "
        "curves).</p>",
        _table(("metric", "median [5 % - 95 %] [h]"), exposure),
        "<h3>Health (Annex B), Directive and point values</h3>",
        _table(("metric", "median [5 % - 95 %]"), health),
        "<details><summary>Every numeric metric of the ride over the ensemble</summary>"
        + _table(("metric", "median [5 % - 95 %]"), [(c, _band_cell(v)) for c, v in m.items()])
        + "</details>",
    ]
    for name, caption in (
        (
            "ensemble_comfort.png",
            "Comfort values k a_w over the ensemble: the bars the median, the whiskers the "
            "5/95 % band, over the Annex C ranges.",
        ),
        (
            "ensemble_transmissibility.png",
            "The members' seat-to-head transmissibility at 24 deg: median and "
            "shaded 5/95 % band; dashed the set the ensemble is about.",
        ),
    ):
        if name in figures:
            h.append(_img(Path(figures[name]), caption, name.removesuffix(".png").replace("_", " ")))
    out = {
        "members": g["members"],
        "ok": d["ok"] + ds["ok"],
        "failed": d["failed"] + ds["failed"],
        "metrics": m,
        "seat_metrics": gs["metrics"],
        "wall_s": d.get("wall_time_s", 0.0) + ds.get("wall_time_s", 0.0),
    }
    return "\n".join(h), out


# --- 7. claims -------------------------------------------------------------------------------


# --- 7. seats --------------------------------------------------------------------------------------


def _section_occupants(params_name, fast) -> tuple:
    """Every occupant of the shipped two-occupant scenario
    (``driver_and_rear_passenger``: driver on seat point 1, rear passenger on
    4): ISO 2631-1 a_w (Wk, vertical) of each one's seat surface, head and
    pelvis, from the extended monolithic reference (every occupant in one
    linear system; the co-simulation's agreement with it per occupant is in
    ``docs/orchestrator.md``)."""
    from orchestrator.apps import shipped
    from orchestrator.apps.reference import simulate_places_reference
    from ridecomfort_analysis.iso2631 import evaluate

    doc = tomllib.loads(shipped.scenario("driver_and_rear_passenger").read_text())
    duration = 10.0 if fast else 60.0
    doc["experiment"]["stop"] = duration
    sc = parse(doc)
    for o in sc.role("occupant"):
        if params_name:
            sc.fmus[o].parameters["parameter_set"] = params_name
    t, by_occupant, _ = simulate_places_reference(sc, resolve_fmus(sc), segments=("head", "pelvis"))
    keep = t >= sc.iso2631["discard_initial"]
    fs = 1.0 / (t[1] - t[0])
    rows, out = [], {}
    for o, ref in by_occupant.items():
        aw = {k: evaluate(ref[f"{k}_az"][keep], fs, "Wk", "z")["aw"] for k in ("seat", "head", "pelvis")}
        out[o] = {"seat_point": sc.fmus[o].seat_point, **{f"{k}_aw": v for k, v in aw.items()}}
        rows.append((o, str(sc.fmus[o].seat_point), f"{aw['seat']:.3f}", f"{aw['head']:.3f}", f"{aw['pelvis']:.3f}"))
    h = [
        "<h3>Several occupants</h3>",
        "<p>The shipped two-occupant ride (<code>driver_and_rear_passenger</code>: the four-seat full car, "
        f"class C at 72 km/h, {duration:g} s, the first {sc.iso2631['discard_initial']:g} s left out), each "
        "occupant directly on its seat point, from the extended monolithic reference; the vertical weighted "
        "r.m.s. (Wk) per occupant. In a run, <code>summary.json</code> gives each one's full ISO 2631-1 results "
        "under <code>occupants</code>, a sweep's table under <code>occupants.&lt;name&gt;.</code> columns.</p>",
        _table(
            ("occupant", "seat point", "seat a_w [m/s2]", "head a_w [m/s2]", "pelvis a_w [m/s2]"),
            rows,
            (1, 2, 3, 4),
        ),
    ]
    return "\n".join(h), out


def _published_cell(published: list) -> str:
    """One table cell: each published seat figure with a number, the preset's
    value, the bounds, inside or not, and the trust of its source."""
    names = {"resonance_frequency": "resonance", "isolation_onset": "attenuates from"}
    parts = []
    for r in published:
        if r["value_hz"] is None:
            parts.append(f"{names.get(r['quantity'], r['quantity'])}: none published found")
            continue
        lo = "" if r["lower_hz"] is None else f"{r['lower_hz']:g}-"
        verdict = {True: "inside", False: "OUTSIDE", None: "-"}[r["inside"]]
        got = "-" if r["model_hz"] is None else f"{r['model_hz']:.2f} Hz"
        parts.append(
            f"{names.get(r['quantity'], r['quantity'])} {got} against {lo}{r['upper_hz']:g} Hz: {verdict} ({r['trust']})"
        )
    return "; ".join(parts) or "-"


def _section_seats(params_name, tmp, fast) -> tuple:
    """The three seat presets under the passenger: transmissibility (core,
    :func:`ridecomfort_core.coupled.seat_response`) and SEAT on the shipped
    class C seat scenario from its monolithic reference (the co-simulation's
    agreement with it is in ``fmus/seat/README.md``)."""
    from orchestrator.apps import shipped
    from orchestrator.apps.reference import simulate_reference
    from orchestrator.apps.run import published_comparison
    from ridecomfort_analysis.iso2631 import seat_value
    from ridecomfort_core.coupled import Place, seat_response
    from ridecomfort_core.seat import SEAT_PRESETS, SeatModel

    occ = OccupantModel(load_parameters(params_name), backrest_angle=24.0)
    f = np.linspace(0.5, 20.0, 781)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    rows, out = [], {}
    duration = 10.0 if fast else 60.0
    for preset in ("rigid", "cushion", "suspension"):
        T = np.abs(seat_response(Place(None, SeatModel(SEAT_PRESETS[preset]), occ), f)["transmissibility"])
        ax.plot(f, T, label=preset)
        doc = tomllib.loads(shipped.scenario("cushion_seat").read_text())
        doc["fmus"]["seat"]["parameters"]["preset"] = preset
        doc["experiment"]["stop"] = duration
        sc = parse(doc)
        if params_name:
            sc.fmus["occupant"].parameters["parameter_set"] = params_name
        t, ref, _ = simulate_reference(sc, resolve_fmus(sc))
        keep = t >= sc.iso2631["discard_initial"]
        fs = 1.0 / (t[1] - t[0])
        rms = seat_value(ref["seat_pan_az"][keep], ref["seat_az"][keep], fs)
        vdv = seat_value(ref["seat_pan_az"][keep], ref["seat_az"][keep], fs, measure="vdv")
        i = int(np.argmax(T))
        peak = "-" if preset == "rigid" else f"{f[i]:.2f} Hz, {T[i]:.2f}"
        published = published_comparison(preset, f, T)
        rows.append((preset, peak, _published_cell(published), f"{rms:.1f}", f"{vdv:.1f}"))
        out[preset] = {
            "resonance_hz": float(f[i]),
            "peak": float(T[i]),
            "seat_rms_percent": rms,
            "seat_vdv_percent": vdv,
            "published": published,
        }
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|seat-pan surface z / floor z| [-]")
    ax.set_title("Seat transmissibility with the passenger (vertical)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    path = _savefig(fig, tmp / "seats.png")
    h = [
        "<h2 id='seats'>7. Seats between car and passenger</h2>",
        "<p>The seat FMU's presets under the passenger (<code>fmus/seat/README.md</code>; the cushion's and the "
        "suspension's values are ASSUMPTIONS, no measured seat was at hand): the vertical transmissibility from "
        "the floor (the car's seat point) to the seat-pan surface, from the core, and SEAT (ISO 10326-1: the "
        "Wk-weighted seat-surface r.m.s. or VDV over the floor's) on the ISO 8608 class C road at 72 km/h "
        f"({duration:g} s, the first {sc.iso2631['discard_initial']:g} s left out) from the monolithic "
        "reference of car, seat and passenger. The co-simulation agrees with it to about 1-2 % at 1 ms.</p>",
        _table(
            ("preset", "resonance, peak |T|", "against published figures", "SEAT r.m.s. [%]", "SEAT VDV [%]"),
            rows,
            (3, 4),
        ),
        "<p>Published figures: <code>ridecomfort_analysis/data/seat_resonance_published.csv</code>, where each was read "
        "and how far to trust it. The cushion's is a secondary quote of an unidentified paper (conventional seats "
        "resonate around 4 Hz, attenuate above about 6 Hz; the 3.5-4.5 Hz band is our reading of 'around'); for "
        "a suspension seat's resonance no published number was found, so the suspension preset's 2 Hz is an "
        "assumption.</p>",
        _img(path, "Floor-to-seat-surface transmissibility of the three presets with the passenger.", "seats"),
    ]
    return "\n".join(h), out


#: the claims table's verdicts
VERDICTS = ("agrees", "differs", "not comparable")


def _claims(model, fit, sens, svt, ride, random_ride=None) -> list:
    """The study's claims against ours, each with a verdict: ``agrees``,
    ``differs`` (with the difference explained) or ``not comparable`` (the
    two numbers are not measures of the same thing: other data, another
    posture; the explanation says why)."""
    rows = []

    rec = fit["fit"]
    synthetic = rec.get("target", "target_stht_am_br1998.csv") + (
        " (SYNTHETIC)" if rec.get("target_synthetic", "yes") == "yes" else ""
    )
    from_set = f"parameter set fitted against {synthetic}"

    def add(claim, study, ours, agrees, diff="", target=from_set, comparable=True):
        verdict = ("agrees" if agrees else "differs") if comparable else "not comparable"
        rows.append(
            {
                "claim": claim,
                "study": study,
                "ours": ours,
                "verdict": verdict,
                "agrees": verdict == "agrees",
                "difference": diff,
                "target": target,
            }
        )

    add(
        "passenger model size",
        "32 DOF, 224 decision variables (16 masses + 26 x 4 + 26 x 4)",
        f"{model['occupant_dof']} DOF; 112 free values (10 masses, 17 connection groups x 6) after left/right "
        "equality and kxz = kzx",
        model["occupant_dof"] == 32,
        "same model; we count the decision variables after the Eq. (9) equalities, which the study states as "
        "constraints on its 224",
    )
    g = fit["fit"].get("gof_overall")
    posture = fit["fit"].get("posture", "")
    add(
        "goodness of fit at 24 deg (Eq. (10))",
        "95.10 % (against its measured data, backrest at 24 deg)",
        _num(100 * g if g else None, "{:.2f} %") + f" (against the SYNTHETIC target, in its posture: {posture})",
        False,
        "the study's GOF is against measured subjects leaning on a backrest at 24 deg; ours against the smooth "
        "response of a 4-DOF model without a backrest, fitted in that posture: a GOF against another curve, "
        "of another posture, says nothing about how close the two fits are",
        synthetic,
        comparable=False,
    )
    dev = {
        r["backrest_angle_deg"]: r["deviation_percent"]
        for r in fit["configurations"]
        if r["lower_limbs"] and r["backrest_angle_deg"] is not None
    }
    study_dev = STUDY_FIGURES["deviation_percent"]
    best_ours = min(dev, key=dev.get)
    add(
        "deviation 100 - GOF at 0 / 18 / 21 / 24 deg (best backrest angle)",
        " / ".join(f"{study_dev[a]:.2f}" for a in STUDY_ANGLES) + " % (best at 21 deg)",
        " / ".join(f"{dev[a]:.2f}" for a in STUDY_ANGLES) + f" % (best at {best_ours:g} deg)",
        False,
        "the study fitted measured data taken at each backrest angle; our target has no backrest at all, so at "
        "every angle our model carries backrest contacts (held at the prior, not identified) that the target "
        "never had: which angle fits best is a property of that prior, not a finding to set beside the study's",
        synthetic,
        comparable=False,
    )
    sec = fit.get("second_target")
    if sec:
        name = SECOND_TARGET["params"]
        g2 = sec["sets"].get(name)
        if g2:
            add(
                "deviation 100 - GOF at 0 deg, against a documented target",
                f"{study_dev[0.0]:.2f} % (against its measured data at a vertical backrest, STHT and AM)",
                f"{g2['deviation_percent']:.2f} % (set {name} fitted without a backrest, the target's posture; "
                f"STHT only); model STHT peak {g2['stht_peak']:.2f} at {g2['stht_peak_hz']:.2f} Hz",
                False,
                "different data (the standard's smooth mean STHT, not the study's subjects), another posture (no "
                "backrest, not a vertical one) and other terms (STHT only, no apparent mass): the deviations are "
                "of different quantities",
                f"{sec['target']} (ISO 5982:2001 Annex C mean STHT, trust {sec['trust']})",
                comparable=False,
            )
    r = fit["stht_resonance_hz"]
    ok = abs(r["excluded"] - 4.0) <= 0.75 and abs(r["included"] - 5.0) <= 0.75
    add(
        "primary STHT resonance without / with lower limbs",
        "about 4 Hz / 5 Hz",
        f"{r['excluded']:.2f} Hz / {r['included']:.2f} Hz",
        ok,
        "" if ok else "the resonance shift with the lower limbs differs from the study's",
    )
    top = sens["ranking"][:6]
    both = [lab for lab in top if lab in STUDY_FIGURES["most_influential"]]
    ranks = sens["study_comparison"]["our_ranks_of_study_parameters"]
    add(
        "most influential parameters on the STHT peak",
        ", ".join(STUDY_FIGURES["most_influential"]),
        "our top 6: "
        + ", ".join(top)
        + "; our ranks of the study's: "
        + ", ".join(f"{k} {v}" for k, v in ranks.items()),
        len(both) >= 4,
        ""
        if len(both) >= 4
        else f"only {len(both)} of the study's six are in our top six: our parameters were "
        "identified against a different (synthetic) target, so different connections carry the resonance",
    )
    by = {p["label"]: p for p in sens["parameters"]}
    med = {}
    for grp in ("kzz", "kxx", "kxz", "czz", "cxx", "cxz"):
        med[grp] = float(np.median([p["score"] for p in by.values() if p["group"] == grp]))
    ok = min(med["kzz"], med["czz"]) > max(med["kxx"], med["kxz"], med["cxx"], med["cxz"])
    add(
        "vertical parameters more influential than fore-aft and cross-coupled",
        "yes",
        "median |effect| per group: " + ", ".join(f"{k} {100 * v:.3f} %" for k, v in med.items()),
        ok,
        "" if ok else "not in every group: see the Fig. 5 panels",
    )
    band = STUDY_FIGURES["svt_band_hz"]
    inband = all(band[0] <= svt[s]["peak_hz"] <= band[1] for s in SEGMENTS)
    add(
        "segmental transmissibility peaks between 4 and 6 Hz",
        "4-6 Hz, all four segments",
        ", ".join(f"{s} {svt[s]['peak_hz']:.2f} Hz" for s in SEGMENTS),
        inband,
    )
    hi = max(SEGMENTS, key=lambda s: svt[s]["peak_value"])
    lo = min(SEGMENTS, key=lambda s: svt[s]["peak_value"])
    add("head highest at resonance", "head", f"{hi} ({svt[hi]['peak_value']:.2f})", hi == "head")
    add(
        "abdomen lowest at resonance",
        "abdomen",
        f"{lo} ({svt[lo]['peak_value']:.2f}); abdomen {svt['abdomen']['peak_value']:.2f}",
        lo == "abdomen",
        ""
        if lo == "abdomen"
        else f"in our model the {lo}, next to the seat, moves least relative to it; the "
        "study's abdomen may carry the backrest (lumbar) support more stiffly than ours",
    )
    sig = (random_ride or {}).get("signals", {})
    for row in ride["comparison"]:
        diff = row["difference"]
        seg = row["claim"].split(":", 1)[0]
        allowed = (sig.get(f"{seg}.z") or {}).get("fdp_allowed")
        if "discomfort after" in row["claim"] and not row["agrees"] and allowed:
            diff += (
                f". For scale: on the ISO 8608 class C road at 72 km/h (section 6) the same curves allow the {seg} "
                f"{allowed}, i.e. hours as in the study's verdict - the study's 4-8 h are of the order of a realistic "
                "road, not of a 25 mm sine"
            )
        rows.append(
            {
                "claim": "ride: " + row["claim"],
                "study": row["study"],
                "ours": row["ours"],
                "verdict": "agrees" if row["agrees"] else "differs",
                "agrees": bool(row["agrees"]),
                "difference": diff,
                "target": f"co-simulation with the {from_set}",
            }
        )
    return rows


def _section_claims(rows) -> str:
    h = [
        "<h2 id='claims'>8. The study's claims against ours</h2>",
        "<p>Point by point; where we disagree, the difference and its likely reason. Sources: the study's text "
        "(<code>../shared/source-study</code>) as summarised in the project's reference README.</p>",
        "<p>The column <i>our number from</i> says which identification target each of our numbers comes "
        "from: directly (a goodness of fit against it) or through the parameter set fitted against it.</p>",
        "<table><tr><th>#</th><th>claim</th><th>study</th><th>ours</th><th>our number from</th><th>verdict</th>"
        "<th>difference</th></tr>",
    ]
    for i, r in enumerate(rows, 1):
        cls = {"agrees": "agree", "differs": "differ", "not comparable": "nocompare"}[r["verdict"]]
        h.append(
            f"<tr class='{cls}'><td class='num'>{i}</td><td>{_e(r['claim'])}</td><td>{_e(r['study'])}</td>"
            f"<td>{_e(r['ours'])}</td><td>{_e(r.get('target', ''))}</td>"
            f"<td>{_e(r['verdict'])}</td><td>{_e(r['difference'])}</td></tr>"
        )
    h.append("</table>")
    count = {v: sum(r["verdict"] == v for r in rows) for v in VERDICTS}
    h.append(
        f"<p>Of {len(rows)} claims: {count['agrees']} agree, {count['differs']} differ, "
        f"{count['not comparable']} cannot be compared (other data or another posture; the row says why).</p>"
    )
    return "\n".join(h)


# --- the report --------------------------------------------------------------------------------


#: the file :func:`build_report` writes into its folder
REPORT_FILE = "report.html"


def build_report(
    out_dir="build/report",
    fast: bool = False,
    progress=print,
    params=None,
    target=None,
    fmu_paths=None,
    ensemble=None,
    workers=None,
    standalone: bool = False,
) -> ReportResult:
    """Build ``out_dir/report.html``; returns a :class:`ReportResult`.

    ``progress``: callable taking a message (default ``print``; ``None``: silent).
    ``params``: parameter set name or TOML file (default: the identified set);
    ``target``: target CSV (default: the shipped synthetic one).
    ``ensemble``: an occupant ensemble (a shipped name such as
    ``identified``, or a manifest or its folder): section 6b runs the random
    ride and the cushion seat's ride once per member (on ``workers`` local
    processes; ``standalone``: the ride's built-in FMUs as standalone C FMUs)
    and gives every ISO 2631-1 metric, SEAT and exposure time as median and
    5/95 % band, with the figures' bands.

    ``out_dir`` is claimed for the whole build (:class:`ridecomfort_analysis.outputs.OutputFolder`,
    kind ``report``): a folder in use by another report, holding another
    command's output, or a ``report.html`` ridecomfort did not write is
    refused before the work starts.
    """
    if ensemble is not None:
        from ridecomfort_analysis.ensembles import load_ensemble

        load_ensemble(ensemble)  # refused before any work
    with OutputFolder(out_dir, "report", "report output folder") as folder:
        folder.check_writable([REPORT_FILE])
        return _build_report(folder, fast, progress, params, target, fmu_paths, (ensemble, workers, standalone))


def _build_report(folder, fast, progress, params, target, fmu_paths, ens=(None, None, False)) -> ReportResult:
    say = progress or (lambda m: None)
    t_all = time.perf_counter()
    out_dir = folder.path
    timings = {}
    p = load_parameters(params)
    p_path = resolve(params)
    tg = load_target(target)
    sections = []
    with tempfile.TemporaryDirectory(prefix="rc_report_") as tmp:
        tmp = Path(tmp)

        def step(n, label, fn, *a):
            say(f"[{n}/8] {label} ...")
            t0 = time.perf_counter()
            out = fn(*a)
            timings[label] = time.perf_counter() - t0
            say(f"[{n}/8] {label}: {timings[label]:.1f} s")
            return out

        h1, model = step(1, "model and topology", _section_model, p, tmp)
        h2, fit = step(2, "identified parameters and fit", _section_fit, p, p_path, tg, tmp)
        h3, sens = step(3, "sensitivity", _section_sensitivity, p, tmp)
        h4, svt = step(4, "segmental transmissibility", _section_svt, p, tmp)
        h5, ride = step(5, "harmonic ride study", _section_ride, params, tmp, fast, say, fmu_paths)
        h6, rnd = step(6, "random-road ride", _section_random, params, tmp, fast, say, fmu_paths)
        ensemble = {}
        if ens[0] is not None:
            h6b, ensemble = step(
                6, "ride over the ensemble", _section_ensemble, params, ens[0], tmp, fast, say, *ens[1:]
            )
            h6 += h6b
        h7, seats = step(7, "seats", _section_seats, params, tmp, fast)
        h7b, occupants = step(7, "several occupants", _section_occupants, params, fast)
        h7 += h7b
        say("[8/8] claims table ...")
        claims = _claims(model, fit, sens, svt, ride, rnd)
        h8 = _section_claims(claims)
        sections = [h1, h2, h3, h4, h5, h6, h7, h8]
    seconds = time.perf_counter() - t_all
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    toc = "".join(
        f"<li><a href='#{a}'>{_e(t)}</a></li>"
        for a, t in (
            ("model", "Model and topology"),
            ("fit", "Identified parameters and fit (Fig. 4)"),
            ("sensitivity", "Sensitivity (Fig. 5)"),
            ("svt", "Segmental transmissibility (Fig. 6)"),
            ("ride", "Harmonic ride study (Fig. 7)"),
            ("random", "Random-road ride, ISO 2631-1"),
            *((("ensemble", "The ride over an occupant ensemble"),) if ensemble else ()),
            ("seats", "Seats between car and passenger"),
            ("claims", "The study's claims against ours"),
        )
    )
    flag = (
        f"<p class='synthetic'>The identification target {_e(tg.name)} is SYNTHETIC: every fit shown is against "
        "it, not against measured human data.</p>"
        if tg.synthetic
        else ""
    )
    timing_rows = [(k, f"{v:.1f}") for k, v in timings.items()] + [("total", f"{seconds:.1f}")]
    doc = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>ridecomfort report</title>
<style>{_CSS}</style></head><body>
<h1>Ride comfort of a seated passenger: the study reproduced</h1>
<p>Reproduction of <i>Ride comfort and segmental vibration transmissibility analysis of an automobile passenger
model under whole body vibration</i> (2023) with the open <b>ridecomfort</b> components (FMI co-simulation).
Built {stamp} from commit {_e(_git_commit())}{" in FAST mode (shorter runs, for tests)" if fast else ""};
occupant parameter set <code>{_e(p.name)}</code>.</p>
{flag}
<ol>{toc}</ol>
{"".join(sections)}
<h2>Build</h2>
{_table(("section", "seconds"), timing_rows, (1,))}
<p class="note">All quantities SI. Reference data and their provenance: <code>ridecomfort_analysis/data/*.csv</code> headers.
The old ISO 2631 curves are not verified against the withdrawn standard; the Annex C comfort ranges are as widely
reproduced, not checked against the standard's text.</p>
</body></html>
"""

    folder.expect(REPORT_FILE)
    path = atomic_write_text(out_dir / REPORT_FILE, doc)
    folder.record(REPORT_FILE)
    say(f"report written to {path} ({path.stat().st_size / 1e6:.1f} MB) in {seconds:.1f} s")
    return ReportResult(
        path=path,
        seconds=seconds,
        timings=timings,
        claims=claims,
        ride={"agreement_max_abs": ride.get("agreement", {}).get("max_abs")},
        random_ride=rnd,
        seats=seats,
        occupants=occupants,
        ensemble=ensemble,
    )
