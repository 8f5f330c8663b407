"""Frequency response estimated from a record: Welch cross spectra (H1) and
the local polynomial method.

A run of the co-simulation is a test of the passenger like a shaker test:
the seat point's acceleration is the input, a segment's acceleration the
output. :func:`transmissibility_estimate` is the H1 estimator (output noise
unbiased) of the transmissibility from one or two inputs, with the multiple
coherence that says where to believe it. With the seat moving fore-aft as
well as vertically (a pitching car body), a single-input ``head_az /
seat_az`` would fold the fore-aft path into the vertical one; the two-input
form separates them, so its ``z`` column is comparable with the model's
vertical STHT (:meth:`ridecomfort_core.occupant.OccupantModel.response`).

:func:`transmissibility_lpm` estimates the same from the whole record's
spectrum with the record's transient (what a segment's output owes to the
input before it: leakage) estimated beside the response, as a smooth
function of frequency (the local polynomial method). On a noise-free run
Welch's leakage is its only error, and with two strongly coherent inputs
(a car's seat point: fore-aft and vertical coherence 0.3-0.9) the 2 x 2
solve amplifies it: a minute of a seat ride estimated by H1 is several per
cent off the exact response at single frequencies, by the local polynomial
method some hundredths of a per cent (``docs/orchestrator.md``).
"""

from __future__ import annotations

import numpy as np

from ridecomfort_core.errors import ParameterError

__all__ = ["linear_response", "transmissibility_estimate", "transmissibility_lpm"]


def linear_response(inputs, fs: float, response, f_max: float | None = None) -> np.ndarray:
    """The output of a linear system that starts at rest with the records,
    for the records ``inputs`` (a sequence of equally long 1-D arrays sampled
    at ``fs`` [Hz]) and its frequency response ``response(f)`` (``f`` [Hz],
    1-D; returns ``(len(f), len(inputs))`` complex, output per unit of each
    input): ``y = IFFT(sum_i H_i(f) U_i(f))``, zero-padded to twice the
    length so that the convolution is linear, not circular (the response
    to the end of the record does not wrap round to its start). Above
    ``f_max`` [Hz] (default ``fs / 2``) the response is taken as zero.

    What a model predicts for a recorded input: a run's H1 estimate
    against the same estimate of this prediction leaves the estimator's own
    error out of the comparison (:func:`transmissibility_estimate` on a
    short broadband record is off by several per cent at a resonance, for
    the model's signals as for the run's)."""
    U = [np.asarray(u, dtype=float) for u in inputs]
    if not U or any(u.ndim != 1 or u.shape != U[0].shape for u in U):
        raise ParameterError("inputs must be one or more 1-D records of equal length")
    n = U[0].size
    f = np.fft.rfftfreq(2 * n, 1.0 / fs)
    top = fs / 2 if f_max is None else min(float(f_max), fs / 2)
    band = f <= top
    H = np.zeros((f.size, len(U)), complex)
    H[band] = np.asarray(response(f[band]), complex).reshape(int(band.sum()), len(U))
    Y = sum(H[:, i] * np.fft.rfft(u, 2 * n) for i, u in enumerate(U))
    return np.fft.irfft(Y, 2 * n)[:n]


