"""Names: how a user names a shipped file, and how model outputs are named.

Two facts live here because every layer needs them and none may import
upwards: the FMUs (which carry only the core), the analysis layer and the
orchestrator.

*File or shipped name.* :func:`resolve_named_file` is the one rule by which
a parameter set, scenario, study or target is named: a bare name (no folder,
no suffix) of a file shipped in ``folder`` is that file; anything else is a
path, tried relative to ``relative_to`` first. This looks at the file system
(``is_file``) and reads nothing.

*Output names.* The core names a model output with a signal expression,
``acc(head.z)``, ``pos(thighs.x)``, ``force(total.z)``, ``seat.az``
(:meth:`ridecomfort_core.occupant.OccupantModel.output_names`); the FMUs,
result columns and summaries use FMI-style variable names, ``head_az``,
``thighs_x``, ``force_total_z``, ``seat_az``. :func:`variable_name` is the
one mapping from the first to the second, and :func:`signal_name` its
inverse. A result column is ``<instance>.<variable>`` (``occupant.head_az``);
an ISO 2631-1 evaluation names the acceleration it judged
``<segment>.<axis>`` (``head.z``, ``seat.x``): :func:`evaluation_key`.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

__all__ = [
    "DEFAULT_PARAMETER_SET",
    "FALLBACK_PARAMETER_SET",
    "default_parameter_set",
    "evaluation_key",
    "resolve_named_file",
    "resolve_parameter_set",
    "shipped_names",
    "signal_name",
    "variable_name",
]


def shipped_names(folder, suffix: str = ".toml") -> list:
    """Sorted names of the files ``*<suffix>`` shipped in ``folder``."""
    folder = Path(folder)
    return sorted(p.name[: -len(suffix)] for p in folder.glob(f"*{suffix}") if p.is_file())


def resolve_named_file(name, folder, what: str, suffix: str = ".toml", relative_to=None, noun: str = "") -> Path:
    """The file a user means by ``name``: a shipped ``<folder>/<name><suffix>``
    when ``name`` is a bare name of one, else the path ``name`` (relative
    paths tried against the folder ``relative_to`` first, then the working
    folder). ``FileNotFoundError`` naming ``what`` and listing the shipped
    names otherwise. ``noun`` is how the shipped files are called in the
    message (default ``what``)."""
    s = str(name).strip()
    folder = Path(folder)
    bare = s and os.sep not in s and "/" not in s and not s.endswith(suffix)
    if bare and (folder / f"{s}{suffix}").is_file():
        return folder / f"{s}{suffix}"
    p = Path(s)
    candidates = []
    if relative_to is not None and s and not p.is_absolute():
        candidates.append(Path(relative_to) / p)
    if s:
        candidates.append(p)
    for c in candidates:
        if c.is_file():
            return c
    shipped = ", ".join(shipped_names(folder, suffix)) or "none"
    where = " (relative to its file or the working folder)" if relative_to is not None else ""
    raise FileNotFoundError(f"{what} {s!r} is neither a shipped {noun or what} ({shipped}) nor an existing file{where}")


_SIGNAL = re.compile(r"^(?P<kind>pos|vel|acc|force)\((?P<body>\w+)\.(?P<axis>[xz])\)$")
_KIND_SUFFIX = {"pos": "", "vel": "v", "acc": "a"}


def variable_name(signal: str) -> str:
    """FMI variable name of a core output expression:
    ``acc(head.z)`` -> ``head_az``, ``vel(head.x)`` -> ``head_vx``,
    ``pos(head.z)`` -> ``head_z``, ``force(total.z)`` -> ``force_total_z``,
    ``seat.az`` -> ``seat_az``. ``ValueError`` for anything else."""
    m = _SIGNAL.match(signal)
    if m:
        kind, body, axis = m.group("kind"), m.group("body"), m.group("axis")
        if kind == "force":
            return f"force_{body}_{axis}"
        return f"{body}_{_KIND_SUFFIX[kind]}{axis}"
    m = re.match(r"^(?P<body>\w+)\.(?P<q>[va]?[xz])$", signal)
    if m:
        return f"{m.group('body')}_{m.group('q')}"
    raise ValueError(f"{signal!r} is not a core output name such as 'acc(head.z)', 'force(total.z)' or 'seat.az'")


def evaluation_key(variable: str) -> str:
    """The ISO 2631-1 results' name of an acceleration variable:
    ``head_az`` -> ``head.z``, ``seat_ax`` -> ``seat.x``."""
    m = re.match(r"^(?P<body>\w+)_a(?P<axis>[xz])$", variable)
    if m is None:
        raise ValueError(f"{variable!r} is not an acceleration variable such as 'head_az' or 'seat_ax'")
    return f"{m.group('body')}.{m.group('axis')}"


def signal_name(variable: str) -> str:
    """Inverse of :func:`variable_name` for occupant segment and force
    variables: ``head_az`` -> ``acc(head.z)``, ``force_total_z`` ->
    ``force(total.z)``."""
    m = re.match(r"^force_(?P<body>\w+)_(?P<axis>[xz])$", variable)
    if m:
        return f"force({m.group('body')}.{m.group('axis')})"
    m = re.match(r"^(?P<body>\w+)_(?P<q>[va]?)(?P<axis>[xz])$", variable)
    if m:
        kind = {"": "pos", "v": "vel", "a": "acc"}[m.group("q")]
        return f"{kind}({m.group('body')}.{m.group('axis')})"
    raise ValueError(f"{variable!r} is not an occupant variable name such as 'head_az' or 'force_total_z'")


#: the occupant parameter set used when none is named, and the one used where it is not shipped
DEFAULT_PARAMETER_SET = "identified"
FALLBACK_PARAMETER_SET = "initial"


def default_parameter_set(folder) -> str:
    """Name of the set used when none is named, among those shipped in ``folder``."""
    return (
        DEFAULT_PARAMETER_SET if (Path(folder) / f"{DEFAULT_PARAMETER_SET}.toml").is_file() else FALLBACK_PARAMETER_SET
    )


def resolve_parameter_set(name, folder) -> Path:
    """An occupant parameter set: a set shipped in ``folder`` by name, or a
    TOML file; ``None`` or an empty name is the default set. The one rule for
    the host (``ridecomfort_analysis.params``) and the occupant FMU."""
    s = "" if name is None else str(name).strip()
    return resolve_named_file(s or default_parameter_set(folder), folder, "parameter set", noun="set")
