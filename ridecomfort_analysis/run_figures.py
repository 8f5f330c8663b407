"""The figures of one co-simulation run, as a ride engineer reads them.

* :func:`plot_comfort`: the weighted a_w of every evaluated signal (the
  Annex C comfort value ``k a_w``, Wk or Wd as ISO 2631-1 prescribes) as bars
  against the Annex C comfort ranges, each labelled by where it is measured
  (the ISO results' ``measured_at``: a seat-surface measuring point, or a
  body segment evaluated by the source study's method);
* :func:`plot_spectra`: one-third-octave band r.m.s. of the evaluated
  signals, unweighted and weighted;
* :func:`plot_transmissibility`: the seat-to-head transmissibility estimated
  from the run (:func:`ridecomfort_analysis.spectral.transmissibility_estimate`)
  with its coherence, beside the model's frequency response;
* :func:`plot_seat_transmissibility`: per seat, the vertical transmissibility
  from the floor to the seat-pan surface estimated from the run, beside the
  core's (the seat with its passenger);
* :func:`plot_time_histories`: a short window of the time histories and the
  whole run's envelope;
* :func:`plot_response_band`: an occupant ensemble's frequency responses
  (the STHT, say) as the median and the shaded 5/95 % band over its members.

An ensemble run (``run --ensemble``) draws :func:`plot_comfort` with the
members' median as the bar and their 5/95 % band as whiskers.

Each writes a PNG atomically and returns its path (with ``path`` None: draws
the figure and returns the matplotlib Figure, for the Python API).
"""

from __future__ import annotations

import numpy as np

from .figures import _place, _plain_log_ticks, _plt, _save
from .iso2631 import comfort_table

__all__ = [
    "plot_comfort",
    "plot_response_band",
    "plot_seat_transmissibility",
    "plot_spectra",
    "plot_time_histories",
    "plot_transmissibility",
]

#: colour of a bar by where the signal is measured
_LOCATION_COLOURS = {
    "seat surface": "tab:blue",
    "seat-back": "tab:cyan",
    "feet": "tab:olive",
    "body segment": "tab:orange",
}
_BAND_COLOURS = ("#d9f0d3", "#f7f7c6", "#fde0b2", "#fcc5a0", "#f4a3a3", "#e07b7b")


def _where(result: dict) -> str:
    """Short label of where a signal is measured."""
    loc = result.get("location", "")
    return "body segment (study's method)" if loc == "body segment" else f"{loc} (ISO point)"


# Titles are placed at y = 1.0 (just above the axes, where matplotlib's automatic placement puts them
# when no tick labels are on top): the automatic placement measures the axes' drawn extent first.


def _lines(text: str, fontsize: float) -> float:
    """The height [in] of ``text``'s lines at ``fontsize`` [pt] (matplotlib's 1.2 line spacing)."""
    return (text.count("\n") + 1) * 1.2 * fontsize / 72


