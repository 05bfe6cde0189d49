"""Leaderboard-style scenarios that the synthetic world can stage.

A scenario is attached to the ego's route at arc length ``s`` (metres
along the dense route) and fires when the ego gets close, as the
leaderboard's scenario triggers do (docs/evaluation.md#closed-loop):

* ``PedestrianCrossing``: a walker waits on the right sidewalk at ``s`` and
  crosses the road in front of the ego once the ego is
  ``trigger_distance`` (18 m) before it.
* ``LeadingVehicleBrake``: a vehicle waits on the route at ``s``, drives
  off when the ego is ``trigger_distance`` (30 m) behind, brakes hard
  (``decel`` 8 m/s²) to a stop after ``brake_after`` (25 m), stands
  ``stand_time`` (3 s) and drives on.
* ``RedLightRunner``: ``s`` is where the route enters a signalised
  junction; a vehicle on the crossing road (from the ego's ``side``) runs
  its red light straight across the junction when the ego is
  ``trigger_distance`` (22 m) before it.
* ``ObstacleInLane``: a street barrier blocks the right ``width`` (1.5 m)
  of the ego's lane at ``s``; passing it means moving over to the centre
  line (the oncoming lane there is kept free of traffic). Driving the lane
  centre hits it.

Everything is deterministic: no scenario draws random numbers.
"""
from dataclasses import dataclass, field
from typing import Dict, List

import numpy as np

from .geometry import BoxSet, Polyline
from .traffic import PEDESTRIAN, VEHICLE, VEHICLE_TYPE, Mover

SCENARIO_TYPES = ('PedestrianCrossing', 'LeadingVehicleBrake',
                  'RedLightRunner', 'ObstacleInLane')
#: ids of scenario actors (CARLA-style, for collision messages)
SCENARIO_ID_BASE = 900
OBSTACLE_TYPE = 'static.prop.streetbarrier'
OBSTACLE_TAG = 19  # CARLA 'Static'


class ScenarioError(ValueError):
    """A scenario that cannot be staged where it is placed."""


@dataclass
class ScenarioSpec:
    """A scenario on a route.

    Attributes:
        type: one of :data:`SCENARIO_TYPES`.
        s: trigger position, metres along the dense route.
        params: overrides of the scenario's defaults (see module notes).
    """
    type: str
    s: float
    params: Dict[str, float] = field(default_factory=dict)


class Scenario:
    """Base: set up in the world at construction, ticked every step."""

    defaults: Dict[str, float] = {}

    def __init__(self, spec: ScenarioSpec, world, index: int) -> None:
        unknown = sorted(set(spec.params) - set(self.defaults))
        if unknown:
            raise ScenarioError(f'{spec.type}: unknown parameter(s) '
                                f'{unknown}; known: {sorted(self.defaults)}')
        self.spec = spec
        self.p = dict(self.defaults, **spec.params)
        self.actor_id = SCENARIO_ID_BASE + index
        route = world.route
        if not 0.0 <= spec.s <= route.length:
            raise ScenarioError(f'{spec.type}: s={spec.s} is outside the '
                                f'route (0..{route.length:.1f} m)')
        self.pos, self.heading = route.at(spec.s)
        self.right = np.array([-np.sin(self.heading), np.cos(self.heading)])
        self.triggered = False
        self.setup(world)

    def on_lane(self, world) -> None:
        if world.lanes.in_junction(self.pos):
            raise ScenarioError(f'{self.spec.type}: s={self.spec.s} lies in '
                                'a junction; it needs a lane')

    def setup(self, world) -> None:
        """Spawn the scenario's actors."""

    def tick(self, world) -> None:
        """Per-tick behaviour (after the traffic moved)."""
        if not self.triggered and world.route_s >= \
                self.spec.s - self.p['trigger_distance']:
            self.triggered = True
            self.trigger(world)

    def trigger(self, world) -> None:
        """The ego came close."""


