"""Run an exported SSP archive in OSP libcosim (PyPI ``libcosimpy``) — a
third-party co-simulation master — for cross-checking the orchestrator and
for the benchmark. libcosim steps every slave from the same communication
point and exchanges values after the step (fixed-step, Jacobi-like).

libcosim counts time in integer nanoseconds.
"""

from __future__ import annotations

import time as _time

import numpy as np

__all__ = ["available", "run_ssp"]

NS = 1_000_000_000


def available() -> bool:
    """Whether libcosimpy imports here with its C library (a shared library
    that does not load raises ``OSError``, not ``ImportError``)."""
    try:
        import libcosimpy.CosimExecution  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def run_ssp(ssp_path, stop, step, record):
    """Simulate ``ssp_path`` until ``stop`` [s] with fixed ``step`` [s].

    ``record``: list of ``"instance.variable"`` Real variables. Returns
    ``(t, {name: ndarray}, wall_time)``; samples at every communication point
    from 0 to ``stop`` included. (libcosim's time-series observer samples
    each step's start, so the run goes one step past ``stop`` to sample it.)
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)

    h_ns = int(round(step * NS))
    n = int(round(stop / step))
    ex = CosimExecution.from_ssp_file(str(ssp_path), step_size=h_ns)
    infos = {s.name.decode() if isinstance(s.name, bytes) else s.name: s.index for s in ex.slave_infos()}
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    refs = []
    for full in record:
        inst, var = full.split(".", 1)
        if inst not in infos:
            raise ValueError(f"libcosim: no instance {inst!r} in {ssp_path}; instances: {sorted(infos)}")
        idx = infos[inst]
        vr = None
        for v in ex.slave_variables(idx):
            name = v.name.decode() if isinstance(v.name, bytes) else v.name
            if name == var:
                vr = v.reference
                break
        if vr is None:
            raise ValueError(f"libcosim: instance {inst!r} has no variable {var!r}")
        obs.start_time_series(idx, vr, CosimVariableType.REAL)
        refs.append((full, idx, vr))
    t0 = _time.perf_counter()
    ok = ex.simulate_until((n + 1) * h_ns)
    wall = _time.perf_counter() - t0
    if not ok:
        raise RuntimeError(f"libcosim failed to simulate {ssp_path} to {stop} s")
    out = {}
    t = None
    for full, idx, vr in refs:
        times, _steps, vals = obs.time_series_real_samples(idx, vr, from_step=0, sample_count=n + 5)
        keep = np.asarray(times) <= n * h_ns
        out[full] = np.asarray(vals, float)[keep]
        t = np.asarray(times, float)[keep] / NS
    return t, out, wall
