"""The faster run path gives what the slower one gave (issue 26): each
shortcut against the computation it replaced, kept here as the oracle.

* ``results.csv``: the block-formatted writer against ``np.savetxt`` (the
  writer it replaced), byte for byte, across block boundaries and on NaN,
  inf, -0, integers and extreme magnitudes;
* ``seat_response``: the batched solve against one ``np.linalg.solve`` per
  frequency of the place's own matrices (its definition), bit for bit;
* ``evaluate_record``: a point's combination from the evaluated signals
  against ``evaluate_axes`` evaluating the same signals itself;
* an FMU instance's FMI functions: bound from the binding FMPy derived once
  against FMPy's own ``FMU2Slave`` binding them;
* the ISO 2631-1 weighting through scipy's ``sosfilt`` kernel loaded on its
  own, the exponential running r.m.s. as a first-order section, the
  one-third-octave periodogram through numpy's FFT and the H1 estimate from
  each record's short-time spectra: against ``scipy.signal.sosfilt``,
  ``scipy.signal.lfilter``, ``scipy.fft.rfft`` and ``scipy.signal.csd``
  (the calls they replaced), bit for bit; and an evaluation that imports
  no ``scipy.signal``.
"""

import io
from types import SimpleNamespace

import numpy as np
import pytest

from orchestrator.apps.run import _CSV_BLOCK_ROWS, _csv


def _result(n, rng):
    cols = {f"c{i}": rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n) for i in range(4)}
    cols["c0"][[1, 5, 9]] = [np.nan, np.inf, -np.inf]
    cols["c1"][[2, 3]] = [-0.0, 0.0]
    cols["steps"] = np.arange(n)  # an integer record
    cols["flag"] = (np.arange(n) % 3 == 0).astype(float)
    return SimpleNamespace(time=np.arange(n) * 1e-3, columns=cols)


@pytest.mark.parametrize("n", [12, _CSV_BLOCK_ROWS, 2 * _CSV_BLOCK_ROWS + 3])
def test_results_csv_has_the_bytes_savetxt_wrote(n):
    res = _result(n, np.random.default_rng(n))
    buf = io.StringIO()
    buf.write(",".join(["time", *res.columns]) + "\n")
    np.savetxt(buf, np.column_stack([res.time, *res.columns.values()]), delimiter=",", fmt="%.10g")
    assert _csv(res) == buf.getvalue()


@pytest.mark.parametrize("preset", ["rigid", "cushion", "suspension"])
def test_batched_seat_response_is_the_per_frequency_solve(preset):
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.coupled import Place, place_matrices, seat_response
    from ridecomfort_core.occupant import OccupantModel
    from ridecomfort_core.seat import SeatModel, seat_parameters

    place = Place(None, SeatModel(seat_parameters(preset)), OccupantModel(load_parameters(None), backrest_angle=24.0))
    f = np.linspace(0.05, 100.0, 300)  # more than one block
    got = seat_response(place, f)
    M, K, C, Po = place_matrices(place)
    n = M.shape[0]
    head = place.seat.n + place.occupant.dof("head", "z")
    no = place.occupant.n
    for k, wk in enumerate(2 * np.pi * f):
        Q = np.linalg.solve(K[:n, :n] - wk**2 * M + 1j * wk * C[:n, :n], -(K[:n, n:] + 1j * wk * C[:n, n:]))
        pan = Po[no : no + 2] @ np.vstack([Q, np.eye(2)])
        assert got["transmissibility"][k] == pan[1, 1] and got["transmissibility_x"][k] == pan[0, 1]
        assert got["stht"][k] == Q[head, 1]
        assert np.array_equal(got["head_per_seat_point"][k], Q[head])
        assert got["stht_pan"][k] == (Q[head] @ np.linalg.inv(pan))[1]


def test_a_points_combination_is_evaluate_axes_of_its_signals():
    from ridecomfort_analysis.iso2631 import evaluate_axes, evaluate_record

    fs = 200.0
    t = np.arange(int(20 * fs)) / fs
    rng = np.random.default_rng(3)
    sig = {"seat.z": rng.standard_normal(t.size), "seat.x": 0.4 * rng.standard_normal(t.size)}
    rec = evaluate_record(t, sig, {"exposure_hours": 4.0, "discard_s": 1.0})
    alone = evaluate_axes({"z": sig["seat.z"], "x": sig["seat.x"]}, fs, "seat", 4.0, discard_s=1.0)
    alone.pop("axes")
    point = dict(rec["points"]["seat"])
    assert point.pop("signals") == {"z": "seat.z", "x": "seat.x"}
    assert point == alone


