"""``examples/ride_comfort.ipynb`` executes (nbclient, on an ipykernel of the
test environment) and shows what it says: the ISO table's head a_w is a
direct ``rc.run``'s, the sweep has the speeds asked for, the ensemble's band
is ordered. It is stored without outputs and uses only the public API."""

from __future__ import annotations

import ast
import os
import re
from pathlib import Path

import pytest

import ridecomfort as rc

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "ride_comfort.ipynb"

nbformat = pytest.importorskip("nbformat", reason="pip install -e '.[test]' (nbformat, nbclient, ipykernel)")
nbclient = pytest.importorskip("nbclient", reason="pip install -e '.[test]' (nbformat, nbclient, ipykernel)")


def _tagged(nb, tag: str):
    (cell,) = [c for c in nb.cells if tag in c.metadata.get("tags", [])]
    return cell


def _text(cell) -> str:
    (result,) = [o for o in cell.outputs if o.output_type == "execute_result"]
    return result["data"]["text/plain"]


def _number(text: str) -> float:
    """A float from its repr (``0.48...`` or numpy's ``np.float64(0.48...)``)."""
    return float(re.fullmatch(r"(?:np\.float64\()?([-+0-9.eE]+)\)?", text.strip()).group(1))


def _rows(text: str, first: str) -> list:
    """The rows of a DataFrame's text whose first field matches ``first``, split on blanks."""
    return [line.split() for line in text.splitlines() if re.match(first, line)]


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook run from an empty working folder (as a newcomer's would be)."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    work = tmp_path_factory.mktemp("notebook")
    cwd = Path.cwd()
    os.chdir(work)
    try:
        nbclient.NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(work)}}
        ).execute()
    finally:
        os.chdir(cwd)
    return nb


def test_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def test_cells_use_only_the_public_api():
    """Every import is ``import ridecomfort as rc`` and every ``rc.<name>`` is public."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    for cell in (c for c in nb.cells if c.cell_type == "code"):
        tree = ast.parse(cell.source)
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                assert isinstance(node, ast.Import) and [(a.name, a.asname) for a in node.names] == [
                    ("ridecomfort", "rc")
                ], cell.source
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "rc":
                assert node.attr in rc.__all__, node.attr


@pytest.mark.slow
def test_head_aw_equals_a_direct_run(executed):
    shown = _number(_text(_tagged(executed, "head-aw")))
    ride = rc.scenario(stop_time=4.0, iso2631={"discard_initial": 1.0})
    assert shown == rc.run(ride, standalone=True, progress=False).iso.loc["head.z", "aw"]


@pytest.mark.slow
def test_sweep_has_the_speeds_asked_for(executed):
    rows = _rows(_text(_tagged(executed, "speed-sweep")), r"c\d{4}\s")
    assert [float(r[1]) for r in rows] == [40, 60, 80, 100, 120]
    assert all(float(r[2]) > 0 for r in rows)


@pytest.mark.slow
def test_ensemble_band_is_ordered(executed):
    rows = _rows(_text(_tagged(executed, "ensemble-band")), r"\w+\.z\.aw\s")
    assert [r[0] for r in rows] == ["head.z.aw", "thorax.z.aw", "abdomen.z.aw", "pelvis.z.aw", "seat.z.aw"]
    for name, median, p5, p95 in rows:
        assert float(p5) <= float(median) <= float(p95), name


@pytest.mark.slow
def test_figures_show_inline(executed):
    """The figures the notebook asks for come back as images (Jupyter's inline backend)."""
    images = [o for c in executed.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(images) == 3  # the comfort bars, the speed plot, the ensemble band
