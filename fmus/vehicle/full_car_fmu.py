"""Full-car FMU: the 7-DOF ride model of ``ridecomfort_core.vehicle.FullCar``
(body heave, pitch, roll and four wheels) as an FMI 2.0 co-simulation slave
(built by ``build_fmus.py``). It satisfies the vehicle contract
(``fmus/vehicle/README.md``, ``docs/vehicle.md``).

Inputs, values at the START of each communication step:

* road elevation ``zr_<w>`` [m] and rate ``vr_<w>`` [m/s] under wheels fl, fr,
  rl, rr. Within the step the elevation is extended as a polynomial whose
  derivative is the rate: ``input_extension = "hermite3"`` (default) uses
  the cubic through elevation and rate at the start of this step and of the
  previous one (the first order Taylor polynomial ``zr + vr tau`` on the
  first step); ``"linear"`` always uses ``zr + vr tau`` with ``vr`` held.
* ``seat_force_x``, ``seat_force_z`` [N]: the force the occupant exerts ON
  the body at the seat point (dynamic part), held constant over the step
  (``seat_force_extension = "hold"``, default) or extended along the line
  through its values at the start of this and the previous step
  (``"linear"``, with ``input_extension = "hermite3"``; with a Jacobi master
  the seat coupling is then second order in the step, see
  ``docs/orchestrator.md``).

The model is linear and stepped exactly for these inputs
(``PolynomialInputStepper``), with the tyres unilateral by default (``tyre =
"unilateral"``: a wheel leaves the road and lands again, the instants located
within the step, ``ridecomfort_core.tyre``; ``"linear"``: the tyre pulls on
the road). Outputs: seat-point motion for the occupant, body heave/pitch/roll
with their accelerations, suspension travel, dynamic tyre force, total tyre
load, off-the-road flag and time per wheel. Accelerations and tyre forces have direct feedthrough;
read between ``doStep`` and the next ``setReal`` they use the inputs
extrapolated to the end of the step.

Parameters: every field of ``FullCarParameters`` with SET_A start values
(Minaker 2019), the seat point as ``seat_position_x``, ``seat_position_y``,
``seat_position_h`` [m] from the CG (forward, left, up; default chosen by the
project: 0.10 m behind, 0.37 m right of and 0.10 m above the CG, the front
passenger of a left-hand-drive car).
"""

from __future__ import annotations

from types import MappingProxyType

from pythonfmu import DefaultExperiment
from ridecomfort_fmi import AUTHOR, AdapterSlave, VehicleEngine, parameter, vehicle_ports

from ridecomfort_core.vehicle import FMU_PARAMETER_NAMES, FULL_CAR_PARAMETER_TEXT, SET_A

WHEELS = ("fl", "fr", "rl", "rr")

_PARAMETER_TEXT = MappingProxyType(
    {
        **FULL_CAR_PARAMETER_TEXT,
        "seat_x": ("m", "seat point forward of the CG"),
        "seat_y": ("m", "seat point left of the CG (negative = right)"),
        "seat_h": ("m", "seat point above the CG"),
    }
)
#: FMU parameter name of each model field (the seat position would clash with the seat_x output)
PARAMETER_NAMES = FMU_PARAMETER_NAMES["full_car"]

#: the FMU's variables, value reference = position
PORTS = vehicle_ports(
    WHEELS,
    [
        parameter(
            name, "Real", f"{_PARAMETER_TEXT[f][1]} (SET_A default)", float(getattr(SET_A, f)), _PARAMETER_TEXT[f][0]
        )
        for f, name in PARAMETER_NAMES.items()
    ],
    body=(
        ("heave", "m", "m/s2", "body heave at the CG, up positive"),
        ("pitch", "rad", "rad/s2", "body pitch, positive lowers the nose"),
        ("roll", "rad", "rad/s2", "body roll, positive lowers the right side"),
    ),
)


class FullCarEngine(VehicleEngine):
    """The 7-DOF model stepped exactly for the extended road inputs and the
    held seat force."""

    KIND = "full_car"
    PORTS = PORTS

    def __init__(self, settings, resources, warn):
        # a function defined in this module: pythonfmu 0.7 needs one (see VehicleEngine)
        super().__init__(settings, resources, warn)


class RidecomfortFullCar(AdapterSlave):
    """7-DOF full car with a seat port."""

    author = AUTHOR
    description = (
        "7-DOF full-car ride model (body heave, pitch, roll; four wheels) with a seat port: road "
        "elevation and rate in, occupant force at the seat point in, seat-point motion out; SET_A "
        "parameters by default"
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.001)

    PORTS = PORTS
    ENGINE = FullCarEngine