def test_an_instances_fmi_functions_have_fmpys_own_binding(built_fmus):
    """FmuInstance binds the FMI functions of every instance after the first
    from the binding FMPy derived for the first (``fmuhost._slave_class``):
    the same functions with the argument and result types FMPy's own
    ``FMU2Slave`` gives them."""
    from fmpy.fmi2 import FMU2Slave

    from orchestrator.engine.fmuhost import FmuInstance

    with FmuInstance(built_fmus["road"], "first"), FmuInstance(built_fmus["road"], "second") as inst:
        fmpy_own = FMU2Slave(
            guid=inst.md.guid, unzipDirectory=inst.unzipdir, modelIdentifier=inst.md.coSimulation.modelIdentifier
        )
        ours = inst.slave._functions
        assert set(ours) == set(fmpy_own._functions) and len(ours) > 30
        for name, f in fmpy_own._functions.items():
            assert (ours[name].argtypes, ours[name].restype, ours[name].argnames) == (f.argtypes, f.restype, f.argnames)
        inst.initialize()
        inst.slave.doStep(0.0, 1e-3)


def test_a_scenarios_occupant_mass_is_read_again_when_its_set_changes(tmp_path):
    """The occupant's total mass a scenario puts on its seat point, read
    once per version of the parameter set file (every case of a sweep
    parses its scenario): equal to the set's own total, before and after
    the file is rewritten with other masses."""
    import os

    from orchestrator.apps.scenario import _occupant_mass
    from ridecomfort_analysis.params import load_parameters, resolve
    from ridecomfort_core.textfiles import read_toml_file

    file = tmp_path / "set.toml"
    text = resolve(None).read_text()
    file.write_text(text)
    entry = SimpleNamespace(parameters={"parameter_set": str(file)})
    first = load_parameters(file).total_mass
    assert _occupant_mass(entry, None) == _occupant_mass(entry, None) == first
    data = read_toml_file(file)
    group = next(iter(data["masses"]))
    heavier = text.replace(f"{group} = {data['masses'][group]!r}", f"{group} = {data['masses'][group] + 7.0!r}", 1)
    file.write_text("\n".join(x for x in heavier.splitlines() if not x.startswith("total_mass_kg")) + "\n")
    os.utime(file, ns=(0, 10**18))  # another stamp even within the file system's time resolution
    assert _occupant_mass(entry, None) == load_parameters(file).total_mass != first


def test_a_sealed_records_digest_and_text_are_those_of_the_round_trip_they_replaced():
    """A sweep's record sealed from one conversion (``executors.sealed_text``)
    against the definition it replaced: the digest of the record's JSON text
    read back (``json.loads(dumps(record))``, keys sorted, compact) and the
    text ``dumps`` of the sealed record, on numpy scalars and arrays, NaN,
    infinities, -0, tuples, integer keys and nesting."""
    import hashlib
    import json

    from orchestrator.apps.common import dumps
    from orchestrator.apps.executors import RECORD_DIGEST, record_intact, sealed_text

    rng = np.random.default_rng(3)
    rec = {
        "case_id": "c0001",
        "values": {"road.seed": np.int64(4), "road.speed_kmh": np.float64(72.0)},
        "iso2631": {
            "signals": {"seat": {"z": {"aw": np.float32(0.25), "bands": rng.standard_normal(40) * 1e-3}}},
            "nan": float("nan"),
            "inf": np.float64(-np.inf),
            "zero": -0.0,
            "pair": (1, 2.5),
            10: "ten",
            2: [np.bool_(True), None, "x"],
        },
        "status": "ok",
    }
    body = json.loads(dumps(rec))
    want = hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    digest, text = sealed_text(rec)
    assert digest == want
    assert text == dumps({**rec, RECORD_DIGEST: want})
    assert record_intact(json.loads(text))


