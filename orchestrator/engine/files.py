"""File and cache helpers of the co-simulation engine: reading FMU archives,
file stamps, digests of cached entries, private folders, locks, child
processes. Generic: nothing here knows of ride comfort."""

from __future__ import annotations

import contextlib
import os
import shutil
import zipfile
import zlib
from pathlib import Path

#: what reading a member of a zip archive (an FMU, an SSP) raises when the archive is damaged, encrypted or
#: compressed in a way Python does not read
ZIP_READ_ERRORS = (zipfile.BadZipFile, zlib.error, OSError, EOFError, RuntimeError, NotImplementedError, ValueError)


def package_folder(package: str) -> Path:
    """The folder of an installed (or editable) package, found through the
    import system (:mod:`importlib.resources`), never through a path
    relative to a source file. A package reached through a symbolic link (a
    development overlay of ``fmus/``) resolves to its real folder, so the
    checkout it lives in is found."""
    import importlib.resources

    return Path(str(importlib.resources.files(package))).resolve()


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
    write_text_atomically(Path(f"{entry}{DIGEST_SUFFIX}"), digest + "\n")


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


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in its folder
    (mode 0644), so that a reader sees the old file or the whole new one,
    never a part."""
    import os
    import tempfile

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


COMPILERS = ("cc", "gcc", "clang")


def find_compiler() -> str | None:
    """``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on PATH."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc) or cc
    for name in COMPILERS:
        path = shutil.which(name)
        if path:
            return path
    return None


#: the environment variable naming the folder built FMUs (and the compiled master loop) go to
ENV_OUT = "RIDECOMFORT_FMU_DIR"


def source_checkout_at(root: Path) -> Path | None:
    """``root`` if it is the root of a source checkout (``pyproject.toml`` and
    ``build_fmus.py`` in it), else ``None`` (an installed package)."""
    return root if (root / "pyproject.toml").is_file() and (root / "build_fmus.py").is_file() else None


def build_folder(checkout: Path | None = None) -> Path:
    """Where built things go when no folder is named: ``$RIDECOMFORT_FMU_DIR``
    if set, else ``build/fmus/`` of the source ``checkout`` (``None``: an
    installed package), else the per-user cache
    (``$XDG_CACHE_HOME/ridecomfort/fmus``, default ``~/.cache/ridecomfort/fmus``);
    never a package folder."""
    import os

    env = os.environ.get(ENV_OUT, "").strip()
    if env:
        return Path(env).expanduser().resolve()
    if checkout is not None:
        return checkout / "build" / "fmus"
    cache = os.environ.get("XDG_CACHE_HOME", "").strip() or str(Path.home() / ".cache")
    return Path(cache).expanduser().resolve() / "ridecomfort" / "fmus"
