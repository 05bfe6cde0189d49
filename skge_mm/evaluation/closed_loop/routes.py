"""Route files of the built-in world (leaderboard-style XML).

Format (docs/closed_loop_routes.md)::

    <routes>
      <route id="0" town="Synth03" map_seed="3" vehicles="24" walkers="30">
        <waypoint x="61.75" y="12.0" z="0.0"/>
        ...
        <scenario type="PedestrianCrossing" s="85.0"/>
      </route>
    </routes>

``waypoint`` elements are sparse keypoints on lanes; the dense route is the
shortest lane path through them at 1 m (the leaderboard's
``interpolate_trajectory``). ``meta.route_length`` is the 3-D polyline
length through the keypoints, as the leaderboard records it. Scenario
attributes other than ``type`` and ``s`` override the scenario's defaults.

Sizes have limits (:data:`MAX_VEHICLES`, :data:`MAX_WALKERS`,
:data:`MAX_SCENARIOS`, :data:`MAX_WAYPOINTS`, :data:`MAX_ROUTES`,
``map_seed`` in ``[0, 2**32)``): a route file beyond them is refused with
one line naming the file, the route and the attribute, before any world is
built (docs/reliability.md#closed-loop-and-scorer).
"""
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ...datasets.synthetic.geometry import Polyline
from ...datasets.synthetic.lanes import LaneGraph, RouteError
from ...datasets.synthetic.road_map import RoadMap
from ...datasets.synthetic.scenarios import (SCENARIO_ID_BASE, SCENARIO_TYPES,
                                             ScenarioError, ScenarioSpec)
from ...datasets.synthetic.traffic import VEHICLE_ID_BASE, WALKER_ID_BASE
from ...utils.atomic_write import atomic_write
from ...utils.errors import ExpectedError

#: most background vehicles of a route: the world numbers them from
#: ``VEHICLE_ID_BASE`` up to the walkers' first id
MAX_VEHICLES = WALKER_ID_BASE - VEHICLE_ID_BASE
#: most walkers of a route: numbered up to the scenario actors' first id
MAX_WALKERS = SCENARIO_ID_BASE - WALKER_ID_BASE
#: most scenarios of a route (one actor each, ids from SCENARIO_ID_BASE)
MAX_SCENARIOS = 100
#: most ``<waypoint>`` keypoints of a route
MAX_WAYPOINTS = 10000
#: most routes in a route file
MAX_ROUTES = 10000
#: map seeds are numpy seeds: 0 to 2**32 - 1
MAX_MAP_SEED = 2**32 - 1


class RouteFileError(ExpectedError, ValueError):
    """A malformed route file or a route off the road graph.

    ``str()`` is ``<file>: <what>`` (one line); the tools print it as
    ``error: <file>: <what>`` and exit with status 2.
    """

    def __init__(self, source: str, what: str) -> None:
        self.source = source
        super().__init__(source, what)


def _limit(source: str, label: str, key: str, value: int, low: int,
           high: int, why: str) -> int:
    if not low <= value <= high:
        bound = f'below {low}' if value < low else \
            f'above the limit {high} ({why})'
        raise RouteFileError(source, f'{label}: {key}: {value} is {bound}')
    return value


@dataclass
class RouteSpec:
    """One route of a route file.

    Attributes:
        route_id: the ``id`` attribute (records say ``RouteScenario_<id>``).
        town: label. map_seed: seeds the town layout (``RoadMap``).
        keypoints: float [K, 3] world x, y, z (m).
        num_vehicles, num_walkers: background traffic.
        scenarios: the route's scenarios.
    """
    route_id: str
    town: str
    map_seed: int
    keypoints: np.ndarray
    num_vehicles: int = 20
    num_walkers: int = 24
    scenarios: List[ScenarioSpec] = field(default_factory=list)

    @property
    def name(self) -> str:
        return f'RouteScenario_{self.route_id}'

    def keypoint_length(self) -> float:
        """3-D polyline length through the keypoints (metres)."""
        d = np.diff(self.keypoints, axis=0)
        return float(sum(math.sqrt(float(x @ x)) for x in d))


_MAPS: Dict[int, Tuple[RoadMap, LaneGraph]] = {}


def town(map_seed: int) -> Tuple[RoadMap, LaneGraph]:
    """The map of a seed and its lane graph (cached per process)."""
    if map_seed not in _MAPS:
        road_map = RoadMap(np.random.default_rng(map_seed))
        _MAPS[map_seed] = (road_map, LaneGraph(road_map))
    return _MAPS[map_seed]


def dense_route(spec: RouteSpec) -> Polyline:
    """The route's dense 1 m polyline with RoadOptions (RouteError)."""
    return town(spec.map_seed)[1].route_through(spec.keypoints[:, :2])


def _number(source: str, elem, key: str, kind=float, default=None):
    where = f'route {elem.get("id", "?")}' if elem.tag == 'route' else \
        f'<{elem.tag}>'
    text = elem.get(key)
    if text is None:
        if default is not None:
            return default
        raise RouteFileError(source, f'{where}: attribute {key!r} missing')
    try:
        value = kind(text)
    except ValueError:
        what = 'an integer' if kind is int else 'a number'
        raise RouteFileError(source, f'{where}: attribute {key}={text!r} '
                             f'is not {what}')
    if isinstance(value, float) and not math.isfinite(value):
        raise RouteFileError(source, f'{where}: attribute {key}={text!r} '
                             'is not finite')
    return value


