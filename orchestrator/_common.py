"""Helpers shared by the co-simulation layer and the CLI: TOML reading, JSON
encoding, output-folder checks and source hashing (atomic file output is
:mod:`ridecomfort.atomic`)."""

from __future__ import annotations

import contextlib
import json
import math
import sys
import zipfile
import zlib
from pathlib import Path

#: what reading a member of a zip archive (an FMU, an SSP) raises when the archive is damaged, encrypted or
#: compressed in a way Python does not read
ZIP_READ_ERRORS = (zipfile.BadZipFile, zlib.error, OSError, EOFError, RuntimeError, NotImplementedError, ValueError)

#: the mode of each member of an archive the project writes (an FMU, an SSP): readable by every user, and
#: executable as well under ``binaries/``, where a host loads the shared libraries (zipfile's ``writestr`` of a
#: bare name stores 0600, which a host run by another user than the one who unpacked it cannot read)
MEMBER_MODE, BINARY_MEMBER_MODE = 0o644, 0o755


def archive_member(name: str, date_time=None) -> zipfile.ZipInfo:
    """The :class:`zipfile.ZipInfo` of archive member ``name`` (deflated), its
    mode :data:`BINARY_MEMBER_MODE` under ``binaries/`` and for a folder entry
    (a name ending in ``/``), :data:`MEMBER_MODE` otherwise, stored as a Unix
    mode so that unzip and the FMI hosts' unpackers restore it. ``date_time``:
    the member's time stamp (default now)."""
    import stat
    import time

    info = zipfile.ZipInfo(name, date_time=tuple(date_time or time.localtime()[:6]))
    folder = name.endswith("/")
    mode = BINARY_MEMBER_MODE if folder or name.startswith("binaries/") else MEMBER_MODE
    info.external_attr = ((stat.S_IFDIR if folder else stat.S_IFREG) | mode) << 16
    if folder:
        info.external_attr |= 0x10  # the MS-DOS directory flag, as zipfile writes for a folder
    info.create_system = 3  # Unix: the mode above is read
    info.compress_type = zipfile.ZIP_STORED if folder else zipfile.ZIP_DEFLATED
    return info


#: the generationTool of a standalone C FMU's model description (orchestrator.standalone writes it; the run's
#: fmu_build and the master's native loop tell the builds apart by it)
STANDALONE_GENERATION_TOOL = "ridecomfort standalone (orchestrator.standalone)"


def package_folder(package: str) -> Path:
    """The folder of an installed (or editable) package, found through the
    import system (:mod:`importlib.resources`), never through a path
    relative to a source file. A package reached through a symbolic link (a
    development overlay of ``fmus/``) resolves to its real folder, so the
    checkout it lives in is found."""
    import importlib.resources

    return Path(str(importlib.resources.files(package))).resolve()


