"""Where outputs may go: the one rule every command that writes follows.

* **Names that cannot escape.** A file name taken from an input file (a
  study's ``[[study.plots]] file``) is a plain name: no folder part, no
  ``..``, not hidden, with a suffix the writer produces
  (:func:`check_output_name`, :func:`output_file`).
* **Shipped data is never written.** :func:`refuse_shipped` refuses any path
  inside the project's package folders (the parameter sets, targets,
  scenarios, studies and FMU sources every command reads);
  :func:`ridecomfort_analysis.atomic.atomic_path`, through which every result is
  written, calls it (both live in :mod:`ridecomfort_analysis.atomic`, re-exported here).
* **An output folder is owned by one run at a time, and holds only what the
  project wrote.** :class:`OutputFolder` locks the folder for the duration
  of a run (a second run into it is refused at once, not interleaved), and
  refuses a folder that holds files ridecomfort did not write; it marks the
  folder as written by a command (``.ridecomfort-output.json``, listing the
  files written with their SHA-256), and replaces or deletes only files
  listed there and unchanged since.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import stat
from pathlib import Path

from .atomic import OutputPathError, atomic_write_text, refuse_shipped, shipped_folders

__all__ = [
    "MARKER",
    "OutputFolder",
    "OutputFolderError",
    "OutputPathError",
    "check_output_name",
    "output_file",
    "refuse_shipped",
    "shipped_folders",
    "writable_folder",
]

#: marks a folder as written by a ridecomfort command (its kind and the files it wrote)
MARKER = ".ridecomfort-output.json"
#: the lock file held while a command writes into the folder
LOCK = ".ridecomfort-output.lock"


class OutputFolderError(ValueError):
    """An output folder cannot be used: another run holds it, or it holds
    files the project did not write."""


def check_output_name(name, what: str, suffixes=None) -> str:
    """``name`` if it is a plain file name that stays in the folder it is
    joined to: no folder part (``/``, ``\\``), not ``.`` or ``..``, not
    hidden (a leading ``.``), no NUL, and with one of ``suffixes`` (a tuple
    of lower-case suffixes such as ``(".png", ".svg", ".pdf")``), else
    :class:`OutputPathError` naming ``what``."""
    valid = f"a plain file name such as 'plot{suffixes[0] if suffixes else '.txt'}' (no folder, no '..', not hidden)"
    if not isinstance(name, str) or not name.strip():
        raise OutputPathError(f"{what} = {name!r} must be {valid}")
    if "/" in name or "\\" in name or "\0" in name or name in (".", "..") or name.startswith("."):
        raise OutputPathError(f"{what} = {name!r} must be {valid}: files go inside the output folder")
    if suffixes and Path(name).suffix.lower() not in suffixes:
        raise OutputPathError(f"{what} = {name!r} must end in {', '.join(suffixes)} (the format is read from it)")
    return name


def output_file(folder, name, what: str, suffixes=None) -> Path:
    """``folder / name`` after :func:`check_output_name`."""
    return Path(folder) / check_output_name(name, what, suffixes)


def _plain_name(name) -> bool:
    """True for a plain file name in a folder: a non-empty string with no
    folder part, not ``.`` or ``..``, no NUL, not the marker or the lock."""
    return isinstance(name, str) and name not in ("", ".", "..", MARKER, LOCK) and not any(c in name for c in "/\\\0")


def _read_plain(path: Path, limit: int = 1 << 24) -> str:
    """The UTF-8 text of ``path`` if it is a regular file, read without
    following a symbolic link (``O_NOFOLLOW``) and at most ``limit`` bytes;
    :class:`OSError` otherwise."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise OSError(f"{path} is not a regular file")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise OSError(f"{path} is larger than {limit} bytes")
    return data.decode("utf-8")


def _read_marker(folder: Path):
    try:
        data = json.loads(_read_plain(folder / MARKER))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("kind"), str) else None


