"""Figures in the manner of the source study's Figs. 4, 5 and 6.

* :func:`plot_biodynamic_responses` (Fig. 4): STHT and apparent mass,
  magnitude and phase, target against model without a backrest and at
  backrest angles 0/18/21/24 deg, with and without lower limbs; the curve in
  the target's own posture is drawn thick. The target is named in the title
  and flagged when synthetic.
* :func:`plot_sensitivity` (Fig. 5): one panel per parameter group, the
  +/-delta change of the STHT peak value (Eq. (11)).
* :func:`plot_segmental_transmissibility` (Fig. 6): seat-to-head, -thorax,
  -abdomen and -pelvis vertical transmissibility (Eq. (12)) with each peak's
  frequency and value annotated.

Every function writes a PNG atomically (temporary file, then rename) and
returns its path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ridecomfort_analysis.atomic import atomic_path
from ridecomfort_core.batch import BatchOccupant
from ridecomfort_core.occupant import Posture

__all__ = ["peak", "plot_biodynamic_responses", "plot_segmental_transmissibility", "plot_sensitivity"]

ANGLES = (0.0, 18.0, 21.0, 24.0)
#: the Fig. 4 analogue's postures: no backrest, then the study's angles
FIGURE_ANGLES = (None, *ANGLES)


def _posture_like(target, angle) -> Posture:
    """The posture at backrest ``angle`` (None: no backrest) with the target's feet and hands."""
    tp = getattr(target, "posture", None)
    return Posture(angle, tp.feet, tp.hands) if tp is not None else Posture(angle)


#: the matplotlib backend of a Jupyter kernel (ipykernel sets MPLBACKEND to it): kept, for the Figures the
#: Python API returns to show there; it draws off screen as Agg does
_INLINE_BACKEND = "module://matplotlib_inline.backend_inline"


def _plt():
    """matplotlib.pyplot on the Agg backend (no window, also in a forked
    child), the backend's module imported too (on the first figure
    otherwise: in each forked child that draws one, when the parent imported
    pyplot for them); or on Jupyter's inline backend inside a kernel."""
    import os

    import matplotlib

    if os.environ.get("MPLBACKEND") != _INLINE_BACKEND:
        matplotlib.use("Agg")
        import matplotlib.backends.backend_agg
    import matplotlib.pyplot as plt

    return plt


#: zlib level of the PNG files: 3 encodes in about two thirds of the default's (6) time, files a few per cent larger
PNG_COMPRESS_LEVEL = 3