def _clear_around(world, points: List[np.ndarray], radius: float) -> None:
    """Drop traffic vehicles whose path passes within ``radius`` m."""
    keep = []
    for car in world.traffic.vehicles:
        pts = car.path.points
        near = any(np.min(np.hypot(*(pts - p).T)) < radius for p in points)
        if not near:
            keep.append(car)
    world.traffic.vehicles = keep


class PedestrianCrossing(Scenario):
    defaults = dict(trigger_distance=18.0, speed=2.0)

    def setup(self, world) -> None:
        self.on_lane(world)
        m = world.map
        start = self.pos + self.right * (m.lane_width / 2 + m.sidewalk / 2)
        end = self.pos - self.right * (1.5 * m.lane_width + m.sidewalk / 2)
        path = Polyline(np.array([start, end])).resample(0.5)
        self.walker = Mover(path, 0.0, 0.0, self.p['speed'],
                            (0.25, 0.3, 0.9), (200, 60, 160), PEDESTRIAN,
                            bounce=False, actor_id=self.actor_id,
                            type_id='walker.pedestrian.0050', hold=True)
        world.traffic.walkers.append(self.walker)

    def trigger(self, world) -> None:
        self.walker.hold = False


#: metres past its braking point at which the leading vehicle leaves
LEAD_EXIT_M = 40.0
#: ... and this many metres before an obstacle in its lane
LEAD_OBSTACLE_GAP_M = 8.0


class LeadingVehicleBrake(Scenario):
    defaults = dict(trigger_distance=30.0, speed=6.0, brake_after=25.0,
                    decel=8.0, stand_time=3.0)

    def setup(self, world) -> None:
        self.on_lane(world)
        route = world.route
        i0 = int(np.searchsorted(route.s, self.spec.s))
        if route.length - self.spec.s < self.p['brake_after'] + 10.0:
            raise ScenarioError('LeadingVehicleBrake: the route ends less '
                                f"than {self.p['brake_after'] + 10:.0f} m "
                                f'after s={self.spec.s}')
        # it leaves the world LEAD_EXIT_M after its braking point, as a
        # leaderboard scenario's actor is removed when the scenario ends
        # (it would otherwise follow the rest of the route and stand behind
        # whatever blocks it there, an obstacle of another scenario)
        i1 = int(np.searchsorted(
            route.s, self.spec.s + self.p['brake_after'] + LEAD_EXIT_M))
        path = Polyline(route.points[i0:i1 + 1], route.options[i0:i1 + 1])
        _clear_around(world, [self.pos], 12.0)
        self.car = Mover(path, 0.0, 0.0, self.p['speed'], (2.3, 0.95, 0.75),
                         (230, 230, 235), VEHICLE, actor_id=self.actor_id,
                         type_id=VEHICLE_TYPE, hold=True, despawn=True)
        world.traffic.vehicles.append(self.car)
        self.stand = None

    def trigger(self, world) -> None:
        # it also leaves LEAD_OBSTACLE_GAP_M before the next pass of an
        # obstacle in the lane, which traffic does not steer round (the
        # obstacles of every scenario are in the world by now)
        car = self.car
        ahead = [s - half - self.spec.s for s, half in world.lane_obstacles
                 if s > self.spec.s]
        if ahead:
            end = max(min(ahead) - LEAD_OBSTACLE_GAP_M, 2.0)
            keep = car.path.s <= end
            if not keep.all() and keep.sum() >= 2:
                car.path = Polyline(car.path.points[keep],
                                    car.path.options[keep])
        car.hold = False

    def tick(self, world) -> None:
        super().tick(world)
        car = self.car
        if self.stand is None and car.s >= self.p['brake_after']:
            car.forced_speed, car.max_decel = 0.0, self.p['decel']
            self.stand = self.p['stand_time']
        elif self.stand is not None and self.stand > 0 and car.speed == 0:
            self.stand -= world.dt
            if self.stand <= 0:
                car.forced_speed, car.max_decel = None, 6.0


