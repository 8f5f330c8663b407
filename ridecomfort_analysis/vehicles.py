"""Vehicle parameter files: the reference CSV of full-car parameter sets.

The named sets themselves are constants in the core
(:data:`ridecomfort_core.vehicle.FULL_CAR_PARAMETER_SETS`); this module
reads ``data/full_car_7dof_parameter_sets.csv`` (or a file of the same
layout) so that the constants can be checked against it and other sets
loaded.
"""

from __future__ import annotations

import re
from pathlib import Path

from ridecomfort_core.errors import InputFileError, ParameterError
from ridecomfort_core.textfiles import parse_csv_text, read_text_file
from ridecomfort_core.vehicle import FULL_CAR_PARAMETER_SETS, GRAVITY, FullCarParameters

DATA_DIR = Path(__file__).parent / "data"
PARAMETER_SETS_CSV = DATA_DIR / "full_car_7dof_parameter_sets.csv"

#: CSV row -> FullCarParameters field(s); per-wheel CSV rows shared by both axles
_ROW_FIELDS = {
    "sprung_mass_ms": ("sprung_mass",),
    "pitch_inertia_Iyy": ("pitch_inertia",),
    "roll_inertia_Ixx": ("roll_inertia",),
    "unsprung_front_each": ("unsprung_mass_front",),
    "unsprung_rear_each": ("unsprung_mass_rear",),
    "susp_stiffness_front_each": ("suspension_stiffness_front",),
    "susp_stiffness_rear_each": ("suspension_stiffness_rear",),
    "susp_damping_front_each": ("suspension_damping_front",),
    "susp_damping_rear_each": ("suspension_damping_rear",),
    "tyre_stiffness_each": ("tyre_stiffness_front", "tyre_stiffness_rear"),
    "tyre_damping_each": ("tyre_damping_front", "tyre_damping_rear"),
    "cg_to_front_axle_a": ("cg_to_front_axle",),
    "cg_to_rear_axle_b": ("cg_to_rear_axle",),
    "front_track_tf": ("front_track",),
    "rear_track_tr": ("rear_track",),
    "antiroll_bar": ("antiroll_stiffness_front",),
}

_NUMBER = re.compile(r"^\s*([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)")


def _number(text: str, where: str):
    """Leading number of a CSV cell (``"1460 (unverified)"`` -> 1460.0);
    ``"none"`` -> 0.0."""
    t = text.strip()
    if t.lower() == "none":
        return 0.0
    m = _NUMBER.match(t)
    if not m:
        raise ParameterError(f"{where}: {text!r} is not a number")
    return float(m.group(1))


def read_parameter_sets(path=PARAMETER_SETS_CSV) -> dict:
    """All sets in a parameter-set CSV as ``{column name: FullCarParameters}``.

    Seat position: the core default (the CSV has none). The CSV's
    ``SET_A`` sprung mass (1730.38 kg) is the rounded 16975 N / 9.81.
    """
    path = Path(path)
    try:
        table = parse_csv_text(read_text_file(path, "vehicle parameter file"), f"vehicle parameter file {path}")
    except (OSError, InputFileError) as exc:
        raise ParameterError(str(exc)) from None
    rows = [list(table.columns)] + [cells for _lineno, cells in table.rows() if cells]
    if not rows or rows[0][:2] != ["parameter", "unit"]:
        raise ParameterError(f"{path}: first non-comment row must be 'parameter,unit,<set>...'")
    names = rows[0][2:]
    values = {n: {} for n in names}
    for line in rows[1:]:
        key = line[0].strip()
        if key not in _ROW_FIELDS:
            raise ParameterError(f"{path}: unknown row {key!r}; known: {', '.join(_ROW_FIELDS)}")
        for name, cell in zip(names, line[2:]):
            for fld in _ROW_FIELDS[key]:
                values[name][fld] = _number(cell, f"{path}, row {key}, set {name}")
    out = {}
    for name, kw in values.items():
        missing = sorted({f for fs in _ROW_FIELDS.values() for f in fs} - set(kw))
        if missing:
            raise ParameterError(f"{path}: set {name} lacks {', '.join(missing)}")
        out[name] = FullCarParameters(name=name, source=str(path), **kw)
    return out


def load_vehicle_parameters(name_or_path="SET_A", **changes) -> FullCarParameters:
    """A shipped set name (``SET_A``, ``SET_B``, ``SET_C``) or ``path.csv:COLUMN``."""
    s = str(name_or_path)
    if s in FULL_CAR_PARAMETER_SETS:
        p = FULL_CAR_PARAMETER_SETS[s]
    else:
        path, _, column = s.rpartition(":")
        if not path or not Path(path).exists():
            raise ParameterError(
                f"vehicle parameters {s!r}: neither a shipped set ({', '.join(FULL_CAR_PARAMETER_SETS)}) "
                "nor 'file.csv:COLUMN' of an existing file"
            )
        sets = read_parameter_sets(path)
        if column not in sets:
            raise ParameterError(f"{path}: no column {column!r}; columns: {', '.join(sets)}")
        p = sets[column]
    return p.with_updates(**changes) if changes else p


__all__ = ["GRAVITY", "PARAMETER_SETS_CSV", "load_vehicle_parameters", "read_parameter_sets"]
