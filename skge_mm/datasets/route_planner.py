"""GPS route handling of TransFuser-2021 / x13: the one route planner.

See docs/evaluation.md#driving-agent. The CARLA agents
(``skge_mm.agents``) and the synthetic world's expert
(``skge_mm.datasets.synthetic.expert``) both follow their route with
:class:`RoutePlanner`; the agents down-sample the leaderboard's dense plan
with :func:`downsample_route`. Pure numpy, imports nothing of skge_mm.

Positions are in the measurement frame of the dataset: ``(lat, lon)``
times the CARLA 0.9.10 scale, i.e. x ≈ north, y ≈ east, metres.
"""
import math
import numbers
from collections import deque
from enum import IntEnum
from typing import Any, Deque, Iterable, List, Sequence, Tuple

import numpy as np

#: CARLA 0.9.10 maps: geo-reference (0, 0), metres per degree (lat, lon)
GPS_MEAN = (0.0, 0.0)
GPS_SCALE = (111324.60662786, 111319.490945)


class RoadOption(IntEnum):
    """CARLA's ``agents.navigation.local_planner.RoadOption`` values.

    Used when the CARLA ``agents`` package is absent; any object with the
    same ``value`` (or an int) works wherever a command is expected.
    """

    VOID = -1
    LEFT = 1
    RIGHT = 2
    STRAIGHT = 3
    LANEFOLLOW = 4
    CHANGELANELEFT = 5
    CHANGELANERIGHT = 6


_LANE_CHANGES = (RoadOption.CHANGELANELEFT, RoadOption.CHANGELANERIGHT)


def road_option_value(command: Any) -> int:
    """RoadOption (CARLA's or ours) or int → its int value."""
    return int(getattr(command, 'value', command))


def gps_to_metres(gps: Sequence[float], mean: Sequence[float] = GPS_MEAN,
                  scale: Sequence[float] = GPS_SCALE) -> np.ndarray:
    """GNSS ``(lat, lon[, alt])`` in degrees → float64 [2] metres (x, y)."""
    latlon = np.asarray(gps, dtype=np.float64)[:2]
    return (latlon - np.asarray(mean)) * np.asarray(scale)


def _location_xyz(transform: Any) -> Tuple[float, float, float]:
    """``carla.Transform`` (or anything with ``.location.x/y/z``) → xyz."""
    loc = getattr(transform, 'location', transform)
    return float(loc.x), float(loc.y), float(getattr(loc, 'z', 0.0))


def downsample_route(route: Sequence[Tuple[Any, Any]],
                     sample_factor: float) -> List[int]:
    """Indices of a dense route that the leaderboard keeps for agents.

    A point is kept at every lane change, wherever the RoadOption changes
    (except just after a lane change), once more than ``sample_factor``
    metres were travelled since the last kept point, and at the end.

    Args:
        route: dense ``[(transform, road_option), ...]`` world-frame plan.
        sample_factor: largest distance between kept points, metres (50).
    """
    ids: List[int] = []
    prev = None
    dist = 0.0
    for i, (transform, command) in enumerate(route):
        cur = road_option_value(command)
        if cur in _LANE_CHANGES:
            ids.append(i)
            dist = 0.0
        elif prev != cur and prev not in _LANE_CHANGES:
            ids.append(i)
            dist = 0.0
        elif dist > sample_factor:
            ids.append(i)
            dist = 0.0
        elif i == len(route) - 1:
            ids.append(i)
            dist = 0.0
        else:
            dist += math.dist(_location_xyz(transform),
                              _location_xyz(route[i - 1][0]))
        prev = cur
    return ids


#: GNSS latitude / longitude ranges of a route point, degrees
_GPS_RANGES = dict(lat=90.0, lon=180.0)


def _finite_number(value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond float's range
        return False


def _route_node(index: int, item: Any, gps: bool, mean: np.ndarray,
                scale: np.ndarray) -> Tuple[np.ndarray, Any]:
    """One plan entry → ``(xy metres, command)``; ValueError if malformed."""
    where = f'route point {index}'
    if not isinstance(item, (tuple, list)) or len(item) != 2:
        raise ValueError(f'{where}: expected a (position, command) pair, '
                         f'got {type(item).__name__}')
    pos, cmd = item
    try:
        if gps:
            coords = [pos[key] for key in ('lat', 'lon')]
        else:
            loc = getattr(pos, 'location', pos)
            coords = [loc.x, loc.y]
    except (KeyError, TypeError, IndexError, AttributeError):
        raise ValueError(f'{where}: expected ' + (
            "a dict with 'lat' and 'lon'" if gps else
            'a transform with location.x / .y') + ', got '
            f'{type(pos).__name__}') from None
    for name, value in zip(('lat', 'lon') if gps else ('x', 'y'), coords):
        if not _finite_number(value):
            raise ValueError(f'{where}: {name} {value!r:.40} is not a finite '
                             'number')
        if gps and abs(value) > _GPS_RANGES[name]:
            raise ValueError(f'{where}: {name} {value:g} outside '
                             f'[-{_GPS_RANGES[name]:g}, '
                             f'{_GPS_RANGES[name]:g}]')
    try:
        road_option_value(cmd)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f'{where}: command {cmd!r:.40} is not a '
                         'RoadOption') from None
    if gps:
        xy = gps_to_metres(coords, mean, scale)
    else:
        xy = np.array([float(c) for c in coords]) - mean
    return xy, cmd