class RedLightRunner(Scenario):
    defaults = dict(trigger_distance=22.0, speed=8.0, start_distance=28.0,
                    side=1.0)

    def setup(self, world) -> None:
        m = world.map
        ahead = self.pos + np.array([np.cos(self.heading),
                                     np.sin(self.heading)]) * (
                                         m.junction_half + 1.0)
        node = tuple(int(v) for v in np.round(ahead / m.spacing))
        if node not in m.control or np.hypot(*(m.node_xy(node) - ahead)) > \
                m.junction_half + 2.0:
            raise ScenarioError(f'RedLightRunner: s={self.spec.s} is not '
                                'where the route enters a junction')
        if m.control[node] != 'light':
            raise ScenarioError(f'RedLightRunner: junction {node} at '
                                f's={self.spec.s} has no traffic lights')
        side = np.sign(self.p['side']) or 1.0
        for sign in (side, -side):
            step = np.round(self.right * sign).astype(int)
            p = (node[0] + step[0], node[1] + step[1])
            q = (node[0] - step[0], node[1] - step[1])
            nbrs = m.neighbours(node)
            if p in nbrs and q in nbrs:
                break
        else:
            raise ScenarioError(f'RedLightRunner: junction {node} has no '
                                'crossing road on both sides')
        lanes = world.lanes
        start = max(lanes.lane_length - self.p['start_distance'], 0.0)
        path = lanes.dense_route([(p, node), (node, q)], start,
                                 lanes.lane_length, hop=0.5)
        _clear_around(world, [path.points[0]], 10.0)
        self.car = Mover(path, 0.0, 0.0, self.p['speed'], (2.3, 0.95, 0.75),
                         (250, 120, 20), VEHICLE, actor_id=self.actor_id,
                         type_id=VEHICLE_TYPE, hold=True, ignore_lights=True,
                         despawn=True)
        world.traffic.vehicles.append(self.car)

    def trigger(self, world) -> None:
        self.car.hold = False
        self.car.speed = self.p['speed']


class ObstacleInLane(Scenario):
    defaults = dict(trigger_distance=0.0, length=1.0, width=1.5)

    def setup(self, world) -> None:
        self.on_lane(world)
        m = world.map
        # covers the right ``width`` metres of the lane (and the kerb)
        half = (self.p['length'] / 2, (self.p['width'] + 0.5) / 2, 0.6)
        centre = self.pos + self.right * (m.lane_width / 2 + 0.5 -
                                          half[1])
        world.add_obstacle(BoxSet.from_rows([(
            *centre, half[2], self.heading, *half, OBSTACLE_TAG,
            255, 140, 0)]), self.actor_id, OBSTACLE_TYPE)
        # every pass of the route along this lane point (a route may drive
        # the same lane twice), so the expert steers round it each time
        world.lane_obstacles.extend(
            (s, half[0]) for s in _passes(world.route, self.pos))
        _clear_around(world, [self.pos, self.pos - self.right * m.lane_width],
                      8.0)


def _passes(route, point: np.ndarray, radius: float = 1.0,
            gap: float = 5.0) -> List[float]:
    """Arc lengths (m) at which ``route`` passes within ``radius`` of
    ``point`` (world [2]): one per pass, the nearest point of each run of
    route points closer than ``radius`` (runs split by ``gap`` metres)."""
    dist = np.hypot(*(route.points - point).T)
    close = np.flatnonzero(dist < radius)
    out: List[float] = []
    for run in np.split(close, np.flatnonzero(
            np.diff(route.s[close]) > gap) + 1):
        if len(run):
            out.append(float(route.s[run[np.argmin(dist[run])]]))
    return out


SCENARIOS = dict(PedestrianCrossing=PedestrianCrossing,
                 LeadingVehicleBrake=LeadingVehicleBrake,
                 RedLightRunner=RedLightRunner, ObstacleInLane=ObstacleInLane)


def build_scenario(spec: ScenarioSpec, world, index: int) -> Scenario:
    if spec.type not in SCENARIOS:
        raise ScenarioError(f'unknown scenario type {spec.type!r}; known: '
                            f'{list(SCENARIO_TYPES)}')
    return SCENARIOS[spec.type](spec, world, index)
