"""ISO 2631-1 evaluation of one hour of 1 kHz data (3.6 million samples) with
all metrics -- Wk weighting, a_w, linear and exponential running r.m.s.,
MTVV, VDV, peak, crest factor, one-third-octave bands 0.5-80 Hz, old FDP
curves, Annex B/C and the Directive -- target < 5 s on this machine.

Baseline, measured in the same run on the same data: a naive linear 1 s
running r.m.s. written as one ``np.convolve(a**2, ones(1000)/1000, "valid")``
pass (what a straightforward implementation of Eq. (2) costs), and, for
scale, one plain ``np.sqrt(np.mean(a**2))``.

Also prints the digital weighting filter errors (max relative magnitude and
phase error against Annex A over the weighting's range) at 400 Hz, 500 Hz,
1 kHz and 5 kHz, as tabulated in docs/iso2631.md.

    python benchmarks/bench_iso2631.py [--repeat 3] [--hours 1]

Data: synthetic (Gaussian noise shaped by a 0.5-80 Hz band-pass plus a 5 Hz
sine and a few shocks), seed fixed.
"""

import argparse
import time

import numpy as np
from scipy import signal

from ridecomfort_analysis import iso2631 as ev
from ridecomfort_core import iso2631 as core


def synthetic(n, fs, seed=0):
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, [0.5, 80.0], "bandpass", fs=fs, output="sos")
    a = 0.5 * signal.sosfilt(sos, rng.standard_normal(n))
    t = np.arange(n) / fs
    a += 0.4 * np.sin(2 * np.pi * 5.0 * t)
    for k in rng.integers(0, n - 500, size=20):
        a[k : k + 250] += 5.0 * np.sin(2 * np.pi * 4.0 * np.arange(250) / fs)
    return a


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs (default 3)")
    ap.add_argument("--hours", type=float, default=1.0, help="record length [h] (default 1)")
    args = ap.parse_args()
    fs = 1000.0
    n = int(round(args.hours * 3600 * fs))
    a = synthetic(n, fs)
    ev.evaluate(a[: int(10 * fs)], fs)  # warm the filter-design cache and imports

    t_all, r = best(
        lambda: ev.evaluate(a, fs, weighting="Wk", axis="z", location="seat", exposure_hours=8.0), args.repeat
    )
    t_conv, _run = best(lambda: np.sqrt(np.convolve(a * a, np.full(1000, 1e-3), "valid")), args.repeat)
    t_rms, _ = best(lambda: np.sqrt(np.mean(a * a)), args.repeat)
    print(f"record: {n} samples at {fs:g} Hz ({args.hours:g} h), synthetic; best of {args.repeat}")
    print(f"all ISO 2631-1 metrics (evaluate):           {t_all:7.3f} s   (target < 5 s)")
    print(
        f"baseline np.convolve 1 s running r.m.s.:     {t_conv:7.3f} s   -> ratio all/baseline = {t_all / t_conv:.2f}"
    )
    print(f"plain numpy r.m.s. (np.sqrt(np.mean(a**2))): {t_rms:7.3f} s   -> ratio all/plain = {t_all / t_rms:.0f}")
    print(
        f"a_w {r['aw']:.4f} m/s2, VDV {r['vdv']:.3f} m/s1.75, MTVV {r['mtvv']:.4f}, crest {r['crest_factor']:.2f}, "
        f"comfort {r['comfort']}, FDP governing {r['fdp_1985']['governing']['allowed_exposure']}"
    )
    print(f"warnings: {len(r['warnings'])}")

    print("\ndigital weighting error vs Annex A (method 'matched'; bilinear in brackets), max over the range:")
    names = ["Wk", "Wd", "Wc", "We", "Wj", "Wb", "Wm", "Wf"]
    print("fs [Hz]  " + "  ".join(f"{w:>22s}" for w in names))
    for fs_ in (400.0, 500.0, 1000.0, 5000.0):
        cells = []
        for w in names:
            e = core.digital_error(w, fs_)
            b = core.digital_error(w, fs_, method="bilinear")
            cells.append(
                f"{100 * e['max_magnitude_error']:.3f}% {e['max_phase_error_deg']:.2f}d "
                f"({100 * b['max_magnitude_error']:.2f}%)"
            )
        print(f"{fs_:7g}  " + "  ".join(f"{c:>22s}" for c in cells))
    e = core.digital_error("Wh", 5000.0)
    print(
        f"Wh (hand-arm, 6.3-1250 Hz) at 5 kHz: {100 * e['max_magnitude_error']:.3f} %, "
        f"{e['max_phase_error_deg']:.2f} deg"
    )


if __name__ == "__main__":
    main()
