"""Collision detection of the ego against the boxes of the world.

Every solid thing of the synthetic world is a yawed box on the ground
(:class:`~.geometry.BoxSet`). The ego touches a box when their footprints
overlap (separating-axis test on the 4 edge normals) and the box reaches
below the ego's roof. Each box carries a CARLA-style identity, the
``type_id`` and ``id`` that a CARLA collision sensor reports about the
other actor: ``static.*`` / ``traffic.*`` for the layout (map geometry has
id 0), ``vehicle.*`` and ``walker.*`` for traffic.
"""
from dataclasses import dataclass
from typing import List

import numpy as np

from .geometry import BoxSet
from .road_map import BUILDING, POLE, TRAFFIC_LIGHT, TRAFFIC_SIGN, VEGETATION

#: type_id of map geometry by seg tag (CARLA's environment objects)
STATIC_TYPES = {BUILDING: 'static.building', POLE: 'static.pole',
                VEGETATION: 'static.vegetation',
                TRAFFIC_LIGHT: 'traffic.traffic_light',
                TRAFFIC_SIGN: 'traffic.stop'}
#: CARLA-style ids of the traffic-light / stop-sign actors
CONTROL_ID_BASE = 1000


@dataclass(frozen=True)
class Contact:
    """One box the ego touches.

    Attributes:
        actor_id: the other actor's id (0 = static map geometry).
        type_id: e.g. ``static.building``, ``vehicle.synth.sedan``.
        blocking: solid for the ego (everything but walkers).
    """
    actor_id: int
    type_id: str
    blocking: bool


def footprints_overlap(centre, yaw: float, half, centres: np.ndarray,
                       yaws: np.ndarray, halves: np.ndarray) -> np.ndarray:
    """Whether the rectangle (``centre`` [2], ``yaw``, ``half`` [2]) overlaps
    each of M rectangles (``centres`` [M, 2], ``yaws`` [M], ``halves``
    [M, 2]); bool [M]. Metres and radians, world frame."""
    if len(yaws) == 0:
        return np.zeros(0, bool)
    t = np.asarray(centres, np.float64)[:, :2] - np.asarray(centre)[:2]
    a = np.array([[np.cos(yaw), np.sin(yaw)],
                  [-np.sin(yaw), np.cos(yaw)]])  # ego axes [2, 2]
    c, s = np.cos(yaws), np.sin(yaws)
    b = np.stack([np.stack([c, s], 1), np.stack([-s, c], 1)], 1)  # [M,2,2]
    ha, hb = np.asarray(half)[:2], np.asarray(halves)[:, :2]
    overlap = np.ones(len(yaws), bool)
    for k in range(2):  # the ego's axes
        axis = a[k]
        reach = ha[k] + hb[:, 0] * np.abs(b[:, 0] @ axis) + \
            hb[:, 1] * np.abs(b[:, 1] @ axis)
        overlap &= np.abs(t @ axis) <= reach
    for k in range(2):  # the boxes' axes
        axis = b[:, k]  # [M, 2]
        reach = hb[:, k] + ha[0] * np.abs(axis @ a[0]) + \
            ha[1] * np.abs(axis @ a[1])
        overlap &= np.abs(np.einsum('ij,ij->i', t, axis)) <= reach
    return overlap


def touching(ego_xy, ego_yaw: float, ego_half, boxes: BoxSet,
             reach: float = 30.0) -> np.ndarray:
    """Indices of ``boxes`` the ego footprint overlaps (below its roof)."""
    if len(boxes) == 0:
        return np.zeros(0, np.int64)
    near = np.hypot(*(boxes.centres[:, :2] - ego_xy).T) < reach
    low = boxes.centres[:, 2] - boxes.half[:, 2] < 2 * ego_half[2]
    idx = np.flatnonzero(near & low)
    hit = footprints_overlap(ego_xy, ego_yaw, ego_half,
                             boxes.centres[idx], boxes.yaws[idx],
                             boxes.half[idx])
    return idx[hit]


def static_identity(boxes: BoxSet, approach_boxes: List[int]):
    """(ids [M], type_ids [M]) of the map's boxes: a traffic light (pole and
    head) or stop sign is one actor with its own id, the rest is id 0."""
    ids = np.zeros(len(boxes), np.int64)
    types = [STATIC_TYPES.get(int(tag), 'static.prop') for tag in boxes.tags]
    for k, box in enumerate(sorted(approach_boxes)):
        for j in (box - 1, box):  # the pole and its head / plate
            ids[j] = CONTROL_ID_BASE + k
            types[j] = STATIC_TYPES[int(boxes.tags[box])]
    return ids, types
