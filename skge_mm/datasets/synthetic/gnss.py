"""GNSS / compass as the leaderboard gives them, and the measurement frame.

CARLA's geo-reference is (0, 0): world (x east, y south) → (lat, lon) by its
Mercator formula; the TF-2021 agents scale (lat, lon) by (111324.60662786,
111319.490945) to metres (``route_planner.gps_to_metres``), giving
measurement x ≈ -1.000046 y_world (north) and y = x_world (east). The
compass is 0 north, clockwise: yaw + pi/2.
"""
import numpy as np

from ..route_planner import gps_to_metres

EARTH_RADIUS_EQUA = 6378137.0


def world_to_gnss(x: float, y: float):
    """World position (m) → (lat, lon) in degrees (CARLA, reference 0,0)."""
    lon = x * 180.0 / (np.pi * EARTH_RADIUS_EQUA)
    lat = 360.0 * np.arctan(np.exp(-y / EARTH_RADIUS_EQUA)) / np.pi - 90.0
    return float(lat), float(lon)


def gnss_to_measurement(lat: float, lon: float) -> np.ndarray:
    """(lat, lon) → measurement (x, y) metres, as the TF-2021 agents do."""
    return gps_to_metres((lat, lon))


def world_to_measurement(x: float, y: float) -> np.ndarray:
    return gnss_to_measurement(*world_to_gnss(x, y))


def compass(yaw: float) -> float:
    """World yaw → IMU compass in [0, 2 pi) (0 north, clockwise)."""
    return float((yaw + np.pi / 2) % (2 * np.pi))
