"""Limits of the ride-comfort applications (studies, responses, ISO 2631-1
exposure, road sampling), each named in the message that refuses a value
(``docs/input_checks.md`` lists them); the co-simulation's own are
:mod:`orchestrator.engine.limits`."""

from __future__ import annotations

__all__ = ["MAX_DAILY_EXPOSURE_H", "MAX_RESPONSE_POINTS", "MAX_STUDY_CASES", "MIN_STEPS_PER_PERIOD"]

#: cases of one study (grid product, list or random samples)
MAX_STUDY_CASES = 100_000
#: frequencies of one ``response`` call
MAX_RESPONSE_POINTS = 100_000
#: ISO 2631-1 Annex B: a daily exposure [h]
MAX_DAILY_EXPOSURE_H = 24.0
#: communication steps per period of the highest road excitation frequency below which
#: a run is warned about (2 is the Nyquist limit, refused)
MIN_STEPS_PER_PERIOD = 10
