"""Helpers of the applications: TOML reading, JSON encoding of results
(numpy values as plain numbers, non-finite as null) and the figure
formats every plot writer produces."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path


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
