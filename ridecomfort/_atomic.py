"""Atomic file output: a result is written to a temporary file beside its
final name and renamed over it only when complete, so nothing half-written
ever carries a result's name."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path"]


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp"):
    """Yield a temporary path in ``path``'s folder (created if needed) for
    the caller to write; on success it gets mode 0644 (``mkstemp`` creates
    0600) and replaces ``path``, on any failure it is removed. ``suffix``
    lets writers that pick their format from the name (matplotlib) see it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
