"""The README's FMPy example runs as written and agrees with the model's
frequency response."""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.fmu


def _python_blocks(text):
    return re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)


def test_fmpy_example_matches_the_frequency_response(built_fmus):
    from ridecomfort.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel

    (block,) = [b for b in _python_blocks((ROOT / "README.md").read_text()) if "simulate_fmu" in b]
    assert "build/fmus/occupant.fmu" in block and built_fmus["occupant"] == ROOT / "build" / "fmus" / "occupant.fmu"
    out = io.StringIO()
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)  # the README runs from the checkout
        with contextlib.redirect_stdout(out):
            exec(compile(block, "README.md", "exec"), {})  # noqa: S102 - the documented example itself
    finally:
        os.chdir(cwd)
    got = float(re.search(r"STHT at 4 Hz: ([0-9.eE+-]+)", out.getvalue()).group(1))
    model = OccupantModel(load_parameters(), backrest_angle=24.0)
    want = float(np.abs(model.response([4.0])["stht"][0]))
    # sampling at 1 ms can miss the 4 Hz peak by at most 1 - cos(pi * 4 Hz * 1 ms) = 8e-5 of it, and the
    # FMU's Hermite input extension is exact to about 1e-4 at this step (measured difference: 1.2e-5)
    assert got == pytest.approx(want, rel=5e-4)
