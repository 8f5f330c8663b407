"""The README runs as written: its commands exit 0 and print what it shows,
its links lead to files, and it stays short; the FMPy example of
docs/fmi_hosts.md runs and agrees with the model's frequency response."""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.fmu


def test_fmpy_example_matches_the_frequency_response(built_fmus):
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantModel

    (block,) = [
        b
        for lang, b in _fences((ROOT / "docs" / "fmi_hosts.md").read_text())
        if lang == "python" and "simulate_fmu" in b
    ]
    assert "build/fmus/occupant.fmu" in block and built_fmus["occupant"] == ROOT / "build" / "fmus" / "occupant.fmu"
    out = io.StringIO()
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)  # the README runs from the checkout
        with contextlib.redirect_stdout(out):
            exec(compile(block, "docs/fmi_hosts.md", "exec"), {})  # noqa: S102 - the documented example itself
    finally:
        os.chdir(cwd)
    got = float(re.search(r"STHT at 4 Hz: ([0-9.eE+-]+)", out.getvalue()).group(1))
    model = OccupantModel(load_parameters(), backrest_angle=24.0)
    want = float(np.abs(model.response([4.0])["stht"][0]))
    # sampling at 1 ms can miss the 4 Hz peak by at most 1 - cos(pi * 4 Hz * 1 ms) = 8e-5 of it, and the
    # FMU's Hermite input extension is exact to about 1e-4 at this step (measured difference: 1.2e-5)
    assert got == pytest.approx(want, rel=5e-4)


README = (ROOT / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    """The text of the README's section ``## title`` (to the next ``## ``)."""
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, flags=re.MULTILINE | re.DOTALL)
    assert m, f"README has no section {title!r}"
    return m.group(1)


def _fences(text: str) -> list:
    """``[(language, body)]`` of every fenced block of ``text``, in order."""
    out, lang, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                out.append((lang, "\n".join(body)))
                lang = None
        elif lang is not None:
            body.append(line)
    return out


def _blocks(text: str) -> list:
    """The fenced blocks without a language of ``text`` (commands and printed output)."""
    return [body for lang, body in _fences(text) if not lang]


def test_readme_is_short():
    assert len(README.splitlines()) <= 120


def test_every_link_of_the_readme_leads_to_a_file():
    links = re.findall(r"\]\(([^)#]+)\)", README)
    assert links
    missing = [p for p in links if not (ROOT / p).exists()]
    assert not missing, missing


def test_every_command_of_the_table_exists():
    names = set(re.findall(r"^\| `([a-z0-9-]+)", _section("From the command line"), flags=re.MULTILINE))
    names |= set(
        re.findall(r"^\| `[a-z0-9-]+[^|]*`, `([a-z0-9-]+)", _section("From the command line"), flags=re.MULTILINE)
    )
    assert {"run", "validate", "sweep", "response", "modes", "fit", "check", "export-ssp"} <= names
    out = subprocess.run([sys.executable, "-m", "orchestrator", "--help"], capture_output=True, text=True, check=True)
    listed = set(re.findall(r"^    ([a-z0-9-]+)", out.stdout, flags=re.MULTILINE))
    assert names <= listed, names - listed


@pytest.mark.slow
def test_the_command_line_example_prints_what_the_readme_shows(tmp_path):
    """The section's command, run as written in an empty folder, exits 0 and
    prints every line of the excerpt shown after it."""
    command, shown = _blocks(_section("From the command line"))[:2]
    (line,) = command.strip().splitlines()
    assert line.startswith("python -m orchestrator ")
    argv = [sys.executable, *line.split()[1:]]
    r = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False)
    assert r.returncode == 0, r.stderr
    printed = [" ".join(x.split()) for x in r.stdout.splitlines()]
    for want in shown.strip().splitlines():
        assert " ".join(want.split()) in printed, want
    assert (tmp_path / "out" / "class_c_72kmh" / "summary.json").is_file()


@pytest.mark.slow
def test_the_python_example_prints_what_the_readme_shows(tmp_path):
    """The section's Python block, run as written in an empty folder, prints
    the table shown after it and writes nothing there."""
    section = _section("From Python")
    (code,) = [b for lang, b in _fences(section) if lang == "python"]
    (shown,) = _blocks(section)
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False
    )
    assert r.returncode == 0, r.stderr
    printed = [" ".join(x.split()) for x in r.stdout.splitlines()]
    assert printed == [" ".join(x.split()) for x in shown.strip().splitlines()]
    assert list(tmp_path.iterdir()) == []
