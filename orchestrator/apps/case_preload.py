"""Imported by a sweep's fork server (:data:`orchestrator.apps.executors.PRELOAD`):
whatever a case's ISO 2631-1 evaluation imports on first use, imported once
in the server, so that no worker forked from it pays for it.

The evaluation imports its numerical libraries lazily, inside the functions
that use them (:mod:`ridecomfort_analysis.iso2631`); naming those libraries
here would import some the evaluation no longer uses (``scipy.signal`` costs
about 0.7 s of CPU). Calling the functions on a short signal imports what they
use, whichever that is."""

from __future__ import annotations

import numpy as np

from ridecomfort_analysis import iso2631


def _warm() -> None:
    fs = 1000.0
    a = np.sin(np.linspace(0.0, 20.0, 2000))
    for weighting in ("Wk", "Wd"):
        iso2631.running_rms(iso2631.frequency_weighted(a, fs, weighting), fs)
    iso2631.one_third_octave_spectrum(a, fs)


_warm()