def plot_comfort(iso: dict, path, title: str = "", band=None):
    """Bars of ``comfort_value`` (k a_w) [m/s2] per signal of an
    :func:`ridecomfort_analysis.iso2631.evaluate_record` result over the Annex C
    comfort ranges (they overlap, as in the standard; the lower edge of each
    is drawn). ``band``: ``{signal: (low, high)}`` [m/s2], drawn as whiskers
    on the bars (an ensemble's 5/95 % band about its median)."""
    plt = _plt()
    sig = iso["signals"]
    names = list(sig)
    vals = [sig[n]["comfort_value"] for n in names]
    band = band or {}
    ends = [band.get(n, (v, v)) for n, v in zip(names, vals)]
    fig, ax = plt.subplots(figsize=(max(7.0, 0.9 * len(names) + 3), 5.5))
    top = max(max(max(vals), *(hi for _lo, hi in ends)) * 1.25, 0.4)
    table = comfort_table()
    for (lo, hi, reaction), col in zip(table, _BAND_COLOURS):
        ax.axhspan(lo, min(hi, top * 2), color=col, alpha=0.55, lw=0, zorder=0)
        if lo < top:
            ax.axhline(lo, color="0.4", lw=0.6, zorder=1)
            ax.text(len(names) - 0.45, lo, f" {reaction} (from {lo:g})", va="bottom", ha="left", fontsize=7)
    x = np.arange(len(names))
    cols = [_LOCATION_COLOURS.get(sig[n]["location"], "0.5") for n in names]
    ax.bar(x, vals, color=cols, edgecolor="k", lw=0.6, zorder=2)
    if band:
        lo = [v - e[0] for v, e in zip(vals, ends)]
        hi = [e[1] - v for v, e in zip(vals, ends)]
        ax.errorbar(x, vals, yerr=[lo, hi], fmt="none", ecolor="k", elinewidth=1.1, capsize=4, zorder=4)
    for xi, n, v, (_lo, h) in zip(x, names, vals, ends):
        ax.text(xi, max(v, h), f"{v:.3g}\n{sig[n]['weighting']}", ha="center", va="bottom", fontsize=7, zorder=3)
    ax.set_xticks(x, [f"{n}\n{_where(sig[n])}" for n in names], fontsize=7, rotation=30, ha="right")
    ax.set_xlim(-0.6, len(names) + 1.6)
    ax.set_ylim(0, top)
    ax.set_ylabel("comfort value k a_w [m/s2]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in _LOCATION_COLOURS.values()]
    ax.legend(handles, list(_LOCATION_COLOURS), fontsize=7, loc="center right", title="measured at", title_fontsize=7)
    heading = (
        (title + "\n" if title else "")
        + "ISO 2631-1 Annex C comfort ranges (public transport; as widely reproduced, not checked against the "
        "standard's text)\nbody segments: not ISO measuring points, evaluated by the source study's method"
    )
    ax.set_title(heading, fontsize=8, y=1.0)
    # the x labels, two lines turned 30 degrees, reach 1.2 in below the axes and 1.1 in left of it at most
    _place(fig, left=1.2, right=0.35, bottom=1.25, top=0.2 + _lines(heading, 8))
    return _save(fig, path)


def plot_spectra(iso: dict, path, title: str = ""):
    """One-third-octave band r.m.s. [m/s2] of every evaluated signal, one
    panel per axis; solid unweighted, dashed weighted (Wk/Wd)."""
    plt = _plt()
    sig = iso["signals"]
    axes_of = sorted({r["axis"] for r in sig.values()}, key=lambda a: ("z", "x", "y").index(a) if a in "zxy" else 9)
    fig, axs = plt.subplots(1, len(axes_of), figsize=(6.5 * len(axes_of), 5), squeeze=False)
    for ax, a in zip(axs[0], axes_of):
        for i, (name, r) in enumerate((n, r) for n, r in sig.items() if r["axis"] == a):
            s = r["one_third_octave"]
            fc = np.array(s["nominal_hz"], dtype=float)
            raw = np.array([np.nan if v is None else v for v in s["rms"]], dtype=float)
            w = np.array([np.nan if v is None else v for v in s["weighted_rms"]], dtype=float)
            col = f"C{i % 10}"
            ax.loglog(fc, raw, "-o", ms=3, color=col, lw=1.1, label=f"{name} ({_where(r)})")
            ax.loglog(fc, w, "--", color=col, lw=0.9)
        ax.set_xlabel("one-third-octave band centre [Hz]")
        ax.set_ylabel("band r.m.s. acceleration [m/s2]")
        ax.set_title(f"axis {a}: solid unweighted, dashed weighted", fontsize=9, y=1.0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        _plain_log_ticks(ax)
    heading = (title + "\n" if title else "") + "evaluated signals after the discarded start"
    fig.suptitle(heading, fontsize=9)
    _place(fig, left=0.9, right=0.25, bottom=0.61, top=0.5 + _lines(heading, 9), wgap=1.0)
    return _save(fig, path)


def _estimate_points(ax, f, y, band, good, coherence_min, note=""):
    """An estimate's values ``y`` over ``f`` [Hz] on ``ax``: faint where in
    ``band`` but not ``good`` (coherence below ``coherence_min``), red where
    ``good``; ``note`` ends both labels."""
    faint = band & ~good
    ax.plot(f[faint], y[faint], ".", color="0.75", ms=4, label=f"run, coherence < {coherence_min:g}{note}")
    ax.plot(f[good], y[good], "o", color="tab:red", ms=3.5, label=f"run, coherence >= {coherence_min:g}{note}")


#: :func:`plot_transmissibility` marks at most about this many of an estimate's frequencies
STHT_MARKERS = 160


def plot_transmissibility(
    estimate: dict,
    model_f,
    model_stht,
    path,
    title: str = "",
    coherence_min: float = 0.9,
    model_label: str = "model frequency response (OccupantModel.response)",
    seat_label: str = "seat",
    alone=None,
    model_estimate=None,
):
    """The run's seat-to-head transmissibility (``estimate["H"]["z"]``, from
    :func:`ridecomfort_analysis.spectral.transmissibility_lpm` or
    :func:`~ridecomfort_analysis.spectral.transmissibility_estimate`) against the
    model's (``model_stht`` over ``model_f`` [Hz], labelled ``model_label``);
    estimates where the coherence is below ``coherence_min`` are drawn faint.
    ``seat_label``: what the head is measured over (``seat``, ``seat-pan
    surface``); ``alone``: the occupant's own STHT over ``model_f``, drawn
    dashed for comparison (with a seat, where it is not the model);
    ``model_estimate``: the same estimate of the model's response to the
    run's own inputs (``f``, ``H`` as ``estimate``), drawn as crosses: where
    the run's points sit on them and off the line, the estimator, not the
    run, is off. Of an estimate at more than :data:`STHT_MARKERS`
    frequencies in the band (a whole record's resolution) every n-th is
    marked, so that the model's line stays visible; the coherence is drawn
    at all."""
    plt = _plt()
    f = estimate["f"]
    H = estimate["H"]["z"]
    coh = estimate["coherence"]
    band = (f >= float(np.min(model_f))) & (f <= float(np.max(model_f)))
    every = max(1, -(-int(band.sum()) // STHT_MARKERS))
    coh_band = band
    band = band & (np.arange(f.size) % every == 0)
    good = band & (coh >= coherence_min)
    shown = "" if every == 1 else f", every {every}th frequency"
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True, gridspec_kw={"height_ratios": [3, 2, 1.3]})
    ax[0].plot(model_f, np.abs(model_stht), "k-", lw=1.6, label=model_label)
    if alone is not None:
        ax[0].plot(
            model_f, np.abs(alone), "--", color="0.45", lw=1.2, label="the occupant's own STHT (every support moving)"
        )
    _estimate_points(ax[0], f, np.abs(H), band, good, coherence_min, shown)
    if model_estimate is not None:
        Hm = model_estimate["H"]["z"]
        ax[0].plot(
            f[good],
            np.abs(Hm[good]),
            "x",
            color="k",
            ms=4,
            label="model's response to the run's inputs, estimated alike",
        )
    ax[0].set_ylabel(f"|head z / {seat_label} z| [-]")
    ax[0].legend(fontsize=8)
    ax[1].plot(model_f, np.rad2deg(np.angle(model_stht)), "k-", lw=1.6)
    ax[1].plot(f[band & ~good], np.rad2deg(np.angle(H[band & ~good])), ".", color="0.75", ms=4)
    ax[1].plot(f[good], np.rad2deg(np.angle(H[good])), "o", color="tab:red", ms=3.5)
    ax[1].set_ylabel("phase [deg]")
    ax[2].plot(f[coh_band], coh[coh_band], "-", color="tab:blue", lw=1)
    ax[2].axhline(coherence_min, color="0.5", ls=":", lw=1)
    ax[2].set_ylim(0, 1.05)
    ax[2].set_ylabel("coherence [-]")
    ax[2].set_xlabel("frequency [Hz]")
    for a in ax:
        a.grid(True, alpha=0.3)
    prefix = "seat_pan_a" if seat_label != "seat" else "seat_a"
    inputs = " and ".join(f"{prefix}{k}" for k in estimate["inputs"])
    heading = (
        title + "\n" if title else ""
    ) + f"seat-to-head transmissibility from the run (inputs {inputs};\n{estimate['label']}) and the model"
    fig.suptitle(heading, fontsize=9)
    _place(fig, left=0.84, right=0.15, bottom=0.59, top=0.35 + _lines(heading, 9), hgap=0.2)
    return _save(fig, path)


def _envelope(t, y, blocks: int = 400):
    n = max(1, y.size // blocks)
    m = (y.size // n) * n
    yb = y[:m].reshape(-1, n)
    return t[:m].reshape(-1, n)[:, 0], yb.min(axis=1), yb.max(axis=1)


def plot_seat_transmissibility(curves: dict, path, title: str = "", coherence_min: float = 0.9):
    """Per seat (``curves``: seat name -> ``{"estimate", "model_f", "model",
    "preset"}``, from :func:`orchestrator.apps.run.seat_results`), the floor-to-seat-pan
    vertical transmissibility: the run's H1 estimate (``estimate["H"]["z"]``;
    faint where the coherence is below ``coherence_min``) and the core's
    frequency response (``model`` over ``model_f`` [Hz]); magnitude above,
    phase below, one column per seat."""
    plt = _plt()
    names = list(curves)
    fig, ax = plt.subplots(2, len(names), figsize=(5.5 * len(names) + 1.5, 7), sharex=True, squeeze=False)
    for j, name in enumerate(names):
        c = curves[name]
        est, fm, model = c["estimate"], np.asarray(c["model_f"]), np.asarray(c["model"])
        f, H, coh = est["f"], est["H"]["z"], est["coherence"]
        band = (f >= float(fm.min())) & (f <= float(fm.max()))
        good = band & (coh >= coherence_min)
        top, bottom = ax[0, j], ax[1, j]
        top.plot(fm, np.abs(model), "k-", lw=1.6, label="core (seat with its passenger)")
        _estimate_points(top, f, np.abs(H), band, good, coherence_min)
        top.set_title(f"{name} ({c.get('preset', '?')})", fontsize=10, y=1.0)
        top.legend(fontsize=8)
        bottom.plot(fm, np.rad2deg(np.angle(model)), "k-", lw=1.6)
        bottom.plot(f[good], np.rad2deg(np.angle(H[good])), "o", color="tab:red", ms=3.5)
        bottom.set_xlabel("frequency [Hz]")
        for a in (top, bottom):
            a.grid(True, alpha=0.3)
    ax[0, 0].set_ylabel("|seat pan z / floor z| [-]")
    ax[1, 0].set_ylabel("phase [deg]")
    heading = (
        title + "\n" if title else ""
    ) + "seat transmissibility, floor to seat-pan surface (vertical): run (H1) and core"
    fig.suptitle(heading, fontsize=9)
    _place(fig, left=0.84, right=0.15, bottom=0.59, top=0.6 + _lines(heading, 9), wgap=0.5, hgap=0.2)
    return _save(fig, path)


def plot_time_histories(t, groups: list, path, title: str = "", window_s: float = 4.0):
    """Time histories, readable: for each group ``(ylabel, {label: series})``
    the last ``window_s`` seconds [s] on the left and the whole run's
    envelope (minimum and maximum per block) on the right."""
    plt = _plt()
    groups = [g for g in groups if g[1]]
    fig, axs = plt.subplots(len(groups), 2, figsize=(13, 2.9 * len(groups) + 0.8), squeeze=False)
    t = np.asarray(t, dtype=float)
    w = t >= t[-1] - window_s
    for (ylabel, series), (a0, a1) in zip(groups, axs):
        for i, (lab, y) in enumerate(series.items()):
            y = np.asarray(y, dtype=float)
            col = "k" if lab == "seat" else f"C{i % 10}"
            a0.plot(t[w], y[w], lw=0.9, color=col, label=lab)
            tb, lo, hi = _envelope(t, y)
            if lab == "seat" or len(series) == 1:
                a1.fill_between(tb, lo, hi, color="0.6" if lab == "seat" else col, alpha=0.5, lw=0, label=lab)
            else:
                a1.plot(tb, hi, color=col, lw=0.8, label=lab)
                a1.plot(tb, lo, color=col, lw=0.8)
        a0.set_ylabel(ylabel)
        a0.legend(fontsize=7, ncol=3)
        a0.grid(True, alpha=0.3)
        a1.grid(True, alpha=0.3)
    axs[0, 0].set_title(f"last {window_s:g} s", fontsize=9, y=1.0)
    axs[0, 1].set_title("whole run: envelope (min and max per block; the seat shaded)", fontsize=9, y=1.0)
    axs[-1, 0].set_xlabel("time [s]")
    axs[-1, 1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    _place(
        fig,
        left=0.88,
        right=0.15,
        bottom=0.59,
        top=0.4 + (0.07 + _lines(title, 10) if title else 0.0),
        wgap=0.64,
        hgap=0.4,
    )
    return _save(fig, path)


def plot_response_band(f, responses, path, title: str = "", ylabel: str = "|H| [-]", central=None, label: str = ""):
    """The frequency responses of an ensemble's members (``responses``,
    complex, members x frequencies over ``f`` [Hz]) as the median of the
    magnitude and phase with the 5/95 % band shaded between; ``central``:
    one more response (the set the ensemble is about), drawn dashed.
    ``label`` names what the members are."""
    plt = _plt()
    R = np.asarray(responses)
    f = np.asarray(f, dtype=float)
    mag = np.abs(R)
    phase = np.rad2deg(np.unwrap(np.angle(R), axis=1))
    fig, ax = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    for a, y in zip(ax, (mag, phase)):
        lo, med, hi = np.percentile(y, [5.0, 50.0, 95.0], axis=0)
        a.fill_between(f, lo, hi, color="tab:blue", alpha=0.3, lw=0, label="5-95 % band over the members")
        a.plot(f, med, "-", color="tab:blue", lw=1.6, label=f"median of {R.shape[0]} members")
        a.grid(True, alpha=0.3)
    if central is not None:
        c = np.asarray(central)
        ax[0].plot(f, np.abs(c), "k--", lw=1.1, label="the set the ensemble is about")
        ax[1].plot(f, np.rad2deg(np.unwrap(np.angle(c))), "k--", lw=1.1)
    ax[0].set_ylabel(ylabel)
    ax[0].legend(fontsize=8)
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("frequency [Hz]")
    fig.suptitle((title + "\n" if title else "") + (label or "ensemble of parameter sets"), fontsize=9)
    fig.tight_layout()
    return _save(fig, path)
