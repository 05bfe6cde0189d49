"""Lane geometry of the synthetic town and routes on its road graph.

The town's lanes are directed *segments*: the lane from junction ``u`` to
its neighbour ``v`` runs between the two stop lines, ``lane_width / 2`` to
the right of the road's centre line. Junction squares (``junction_half``
around a junction centre) join them. :class:`LaneGraph` answers what the
closed-loop criteria ask of CARLA's map (docs/evaluation.md#closed-loop):
the lane nearest a point (``get_waypoint``), whether a point is in a
junction, and the dense route through a list of keypoints
(``interpolate_trajectory`` with CARLA's 1 m hop).
"""
from collections import deque
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .geometry import Polyline
from .road_map import LANEFOLLOW, LEFT, RIGHT, STRAIGHT, RoadMap

Node = Tuple[int, int]
Segment = Tuple[Node, Node]


class RouteError(ValueError):
    """A route that cannot be laid on the road graph (says why)."""


@dataclass(frozen=True)
class LanePoint:
    """Where a point is on the road network (CARLA's ``get_waypoint``).

    Attributes:
        segment: the nearest lane, ``(from junction, to junction)``; None
            inside a junction square.
        along: metres from the lane's start (its first stop line).
        offset: signed distance from the lane centre, metres (+ right).
        yaw: the lane's direction, radians (world frame).
        junction: the point lies in a junction square.
    """
    segment: Optional[Segment]
    along: float
    offset: float
    yaw: float
    junction: bool