def _save(fig, path):
    """Write ``fig`` to the PNG ``path`` atomically at 120 dpi, drawn once,
    and close it; returns the path. With ``path`` ``None``: closes it in
    pyplot (it is not shown twice in Jupyter) and returns the Figure itself
    (the Python API's figures, drawn in memory)."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    if path is None:
        _plt().close(fig)
        return fig
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"plot file must end in .png, got {str(path)!r}")
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        # what tight_layout leaves behind: the layout is done, and savefig would draw the figure once more
        # (without output) for a layout engine that does nothing
        fig.set_layout_engine(None)
    try:
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=120, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    finally:
        _plt().close(fig)
    return path


def _place(fig, left: float, right: float, bottom: float, top: float, wgap: float = 0.0, hgap: float = 0.0):
    """Put ``fig``'s grid of axes at fixed margins [in] from the figure's
    edges, ``wgap`` and ``hgap`` [in] between columns and rows: what
    ``tight_layout`` computes from every label's drawn extent, without
    drawing them (the callers' margins hold their labels and titles)."""
    w, h = fig.get_size_inches()
    rows, cols = fig.axes[0].get_gridspec().get_geometry()
    aw = (w - left - right - (cols - 1) * wgap) / cols
    ah = (h - bottom - top - (rows - 1) * hgap) / rows
    fig.subplots_adjust(
        left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h, wspace=wgap / aw, hspace=hgap / ah
    )


def _plain_log_ticks(ax) -> None:
    """Label a log-log axes' decades as plain numbers (``0.1``, ``10``,
    ``1e-05``) rather than the default's mathtext powers of ten, whose parser
    costs about 0.2 s to build in every process that draws one; minor ticks
    (and their grid lines) at 2 and 5 times each decade rather than at every
    integer multiple (each tick is a few artists, a few ms to make)."""
    from matplotlib.ticker import FuncFormatter, LogFormatter, LogLocator

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        axis.set_minor_formatter(LogFormatter(labelOnlyBase=False))


def peak(f, magnitude):
    """Frequency [Hz] and value of the largest magnitude, refined by a
    parabola through the three samples around the largest one."""
    f = np.asarray(f, dtype=float)
    y = np.asarray(magnitude, dtype=float)
    i = int(np.argmax(y))
    if 0 < i < len(y) - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            d = 0.5 * (y0 - y2) / den
            h = 0.5 * (f[i + 1] - f[i - 1])
            return float(f[i] + d * h), float(y1 - 0.25 * (y0 - y2) * d)
    return float(f[i]), float(y[i])


def _unwrapped_deg(z):
    return np.rad2deg(np.unwrap(np.angle(z), axis=-1))


def plot_biodynamic_responses(params, target, path, angles=FIGURE_ANGLES, f=None):
    """Fig. 4 analogue. ``angles`` [deg] (None: no backrest contact); feet
    and hands as the target's posture. ``f`` [Hz] defaults to a fine grid
    over the target's range."""
    plt = _plt()
    ft = target.frequency_hz
    f = np.linspace(ft[0], ft[-1], 400) if f is None else np.asarray(f, dtype=float)
    v = params.to_vector()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5), sharex=True)
    colours = plt.cm.viridis(np.linspace(0, 0.85, len(angles)))
    own = getattr(target, "posture", None)
    for ll, style, tag in ((False, "--", "ex"), (True, "-", "in")):
        for a, col in zip(angles, colours):
            posture = _posture_like(target, a)
            r = BatchOccupant(lower_limbs=ll, posture=posture).response(v, f)
            name = "no backrest" if a is None else f"{a:g} deg"
            mark = " (target's posture)" if posture == own and ll else ""
            lw = 2.6 if mark else 1.2
            for j, key in enumerate(("stht", "apparent_mass")):
                z = r[key][0]
                axes[0, j].plot(f, np.abs(z), style, color=col, lw=lw, label=f"{name}, {tag}{mark}")
                axes[1, j].plot(f, _unwrapped_deg(z), style, color=col, lw=lw)
    for j, key in enumerate(("stht", "apparent_mass")):
        if key in target.magnitude:
            lab = f"target: {target.label}"
            axes[0, j].plot(ft, target.magnitude[key], "ko", ms=3, label=lab)
            axes[1, j].plot(ft, target.phase_deg[key], "ko", ms=3)
    axes[0, 0].set_ylabel("STHT magnitude [-]")
    axes[1, 0].set_ylabel("STHT phase [deg]")
    axes[0, 1].set_ylabel("apparent mass magnitude [kg]")
    axes[1, 1].set_ylabel("apparent mass phase [deg]")
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    fig.legend(*axes[0, 1].get_legend_handles_labels(), fontsize=8, ncol=5, loc="lower center")
    flag = " - SYNTHETIC target, not measured data" if target.synthetic else ""
    where = f"; target measured with {own.label}" if own is not None else "; target states no posture"
    fig.suptitle(
        f"{params.name}: STHT and apparent mass vs {target.name}{flag}{where}\n"
        "'in'/'ex': lower limbs included/excluded (solid/dashed)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return _save(fig, path)


def plot_sensitivity(result, path):
    """Fig. 5 analogue from :func:`ridecomfort_analysis.sensitivity.sensitivity` output."""
    plt = _plt()
    groups = result["groups"]
    fig, axes = plt.subplots(len(groups), 1, figsize=(12, 2.3 * len(groups)))
    axes = np.atleast_1d(axes)
    by_label = {r["label"]: r for r in result["parameters"]}
    for ax, (gname, labels) in zip(axes, groups.items()):
        x = np.arange(len(labels))
        up = [100 * by_label[lab]["plus"] if by_label[lab]["plus"] is not None else np.nan for lab in labels]
        dn = [100 * by_label[lab]["minus"] if by_label[lab]["minus"] is not None else np.nan for lab in labels]
        ax.bar(x - 0.2, up, 0.4, label=f"+{100 * result['delta']:g} %", color="tab:red")
        ax.bar(x + 0.2, dn, 0.4, label=f"-{100 * result['delta']:g} %", color="tab:blue")
        ax.set_xticks(x)
        ax.set_xticklabels(labels, rotation=90 if len(labels) > 12 else 0, fontsize=7)
        ax.set_ylabel("change of\nSTHT peak [%]", fontsize=8)
        ax.set_title(gname, fontsize=9)
        ax.axhline(0, color="k", lw=0.5)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"One-at-a-time sensitivity of the STHT peak (Eq. (11)), {result['params']}, "
        f"backrest {result['backrest_angle_deg']:g} deg; baseline peak {result['baseline_peak']:.3f} at "
        f"{result['baseline_peak_hz']:.2f} Hz",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path)


SVT_SEGMENTS = ("head", "thorax", "abdomen", "pelvis")


def segmental_peaks(params, backrest_angle=None, lower_limbs=True, f=None, posture=None) -> dict:
    """Peak frequency [Hz] and value of the vertical seat-to-segment
    transmissibility (Eq. (12)) of head, thorax, abdomen and pelvis, in
    ``posture`` (default: a backrest at ``backrest_angle``, 24 deg)."""
    f = np.linspace(0.5, 20.0, 2000) if f is None else np.asarray(f, dtype=float)
    model = BatchOccupant(backrest_angle, lower_limbs, posture=posture)
    r = model.response(params.to_vector(), f, segments=SVT_SEGMENTS)
    out = {}
    for s in SVT_SEGMENTS:
        m = np.abs(r["transmissibility"][s]["z"][0])
        fp, vp = peak(f, m)
        out[s] = {"frequency_hz": f, "magnitude": m, "peak_hz": fp, "peak_value": vp}
    return out


def plot_segmental_transmissibility(params, path, backrest_angle=None, lower_limbs=True, posture=None):
    """Fig. 6 analogue: one panel per segment, peak annotated (posture as :func:`segmental_peaks`)."""
    plt = _plt()
    data = segmental_peaks(params, backrest_angle, lower_limbs, posture=posture)
    posture = BatchOccupant(backrest_angle, lower_limbs, posture=posture).posture
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for ax, s in zip(axes.flat, SVT_SEGMENTS):
        d = data[s]
        ax.plot(d["frequency_hz"], d["magnitude"], "k-", lw=1.3)
        ax.plot([d["peak_hz"]], [d["peak_value"]], "ro")
        ax.annotate(
            f"peak {d['peak_value']:.2f} at {d['peak_hz']:.2f} Hz",
            (d["peak_hz"], d["peak_value"]),
            xytext=(10, -15),
            textcoords="offset points",
            fontsize=9,
        )
        ax.set_title(f"seat to {s} (z{SVT_SEGMENTS.index(s) + 1}/z0)", fontsize=10)
        ax.set_ylabel("transmissibility [-]")
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    fig.suptitle(
        f"Segmental vertical transmissibility, {params.name}, {posture.label}, "
        f"lower limbs {'included' if lower_limbs else 'excluded'}",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path)
