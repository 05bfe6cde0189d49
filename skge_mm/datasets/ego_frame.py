"""The x13 / TransFuser ego frame (docs/data.md#ego-frame).

Measurements give GPS-style positions (x north, y east, metres) and the
compass ``theta`` (0 north, clockwise, radians). The ego frame is
``Rot(pi/2 + theta)^T (p - p_ego)``: +x right of the vehicle, -y forward.
"""
import numpy as np


def to_ego_frame(points: np.ndarray, ego_xy: np.ndarray,
                 theta: float) -> np.ndarray:
    """Measurement-frame points → ego frame.

    Args:
        points: float [..., 2] positions (x north, y east), metres.
        ego_xy: float [2] ego position in the same frame.
        theta: ego compass, radians.

    Returns:
        float64 [..., 2]: (right, backward) in metres.
    """
    angle = np.pi / 2 + theta
    c, s = np.cos(angle), np.sin(angle)
    rot_t = np.array([[c, s], [-s, c]])  # Rot(angle)^T
    delta = np.asarray(points, np.float64) - np.asarray(ego_xy, np.float64)
    return delta @ rot_t.T