class RoutePlanner:
    """Keeps the next route node ahead of the vehicle (TransFuser / x13).

    :meth:`run_step` looks along the route from node 1 while the distance
    summed along the route is at most ``max_distance``, finds the farthest
    node within ``min_distance`` of the vehicle, pops every node before it
    (always leaving two), and returns ``route[1]``. With one node left it
    returns that node. x13's agent uses ``RoutePlanner(4.0, 50.0)`` on the
    leaderboard's 50 m-down-sampled GPS plan; its training targets came from
    ``RoutePlanner(7.5, 25.0)``. The synthetic expert runs
    ``RoutePlanner(4.0, 50.0)`` on its dense 1 m route (near node) and
    ``RoutePlanner(7.5, 25.0)`` on the sparse one (far node), both loaded
    with :meth:`set_nodes`.

    Args:
        min_distance: a node this close (metres) counts as reached.
        max_distance: how far along the route to look, metres.
        mean: GPS reference subtracted before scaling (degrees).
        scale: metres per degree (lat, lon).
    """

    def __init__(self, min_distance: float, max_distance: float,
                 mean: Sequence[float] = GPS_MEAN,
                 scale: Sequence[float] = GPS_SCALE) -> None:
        self.min_distance = min_distance
        self.max_distance = max_distance
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.asarray(scale, dtype=np.float64)
        self.route: Deque[Tuple[np.ndarray, Any]] = deque()

    def set_route(self, global_plan: Sequence[Tuple[Any, Any]],
                  gps: bool = False) -> None:
        """Load a plan of ``(position, command)`` pairs.

        Args:
            global_plan: with ``gps=True`` positions are dicts with ``lat``
                and ``lon`` (degrees), converted to metres; otherwise
                ``carla.Transform``-like objects whose ``location.x/y`` are
                used as they are (minus ``mean``).
            gps: which kind of positions the plan holds.

        Raises:
            ValueError: the plan has no points (``route has no points``), or
                a point is not a ``(position, command)`` pair, its
                coordinates are not finite numbers (latitude within ±90°,
                longitude within ±180°) or its command is not a RoadOption
                (``route point <i>: ...``). The planner's route is then
                left as it was.
        """
        try:
            plan = list(global_plan)
        except TypeError:
            raise ValueError('route: expected a list of (position, command) '
                             f'pairs, got {type(global_plan).__name__}'
                             ) from None
        if not plan:
            raise ValueError('route has no points')
        nodes = [_route_node(i, item, gps, self.mean, self.scale)
                 for i, item in enumerate(plan)]
        self.route.clear()
        self.route.extend(nodes)

    def set_nodes(self, nodes: Iterable[Tuple[Sequence[float], Any]]
                  ) -> None:
        """Load a route already in metres.

        Args:
            nodes: ``(xy, command)`` pairs, xy float [2] in the measurement
                frame (metres, used as they are: ``mean`` is not applied).
        """
        self.route.clear()
        for xy, cmd in nodes:
            self.route.append((np.asarray(xy, dtype=np.float64), cmd))

    def run_step(self, gps: Sequence[float]) -> Tuple[np.ndarray, Any]:
        """Advance along the route and return the next node ``(xy, cmd)``.

        Args:
            gps: vehicle position in metres (already scaled), float [2].
        """
        if not self.route:
            raise RuntimeError('RoutePlanner.run_step: no route set (call '
                               'set_route with the global plan first)')
        if len(self.route) == 1:
            return self.route[0]
        pos = np.asarray(gps, dtype=np.float64)
        to_pop = 0
        farthest_in_range = -np.inf
        cumulative = 0.0
        for i in range(1, len(self.route)):
            if cumulative > self.max_distance:
                break
            cumulative += float(np.linalg.norm(self.route[i][0] -
                                               self.route[i - 1][0]))
            distance = float(np.linalg.norm(self.route[i][0] - pos))
            if farthest_in_range < distance <= self.min_distance:
                farthest_in_range = distance
                to_pop = i
        for _ in range(to_pop):
            if len(self.route) > 2:
                self.route.popleft()
        return self.route[1]
