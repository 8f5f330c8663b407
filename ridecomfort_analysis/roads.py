"""Road files: measured profiles read from CSV.

The parsing and checking is in the core
(:func:`ridecomfort_core.road.parse_profile_text`, so that an FMU carrying
only the core parses the same way); this module reads the file.
"""

from __future__ import annotations

from ridecomfort_core.road import ProfileRoad, measured_road, read_profile_file

__all__ = ["measured_road_from_csv", "read_profile_csv"]


def read_profile_csv(path) -> tuple:
    """``(distance, left, right)`` [m] from a CSV file (format in
    :func:`ridecomfort_core.road.parse_profile_text`; read by
    :func:`ridecomfort_core.road.read_profile_file`)."""
    return read_profile_file(path)


def measured_road_from_csv(
    path,
    speed: float = 20.0,
    wheelbase: float = 2.885,
    interpolation: str = "linear",
    start_position: float | None = None,
) -> ProfileRoad:
    """A :class:`~ridecomfort_core.road.ProfileRoad` from a measured-profile
    CSV; speed [m/s], wheelbase [m]."""
    x, left, right = read_profile_csv(path)
    return measured_road(
        x, left, right, speed=speed, wheelbase=wheelbase, interpolation=interpolation, start_position=start_position
    )
