"""Occupant parameter files: loading, saving and the named sets shipped with
the package.

A parameter file is TOML (see ``ridecomfort_analysis/data/params/initial.toml`` for a
documented example): ``[units]``, ``[masses]`` (kg, one per mass group) and one
``[connections.<group>]`` table per connection group with ``kxx, kxz, kzz``
[N/m] and ``cxx, cxz, czz`` [N.s/m]. Validation is in the core
(:func:`ridecomfort_core.occupant.parameters_from_mapping`); this module only
reads and writes files.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from ridecomfort_analysis.atomic import atomic_path
from ridecomfort_core.errors import InputFileError, ParameterError
from ridecomfort_core.naming import DEFAULT_PARAMETER_SET, resolve_parameter_set, shipped_names
from ridecomfort_core.occupant import OccupantParameters, parameters_from_mapping, parameters_to_toml
from ridecomfort_core.textfiles import read_toml_file

DATA_DIR = Path(__file__).parent / "data"
PARAMS_DIR = DATA_DIR / "params"

#: the set used when none is named
DEFAULT_SET = DEFAULT_PARAMETER_SET


def named_sets() -> list:
    return shipped_names(PARAMS_DIR)


def resolve(name_or_path) -> Path:
    """A set name (``initial``, ``identified``) or a path to a TOML file;
    ``None`` is the default set (:func:`ridecomfort_core.naming.resolve_parameter_set`)."""
    return resolve_parameter_set(name_or_path, PARAMS_DIR)


def load_parameters(name_or_path=None, strict_bounds: bool = False) -> OccupantParameters:
    """Load and validate a parameter set.

    Values outside the Eq. (9) bounds are warned about (``UserWarning``), or
    raised as :class:`ParameterError` with ``strict_bounds=True``.
    """
    path = resolve(name_or_path)
    try:
        data = read_toml_file(path, "parameter set")
    except InputFileError as exc:
        raise ParameterError(str(exc)) from None
    params, warns = parameters_from_mapping(data, where=str(path))
    if warns:
        if strict_bounds:
            raise ParameterError(f"{path}: " + "; ".join(warns))
        for w in warns:
            warnings.warn(f"{path}: {w}", stacklevel=2)
    return params


def save_parameters(params: OccupantParameters, path, description: str = "", fit: dict | None = None) -> Path:
    """Write atomically (temporary file, then rename); never into the shipped
    package folders (:func:`ridecomfort_analysis.outputs.refuse_shipped`)."""
    path = Path(path)
    text = parameters_to_toml(params, description=description, fit=fit)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path