def transmissibility_estimate(output, inputs: dict, fs: float, segment_s: float = 8.0, min_power: float = 1e-6) -> dict:
    """H1 estimate of ``output`` per unit of each input, from Welch spectra.

    Parameters
    ----------
    output : array_like, 1-D
        Response record, e.g. the head's vertical acceleration [m/s2].
    inputs : dict
        ``{name: 1-D array}``, one or two input records as long as ``output``
        (e.g. ``{"z": seat_az, "x": seat_ax}``) [m/s2]. An input whose mean
        square is below ``min_power`` times the largest input's is left out
        (recorded in ``"dropped"``): a zero fore-aft seat motion would make
        the input spectral matrix singular.
    fs : float
        Sampling rate [Hz].
    segment_s : float
        Welch segment length [s] (Hann window, 50 % overlap); the frequency
        resolution is ``1 / segment_s`` [Hz].
    min_power : float
        See ``inputs`` [-].

    Returns
    -------
    dict
        ``f`` [Hz], ``H`` ``{name: complex array}`` (output per unit input,
        [-] for acceleration over acceleration), ``coherence`` (the multiple
        coherence of the output on the inputs kept, in [0, 1]; the ordinary
        coherence with one input), ``inputs`` (kept), ``dropped``,
        ``segments`` (number of averages), ``segment_s``, ``method``, ``label``
        (its short form, for a figure).
    """
    y, u, keep, dropped = _records(output, inputs, fs, min_power)
    nper = int(round(segment_s * fs))
    if nper < 16 or nper > y.size:
        raise ParameterError(
            f"segment_s = {segment_s!r} s gives {nper} samples per segment at {fs:g} Hz; need 16 to "
            f"{y.size} (the record is {y.size / fs:.4g} s): choose a segment of at most the record's length"
        )
    # each record's short-time spectra once; every (cross) spectrum from them
    Y = _segment_spectra(y, fs, nper)
    U = {k: _segment_spectra(u[k], fs, nper) for k in keep}
    f = np.fft.rfftfreq(nper, 1.0 / fs)
    Syy = _averaged(Y.real**2 + Y.imag**2, nper)
    n = len(keep)
    Suu = np.empty((f.size, n, n), complex)
    Suy = np.empty((f.size, n), complex)
    for i, a in enumerate(keep):
        # conj(U) Y: S_uy, and H1 = S_uu^-1 S_uy
        Suy[:, i] = _averaged(Y * U[a].conj(), nper)
        for j, b in enumerate(keep):
            # a record with itself: |U|^2, real (as scipy.signal.csd takes a record's own spectrum)
            Suu[:, i, j] = _averaged(U[a].real ** 2 + U[a].imag ** 2 if a == b else U[b] * U[a].conj(), nper)
    ok = np.abs(np.linalg.det(Suu)) > 0
    H = np.full((f.size, n), np.nan + 0j)
    H[ok] = np.linalg.solve(Suu[ok], Suy[ok][..., None])[..., 0]
    # multiple coherence: H^T S_uy* / S_yy (real for the H1 solution)
    with np.errstate(invalid="ignore", divide="ignore"):
        coh = np.real(np.einsum("fi,fi->f", H, np.conj(Suy))) / np.real(Syy)
    coh = np.clip(np.where(np.isfinite(coh), coh, 0.0), 0.0, 1.0)
    segments = 1 + (y.size - nper) // (nper - nper // 2)
    return {
        "f": f,
        "H": {k: H[:, i] for i, k in enumerate(keep)},
        "coherence": coh,
        "inputs": keep,
        "dropped": dropped,
        "segments": int(segments),
        "segment_s": nper / fs,
        "method": f"H1 = S_uu^-1 S_uy from Welch cross spectra (Hann, {nper} samples, 50 % overlap, "
        f"{segments} segments); {'multiple' if n > 1 else 'ordinary'} coherence",
        "label": f"H1, {segments} Welch segments of {nper / fs:g} s",
    }


