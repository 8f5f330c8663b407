"""Shared pytest fixtures. Keep this file minimal and generic; add fixtures
that several test modules need.

* ``built_fmus`` (session): ``{name: Path}`` of every FMU, built once per
  test session into the builder's default folder (``build/fmus/`` of the
  checkout; rebuilt only when stale).
* ``import_or_skip(module, install)``: a third-party module, or the test
  skipped naming what is missing (``from conftest import import_or_skip``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def built_fmus():
    from orchestrator import builder as build_fmus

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
