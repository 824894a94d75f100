"""Where the grid lies on Earth: a home (the start cell's centre) and local NED metres to latitude, longitude."""

from __future__ import annotations

import math
from dataclasses import dataclass

from infrastructure.errors import InputError

EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius; a flat-earth offset is exact enough over a grid of metres
MIN_ALTITUDE_AMSL_M, MAX_ALTITUDE_AMSL_M = -500.0, 9_000.0  # the Dead Sea shore to above Everest


class HomeError(InputError):
    """A home that is not a place on Earth."""


@dataclass(frozen=True)
class Home:
    """Where the start cell lies: degrees and metres above mean sea level (PX4 SITL's default home by default)."""

    latitude: float = 47.397742
    longitude: float = 8.545594
    altitude_amsl_m: float = 488.0

    def validate(self) -> Home:
        # Poles excluded: east-west metres per degree vanish there.
        if not -90 < self.latitude < 90 or not -180 <= self.longitude <= 180:
            raise HomeError(f"home ({self.latitude}, {self.longitude}) is not a valid latitude, longitude")
        if not MIN_ALTITUDE_AMSL_M <= self.altitude_amsl_m <= MAX_ALTITUDE_AMSL_M:
            raise HomeError(f"home altitude {self.altitude_amsl_m} m is outside "
                            f"{MIN_ALTITUDE_AMSL_M:g}..{MAX_ALTITUDE_AMSL_M:g} m above mean sea level")
        return self


def local_to_global(north_m: float, east_m: float, home: Home) -> tuple[float, float]:
    """Latitude and longitude of a point north_m, east_m metres from home."""
    latitude = home.latitude + math.degrees(north_m / EARTH_RADIUS_M)
    longitude = home.longitude + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(home.latitude))))
    return latitude, longitude


def global_to_local(latitude: float, longitude: float, home: Home) -> tuple[float, float]:
    """North, east metres from home of a point: the inverse of local_to_global."""
    north = math.radians(latitude - home.latitude) * EARTH_RADIUS_M
    east = math.radians(longitude - home.longitude) * EARTH_RADIUS_M * math.cos(math.radians(home.latitude))
    return north, east

DEFAULT_HOME = Home()
