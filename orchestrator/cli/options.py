"""Options and checks shared by the commands: ``--force`` and the early
refusal of an output file named on the command line that cannot be
written."""

from __future__ import annotations

from pathlib import Path

from orchestrator.apps.common import PLOT_SUFFIXES


def add_force_argument(p) -> None:
    """The ``--force`` option of a command that writes single files named
    on its command line (:func:`check_output_path`)."""
    p.add_argument("--force", action="store_true", help="replace an output file that exists already")


def check_output_path(path, option: str, suffixes=None, force: bool = False):
    """Fail early (before any computation) on an output file named on the
    command line that cannot be written: a suffix the writer does not
    produce, a folder that does not exist or is not writable, a path inside
    the shipped package folders (:func:`ridecomfort_analysis.outputs.refuse_shipped`),
    a file that exists already unless ``force`` (``--force``)."""
    import os

    from ridecomfort_analysis.outputs import refuse_shipped

    if path is None:
        return
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise ValueError(f"{option} {path}: the file name must end in {', '.join(suffixes)}")
    if p.is_dir():
        raise ValueError(f"{option} {path} is a folder; name a file in it")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{option} {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"{option} {path}: folder {folder} is not writable")
    refuse_shipped(p, option)
    if not force and (p.exists() or p.is_symlink()):
        raise ValueError(f"{option} {path} exists already and is not replaced; add --force to replace it")


def check_plot_path(path, force: bool = False):
    """:func:`check_output_path` for a ``--plot`` figure."""
    check_output_path(path, "--plot", PLOT_SUFFIXES, force)