def test_the_fork_servers_preload_imports_what_a_cases_evaluation_needs():
    """A sweep's workers are forked from a server that imported
    ``orchestrator.apps.case_preload``: an ISO 2631-1 evaluation of a seat
    and a head record after it imports no further module of scipy or numpy
    (each would be imported again by every worker)."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "import orchestrator.apps.case_preload\n"
        "from ridecomfort_analysis.iso2631 import evaluate_record\n"
        "before = set(sys.modules)\n"
        "t = np.arange(4000) / 1000.0\n"
        "a = {f'{p}.{x}': np.sin(7.0 * t + i) for i, p in enumerate(('seat', 'head')) for x in 'xyz'}\n"
        "evaluate_record(t, a, {'discard_s': 1.0})\n"
        "print(sorted(m for m in set(sys.modules) - before if m.split('.')[0] in ('scipy', 'numpy')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


@pytest.mark.parametrize("weighting", ["Wk", "Wd", "Wf", "Wc", "We", "Wj"])
def test_the_weighting_kernel_is_scipy_signal_sosfilt(weighting):
    from scipy.signal import sosfilt

    from ridecomfort_analysis import iso2631

    x = np.random.default_rng(7).standard_normal(20001)
    sos = iso2631._sos(weighting, 1000.0, "matched")
    assert np.array_equal(iso2631.frequency_weighted(x, 1000.0, weighting), sosfilt(sos, x))


def test_sections_the_kernel_does_not_take_go_through_scipy_signal():
    from scipy.signal import sosfilt

    from ridecomfort_analysis.iso2631 import _sosfilt

    x = np.random.default_rng(8).standard_normal(500)
    with pytest.raises(ValueError, match="should be all ones"):  # a0 = 2: scipy's check, not the kernel's assumption
        _sosfilt(np.array([[0.2, 0.1, 0.0, 2.0, -0.5, 0.1]]), x)
    sos = np.array([[0.2, 0.1, 0.0, 1.0, -0.5, 0.1]])
    for rec in (x.astype(np.float32), np.stack([x, -x])):  # scipy's casting, scipy's second dimension
        assert np.array_equal(_sosfilt(sos, rec), sosfilt(sos, rec))


def test_the_exponential_running_rms_is_scipy_signal_lfilter():
    from scipy.signal import lfilter

    from ridecomfort_analysis.iso2631 import running_rms

    x = np.random.default_rng(9).standard_normal(30000)
    for fs, tau in ((1000.0, 1.0), (200.0, 0.125)):
        alpha = np.exp(-1.0 / (fs * tau))
        ms = lfilter([1.0 - alpha], [1.0, -alpha], x * x)
        assert np.array_equal(running_rms(x, fs, tau, "exponential"), np.sqrt(np.maximum(ms, 0.0)))


@pytest.mark.parametrize("n", [977, 4096, 58001, 60000])
def test_the_band_spectrum_fft_is_scipy_fft(n):
    import scipy.fft

    x = np.random.default_rng(n).standard_normal(n)
    assert np.array_equal(np.fft.rfft(x), scipy.fft.rfft(x, workers=-1))


def _h1_with_csd(output, inputs, fs, segment_s):
    """The H1 estimate as written with scipy.signal.csd (one call per pair of records)."""
    from scipy.signal import csd

    y = np.asarray(output, float) - np.mean(output)
    u = {k: np.asarray(v, float) - np.mean(v) for k, v in inputs.items()}
    nper = int(round(segment_s * fs))
    kw = dict(fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend=False)
    f, Syy = csd(y, y, **kw)
    Suu = np.empty((f.size, len(u), len(u)), complex)
    Suy = np.empty((f.size, len(u)), complex)
    for i, a in enumerate(u):
        Suy[:, i] = csd(u[a], y, **kw)[1]
        for j, b in enumerate(u):
            Suu[:, i, j] = csd(u[a], u[b], **kw)[1]
    H = np.linalg.solve(Suu, Suy[..., None])[..., 0]
    coh = np.clip(np.real(np.einsum("fi,fi->f", H, np.conj(Suy))) / np.real(Syy), 0.0, 1.0)
    return f, H, coh


@pytest.mark.parametrize(("n", "fs", "segment_s"), [(58001, 1000.0, 8.0), (12345, 200.0, 4.005)])
def test_the_h1_estimate_is_the_one_scipy_signal_csd_gives(n, fs, segment_s):
    from ridecomfort_analysis.spectral import transmissibility_estimate

    rng = np.random.default_rng(n)
    uz = rng.standard_normal(n)
    ux = 0.3 * rng.standard_normal(n) + 0.2 * uz
    y = np.convolve(uz, [0.5, 0.3, 0.1], "same") + np.convolve(ux, [0.2, -0.1], "same") + 0.05 * rng.standard_normal(n)
    for inputs in ({"z": uz, "x": ux}, {"z": uz}):
        got = transmissibility_estimate(y, inputs, fs, segment_s=segment_s)
        f, H, coh = _h1_with_csd(y, inputs, fs, segment_s)
        assert np.array_equal(got["f"], f)
        for i, k in enumerate(inputs):
            assert np.array_equal(got["H"][k], H[:, i])
        assert np.array_equal(got["coherence"], coh)


def test_an_evaluation_and_an_h1_estimate_import_no_scipy_signal():
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from ridecomfort_analysis.iso2631 import evaluate_record\n"
        "from ridecomfort_analysis.spectral import transmissibility_estimate\n"
        "t = np.arange(20000) / 1000.0\n"
        "a = np.sin(2 * np.pi * 3 * t) + np.random.default_rng(1).standard_normal(t.size)\n"
        "evaluate_record(t, {'seat.z': a, 'seat.x': 0.5 * a}, {'discard_s': 1.0})\n"
        "transmissibility_estimate(a[::-1], {'z': a}, 1000.0, segment_s=4.0)\n"
        "print(sorted(m for m in sys.modules if m.startswith(('scipy.signal', 'scipy.stats', 'scipy.fft'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # the one compiled kernel, loaded on its own, and nothing else of scipy.signal, scipy.stats or scipy.fft
    assert out.stdout.strip() == "['scipy.signal._sosfilt']", out.stdout + out.stderr