def _parse_route(source: str, elem) -> RouteSpec:
    route_id = elem.get('id')
    if not route_id:
        raise RouteFileError(source, "<route>: attribute 'id' missing")
    label = f'route {route_id}'
    points = []
    scenarios = []
    for tag, high, why in (
            ('waypoint', MAX_WAYPOINTS, 'a limit of the route reader'),
            ('scenario', MAX_SCENARIOS, 'scenario actors are numbered from '
             f'{SCENARIO_ID_BASE}')):
        _limit(source, label, f'{tag}s', sum(c.tag == tag for c in elem), 0,
               high, why)
    for child in elem:
        if child.tag == 'waypoint':
            points.append([_number(source, child, k, default=0.0 if k == 'z'
                                   else None) for k in ('x', 'y', 'z')])
        elif child.tag == 'scenario':
            kind = child.get('type')
            if kind not in SCENARIO_TYPES:
                raise RouteFileError(source, f'{label}: scenario type '
                                     f'{kind!r} is not one of '
                                     f'{list(SCENARIO_TYPES)}')
            params = {k: _number(source, child, k) for k in child.keys()
                      if k not in ('type', 's')}
            scenarios.append(ScenarioSpec(kind, _number(source, child, 's'),
                                          params))
        elif child.tag != 'weather':
            raise RouteFileError(source, f'{label}: unknown element '
                                 f'<{child.tag}>')
    if len(points) < 2:
        raise RouteFileError(source, f'{label}: needs at least 2 '
                             f'<waypoint> elements, has {len(points)}')
    counts = [_limit(source, label, k,
                     _number(source, elem, k, int, default=d), 0, high,
                     f'the world numbers its {k} {base} to '
                     f'{base + high - 1}')
              for k, d, high, base in (
                  ('vehicles', 20, MAX_VEHICLES, VEHICLE_ID_BASE),
                  ('walkers', 24, MAX_WALKERS, WALKER_ID_BASE))]
    map_seed = _limit(source, label, 'map_seed',
                      _number(source, elem, 'map_seed', int), 0,
                      MAX_MAP_SEED, 'a numpy seed')
    return RouteSpec(route_id, elem.get('town', 'Synth'), map_seed,
                     np.array(points, np.float64), counts[0], counts[1],
                     scenarios)


def load_routes(path: str, check: bool = True) -> List[RouteSpec]:
    """Read a route file; with ``check`` also lay every route and its
    scenarios on the road graph.

    Raises:
        RouteFileError: ``<file>: <what>`` for any problem.
    """
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise RouteFileError(path, 'no such file')
    except (ET.ParseError, OSError) as err:
        raise RouteFileError(path, f'not a valid XML route file ({err})')
    if root.tag != 'routes':
        raise RouteFileError(path, f'top element is <{root.tag}>, expected '
                             '<routes>')
    if len(root) > MAX_ROUTES:
        raise RouteFileError(path, f'{len(root)} routes, above the limit '
                             f'{MAX_ROUTES} (a limit of the route reader; '
                             'split the file)')
    specs = [_parse_route(path, elem) for elem in root]
    if not specs:
        raise RouteFileError(path, 'holds no <route>')
    ids = [s.route_id for s in specs]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise RouteFileError(path, f'duplicate route id(s) {dup}')
    if check:
        for spec in specs:
            check_route(spec, path)
    return specs


def check_route(spec: RouteSpec, source: str = '<routes>') -> Polyline:
    """Lay the route and stage its scenarios (no traffic); RouteFileError."""
    from ...datasets.synthetic.world import SyntheticWorld
    try:
        route = dense_route(spec)
        SyntheticWorld(seed=0, map_seed=spec.map_seed, num_vehicles=0,
                       num_walkers=0, lidar=False, route=route,
                       scenarios=spec.scenarios, physics=True)
    except (RouteError, ScenarioError) as err:
        raise RouteFileError(source, f'route {spec.route_id}: {err}')
    return route


def write_routes(path: str, specs: Sequence[RouteSpec],
                 comment: Optional[str] = None) -> None:
    """Write route specs as a route file (numbers with 3 decimals),
    atomically."""
    root = ET.Element('routes')
    if comment:
        root.append(ET.Comment(f' {comment} '))
    for spec in specs:
        elem = ET.SubElement(root, 'route', {
            'id': spec.route_id, 'town': spec.town,
            'map_seed': str(spec.map_seed),
            'vehicles': str(spec.num_vehicles),
            'walkers': str(spec.num_walkers)})
        for x, y, z in spec.keypoints:
            ET.SubElement(elem, 'waypoint', {'x': f'{x:.3f}',
                                             'y': f'{y:.3f}',
                                             'z': f'{z:.3f}'})
        for sc in spec.scenarios:
            attrs = {'type': sc.type, 's': f'{sc.s:.1f}'}
            attrs.update({k: f'{v:g}' for k, v in sc.params.items()})
            ET.SubElement(elem, 'scenario', attrs)
    ET.indent(root)
    atomic_write(path, ET.tostring(root, encoding='unicode') + '\n')