def _segment_spectra(x, fs: float, nper: int) -> np.ndarray:
    """Short-time spectra of a record, frequencies x segments (``(nper // 2
    + 1, segments)``): segments of ``nper`` samples every ``nper - nper //
    2``, each times the periodic Hann window scaled for a power spectral
    density (``1 / sqrt(fs sum(w^2))``), Fourier transformed. The numbers
    ``scipy.signal.csd(..., window="hann", nperseg=nper, noverlap=nper // 2,
    detrend=False)`` forms, operation for operation (its ``ShortTimeFFT``;
    bit for bit: ``tests/test_job_speed.py``), without importing
    ``scipy.signal`` (about 0.7 s)."""
    hop = nper - nper // 2
    segments = (x.size - nper // 2) // hop
    # the periodic Hann window: scipy.signal.windows.general_cosine's sum for nper + 1 points, the last dropped
    fac = np.linspace(-np.pi, np.pi, nper + 1)
    w = np.zeros(nper + 1)
    for k, a in enumerate(np.array([0.5, 0.5])):
        w += a * np.cos(k * fac)
    w = w[:-1]
    w = w * (1 / np.sqrt(sum(w**2) / (1 / fs)))  # Python's sum, in order, as scipy's scaling sums
    frames = np.lib.stride_tricks.sliding_window_view(x, nper)[: (segments - 1) * hop + 1 : hop]
    return np.ascontiguousarray(np.fft.rfft(frames * w, n=nper, axis=-1).T)


def _averaged(P: np.ndarray, nper: int) -> np.ndarray:
    """A one-sided density from the per-segment products ``P`` (frequencies
    x segments, of :func:`_segment_spectra` of ``nper`` samples; changed in
    place): every bin but the first and (``nper`` even) the Nyquist doubled,
    then the mean over the segments, as ``scipy.signal.csd`` averages."""
    P[1 : -1 if nper % 2 == 0 else None] *= 2
    return P.mean(axis=-1)


def _records(output, inputs: dict, fs: float, min_power: float):
    """The estimators' checked records: the output and each input less its
    mean, the inputs kept and those dropped for want of power (see
    :func:`transmissibility_estimate`)."""
    y = np.asarray(output, dtype=float)
    if y.ndim != 1:
        raise ParameterError(f"output must be a 1-D record, got shape {y.shape}")
    if not (np.isfinite(fs) and fs > 0):
        raise ParameterError(f"fs must be a positive sampling rate in Hz, got {fs!r}")
    if not inputs or len(inputs) > 2:
        raise ParameterError(f"inputs must hold one or two records, got {len(inputs or {})}: {list(inputs or {})}")
    u = {}
    for name, rec in inputs.items():
        a = np.asarray(rec, dtype=float)
        if a.shape != y.shape:
            raise ParameterError(f"input {name!r} has shape {a.shape}, the output {y.shape}")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"input {name!r} holds NaN or inf")
        u[name] = a - a.mean()
    power = {k: float(np.mean(a**2)) for k, a in u.items()}
    top = max(power.values())
    if top <= 0:
        raise ParameterError("every input record is zero: nothing excites the output")
    keep = [k for k in u if power[k] > min_power * top]
    return y - y.mean(), u, keep, [k for k in u if k not in keep]