class LaneGraph:
    """Lanes, junctions and route planning of a :class:`RoadMap`.

    Args:
        road_map: the town.
    """

    def __init__(self, road_map: RoadMap) -> None:
        self.map = road_map
        self.segments: List[Segment] = [
            (u, v) for u in road_map.nodes() for v in road_map.neighbours(u)]
        starts, dirs = [], []
        for u, v in self.segments:
            start, d = self.lane_start(u, v)
            starts.append(start)
            dirs.append(d)
        self._starts = np.array(starts)
        self._dirs = np.array(dirs)
        self.lane_length = road_map.spacing - 2 * road_map.junction_half

    # -- geometry ------------------------------------------------------
    def lane_start(self, u: Node, v: Node) -> Tuple[np.ndarray, np.ndarray]:
        """Start point (world [2], at u's stop line) and unit direction."""
        m = self.map
        d = np.sign(m.node_xy(v) - m.node_xy(u))
        return m.node_xy(u) + d * m.junction_half + m.lane_offset(d), d

    def lane_point(self, u: Node, v: Node, along: float) -> np.ndarray:
        start, d = self.lane_start(u, v)
        return start + d * along

    def in_junction(self, xy: np.ndarray) -> bool:
        """Whether ``xy`` lies inside a junction square."""
        m = self.map
        i = int(np.round(xy[0] / m.spacing))
        j = int(np.round(xy[1] / m.spacing))
        if not (0 <= i < m.size and 0 <= j < m.size):
            return False
        return (abs(xy[0] - i * m.spacing) <= m.junction_half and
                abs(xy[1] - j * m.spacing) <= m.junction_half)

    def locate(self, xy: Sequence[float]) -> LanePoint:
        """The lane nearest ``xy`` (world, metres), projected onto it."""
        p = np.asarray(xy, np.float64)
        rel = p[None] - self._starts
        along = np.einsum('ij,ij->i', rel, self._dirs)
        right = np.stack([-self._dirs[:, 1], self._dirs[:, 0]], 1)
        offset = np.einsum('ij,ij->i', rel, right)
        clamped = np.clip(along, 0.0, self.lane_length)
        dist = np.hypot(along - clamped, offset)
        k = int(np.argmin(dist))
        seg = self.segments[k]
        yaw = float(np.arctan2(self._dirs[k, 1], self._dirs[k, 0]))
        return LanePoint(seg, float(clamped[k]), float(offset[k]), yaw,
                         self.in_junction(p))

    def lane_distance(self, xy: Sequence[float]) -> float:
        """Distance (m) from ``xy`` to the nearest driving-lane centre; 0
        inside a junction (its turning lanes cover the square)."""
        p = np.asarray(xy, np.float64)
        if self.in_junction(p):
            return 0.0
        lp = self.locate(p)
        if lp.segment is None:
            return 0.0
        centre = self.lane_point(*lp.segment, lp.along)
        return float(np.hypot(*(p - centre)))

    # -- routes --------------------------------------------------------
    def _turn(self, prev: Node, node: Node, nxt: Node):
        """Points through junction ``node`` (from the end of lane prev→node
        to the start of node→nxt, excluded) and their RoadOption."""
        m = self.map
        d_in = np.sign(m.node_xy(node) - m.node_xy(prev))
        d_out = np.sign(m.node_xy(nxt) - m.node_xy(node))
        b = m.node_xy(node) - d_in * m.junction_half + m.lane_offset(d_in)
        exit_pt = (m.node_xy(node) + d_out * m.junction_half +
                   m.lane_offset(d_out))
        turn = d_in[0] * d_out[1] - d_in[1] * d_out[0]
        option = STRAIGHT if turn == 0 else (RIGHT if turn > 0 else LEFT)
        if turn == 0:
            control = b + (exit_pt - b) / 2
        else:
            control = b + d_in * np.dot(exit_pt - b, d_in)
        t = np.linspace(0, 1, 16)[:, None]
        curve = (1 - t)**2 * b + 2 * (1 - t) * t * control + t**2 * exit_pt
        return curve[:-1], option

    def dense_route(self, segments: Sequence[Segment], start_along: float,
                    end_along: float, hop: float = 1.0) -> Polyline:
        """The route along ``segments`` (consecutive lanes), from
        ``start_along`` on the first to ``end_along`` on the last, sampled
        every ``hop`` metres with RoadOptions (LANEFOLLOW on lanes, the turn
        inside junctions)."""
        pts: List[np.ndarray] = []
        opts: List[int] = []
        for k, (u, v) in enumerate(segments):
            a = start_along if k == 0 else 0.0
            b = end_along if k == len(segments) - 1 else self.lane_length
            n = max(int(np.ceil((b - a) / 0.5)), 1)
            alongs = np.linspace(a, b, n + 1)
            if k < len(segments) - 1:
                alongs = alongs[:-1]
            pts.extend(self.lane_point(u, v, s) for s in alongs)
            opts.extend([LANEFOLLOW] * len(alongs))
            if k < len(segments) - 1:
                nxt = segments[k + 1][1]
                curve, option = self._turn(u, v, nxt)
                pts.extend(curve)
                opts.extend([option] * len(curve))
        if len(pts) < 2:
            raise RouteError('the route is shorter than 1 m')
        return Polyline(np.array(pts), np.array(opts)).resample(hop)

    def _path(self, a: Segment, b: Segment) -> List[Segment]:
        """Fewest lanes from lane ``a`` to lane ``b`` (no U-turns)."""
        prev: Dict[Segment, Optional[Segment]] = {a: None}
        queue = deque([a])
        while queue:
            seg = queue.popleft()
            if seg == b and seg != a:
                break
            u, v = seg
            for w in self.map.neighbours(v):
                nxt = (v, w)
                if w != u and nxt not in prev:
                    prev[nxt] = seg
                    queue.append(nxt)
        if b not in prev or b == a:
            raise RouteError(f'no path from lane {a} to lane {b}')
        path = [b]
        while prev[path[-1]] is not None:
            path.append(prev[path[-1]])
        return path[::-1]

    def locate_keypoint(self, xy: Sequence[float], tolerance: float
                        ) -> Tuple[Segment, float]:
        """Lane and position of a route keypoint, or RouteError."""
        lp = self.locate(xy)
        if lp.junction or abs(lp.offset) > tolerance or \
                self.lane_distance(xy) > tolerance:
            raise RouteError(
                f'keypoint (x={xy[0]:.3f}, y={xy[1]:.3f}) is not on a lane '
                f'of the road graph (needs to be within {tolerance} m of a '
                'lane centre, outside junctions)')
        return lp.segment, lp.along

    def route_through(self, keypoints: Sequence[Sequence[float]],
                      hop: float = 1.0, tolerance: float = 1.0) -> Polyline:
        """Dense route through ``keypoints`` (world x, y): the shortest
        lane path between each consecutive pair, as the leaderboard's
        ``interpolate_trajectory``.

        Raises:
            RouteError: fewer than 2 keypoints, a keypoint off the lanes,
                or no path between two keypoints.
        """
        if len(keypoints) < 2:
            raise RouteError('a route needs at least 2 keypoints')
        located = [self.locate_keypoint(p, tolerance) for p in keypoints]
        segments: List[Segment] = [located[0][0]]
        for (seg_a, s_a), (seg_b, s_b) in zip(located, located[1:]):
            if seg_a == seg_b and s_b >= s_a:
                continue
            segments.extend(self._path(seg_a, seg_b)[1:])
        return self.dense_route(segments, located[0][1], located[-1][1], hop)

    def random_segments(self, rng: np.random.Generator, min_length: float,
                        start: Optional[Segment] = None) -> List[Segment]:
        """A random lane walk (no U-turns) of at least ``min_length`` m."""
        if start is None:
            start = self.segments[int(rng.integers(len(self.segments)))]
        segments = [start]
        length = self.lane_length
        while length < min_length:
            u, v = segments[-1]
            choices = [w for w in self.map.neighbours(v) if w != u]
            segments.append((v, choices[int(rng.integers(len(choices)))]))
            length += self.map.spacing
        return segments
