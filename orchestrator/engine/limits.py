"""Limits of a co-simulation on sizes and integers, checked where values
enter (the application's scenario) and again where memory is allocated,
each named in the message that refuses a value (``docs/input_checks.md``
lists them; the applications' own are :mod:`orchestrator.apps.limits`)."""

from __future__ import annotations

__all__ = [
    "FMI_INTEGER",
    "MAX_RECORDED_VALUES",
    "MAX_STEPS",
    "fmi_integer_problem",
    "run_size_problems",
]

#: communication steps of one co-simulation (1e8 steps: 27.8 h of ride at 1 ms, about an
#: hour and a half of wall time at the measured ~20 000 steps/s)
MAX_STEPS = 100_000_000
#: values the master records (time column included), allocated up front as float64:
#: 1e8 values are 0.8 GB in memory and several GB of results.csv
MAX_RECORDED_VALUES = 100_000_000
#: the range of an FMI 2.0 Integer (a C int, 32 bits)
FMI_INTEGER = (-(2**31), 2**31 - 1)


def run_size_problems(n_steps: int, record_every: int, n_recorded: int) -> list:
    """Messages for a run of ``n_steps`` communication steps recording
    ``n_recorded`` variables every ``record_every`` steps that exceeds
    :data:`MAX_STEPS` or :data:`MAX_RECORDED_VALUES`."""
    out = []
    if n_steps > MAX_STEPS:
        out.append(
            f"experiment: (stop - start) / step = {n_steps:.6g} communication steps, more than the "
            f"{MAX_STEPS:.6g} allowed (MAX_STEPS); shorten the run or take a longer step"
        )
    values = (n_steps // max(1, record_every) + 2) * (n_recorded + 1)
    if values > MAX_RECORDED_VALUES:
        out.append(
            f"experiment: recording {n_recorded} output(s) at {n_steps // max(1, record_every) + 1:.6g} points "
            f"would hold {values:.6g} values ({values * 8 / 2**30:.3g} GiB), more than the "
            f"{MAX_RECORDED_VALUES:.6g} allowed (MAX_RECORDED_VALUES); record fewer outputs ([outputs] record), "
            "a longer experiment.record_interval or a shorter run"
        )
    return out


def fmi_integer_problem(where: str, value) -> str | None:
    """A message if ``value`` does not fit an FMI Integer (it would arrive
    wrapped modulo 2^32), else None."""
    lo, hi = FMI_INTEGER
    if isinstance(value, int) and not isinstance(value, bool) and not lo <= value <= hi:
        wrapped = (value - lo) % 2**32 + lo
        return (
            f"{where} = {value} does not fit an FMI Integer (32 bits: {lo}..{hi}, FMI_INTEGER); "
            f"the FMU would receive {wrapped}"
        )
    return None