def writable_folder(path, what: str = "folder") -> Path:
    """Create ``path`` (and its parents) and check that a file can be
    written in it and that it is not a shipped package folder;
    :class:`OutputFolderError` naming the folder otherwise. Called before
    long work whose results go there (and on entering an :class:`OutputFolder`)."""
    import tempfile

    path = Path(path)
    refuse_shipped(path, what)
    if path.exists() and not path.is_dir():
        raise OutputFolderError(f"{what} {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise OutputFolderError(f"{what} {path} cannot be created or written: {exc}") from None
    return path


class OutputFolder:
    """An output folder claimed by one command run (a context manager).

    On entry the folder is created if needed and checked writable and not
    shipped; a lock (``fcntl.flock`` on ``.ridecomfort-output.lock``) is taken
    without waiting (:class:`OutputFolderError` if another run holds it);
    then the folder must be empty or marked as written by a command of the
    same ``kind`` (``run``, ``sweep`` ...), else :class:`OutputFolderError`
    lists the foreign files. The lock is released on exit.

    :meth:`remove` deletes only files listed in the marker and unchanged
    since; :meth:`expect` and :meth:`record` add files to it (before and
    after writing them)."""

    def __init__(self, path, kind: str, what: str = "output folder"):
        self.path = Path(path)
        self.kind = kind
        self.what = what
        self._lock = None
        self.files = {}  # name -> SHA-256 of what was written (None: being written)

    def __enter__(self):
        self._existed = os.path.lexists(self.path)
        self._had_marker = self._existed and os.path.lexists(self.path / MARKER)
        self._made = []  # sub-folders this claim created (subfolder)
        p = writable_folder(self.path, self.what)
        fd = self._open_lock(p)
        self._lock = fd
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self._check_owner()
        except BaseException:
            self._release()
            raise
        return self

    def _open_lock(self, p: Path) -> int:
        """Open and ``flock`` the lock file of folder ``p``: never through a
        symbolic link (``O_NOFOLLOW``), only a regular file, and the file
        still of that name once locked (an earlier holder unlinks it on
        release); :class:`OutputFolderError` for a folder in use or a lock
        name that is not a plain file of ours."""
        lock = p / LOCK
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        flags |= getattr(os, "O_NONBLOCK", 0)  # a FIFO planted under the lock's name must not block the open
        for _ in range(10):  # another holder may unlink the lock between our open and flock
            try:
                fd = os.open(lock, flags, 0o644)
            except OSError as exc:
                kind = "a symbolic link" if lock.is_symlink() else "not a regular file"
                if lock.is_symlink() or exc.errno in (errno.ELOOP, errno.EISDIR):
                    raise OutputFolderError(
                        f"{self.what} {p}: its lock {LOCK} is {kind}; nothing is written through it "
                        "(remove it or name another folder)"
                    ) from None
                raise OutputFolderError(f"{self.what} {p} cannot be created or written: {exc}") from None
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode) or st.st_nlink > 1:
                os.close(fd)
                raise OutputFolderError(
                    f"{self.what} {p}: its lock {LOCK} is not a regular file of its own (a device, FIFO or "
                    "hard link); nothing is written through it (remove it or name another folder)"
                )
            try:
                import fcntl

                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except ImportError:  # pragma: no cover - not POSIX: no lock, the other checks still hold
                return fd
            except OSError:
                os.close(fd)
                holder = ""
                with contextlib.suppress(OSError, ValueError):
                    holder = f" (process {int(_read_plain(lock).split()[0])})"
                raise OutputFolderError(
                    f"{self.what} {p} is in use by another run{holder}; wait for it to finish or name another folder"
                ) from None
            try:
                same = os.path.samestat(st, os.lstat(lock))
            except OSError:
                same = False
            if same:
                return fd
            os.close(fd)  # unlinked (or replaced) by its last holder meanwhile: open the new one
        raise OutputFolderError(f"{self.what} {p}: its lock {LOCK} keeps changing; try again")

    def _check_owner(self):
        p = self.path
        marker = _read_marker(p)
        entries = sorted(e.name for e in p.iterdir() if e.name not in (MARKER, LOCK))
        if marker is None:
            if entries:
                shown = ", ".join(entries[:8]) + (f" and {len(entries) - 8} more" if len(entries) > 8 else "")
                raise OutputFolderError(
                    f"{self.what} {p} is not empty and was not written by ridecomfort ({shown}); "
                    "nothing in it is overwritten or deleted: name a new or empty folder"
                )
        elif marker["kind"] != self.kind:
            raise OutputFolderError(
                f"{self.what} {p} holds the output of '{marker['kind']}', not of '{self.kind}'; name another folder"
            )
        files = (marker or {}).get("files", {})
        self.files = (  # a name with a folder part or '..' is never ours, whatever the marker says
            {k: v for k, v in files.items() if _plain_name(k) and isinstance(v, (str, type(None)))}
            if isinstance(files, dict)
            else {}
        )
        self._write_marker()

    def _write_marker(self):
        atomic_write_text(
            self.path / MARKER, json.dumps({"kind": self.kind, "files": self.files}, indent=1, sort_keys=True) + "\n"
        )

    def _digest(self, name: str):
        import hashlib

        h = hashlib.sha256()
        fd = os.open(self.path / name, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise OSError(f"{self.path / name} is not a regular file")
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()

    def _lstat(self, name: str):
        """``os.lstat`` of ``name`` in the folder (the entry itself, never
        what a symbolic link names), None if there is none."""
        try:
            return os.lstat(self.path / name)
        except FileNotFoundError:
            return None

    def owns(self, name: str) -> bool:
        """True if ``name`` does not exist, or is a file a command wrote here
        and nobody changed since (its SHA-256 is the one recorded; a file
        being written has none yet). Only a plain name (:func:`_plain_name`)
        for a regular file in the folder itself can be owned: a symbolic
        link, a folder part or ``..`` never."""
        if not _plain_name(name):
            return False
        st = self._lstat(name)
        if st is None:
            return True
        if name not in self.files or not stat.S_ISREG(st.st_mode):
            return False
        digest = self.files[name]
        try:
            return digest is None or self._digest(name) == digest
        except OSError:
            return False

    def check_writable(self, names):
        """:class:`OutputFolderError` if any of ``names`` exists and was not
        written by a command (a file the user put there)."""
        foreign = [n for n in names if not self.owns(n)]
        if foreign:
            raise OutputFolderError(
                f"{self.what} {self.path}: {', '.join(foreign)} would be overwritten but was not written by "
                "ridecomfort; move it away or name another folder"
            )

    def expect(self, *names):
        """Note files about to be written here (before writing them)."""
        self.files.update({n: None for n in names})
        self._write_marker()

    def record(self, *names):
        """Note files written here, with their SHA-256 (after writing them)."""
        for n in names:
            st = self._lstat(n) if _plain_name(n) else None
            if st is not None and stat.S_ISREG(st.st_mode):
                self.files[n] = self._digest(n)
        self._write_marker()

    def subfolder(self, name: str) -> Path:
        """The folder ``name`` inside this one (a plain name), created if
        needed: a real folder, never a symbolic link to one elsewhere
        (:class:`OutputFolderError` otherwise), so that what is written into
        it stays inside the output folder."""
        if not _plain_name(name):
            raise OutputFolderError(f"{self.what} {self.path}: {name!r} is not a plain folder name")
        target = self.path / name
        with contextlib.suppress(FileExistsError):
            target.mkdir()
            self._made.append(name)
        st = self._lstat(name)
        if st is None or not stat.S_ISDIR(st.st_mode):
            kind = "a symbolic link" if st is not None and stat.S_ISLNK(st.st_mode) else "not a folder"
            raise OutputFolderError(
                f"{self.what} {self.path}: {name}/ is {kind}; nothing is written through it "
                "(remove it or name another folder)"
            )
        return target

    def remove(self, name: str) -> bool:
        """Delete ``name`` if a command wrote it here (:meth:`owns`: a plain
        name of a regular file in this folder, listed in the marker and
        unchanged since); returns whether it did. Nothing outside the
        folder can be named: the marker is input like any file there."""
        if name in self.files and _plain_name(name) and self._lstat(name) is not None and self.owns(name):
            os.unlink(self.path / name)  # a plain name: the entry in this folder, no link followed
            del self.files[name]
            self._write_marker()
            return True
        return False

    def _release(self):
        if self._lock is not None:
            with contextlib.suppress(OSError):  # while still held: no stray lock file stays behind
                if os.path.samestat(os.fstat(self._lock), os.lstat(self.path / LOCK)):
                    os.unlink(self.path / LOCK)
            with contextlib.suppress(OSError):
                os.close(self._lock)  # closing the descriptor releases the flock
            self._lock = None

    def _leave_as_found(self):
        """A claim that wrote nothing (a command refused after it, for bad
        input) leaves the folder as it found it: its empty sub-folders, the
        marker it wrote into a folder without one and, once the lock is
        released, the folder it created are removed (a refused run left a
        folder holding only the marker). A folder another process fills
        meanwhile is not empty and stays."""
        if self._had_marker or self.files:
            return
        for name in reversed(self._made):
            with contextlib.suppress(OSError):
                os.rmdir(self.path / name)  # only if empty
        with contextlib.suppress(OSError):
            if {e.name for e in os.scandir(self.path)} - {LOCK} == {MARKER}:
                os.unlink(self.path / MARKER)

    def __exit__(self, *exc):
        if self._lock is not None:
            self._leave_as_found()
        self._release()
        if not self._existed:
            with contextlib.suppress(OSError):
                os.rmdir(self.path)  # only if empty
        return False
