"""Shared pytest fixtures. Keep this file minimal and generic; add fixtures
that several test modules need.

* the repository root is put on ``sys.path`` so tests can import the
  top-level ``build_fmus`` module;
* ``built_fmus`` (session): ``{name: Path}`` of every FMU, built once per
  test session into ``build/fmus/`` (rebuilt only when stale).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def built_fmus():
    import build_fmus

    return build_fmus.build()
