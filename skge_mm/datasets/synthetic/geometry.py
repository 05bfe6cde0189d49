"""Small planar-geometry helpers of the synthetic world.

World frame as CARLA's: x east, y south, z up, metres; yaw in radians from
+x towards +y (so a positive yaw change is a right turn). Local frames of
vehicles and sensors are UE's: x forward, y right, z up.
"""
import bisect
from dataclasses import dataclass

import numpy as np


def wrap_angle(angle):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


@dataclass
class BoxSet:
    """Axis-aligned-in-yaw boxes: the solid objects of a scene.

    Attributes:
        centres: float [M, 3] world centres (z = half height for boxes on
            the ground). yaws: float [M]. half: float [M, 3] half extents
            (along the box's forward, right, up). tags: uint8 [M] CARLA
            semantic tag. colours: uint8 [M, 3] RGB.
    """
    centres: np.ndarray
    yaws: np.ndarray
    half: np.ndarray
    tags: np.ndarray
    colours: np.ndarray

    @classmethod
    def empty(cls) -> 'BoxSet':
        return cls(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)),
                   np.zeros(0, np.uint8), np.zeros((0, 3), np.uint8))

    @classmethod
    def from_rows(cls, rows) -> 'BoxSet':
        """From ``(cx, cy, cz, yaw, hx, hy, hz, tag, r, g, b)`` rows."""
        if not rows:
            return cls.empty()
        arr = np.asarray(rows, np.float64)
        return cls(arr[:, :3], arr[:, 3], arr[:, 4:7],
                   arr[:, 7].astype(np.uint8), arr[:, 8:11].astype(np.uint8))

    def __len__(self) -> int:
        return len(self.yaws)

    def concat(self, other: 'BoxSet') -> 'BoxSet':
        return BoxSet(*(np.concatenate([a, b]) for a, b in zip(
            (self.centres, self.yaws, self.half, self.tags, self.colours),
            (other.centres, other.yaws, other.half, other.tags,
             other.colours))))

    def corners(self) -> np.ndarray:
        """World corners, float [M, 8, 3]."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                          for sz in (-1, 1)], np.float64)
        local = signs[None] * self.half[:, None]
        c, s = np.cos(self.yaws)[:, None], np.sin(self.yaws)[:, None]
        x = self.centres[:, None, 0] + c * local[..., 0] - s * local[..., 1]
        y = self.centres[:, None, 1] + s * local[..., 0] + c * local[..., 1]
        return np.stack([x, y, self.centres[:, None, 2] + local[..., 2]], -1)


class Polyline:
    """A path sampled densely, evaluated by arc length.

    Args:
        points: float [N, 2] world positions (N >= 2).
        options: int [N] CARLA RoadOption of each point (optional).
    """

    def __init__(self, points: np.ndarray, options=None) -> None:
        self.points = np.asarray(points, np.float64)
        seg = np.diff(self.points, axis=0)
        self.seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self.s = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self._s_list, self._seg_list = self.s.tolist(), self.seg_len.tolist()
        self.headings = np.arctan2(seg[:, 1], seg[:, 0])
        self.options = (np.full(len(self.points), 4, np.int64)
                        if options is None else np.asarray(options))

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s: float):
        """(position [2], heading) at arc length ``s`` (clamped)."""
        # scalar Python arithmetic: this runs for every mover every tick
        s = min(max(float(s), 0.0), self.length)
        i = min(max(bisect.bisect_right(self._s_list, s) - 1, 0),
                len(self.seg_len) - 1)
        frac = (s - self._s_list[i]) / max(self._seg_list[i], 1e-9)
        pos = self.points[i] + frac * (self.points[i + 1] - self.points[i])
        return pos, float(self.headings[i])

    def resample(self, spacing: float) -> 'Polyline':
        """Points every ``spacing`` metres (plus the end), with options."""
        s_new = np.append(np.arange(0.0, self.length, spacing), self.length)
        x = np.interp(s_new, self.s, self.points[:, 0])
        y = np.interp(s_new, self.s, self.points[:, 1])
        idx = np.clip(np.searchsorted(self.s, s_new, side='right') - 1, 0,
                      len(self.points) - 1)
        return Polyline(np.stack([x, y], 1), self.options[idx])
