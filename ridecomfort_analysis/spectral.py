"""Frequency response estimated from a record: Welch cross spectra, H1.

A run of the co-simulation is a test of the passenger like a shaker test:
the seat point's acceleration is the input, a segment's acceleration the
output. :func:`transmissibility_estimate` is the H1 estimator (output noise
unbiased) of the transmissibility from one or two inputs, with the multiple
coherence that says where to believe it. With the seat moving fore-aft as
well as vertically (a pitching car body), a single-input ``head_az /
seat_az`` would fold the fore-aft path into the vertical one; the two-input
form separates them, so its ``z`` column is comparable with the model's
vertical STHT (:meth:`ridecomfort_core.occupant.OccupantModel.response`).
"""

from __future__ import annotations

import numpy as np

from ridecomfort_core.errors import ParameterError

__all__ = ["linear_response", "transmissibility_estimate"]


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
        ``segments`` (number of averages), ``segment_s``, ``method``.
    """
    from scipy.signal import csd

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
    nper = int(round(segment_s * fs))
    if nper < 16 or nper > y.size:
        raise ParameterError(
            f"segment_s = {segment_s!r} s gives {nper} samples per segment at {fs:g} Hz; need 16 to "
            f"{y.size} (the record is {y.size / fs:.4g} s): choose a segment of at most the record's length"
        )
    power = {k: float(np.mean(a**2)) for k, a in u.items()}
    top = max(power.values())
    if top <= 0:
        raise ParameterError("every input record is zero: nothing excites the output")
    keep = [k for k in u if power[k] > min_power * top]
    dropped = [k for k in u if k not in keep]
    y = y - y.mean()
    kw = dict(fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend=False)
    f, Syy = csd(y, y, **kw)
    n = len(keep)
    Suu = np.empty((f.size, n, n), complex)
    Suy = np.empty((f.size, n), complex)
    for i, a in enumerate(keep):
        # scipy's csd(x, y) estimates conj(X) Y, so csd(u, y) is S_uy and H1 = S_uu^-1 S_uy
        Suy[:, i] = csd(u[a], y, **kw)[1]
        for j, b in enumerate(keep):
            Suu[:, i, j] = csd(u[a], u[b], **kw)[1]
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
    }