def transmissibility_lpm(
    output,
    inputs: dict,
    fs: float,
    half_width: int = 6,
    order: int = 2,
    f_max: float | None = None,
    min_power: float = 1e-6,
) -> dict:
    """Local polynomial estimate of ``output`` per unit of each input, at
    every frequency of the whole record's spectrum (resolution ``fs / N``).

    Around each frequency bin ``k`` the record's spectra obey, over the
    ``2 half_width + 1`` bins ``k + r``, ``Y(k + r) = sum_i G_i(k + r)
    U_i(k + r) + T(k + r)``: ``G_i`` the frequency responses and ``T`` the
    transient (the response to the input before the record begins and the
    part of the response after it ends that the record leaves out: leakage),
    both smooth in frequency and taken as polynomials of degree ``order`` in
    ``r``; a complex least-squares fit of the ``(order + 1) (inputs + 1)``
    coefficients gives ``G_i(k)``. The transient is estimated, not averaged
    away, so no window is needed and a noise-free record gives the response
    to the accuracy of the local polynomials (Pintelon, Schoukens,
    Vandersteen, Barbe, "Estimation of nonparametric noise and FRF models
    for multivariable systems - Part I: Theory", Mechanical Systems and
    Signal Processing 24 (2010) 573-595).

    Parameters
    ----------
    output, inputs, fs, min_power
        As :func:`transmissibility_estimate` (one or two inputs) [m/s2,
        m/s2, Hz, -].
    half_width : int
        Bins on each side of the one estimated [-]; the fit spans
        ``(2 half_width + 1) fs / N`` [Hz] and needs more bins than
        coefficients.
    order : int
        Degree of the local polynomials [-] (0 to 4).
    f_max : float, optional
        Highest frequency estimated [Hz] (default: the last bin whose
        neighbours fit below ``fs / 2``).

    Returns
    -------
    dict
        ``f`` [Hz] (bins ``half_width + 1`` up to ``f_max``), ``H``
        ``{name: complex array}`` [-], ``coherence`` (per bin ``1 -`` the
        fit's residual power, scaled to its degrees of freedom, over the
        output's power in the bins fitted: the share of the output the
        inputs and a smooth transient explain, in [0, 1]; 1 on a noise-free
        linear record), ``inputs``, ``dropped``, ``resolution_hz``,
        ``half_width``, ``order``, ``method``, ``label``.
    """
    y, u, keep, dropped = _records(output, inputs, fs, min_power)
    n, R, m = int(half_width), int(order), len(keep)
    if not 0 <= R <= 4:
        raise ParameterError(f"order must be 0 to 4, got {order!r}")
    p = (R + 1) * (m + 1)  # coefficients per fit: each input's response and the transient
    if n < 1 or 2 * n + 1 <= p:
        raise ParameterError(
            f"half_width = {half_width!r} gives {2 * n + 1} bins per fit, not more than its {p} coefficients "
            f"(order {R}, {m} input(s)): choose half_width of at least {(p + 1) // 2}"
        )
    N = y.size
    Y = np.fft.rfft(y)
    U = [np.fft.rfft(u[k]) for k in keep]
    last = Y.size - 1 - n if f_max is None else min(Y.size - 1 - n, int(np.floor(float(f_max) * N / fs + 1e-9)))
    if last < n + 1:
        raise ParameterError(
            f"a record of {N} samples ({N / fs:.4g} s) has {Y.size} frequency bins, too few for fits of "
            f"{2 * n + 1} bins below {fs / 2 if f_max is None else f_max:g} Hz: give a longer record (or a higher f_max)"
        )
    k = np.arange(n + 1, last + 1)  # bin 0 (the removed mean) is never in a fit
    r = np.arange(-n, n + 1)
    P = (r[:, None] / n) ** np.arange(R + 1)[None, :]  # (2n + 1, R + 1), scaled: a well-conditioned basis
    H = np.empty((k.size, m), complex)
    coh = np.empty(k.size)
    for s in range(0, k.size, _LPM_BLOCK):  # blocks of fits: bounded memory on long records
        idx = k[s : s + _LPM_BLOCK, None] + r[None, :]
        A = np.concatenate([Ui[idx][..., None] * P for Ui in U] + [np.broadcast_to(P, idx.shape + P.shape[1:])], axis=2)
        b = Y[idx]
        theta = np.einsum("kij,kj->ki", np.linalg.pinv(A), b)
        H[s : s + idx.shape[0]] = theta[:, :: R + 1][:, :m]  # each input's polynomial at r = 0
        e = b - np.einsum("kij,kj->ki", A, theta)
        noise = np.sum(np.abs(e) ** 2, axis=1) / (2 * n + 1 - p)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = 1.0 - noise / (np.sum(np.abs(b) ** 2, axis=1) / (2 * n + 1))
        coh[s : s + idx.shape[0]] = np.clip(np.where(np.isfinite(c), c, 0.0), 0.0, 1.0)
    df = fs / N
    return {
        "f": k * df,
        "H": {name: H[:, i] for i, name in enumerate(keep)},
        "coherence": coh,
        "inputs": keep,
        "dropped": dropped,
        "resolution_hz": df,
        "half_width": n,
        "order": R,
        "method": f"local polynomial method (whole record, {df:.4g} Hz bins; per bin a least-squares fit over "
        f"{2 * n + 1} bins of each input's response and the transient as polynomials of degree {R}: no window, "
        f"no leakage); coherence 1 - residual / output power",
        "label": f"local polynomial method, {2 * n + 1} bins of {df:.3g} Hz",
    }


#: frequency bins per batched least-squares solve in :func:`transmissibility_lpm`
_LPM_BLOCK = 512
