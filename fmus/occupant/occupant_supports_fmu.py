"""Occupant FMU with separate supports: the 32-DOF seated passenger of
``ridecomfort_core.occupant`` (``OccupantModel(..., supports="separate")``)
whose seat pan, backrest and floor each have their own motion inputs, as an
FMI 2.0 co-simulation slave (built by ``build_fmus.py``; documented in
``fmus/occupant/README.md``).

Beside ``occupant.fmu`` (one seat point of the vehicle body moves all three
supports), not an option of it: the seat-point FMU keeps its six inputs and
its hot path, this one has eighteen. Same core model, parameter sets, outputs
and stepping.

Inputs, values at the START of each communication step, per support
``seat_pan``, ``backrest`` (e.g. from a seat FMU) and ``floor`` (the vehicle
body under the feet): displacement ``<support>_x``, ``<support>_z`` [m],
velocity ``<support>_vx``, ``<support>_vz`` [m/s] and acceleration
``<support>_ax``, ``<support>_az`` [m/s2], extended over the step as the
seat-point occupant extends its inputs (``input_extension``). With
``input_timing = "end"`` (for a master that iterates each step, as the
seat-point occupant has it) they are the values at the END of the step and
the FMU steps exactly for the quintic between both ends.

Outputs as ``occupant.fmu``'s: the force the occupant exerts on each support
(and their total) [N] and every segment's displacement [m] and acceleration
[m/s2]; forces and accelerations have direct feedthrough from every
support's displacement and velocity. Then ``still_force_seat_pan_x`` ...
``still_force_backrest_z`` [N]: the force on the seat pan and backrest were
they held still, the part from the body's motion, with no direct feedthrough:
what a seat FMU takes, adding the occupant's contact stiffness and damping
times its surfaces' own motion (``fmus/seat/README.md``).
"""

from __future__ import annotations

from pythonfmu import DefaultExperiment
from ridecomfort_fmi import (
    AUTHOR,
    INPUT_TIMING,
    AdapterSlave,
    InputExtension,
    LinearEngine,
    input_timing_problem,
    occupant_model,
    occupant_output_rows,
    occupant_ports,
    real_in,
    real_out,
    with_default_set,
)

_SUPPORTS = (("seat_pan", "seat pan"), ("backrest", "backrest surface"), ("floor", "floor under the feet"))
_MOTION = (("", "displacement", "m"), ("v", "velocity", "m/s"), ("a", "acceleration", "m/s2"))


def _inputs():
    ports = []
    for base, label in _SUPPORTS:
        for q, what, unit in _MOTION:
            for ax, word in (("x", "fore-aft"), ("z", "vertical")):
                ports.append(real_in(f"{base}_{q}{ax}", unit, f"{word} {what} of the {label} at the start of the step"))
    return tuple(ports)


_INPUTS = _inputs()
#: the force on a support held still, per seat surface: what a seat FMU takes (it adds the occupant's contact
#: impedance times its surfaces' own motion), no direct feedthrough
_STILL = tuple(
    real_out(
        f"still_force_{base}_{ax}",
        "N",
        f"{word} force the occupant would exert on the {label} were it held still (the part from the body's "
        "motion; no direct feedthrough)",
    )
    for base, label in _SUPPORTS[:2]
    for ax, word in (("x", "fore-aft"), ("z", "vertical"))
)
#: the FMU's variables, value reference = position
PORTS = occupant_ports(_INPUTS, (INPUT_TIMING,), tuple(p.name for p in _INPUTS if p.unit in ("m", "m/s"))) + _STILL


class OccupantSupportsEngine(LinearEngine):
    """The assembled model with separate supports, stepped exactly for the
    extended support motion (``input_timing = "end"``: interpolated between
    both ends of the step)."""

    def __init__(self, settings, resources, warn):
        problem = input_timing_problem(settings, "input_extension", "hermite5")
        if problem is not None:
            raise ValueError(problem)
        model = occupant_model(settings, resources, warn, supports="separate")
        ss = model.state_space(reduced=True)
        # raw inputs per support b: x, z, vx, vz, ax, az at 6 b ...; one channel per support and axis; the
        # state space takes every support's displacement (seat_pan.x, seat_pan.z, backrest.x, ...), then
        # every velocity
        channels = [(6 * b + ax, 6 * b + 2 + ax, 6 * b + 4 + ax) for b in range(len(_SUPPORTS)) for ax in (0, 1)]
        stepper_inputs = [(c, 0) for c in range(len(channels))] + [(c, 1) for c in range(len(channels))]
        ext = InputExtension(len(_INPUTS), channels, stepper_inputs, hermite=settings["input_extension"] == "hermite5")
        still = {
            p.name: ss.output_index(f"still_force({p.name[len('still_force_') : -2]}.{p.name[-1]})") for p in _STILL
        }
        rows = occupant_output_rows(ss, [p for p in PORTS if p.name not in still])
        end = settings["input_timing"] == "end"
        self.bind(ss, ext, rows + [still[p.name] for p in _STILL], end_timing=end)


class RidecomfortOccupantSupports(AdapterSlave):
    """32-DOF seated passenger on separate supports (seat pan, backrest, floor)."""

    author = AUTHOR
    description = (
        "32-DOF seated passenger (16 segments, fore-aft and vertical) whose seat pan, backrest and floor "
        "each have their own motion inputs (e.g. a seat FMU and the vehicle floor); outputs the forces on "
        "them and every segment's motion"
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.001)

    PORTS = PORTS
    ENGINE = OccupantSupportsEngine

    def ports(self):
        # the default parameter set is the one shipped in this FMU's resources
        return with_default_set(PORTS, self.resources)
