"""``python -m orchestrator iso2631``: ISO 2631-1:1997 evaluation of any
acceleration record in a CSV file.

    python -m orchestrator iso2631 FILE.csv --column NAME [--column NAME2 ...]
        [--time-column time | --fs HZ] [--weighting Wk] [--axis z]
        [--location seat] [--exposure-hours 8] [--units m/s2|g]
        [--json] [--plot FILE.png]

The CSV has one header line of column names (``#`` comment lines are
skipped; comma, semicolon, tab or white space separated). Give ``--axis`` and
``--weighting`` once per ``--column`` (same order) or not at all: the axis is
then read from the column name (``az``, ``seat.z``, ``acc_x`` ...; a single
column defaults to z) and the weighting is the one the standard prescribes.
Several columns are evaluated as axes of one point and combined (vibration
total value, health on the governing axis).

Without ``--location`` the place is read from the column name, as
``results.csv`` names it: ``<instance>.<segment>_a<axis>`` (``occupant.head_az``)
is a body segment, ``vehicle.seat_az`` (``_<k>`` for a seat point) and
``seat.seat_pan_az`` the seat surface, ``backrest``/``floor`` the seat-back
and the feet. A column whose place is not recognised (``az``, ``acc``) is
evaluated for comfort with the seat surface's weightings and gets no health
verdict (no Annex B, no Directive A(8)) unless ``--location seat`` says it
was measured on the seat surface.

``--json`` prints one object. One column: the :func:`ridecomfort_analysis.iso2631.evaluate`
result (``weighting, aw, vdv, mtvv, peak, crest_factor, comfort, health,
one_third_octave, fdp_1985`` ...) plus ``file`` and ``column``. Several
columns: ``{"file", "columns": {name: <that object>}, "combined": {...}}``.
All values SI: m/s2, m/s1.75, s, Hz.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from orchestrator.apps.common import dumps
from orchestrator.apps.limits import MAX_DAILY_EXPOSURE_H
from orchestrator.cli.options import add_force_argument, check_plot_path
from ridecomfort_analysis.atomic import atomic_savefig

NAME = "iso2631"
HELP = "ISO 2631-1 evaluation (a_w, VDV, MTVV, comfort, health, 1/3-octave bands) of an acceleration CSV"
DESCRIPTION = __doc__.split("\n\n")[0].replace("``", "")


def add_arguments(p):
    p.add_argument("file", metavar="FILE.csv", help="CSV file with a header line of column names")
    p.add_argument(
        "--column",
        action="append",
        required=True,
        metavar="NAME",
        help="acceleration column to evaluate (repeat for several axes)",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--time-column", default=None, metavar="NAME", help="time column [s] (default: 'time' if present)")
    src.add_argument(
        "--fs", type=float, default=None, metavar="HZ", help="sampling rate [Hz] if there is no time column"
    )
    p.add_argument(
        "--weighting",
        action="append",
        default=None,
        metavar="W",
        help="frequency weighting (Wk, Wd, Wc, We, Wj, Wf, Wb ...); default: as ISO 2631-1 prescribes",
    )
    p.add_argument(
        "--axis",
        action="append",
        default=None,
        metavar="AXIS",
        help="x, y, z, rx, ry or rz (default: from the column name, else z)",
    )
    p.add_argument(
        "--location",
        default=None,
        choices=("seat", "seat-back", "feet", "segment", "unknown"),
        help="measurement location (default: read from the column name, e.g. occupant.head_az is a body segment "
        "and vehicle.seat_az the seat surface; a name of unknown place gets no health verdict unless you say "
        "seat; segment: a body segment by the source study's method, no health verdict)",
    )
    p.add_argument(
        "--exposure-hours",
        type=float,
        default=8.0,
        metavar="H",
        help="daily exposure for Annex B and Directive 2002/44/EC [h] (default 8)",
    )
    p.add_argument(
        "--units",
        default="m/s2",
        choices=("m/s2", "g"),
        help="units of the acceleration columns; g is converted with 9.80665 m/s2 (default m/s2)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (SI units)")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="write a figure (time history and bands)")
    add_force_argument(p)


# --- reading ---------------------------------------------------------------------


def read_header(path):
    """``(columns, delimiter, data_lines)`` of a CSV file, read by the one CSV
    reader (:func:`ridecomfort_core.textfiles.parse_csv_text`: byte-order
    mark, encoding and repeated column names handled as everywhere)."""
    from ridecomfort_core.textfiles import parse_csv_text, read_text_file

    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder, not a CSV file")
    table = parse_csv_text(read_text_file(path, "CSV file"), f"CSV file {str(path)!r}")
    body = [text for _lineno, text in table.lines]
    if not body:
        raise ValueError(f"{path}: no data rows below the header")
    return list(table.columns), table.delimiter, body


def read_columns(path, names, table=None) -> dict:
    """``{name: float array}`` for the requested columns of a CSV file.

    Raises ``ValueError`` (one line) for a missing column (listing the
    available ones) or a non-numeric value; empty fields become NaN.
    """
    import numpy as np

    from ridecomfort_core.textfiles import split_line

    cols, delim, body = table if table is not None else read_header(path)
    missing = [n for n in names if n not in cols]
    if missing:
        raise ValueError(
            f"{path}: no column {', '.join(repr(m) for m in missing)}; available columns: {', '.join(cols)}"
        )
    idx = [cols.index(n) for n in names]
    try:  # fast path: numpy's C parser
        arr = np.loadtxt(body, delimiter=delim, usecols=idx, ndmin=2, dtype=float)
        return {n: arr[:, j].copy() for j, n in enumerate(names)}
    except ValueError:
        pass
    out = {n: np.empty(len(body)) for n in names}
    for r, ln in enumerate(body):
        parts = split_line(ln, delim)
        if max(idx) >= len(parts):
            raise ValueError(f"{path}: data row {r + 1} has {len(parts)} fields, the header has {len(cols)}")
        for n, i in zip(names, idx):
            s = parts[i]
            try:
                out[n][r] = float(s) if s else math.nan
            except ValueError:
                raise ValueError(f"{path}: column {n!r}, data row {r + 1}: {s!r} is not a number") from None
    return out


def _axis_from_name(name: str):
    m = re.search(r"(?:^|[._\-\s(])a?(rx|ry|rz|x|y|z)\)?$", name.strip(), re.IGNORECASE)
    return m.group(1).lower() if m else None


def _per_column(option, values, columns, what):
    if values is None:
        return [None] * len(columns)
    if len(values) == 1 and len(columns) == 1:
        return values
    if len(values) != len(columns):
        raise ValueError(
            f"--{option} given {len(values)} time(s) for {len(columns)} --column(s); give it once per column "
            f"(same order) or leave it out to {what}"
        )
    return values


def run(args) -> int:
    import numpy as np

    from ridecomfort_analysis import iso2631 as iso

    check_plot_path(args.plot, args.force)
    columns = list(args.column)
    if len(set(columns)) != len(columns):
        raise ValueError(f"--column given twice for the same column: {columns}")
    if not (math.isfinite(args.exposure_hours) and args.exposure_hours > 0):
        raise ValueError(f"--exposure-hours must be a positive number of hours, got {args.exposure_hours}")
    if args.exposure_hours > MAX_DAILY_EXPOSURE_H:
        raise ValueError(
            f"--exposure-hours {args.exposure_hours:g}: a daily exposure is at most {MAX_DAILY_EXPOSURE_H:g} h "
            "(MAX_DAILY_EXPOSURE_H)"
        )
    axes = _per_column("axis", args.axis, columns, "read the axis from the column name")
    weightings = _per_column("weighting", args.weighting, columns, "use the prescribed weighting")
    for i, c in enumerate(columns):
        if axes[i] is None:
            axes[i] = _axis_from_name(c) or ("z" if len(columns) == 1 else None)
            if axes[i] is None:
                raise ValueError(f"cannot tell the axis of column {c!r} from its name; give --axis once per --column")
        axes[i] = axes[i].lower()
        if axes[i] not in iso.AXES:
            raise ValueError(f"--axis {axes[i]!r} is not one of {', '.join(iso.AXES)}")
    if len(set(axes)) != len(axes):
        raise ValueError(f"two columns for the same axis ({dict(zip(columns, axes))}); evaluate them separately")
    if args.units == "g" and any(a.startswith("r") for a in axes):
        raise ValueError("--units g does not apply to rotational axes (rx, ry, rz are in rad/s2)")
    if args.fs is not None and not (math.isfinite(args.fs) and args.fs > 0):
        raise ValueError(f"--fs must be a positive sampling rate in Hz, got {args.fs}")

    if args.location is not None:
        location = args.location
    else:
        places = {c: iso.signal_location(c) for c in columns}
        if len({iso.location_name(v) for v in places.values()}) > 1:
            raise ValueError(
                "the columns are at different places ("
                + ", ".join(f"{c}: {iso.location_name(v)}" for c, v in places.items())
                + "); evaluate them separately or give --location"
            )
        location = next(iter(places.values()))
    args.location = location

    table = read_header(args.file)
    wanted = list(columns)
    time_col = None
    if args.fs is None:
        time_col = args.time_column or "time"
        if time_col not in table[0]:
            hint = "" if args.time_column else "; give --time-column NAME or --fs HZ"
            raise ValueError(
                f"{args.file}: no time column {time_col!r} (available columns: {', '.join(table[0])}){hint}"
            )
        if time_col in wanted:
            raise ValueError(f"column {time_col!r} is the time column; it cannot also be an acceleration --column")
        wanted.append(time_col)
    data = read_columns(args.file, wanted, table)
    if time_col:
        t = data.pop(time_col)
        if np.isnan(t).any():
            raise ValueError(
                f"{args.file}: time column {time_col!r} has NaN at data row {int(np.argmax(np.isnan(t))) + 1}"
            )
        fs = iso.sampling_rate_from_time(t)
        t0 = float(t[0])
    else:
        fs, t0 = float(args.fs), 0.0
    scale = iso.STANDARD_GRAVITY if args.units == "g" else 1.0
    for c in columns:
        bad = ~np.isfinite(data[c])
        if bad.any():
            r = int(np.argmax(bad))
            raise ValueError(
                f"{args.file}: column {c!r} has {int(bad.sum())} NaN/missing value(s), first at data row "
                f"{r + 1} (t = {t0 + r / fs:.6g} s); fill or cut them before evaluating"
            )
        data[c] = data[c] * scale
    n = len(data[columns[0]])
    if n / fs < 1.0:
        raise ValueError(
            f"{args.file}: the record is {n / fs:.4g} s long ({n} samples at {fs:.6g} Hz); the 1 s "
            "running r.m.s. window of ISO 2631-1 clause 6.3.1 needs at least 1 s"
        )
    from ridecomfort_core import iso2631 as core

    for c, a, w in zip(columns, axes, weightings):
        name = core.get_weighting(w).name if w else iso.weighting_for(a, args.location)
        need = core.get_weighting(name).min_sampling_rate
        if fs < need:
            raise ValueError(
                f"{args.file}: sampling rate {fs:.6g} Hz is too low for {name} (column {c!r}): it needs "
                f"at least {need:g} Hz; record at a higher rate"
            )

    keep = args.plot is not None
    if len(columns) == 1:
        res = iso.evaluate(
            data[columns[0]], fs, weightings[0], axes[0], args.location, args.exposure_hours, _keep_series=keep
        )
        results = {columns[0]: res}
        combined = None
    else:
        comb = iso.evaluate_axes(
            {a: data[c] for c, a in zip(columns, axes)},
            fs,
            args.location,
            args.exposure_hours,
            {a: w for a, w in zip(axes, weightings) if w},
            _keep_series=keep,
        )
        results = {c: comb["axes"][a] for c, a in zip(columns, axes)}
        combined = {k: v for k, v in comb.items() if k != "axes"}
        combined["columns"] = dict(zip(columns, axes))
    series = {c: r.pop("_series", None) for c, r in results.items()}
    for c, r in results.items():
        r["file"] = str(args.file)
        r["column"] = c
        r["input_units"] = args.units

    if args.plot:
        _plot(args.plot, results, series, fs, t0, combined)
    if args.json:
        if combined is None:
            print(dumps(results[columns[0]], indent=1))
        else:
            print(dumps({"file": str(args.file), "columns": results, "combined": combined}, indent=1))
        return 0
    _print_text(args, results, combined, fs)
    return 0


def _f(v, fmt=".4g"):
    return "n/a" if v is None else format(v, fmt)


def _print_text(args, results, combined, fs):
    print(
        f"{args.file}: {next(iter(results.values()))['duration_s']:.6g} s at {fs:.6g} Hz, "
        f"{args.location}, exposure {args.exposure_hours:g} h ({next(iter(results.values()))['edition']})"
    )
    print(
        f"{'column':14s} {'axis':4s} {'W':3s} {'a_w m/s2':>9s} {'VDV':>8s} {'MTVV':>8s} {'peak':>8s} "
        f"{'crest':>6s}  comfort"
    )
    for c, r in results.items():
        print(
            f"{c:14s} {r['axis']:4s} {r['weighting']:3s} {_f(r['aw']):>9s} {_f(r['vdv']):>8s} {_f(r['mtvv']):>8s} "
            f"{_f(r['peak']):>8s} {_f(r['crest_factor'], '.3g'):>6s}  {', '.join(r['comfort'])}"
        )
    for c, r in results.items():
        for w in r["warnings"]:
            print(f"warning ({c}): {w}")
    health = combined["health"] if combined else next(iter(results.values()))["health"]
    if combined:
        print(
            f"vibration total value a_v (comfort) = {combined['a_v_comfort']:.4g} m/s2: "
            f"{', '.join(combined['comfort'])}"
        )
    first = next(iter(results.values()))
    note = (combined or {}).get("health_note") or first.get("health_note")
    if not health and note:
        print(f"health: none ({first['measured_at']}): {note}")
    if health:
        print(f"health (Annex B, {health['exposure_hours']:g} h): k a_w = {health['aw_health']:.4g} m/s2")
        for key, title in (("eq_B1", "Eq. (B.1)"), ("eq_B2", "Eq. (B.2)"), ("vdv", "VDV")):
            z = health[key]
            print(f"  {title:9s} zone {z['lower']:.3g}-{z['upper']:.3g} {z['unit']}: {z['value']:.4g} -> {z['zone']}")
        d = health["directive_2002_44_ec"]
        print(
            f"  Directive 2002/44/EC: A(8) = {d['A8']:.3g} m/s2 ({d['A8_status']}); "
            f"VDV = {d['VDV']:.3g} m/s1.75 ({d['VDV_status']})"
        )
    for c, r in results.items():
        fdp = r.get("fdp_1985")
        if fdp:
            g = fdp["governing"]
            where = f" (band {g['band_hz']:g} Hz)" if g["band_hz"] else ""
            print(f"{c}: allowed exposure {g['allowed_exposure']}{where} -- {fdp['label']}")


def _plot(path, results, series, fs, t0, combined):
    import numpy as np
    from matplotlib.figure import Figure

    from ridecomfort_analysis import iso2631 as iso

    fig = Figure(figsize=(10, 8))
    ax1, ax2 = fig.subplots(2, 1)
    for c, r in results.items():
        s = series[c]
        if s is None:
            continue
        y, run = s["aw"], s["running_rms"]
        step = max(1, y.size // 20000)
        t = t0 + r["discard_s"] + np.arange(y.size) / fs
        ax1.plot(t[::step], y[::step], lw=0.5, alpha=0.6, label=f"{c}: a_w(t) ({r['weighting']})")
        tr = t0 + r["discard_s"] + r["tau_s"] + np.arange(run.size) / fs
        ax1.plot(tr[::step], run[::step], lw=1.2, label=f"{c}: running r.m.s. (1 s), MTVV {r['mtvv']:.3g}")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("weighted acceleration [m/s2]")
    ax1.legend(fontsize=7, loc="upper right")
    ax1.set_title("ISO 2631-1:1997 frequency-weighted acceleration", fontsize=10)
    drawn = False
    top = max((x for r in results.values() for x in r["one_third_octave"]["rms"] if x), default=1.0)
    for c, r in results.items():
        b = r["one_third_octave"]
        f = np.array(b["nominal_hz"])
        v = np.array([np.nan if x is None else x for x in b["rms"]])
        ax2.loglog(f, v, "o-", ms=3, label=f"{c} (unweighted)")
        if r.get("fdp_1985") and not drawn:
            f_tab, _hours, levels, cols, _ = iso._fdp_table()
            for j, name in enumerate(cols):
                if name in ("24h", "16h", "8h", "4h", "1h"):
                    ax2.loglog(f_tab, levels[:, j], "--", lw=0.8, color="grey")
                    ax2.annotate(name, (f_tab[-1], levels[-1, j]), fontsize=7, color="grey")
            drawn = True
    ax2.set_ylim(top * 1e-4, None)
    ax2.set_xlabel("one-third-octave band [Hz]")
    ax2.set_ylabel("band r.m.s. [m/s2]")
    ax2.legend(fontsize=7, loc="lower right")
    title = "one-third-octave band r.m.s."
    if drawn:
        title += "; dashed: " + iso.FDP_LABEL
    ax2.set_title(title, fontsize=7, wrap=True)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
