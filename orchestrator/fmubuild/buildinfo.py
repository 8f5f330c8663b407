"""What an FMU archive carries about its build: member modes, the hash of
its sources and its ``resources/build_info.json``."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

from orchestrator.engine.files import file_stamp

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
