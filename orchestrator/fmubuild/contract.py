"""The vehicle FMU contract, checked on an FMU file.

The contract itself (names, causality, units, signs) is data in the core,
:func:`ridecomfort_core.vehicle.vehicle_contract`, documented in
``docs/vehicle.md`` and ``fmus/vehicle/README.md``. This module reads an
FMU's model description and reports every way it falls short.
"""

from __future__ import annotations

from pathlib import Path

from ridecomfort_core.seat import check_seat_variables, seat_contract
from ridecomfort_core.vehicle import (
    check_vehicle_variables,
    contract_seats,
    contract_wheels,
    seat_suffixes,
    vehicle_contract,
)

__all__ = ["check_seat_fmu", "check_vehicle_fmu", "seat_contract", "vehicle_contract"]


def _read(path, what: str):
    """``(model description, {name: (causality, unit)})`` of the FMU ``path``
    (a Real's unit is its own or its declared type's), or ``(None, [problem])``
    when its model description cannot be read: a broken FMU is a finding, not
    a crash. ``what`` names the FMU in the error for a missing file."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{what} {str(path)!r} does not exist")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - a broken FMU is a finding, not a crash
        return None, [f"cannot read the model description of {path.name}: {exc}"]
    variables = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        variables[v.name] = (v.causality, unit or "")
    return md, variables


def check_vehicle_fmu(path, wheels: int | None = None) -> list:
    """Every missing or wrong variable of the vehicle FMU ``path`` as a
    readable message (empty list: the FMU satisfies the contract).

    Beyond names, causality and units (the core check) it requires the
    contract variables to be continuous Reals, the FMU to support
    co-simulation, and the seat displacement and velocity outputs to have no
    direct feedthrough (``ModelStructure/Outputs`` dependencies), which keeps
    the seat interface free of algebraic loops. ``wheels``: 1, 2 or 4, default
    inferred (:func:`ridecomfort_core.vehicle.contract_wheels`); the seat
    points are inferred too (:func:`~ridecomfort_core.vehicle.contract_seats`:
    ``seat_force_z_1`` .. ``_n``, every seat variable once per seat point).
    """
    md, variables = _read(path, "vehicle FMU")
    if md is None:
        return variables
    by_name = {v.name: v for v in md.modelVariables}
    problems = []
    if md.coSimulation is None:
        problems.append("the FMU does not support co-simulation (no <CoSimulation> element)")
    problems += check_vehicle_variables(variables, wheels)
    if wheels is None:
        wheels = contract_wheels(variables)
    seats = contract_seats(variables)
    for name in vehicle_contract(wheels, seats):
        v = by_name.get(name)
        if v is None:
            continue
        if v.type != "Real":
            problems.append(f"{name!r} is of type {v.type}, the contract requires Real")
        if v.variability not in (None, "continuous"):
            problems.append(f"{name!r} has variability {v.variability!r}, the contract requires 'continuous'")
    inputs = {v for v in md.modelVariables if v.causality == "input"}
    no_feedthrough = {f"seat_{q}{s}" for s in seat_suffixes(seats) for q in ("x", "z", "vx", "vz")}
    for unknown in md.outputs:
        name = unknown.variable.name
        if name in no_feedthrough:
            deps = unknown.dependencies
            if deps is None:
                problems.append(
                    f"{name!r} declares no dependencies (so it may depend on every input); the "
                    "contract requires no direct feedthrough for seat displacement and velocity"
                )
            elif any(d in inputs for d in deps):
                problems.append(
                    f"{name!r} depends directly on input(s) "
                    f"{', '.join(d.name for d in deps if d in inputs)}; the contract requires none"
                )
    return problems


def check_seat_fmu(path) -> list:
    """Every way the seat FMU ``path`` falls short of the seat contract
    (:func:`ridecomfort_core.seat.seat_contract`: names, causality, units,
    continuous Reals) and of its loop rule: the seat-pan and backrest
    displacement and velocity outputs must not depend directly on the
    occupant's force inputs (no algebraic loop seat -> occupant -> seat)."""
    md, variables = _read(path, "seat FMU")
    if md is None:
        return variables
    for v in md.modelVariables:
        if v.name in seat_contract() and (v.type != "Real" or v.variability not in (None, "continuous")):
            problems_type = f"{v.name!r} must be a continuous Real, got {v.variability} {v.type}"
            variables[v.name] = (problems_type, variables[v.name][1])
    problems = check_seat_variables(variables)
    forces = {v for v in md.modelVariables if v.causality == "input" and v.name.startswith(("force_", "still_force_"))}
    for unknown in md.outputs:
        name = unknown.variable.name
        if name.startswith(("seat_pan_", "backrest_")) and name.rsplit("_", 1)[1] in ("x", "z", "vx", "vz"):
            deps = unknown.dependencies
            if deps is None or any(d in forces for d in deps):
                problems.append(
                    f"{name!r} may depend directly on the occupant's forces; the seat contract requires "
                    "surface displacement and velocity free of them"
                )
    return problems
