"""Shared pytest fixtures. Keep this file minimal and generic; add fixtures
that several test modules need.

* ``built_fmus`` (session): ``{name: Path}`` of every FMU, built once per
  test session into the builder's default folder (``build/fmus/`` of the
  checkout; rebuilt only when stale).
* ``libcosim_initial_value(fmu, name, value, cwd)``: libcosim on an
  occupant FMU with one initial value, in a subprocess.
* ``import_or_skip(module, install)``: a third-party module, or the test
  skipped naming what is missing (``from conftest import import_or_skip``).
* ``shipped_experiment(name, stop, iso2631=None, **experiment)``: a
  shipped scenario parsed with its ``[experiment]`` (and ``[iso2631]``)
  table changed.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def built_fmus():
    from orchestrator.fmubuild import builder as build_fmus

    return build_fmus.build()


def import_or_skip(module: str, install: str):
    """``module`` imported, or the test skipped with a reason that names what
    is missing: the package (``install`` says how to get it), or the shared
    library its C part needs. ``pytest.importorskip`` catches ``ImportError``
    only, and a package whose C library does not load (libcosimpy, ecospy)
    raises ``OSError`` naming the library."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        pytest.skip(f"{module} is not installed ({install}): {exc}")
    except OSError as exc:
        pytest.skip(f"{module} is installed but its C library does not load here: {exc}")


def shipped_experiment(name: str, stop: float, iso2631: dict | None = None, **experiment):
    """The shipped scenario ``name`` parsed with its experiment table changed
    (``stop`` [s] and any other ``[experiment]`` key; ``iso2631``: keys of
    its ``[iso2631]`` table), so that it gets the defaults a user's scenario
    with these settings gets."""
    import copy

    from orchestrator.apps import scenario as scn
    from orchestrator.apps import shipped

    doc = copy.deepcopy(scn.load(shipped.scenario(name)).raw)
    doc["experiment"].update(stop=stop, **experiment)
    doc.setdefault("iso2631", {}).update(iso2631 or {})
    return scn.parse(doc)


#: libcosim on one occupant FMU with one Real initial value, three steps; prints the outcome as JSON
_LIBCOSIM_INITIAL_VALUE = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

log_output_level(CosimLogLevel.ERROR)
fmu, name, value = sys.argv[1], sys.argv[2], float(sys.argv[3])
ex = CosimExecution.from_step_size(1_000_000)  # 1 ms [ns]
occ = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="occupant"))
vr = {v.name.decode(): v.reference for v in ex.slave_variables(occ)}
obs = CosimObserver.create_last_value()
ex.add_observer(obs)
accepted = ex.real_initial_value(occ, vr[name], value)
steps = [bool(ex.step()) for _ in range(3)]
print(json.dumps({"accepted": accepted, "steps": steps, "head_az": obs.last_real_values(occ, [vr["head_az"]])}))
"""


def libcosim_initial_value(fmu, name: str, value: float, cwd):
    """``(returncode, outcome dict or None, log)`` of libcosim (libcosimpy)
    stepping the occupant FMU ``fmu`` three times after the initial value
    ``name`` = ``value``, in a subprocess: libcosim can abort its process
    (a C++ exception through its C API), which must not end the test run."""
    import json
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-c", _LIBCOSIM_INITIAL_VALUE, str(fmu), name, repr(value)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        check=False,
    )
    out = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else None
    return r.returncode, out, r.stdout + r.stderr  # libcosim logs to stdout
