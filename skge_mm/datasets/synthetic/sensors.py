"""Sensor models: ray grids of the x13 front camera and the TF-2021 LiDAR.

Each sensor is a grid of rays in the vehicle's local frame (x forward,
y right, z up) from its mount point, plus a projection from local points to
fractional grid coordinates used to bound the rays a box can hit.
"""
from typing import Optional, Tuple

import numpy as np


class PinholeCamera:
    """x13's front camera: 400×300, horizontal FOV 100°, at (1.3, 0, 2.3).

    Ray (v, u) has local direction (1, (u + 0.5 - cx) / f, -(v + 0.5 - cy)
    / f): its forward component is 1, so a hit at ray parameter t lies at
    planar (CARLA) depth t. f = W / (2 tan(FOV / 2)) ≈ 167.8 px.

    Args:
        width, height: pixels. fov: horizontal, degrees. mount: (x, y, z)
        in the vehicle frame, metres.
    """

    def __init__(self, width: int = 400, height: int = 300,
                 fov: float = 100.0,
                 mount: Tuple[float, float, float] = (1.3, 0.0, 2.3)):
        self.width, self.height, self.fov = width, height, fov
        self.mount = np.asarray(mount, np.float64)
        self.focal = width / (2 * np.tan(np.radians(fov) / 2))
        self.cx, self.cy = width / 2, height / 2
        u = (np.arange(width) + 0.5 - self.cx) / self.focal
        v = (np.arange(height) + 0.5 - self.cy) / self.focal
        self.dirs = np.stack(np.broadcast_arrays(
            np.ones((height, width)), u[None, :], -v[:, None]),
            -1).astype(np.float32)

    @property
    def shape(self) -> Tuple[int, int]:
        return self.height, self.width

    def window(self, local: np.ndarray) -> Optional[Tuple[int, ...]]:
        """Grid window (r0, r1, c0, c1) holding the box with local corners
        [8, 3] (edges crossing the near plane are clipped to it)."""
        fwd = local[:, 0]
        front = fwd > _NEAR
        if not front.any():
            return None
        if not front.all():
            local = _clip_to_near(local, front)
            fwd = local[:, 0]
        u = self.cx + self.focal * local[:, 1] / fwd
        v = self.cy - self.focal * local[:, 2] / fwd
        return _clip_window(v.min(), v.max(), u.min(), u.max(), self.shape)


class LidarSensor:
    """TF-2021's ray-cast LiDAR, front half sweep.

    64 channels from +10° to -30°, ``azimuths`` columns over ±90° of the
    vehicle's forward direction (the half sweep every saved frame holds,
    docs/data.md#file-formats), range 85 m, mounted at (1.3, 0, 2.5). Ray
    directions are unit vectors, so t is the range.
    """

    def __init__(self, channels: int = 64, azimuths: int = 256,
                 upper: float = 10.0, lower: float = -30.0,
                 max_range: float = 85.0,
                 mount: Tuple[float, float, float] = (1.3, 0.0, 2.5)):
        self.mount = np.asarray(mount, np.float64)
        self.max_range = max_range
        self.elev = np.radians(np.linspace(upper, lower, channels))
        self.azim = np.radians(np.linspace(-90.0, 90.0, azimuths))
        e, a = np.meshgrid(self.elev, self.azim, indexing='ij')
        self.dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a),
                              np.sin(e)], -1).astype(np.float32)

    @property
    def shape(self) -> Tuple[int, int]:
        return len(self.elev), len(self.azim)

    def window(self, local: np.ndarray) -> Optional[Tuple[int, ...]]:
        fwd, right, up = local[:, 0], local[:, 1], local[:, 2]
        if np.all(fwd < 0) or np.hypot(fwd, right).min() > self.max_range:
            return None
        if np.any(fwd < 0):
            return 0, self.shape[0], 0, self.shape[1]
        az = np.arctan2(right, fwd)
        el = np.arctan2(up, np.maximum(np.hypot(fwd, right), 1e-6))
        step_a = self.azim[1] - self.azim[0]
        step_e = self.elev[0] - self.elev[1]
        cols = (az - self.azim[0]) / step_a
        rows = (self.elev[0] - el) / step_e
        # a box face can bulge past its corners' elevations: widen by 1
        return _clip_window(rows.min() - 1, rows.max() + 1, cols.min(),
                            cols.max(), self.shape)

    def to_sensor_frame(self, local: np.ndarray) -> np.ndarray:
        """Vehicle-local offsets from the mount → CARLA LiDAR frame at yaw
        -90: (x left, y forward, z up)."""
        return np.stack([-local[..., 1], local[..., 0], local[..., 2]], -1)


_NEAR = 0.05
#: the 12 edges of a box, as pairs of corner indices of BoxSet.corners()
_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                   if bin(a ^ b).count('1') == 1])


def _clip_to_near(local: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Corners in front of the near plane plus the points where box edges
    cross it."""
    a, b = local[_EDGES[:, 0]], local[_EDGES[:, 1]]
    crossing = front[_EDGES[:, 0]] != front[_EDGES[:, 1]]
    a, b = a[crossing], b[crossing]
    w = ((_NEAR - a[:, 0]) / (b[:, 0] - a[:, 0]))[:, None]
    cut = a + w * (b - a)
    cut[:, 0] = _NEAR * 1.0001
    return np.concatenate([local[front], cut])


def _clip_window(r0, r1, c0, c1, shape) -> Optional[Tuple[int, ...]]:
    r0, c0 = max(int(np.floor(r0)), 0), max(int(np.floor(c0)), 0)
    r1 = min(int(np.ceil(r1)) + 1, shape[0])
    c1 = min(int(np.ceil(c1)) + 1, shape[1])
    if r0 >= r1 or c0 >= c1:
        return None
    return r0, r1, c0, c1
