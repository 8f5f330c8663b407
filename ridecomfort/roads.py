"""Road files: measured profiles read from CSV.

The parsing and checking is in the core
(:func:`ridecomfort_core.road.parse_profile_text`, so that an FMU carrying
only the core parses the same way); this module reads the file.
"""

from __future__ import annotations

from pathlib import Path

from ridecomfort_core.errors import ParameterError
from ridecomfort_core.road import ProfileRoad, measured_road, parse_profile_text

__all__ = ["measured_road_from_csv", "read_profile_csv"]


def read_profile_csv(path) -> tuple:
    """``(distance, left, right)`` [m] from a CSV file (format in
    :func:`ridecomfort_core.road.parse_profile_text`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParameterError(f"road profile file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"cannot read road profile file {str(path)!r}: {exc}") from None
    return parse_profile_text(text, source=str(path))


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