def read_toml(path, error_class, what="file"):
    """Parse a TOML file (decoded by :func:`ridecomfort_core.textfiles.read_text_file`:
    a byte-order mark is dropped, another encoding named); a missing file is
    ``FileNotFoundError``, a syntax or encoding error ``error_class([message],
    path)`` (scenario and study errors)."""
    import tomllib

    from ridecomfort_core.errors import InputFileError
    from ridecomfort_core.textfiles import read_text_file

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist")
    try:
        return tomllib.loads(read_text_file(path, what))
    except InputFileError as exc:
        raise error_class([str(exc)], str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise error_class([f"not valid TOML: {exc}"], str(path)) from None


_PLAIN = (str, int, bool, type(None))


def to_jsonable(obj):
    """``obj`` with numpy arrays and scalars as lists and Python numbers, and
    a non-finite float as ``None`` (JSON has no NaN)."""
    # numpy is not imported here: where it is not loaded, no numpy object can be in ``obj``
    return _jsonable(obj, sys.modules.get("numpy"))


def _jsonable(obj, np):
    t = type(obj)
    if t is float:  # the common leaves first (a sweep's record holds thousands)
        return obj if math.isfinite(obj) else None
    if t in _PLAIN:
        return obj
    if isinstance(obj, dict):
        return {str(k): _jsonable(v, np) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, np) for v in obj]
    if np is not None and isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist(), np)
    if isinstance(obj, float) or (np is not None and isinstance(obj, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if np is not None and isinstance(obj, np.integer):
        return int(obj)
    if np is not None and isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def dumps(obj, **kw) -> str:
    return json.dumps(to_jsonable(obj), **kw)


#: suffixes of the figure formats every plot writer produces
PLOT_SUFFIXES = (".png", ".svg", ".pdf")


def add_force_argument(p) -> None:
    """The ``--force`` option of a command that writes single files named
    on its command line (:func:`check_output_path`)."""
    p.add_argument("--force", action="store_true", help="replace an output file that exists already")


def check_output_path(path, option: str, suffixes=None, force: bool = False):
    """Fail early (before any computation) on an output file named on the
    command line that cannot be written: a suffix the writer does not
    produce, a folder that does not exist or is not writable, a path inside
    the shipped package folders (:func:`ridecomfort.outputs.refuse_shipped`),
    a file that exists already unless ``force`` (``--force``)."""
    import os

    from ridecomfort.outputs import refuse_shipped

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


def forget_unpacked_fmu(unzipdir) -> int:
    """Drop the ``sys.path`` entries under ``unzipdir`` (an unpacked FMU
    that is freed and about to be deleted); returns how many.

    pythonfmu puts each instance's ``resources`` folder on ``sys.path`` and
    never takes it off: a long sweep would otherwise collect thousands of
    entries pointing at deleted folders, which every later import then
    searches. The FMU's modules stay loaded; ridecomfort FMUs need no
    further file from the folder."""
    import sys

    root = str(Path(unzipdir).resolve())
    stale = [p for p in sys.path if isinstance(p, str) and p and str(Path(p).resolve()).startswith(root)]
    for p in stale:
        while p in sys.path:
            sys.path.remove(p)
        sys.path_importer_cache.pop(p, None)
    return len(stale)


def file_stamp(path) -> tuple | None:
    """``(inode, size, modification and change time)`` of a file, or None
    when it cannot be read: a file replaced or rewritten since it was looked
    at has another (what the caches of one process check their entries by)."""
    try:
        st = Path(path).stat()
    except OSError:
        return None
    return (st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


#: :func:`hash_sources` digests by the files hashed and their stamps (a sweep's worker asks for the same
#: sources at every export lookup)
_SOURCE_DIGESTS: dict = {}


def hash_sources(paths) -> str:
    """SHA-256 (hex) over the files under ``paths`` (files or folders; no
    ``__pycache__`` or ``.pyc``), each named by its path relative to the
    folder that holds the given path, so the hash does not depend on where
    the package is installed. The builder stamps FMUs with it; ``run``
    recomputes it for the core it imported, so both use this one definition.
    Read once per version of the files in a process (:func:`file_stamp` of
    each: a file changed, added or removed since is read again)."""
    import hashlib

    entries = []
    for base in map(Path, paths):
        files = [base] if base.is_file() else sorted(base.rglob("*"))
        for f in files:
            if f.is_file() and "__pycache__" not in f.parts and not f.name.endswith(".pyc"):
                entries.append((f, str(f.relative_to(base.parent)), file_stamp(f)))
    key = tuple((str(f), rel, stamp) for f, rel, stamp in entries)
    if None not in (stamp for _f, _rel, stamp in entries) and key in _SOURCE_DIGESTS:
        return _SOURCE_DIGESTS[key]
    h = hashlib.sha256()
    for f, rel, _stamp in entries:
        h.update(rel.encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    _SOURCE_DIGESTS[key] = h.hexdigest()
    return _SOURCE_DIGESTS[key]


# --- caches that check what they hand out ---------------------------------------------------------------------

#: the suffix of the file beside a cache entry that records the SHA-256 of its content when it was made
DIGEST_SUFFIX = ".sha256"


def sha256_file(path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sha256_tree(folder) -> str:
    """SHA-256 (hex) over every entry under ``folder``: each file's path
    relative to it and bytes, each symbolic link's target (a link is
    content too: never followed)."""
    import hashlib
    import os

    h = hashlib.sha256()
    root = Path(folder)
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames.sort()
        for name in sorted(filenames) + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]:
            p = Path(dirpath) / name
            h.update(str(p.relative_to(root)).encode() + b"\0")
            h.update(b"L" + os.readlink(p).encode() if p.is_symlink() else b"F" + sha256_file(p).encode())
            h.update(b"\0")
    return h.hexdigest()


def private_folder(folder) -> bool:
    """True if ``folder`` is a real folder (not a symbolic link) owned by
    this user and writable by nobody else (no group or other write bit):
    what a cache of runnable files needs, since anyone who can write there
    can replace an entry and its recorded digest alike. Not POSIX: True."""
    import os
    import stat

    try:
        st = os.lstat(folder)
    except OSError:
        return False
    if not stat.S_ISDIR(st.st_mode):
        return False
    if not hasattr(os, "getuid"):  # pragma: no cover - not POSIX
        return True
    return st.st_uid == os.getuid() and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def make_private_folder(folder) -> bool:
    """Create cache folder ``folder`` if needed and take the group and
    other write bits off it if this user owns it (a cache folder of ours:
    a umask of 002 would leave it group-writable); returns
    :func:`private_folder` of it."""
    import os
    import stat

    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        st = os.lstat(folder)
        if hasattr(os, "getuid") and st.st_uid == os.getuid() and st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            os.chmod(folder, stat.S_IMODE(st.st_mode) & ~(stat.S_IWGRP | stat.S_IWOTH))
    except OSError:
        return False
    return private_folder(folder)


@contextlib.contextmanager
def cache_lock(lock):
    """Hold an exclusive ``flock`` on the file ``lock`` (created if needed)
    while the block runs: builds and exports into one cache folder from
    parallel processes are serialised. The file is opened without following a
    symbolic link and never truncated, so a link planted under its name does
    not reach the file it names (:class:`OSError` naming the lock); not
    POSIX: no lock."""
    import os

    lock = Path(lock)
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(lock, flags, 0o644)
    except OSError as exc:
        kind = "is a symbolic link" if lock.is_symlink() else "cannot be opened"
        raise OSError(f"the lock file {lock} {kind} ({exc.strerror}); remove it or name another folder") from None
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not on POSIX: no lock
            fcntl = None
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX)  # released when the descriptor is closed
        yield
    finally:
        os.close(fd)


def record_digest(entry, digest: str) -> None:
    """Record ``digest`` as the content of cache entry ``entry`` (in
    ``<entry>.sha256`` beside it, written atomically)."""
    from ridecomfort.atomic import atomic_write_text

    atomic_write_text(Path(f"{entry}{DIGEST_SUFFIX}"), digest + "\n")


def cached_entry_ok(entry, digest_of=sha256_file) -> bool:
    """True if cache entry ``entry`` (a file, or a folder with
    ``digest_of=sha256_tree``) has the content recorded when it was made
    (:func:`record_digest`) and its folder is private (:func:`private_folder`).
    Anything else (no record, a changed or truncated file, a cache others can
    write) is False: the caller makes the entry again."""
    entry = Path(entry)
    try:
        if entry.is_symlink() or not private_folder(entry.parent):
            return False
        recorded = Path(f"{entry}{DIGEST_SUFFIX}").read_text(encoding="utf-8").strip()
        return bool(recorded) and digest_of(entry) == recorded
    except (OSError, UnicodeDecodeError):
        return False


def run_child(cmd, timeout=None, grace: float = 10.0, private_tmp: bool = True, **kw):
    """``subprocess.run(cmd, capture_output=True, text=True, **kw)``, except
    that when this process is interrupted meanwhile (Ctrl-C, SIGTERM through
    the CLI, the ``timeout``) the child gets SIGINT, as on Ctrl-C, and
    ``grace`` seconds to clean up (its temporary folders) before it is
    killed; then the exception goes on (``subprocess.TimeoutExpired`` for
    the timeout). The child runs in a session of its own with SIGINT at its
    default (a background job inherits it ignored), so it is interrupted by
    this forwarding only, never half by a terminal's Ctrl-C. With
    ``private_tmp`` the child's ``TMPDIR`` is a folder of its own, removed
    when it has ended however it ended (killed included)."""
    import os
    import shutil
    import signal
    import subprocess
    import tempfile

    if os.name == "posix":
        kw.setdefault("start_new_session", True)
        kw.setdefault("preexec_fn", lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    tmp = tempfile.mkdtemp(prefix="rc_child_") if private_tmp else None
    try:
        if tmp is not None:
            kw["env"] = {**(kw.get("env") or os.environ), "TMPDIR": tmp, "TEMP": tmp, "TMP": tmp}
        with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw) as p:
            try:
                out, err = p.communicate(timeout=timeout)
            except BaseException:
                try:
                    p.send_signal(signal.SIGINT)
                    p.communicate(timeout=grace)
                except BaseException:  # noqa: BLE001 - a second interrupt, or the grace is over: no more waiting
                    p.kill()
                    p.communicate()
                raise
        return subprocess.CompletedProcess(cmd, p.returncode, out, err)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def read_build_info(path) -> dict:
    """The ``resources/build_info.json`` of a ridecomfort FMU at ``path``
    (``{}`` if absent, not JSON or not a JSON object: a file of another kind
    is not ours). The one reader: builder, standalone, compliance, scenario
    and SSP import use it."""
    try:
        with zipfile.ZipFile(path) as zf:
            info = json.loads(zf.read("resources/build_info.json"))
    except (KeyError, OSError, zipfile.BadZipFile, ValueError, RuntimeError):  # RuntimeError: an encrypted member
        return {}
    return info if isinstance(info, dict) else {}
