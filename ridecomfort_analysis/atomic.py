"""Atomic file output: a result is written to a temporary file beside its
final name and renamed over it only when complete, so nothing half-written
ever carries a result's name. The one home of atomic writing for every
layer above the core."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["OutputPathError", "atomic_path", "atomic_savefig", "atomic_write_text", "refuse_shipped", "shipped_folders"]

#: the project's package folders, by the name they have in a source checkout or an
#: installed tree (pyproject.toml: packages and package-dir), beside ``ridecomfort_analysis``
_PACKAGE_FOLDERS = (
    "ridecomfort_core",
    "ridecomfort_analysis",
    "ridecomfort",
    "orchestrator",
    "ridecomfort_fmus",
    "fmus",
    "scenarios",
    "studies",
)


class OutputPathError(ValueError):
    """An output path is not allowed (escapes its folder, is shipped data, has
    a suffix the writer does not produce); the message names the key or
    option, the value and what would be valid."""


def shipped_folders() -> list:
    """The project's package folders (resolved) that exist beside this
    package: in a checkout ``ridecomfort_core/``, ``ridecomfort/``,
    ``orchestrator/``, ``fmus/``, ``scenarios/``, ``studies/``; in an
    installed tree the same packages in ``site-packages``."""
    here = Path(__file__).resolve().parent
    return [p for p in (here.parent / n for n in _PACKAGE_FOLDERS) if p.is_dir()]


def _inside(path: Path, folder: Path) -> bool:
    try:
        path.relative_to(folder)
        return True
    except ValueError:
        return False


def refuse_shipped(path, what: str = "output") -> Path:
    """``path`` unless it lies inside a shipped package folder
    (:func:`shipped_folders`); :class:`OutputPathError` otherwise. Symbolic
    links and ``..`` are resolved first."""
    p = Path(path)
    resolved = p.resolve() if p.exists() or p.is_symlink() else p.parent.resolve() / p.name
    for folder in shipped_folders():
        if resolved == folder or _inside(resolved, folder):
            raise OutputPathError(
                f"{what} {str(path)!r} is inside the shipped package folder {folder}: its files are the "
                "defaults every command reads and are never overwritten; write to a path outside it "
                "(and name that file where it is used, e.g. --params FILE)"
            )
    return p


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp"):
    """Yield a temporary path in ``path``'s folder (created if needed) for
    the caller to write (:class:`ridecomfort_analysis.outputs.OutputPathError` for a
    path inside the shipped package folders); on success it gets mode 0644 (``mkstemp`` creates
    0600) and replaces ``path``, on any failure it is removed. ``suffix``
    lets writers that pick their format from the name (matplotlib) see it."""
    path = Path(path)
    refuse_shipped(path)  # shipped data is never written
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


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def atomic_savefig(fig, path, **kw) -> Path:
    """Save a matplotlib figure atomically; the format follows the suffix."""
    path = Path(path)
    with atomic_path(path, suffix=path.suffix or ".png") as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kw)
    return path
