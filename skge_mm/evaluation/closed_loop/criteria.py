"""The leaderboard-1.0 route criteria, evaluated on the synthetic world.

Same rules, thresholds, event order and message wording as the criteria
the CARLA leaderboard 1.0 attaches to every route
(docs/evaluation.md#leaderboard-scoring): route completion (window of 2
points, > 99 % and < 10 m from the end), outside route lanes (lane_width/2
+ 1.3 m, wrong lane by the 120° / 150° rules, junctions exempt), collisions
(debounced by actor id for 5 s and by location within 3 m), red lights
(within 15 m, the tail segment crossing the stop line), stop signs (within
50 m, 20 look-ahead points, stopped means < 0.1 m/s), in-route (30 m, 15 m,
30 % of the route, window of 5) and agent blocked (< 0.1 m/s for 180 s).
Positions are world metres (x east, y south), z = 0; times are game seconds.
"""
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from ...datasets.synthetic.geometry import Polyline
from ...structures.infractions import INFRACTIONS

# event types of route completion (names of CARLA scenario_runner's
# TrafficEventType); an infraction's event type, message and penalty are its
# declaration's (skge_mm.structures.infractions)
ROUTE_COMPLETION = 'ROUTE_COMPLETION'
ROUTE_COMPLETED = 'ROUTE_COMPLETED'

#: leaderboard timeout: 0.8 s per metre of dense route plus 5 s
SECONDS_GIVEN_PER_METERS, INITIAL_SECONDS_DELAY = 0.8, 5.0


@dataclass
class TrafficEvent:
    """One event of a criterion: type, message and data dict."""
    type: str
    message: str = ''
    data: Dict = field(default_factory=dict)
    #: world (x, y) where it happened (for pictures)
    where: Optional[Tuple[float, float]] = None


def _xyz(x: float, y: float, z: float = 0.0) -> str:
    return f'(x={round(x, 3)}, y={round(y, 3)}, z={round(z, 3)})'


def infraction_event(key: str, data: Dict,
                     where: Optional[Tuple[float, float]] = None,
                     **fields) -> TrafficEvent:
    """An event of the infraction declared under ``key``: its event type
    and its message template filled with ``fields``."""
    infraction = INFRACTIONS[key]
    return TrafficEvent(infraction.event, infraction.message.format(**fields),
                        data, where)


def route_timeout(route: Polyline) -> int:
    """The leaderboard's route timeout (game seconds) of a dense route."""
    return int(SECONDS_GIVEN_PER_METERS * route.length +
               INITIAL_SECONDS_DELAY)


class Criterion:
    """Base: ``update`` once per tick; ``events`` as the leaderboard's
    ``list_traffic_events``; ``status`` RUNNING / SUCCESS / FAILURE."""

    terminate_on_failure = False

    def __init__(self) -> None:
        self.events: List[TrafficEvent] = []
        self.test_status = 'INIT'

    def update(self, world, time: float) -> str:
        return 'RUNNING'

    def terminate(self, world) -> None:
        """Called once when the route ends."""


class _RoutePoints:
    """Dense route points, their lane directions and accumulated metres."""

    def __init__(self, route: Polyline) -> None:
        self.points = route.points
        heads = np.append(route.headings, route.headings[-1:])
        self.forward = np.stack([np.cos(heads), np.sin(heads)], 1)
        self.accum = route.s  # 3-D distance with z = 0


class RouteCompletionTest(Criterion):
    """RC from the route's own points (window of 2 points)."""

    DISTANCE_THRESHOLD = 10.0
    WINDOWS_SIZE = 2

    def __init__(self, route: Polyline) -> None:
        super().__init__()
        self.r = _RoutePoints(route)
        self.current_index = 0
        self.percentage = 0.0
        self.completion = TrafficEvent(ROUTE_COMPLETION)
        self.events.append(self.completion)

    def update(self, world, time: float) -> str:
        if self.test_status == 'SUCCESS':
            return 'SUCCESS'
        loc = world.ego.xy
        n = len(self.r.points)
        for index in range(self.current_index,
                           min(self.current_index + self.WINDOWS_SIZE + 1,
                               n)):
            if (loc - self.r.points[index]) @ self.r.forward[index] > 0:
                self.current_index = index
                self.percentage = 100.0 * float(self.r.accum[index]) / \
                    float(self.r.accum[-1])
                self.completion.data = {'route_completed': self.percentage}
                self.completion.message = (
                    'Agent has completed > {:.2f}% of the route'.format(
                        self.percentage))
        target = self.r.points[-1]
        if self.percentage > 99.0 and math.hypot(*(loc - target)) < \
                self.DISTANCE_THRESHOLD:
            self.events.append(TrafficEvent(
                ROUTE_COMPLETED, 'Destination was successfully reached',
                where=tuple(loc)))
            self.test_status = 'SUCCESS'
            self.percentage = 100
        else:
            self.test_status = 'RUNNING'
        return 'RUNNING'


class OutsideRouteLanesTest(Criterion):
    """Share of the completed route driven off the lanes or in a wrong
    lane; one event, at the end of the route."""

    ALLOWED_OUT_DISTANCE = 1.3
    MAX_ALLOWED_VEHICLE_ANGLE = 120.0
    MAX_ALLOWED_WAYPOINT_ANGLE = 150.0
    WINDOWS_SIZE = 3

    def __init__(self, route: Polyline, world) -> None:
        super().__init__()
        self.r = _RoutePoints(route)
        self.current_index = 0
        self.total_distance = 0.0
        self.wrong_distance = 0.0
        self.outside_lane_active = False
        self.wrong_lane_active = False
        self.last_lane = None
        self.pre_wp = world.lanes.locate(world.ego.xy)
        #: (x, y) where each off-lane stretch began (for pictures)
        self.stretches: List[Tuple[float, float]] = []

    def update(self, world, time: float) -> str:
        lanes = world.lanes
        loc = world.ego.xy
        half_width = world.map.lane_width / 2
        was_out = self.outside_lane_active or self.wrong_lane_active
        self.outside_lane_active = bool(
            lanes.lane_distance(loc) > half_width + self.ALLOWED_OUT_DISTANCE)
        self._is_at_wrong_lane(world, lanes.locate(loc))
        out = self.outside_lane_active or self.wrong_lane_active
        if out:
            self.test_status = 'FAILURE'
            if not was_out:
                self.stretches.append((float(loc[0]), float(loc[1])))
        n = len(self.r.points)
        for index in range(self.current_index + 1,
                           min(self.current_index + self.WINDOWS_SIZE + 1,
                               n)):
            if (loc - self.r.points[index]) @ self.r.forward[index] > 0:
                new_dist = float(np.hypot(*(
                    self.r.points[index] -
                    self.r.points[self.current_index])))
                self.current_index = index
                self.total_distance += new_dist
                if out:
                    self.wrong_distance += new_dist
                break
        return 'RUNNING'

    def _is_at_wrong_lane(self, world, wp) -> None:
        lane = None if wp.junction else wp.segment
        if wp.junction:
            self.wrong_lane_active = False
        elif self.last_lane != lane:
            if self.pre_wp.junction:
                yaw_wp = math.degrees(wp.yaw) % 360
                yaw_actor = math.degrees(world.ego.yaw) % 360
                angle = (yaw_wp - yaw_actor) % 360
                self.wrong_lane_active = not (
                    angle < self.MAX_ALLOWED_VEHICLE_ANGLE or
                    angle > 360 - self.MAX_ALLOWED_VEHICLE_ANGLE)
            else:
                yaw_pre = math.degrees(self.pre_wp.yaw) % 360
                yaw_cur = math.degrees(wp.yaw) % 360
                angle = (yaw_pre - yaw_cur) % 360
                if self.MAX_ALLOWED_WAYPOINT_ANGLE <= angle <= \
                        360 - self.MAX_ALLOWED_WAYPOINT_ANGLE:
                    self.wrong_lane_active = not self.wrong_lane_active
                else:
                    self.wrong_lane_active = False
        self.last_lane = lane
        self.pre_wp = wp

    def terminate(self, world) -> None:
        if self.wrong_distance > 0:
            percentage = self.wrong_distance / self.total_distance * 100
            self.events.append(infraction_event(
                'outside_route_lanes',
                {'percentage': percentage, 'distance': self.wrong_distance},
                self.stretches[0] if self.stretches else None,
                distance=round(self.wrong_distance, 3),
                percentage=round(percentage, 2)))


class CollisionTest(Criterion):
    """Collisions of the ego with static, vehicle and walker actors."""

    MIN_AREA_OF_COLLISION = 3
    MAX_AREA_OF_COLLISION = 5
    MAX_ID_TIME = 5

    def __init__(self) -> None:
        super().__init__()
        self.registered: List[np.ndarray] = []
        self.last_id = None
        self.collision_time = 0.0

    def update(self, world, time: float) -> str:
        loc = world.ego.xy
        self.registered = [p for p in self.registered
                           if math.hypot(*(loc - p)) <=
                           self.MAX_AREA_OF_COLLISION]
        if self.last_id and time - self.collision_time > self.MAX_ID_TIME:
            self.last_id = None
        return 'RUNNING'

    def on_collision(self, world, contact, time: float) -> None:
        """A contact reported by the world after a step (the collision
        sensor's callback)."""
        loc = world.ego.xy
        if self.last_id == contact.actor_id:
            return
        for p in self.registered:
            if math.hypot(*(loc - p)) <= self.MIN_AREA_OF_COLLISION:
                return
        type_id = contact.type_id
        if ('static' in type_id or 'traffic' in type_id) and \
                'sidewalk' not in type_id:
            key = 'collisions_layout'
        elif 'vehicle' in type_id:
            key = 'collisions_vehicle'
        elif 'walker' in type_id:
            key = 'collisions_pedestrian'
        else:
            return
        x, y = float(loc[0]), float(loc[1])
        self.events.append(infraction_event(
            key, {'type': type_id, 'id': contact.actor_id, 'x': x, 'y': y,
                  'z': 0.0}, (x, y), type=type_id, id=contact.actor_id,
            at=_xyz(x, y)))
        self.test_status = 'FAILURE'
        self.collision_time = time
        self.registered.append(loc.copy())
        if contact.actor_id != 0:
            self.last_id = contact.actor_id


def _crossing(a0, a1, b0, b1) -> bool:
    """Whether segments a0-a1 and b0-b1 intersect (touching counts)."""
    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    d1, d2 = cross(b0, b1, a0), cross(b0, b1, a1)
    d3, d4 = cross(a0, a1, b0), cross(a0, a1, b1)
    return d1 * d2 <= 0 and d3 * d4 <= 0 and not (
        d1 == d2 == d3 == d4 == 0)


class RunningRedLightTest(Criterion):
    """The ego's tail crossing a red light's stop line (lights in 15 m)."""

    DISTANCE_LIGHT = 15

    def __init__(self, world) -> None:
        super().__init__()
        self.lights = [a for a in world.map.approaches.values()
                       if a.control == 'light']
        self.last_red_light_id = None

    def update(self, world, time: float) -> str:
        ego = world.ego
        fwd = np.array([math.cos(ego.yaw), math.sin(ego.yaw)])
        tail_close = ego.xy - fwd * 0.8 * ego.half[0]
        tail_far = ego.xy - fwd * (ego.half[0] + 1.0)
        tail_wp = world.lanes.locate(tail_far)
        width = world.map.lane_width
        for approach in self.lights:
            light_id = world.control_id(approach)
            if self.last_red_light_id == light_id:
                continue
            d = np.asarray(approach.direction, np.float64)
            centre = approach.stop_point - d * 1.5  # its trigger volume
            if math.hypot(*(centre - ego.xy)) > self.DISTANCE_LIGHT:
                continue
            if world.traffic.state(approach) != 0:  # not red
                continue
            lane = (tuple(int(v) for v in np.array(approach.node) - d),
                    approach.node)
            if tail_wp.junction or tail_wp.segment != lane or fwd @ d <= 0:
                continue
            side = np.array([-d[1], d[0]]) * 0.4 * width
            if _crossing(tail_close, tail_far, approach.stop_point + side,
                         approach.stop_point - side):
                pole = world.map.boxes.centres[approach.box - 1]
                self.events.append(infraction_event(
                    'red_light', {'id': light_id, 'x': float(pole[0]),
                                  'y': float(pole[1]), 'z': 0.0},
                    (float(ego.x), float(ego.y)), id=light_id,
                    at=_xyz(pole[0], pole[1])))
                self.test_status = 'FAILURE'
                self.last_red_light_id = light_id
                break
        return 'RUNNING'


class RunningStopTest(Criterion):
    """Leaving a stop sign's influence without having stopped."""

    PROXIMITY_THRESHOLD = 50.0
    SPEED_THRESHOLD = 0.1
    WAYPOINT_STEP = 1.0

    def __init__(self, world) -> None:
        super().__init__()
        self.stops = [a for a in world.map.approaches.values()
                      if a.control == 'stop']
        self.target = None
        self.stop_completed = False
        self.affected_by_stop = False

    @staticmethod
    def trigger_box(approach) -> Tuple[np.ndarray, np.ndarray]:
        """World-axis box (centre [2], extent [2]) before the stop line."""
        d = np.abs(np.asarray(approach.direction, np.float64))
        centre = approach.stop_point - np.asarray(approach.direction) * 2.0
        return centre, d * 2.0 + (1 - d) * 1.5

    @staticmethod
    def _inside(point, centre, extent) -> bool:
        return bool(np.all(np.abs(np.asarray(point) - centre) < extent))

    def _affected(self, world, approach, multi_step: int = 20) -> bool:
        pole = world.map.boxes.centres[approach.box - 1][:2]
        if math.hypot(*(pole - world.ego.xy)) > self.PROXIMITY_THRESHOLD:
            return False
        centre, extent = self.trigger_box(approach)
        locations = [world.ego.xy]
        wp = world.lanes.locate(world.ego.xy)
        if not wp.junction:
            for k in range(1, multi_step + 1):
                along = wp.along + k * self.WAYPOINT_STEP
                if along > world.lanes.lane_length:
                    break
                locations.append(world.lanes.lane_point(*wp.segment, along))
        return any(self._inside(p, centre, extent) for p in locations)

    def _scan(self, world):
        ego = world.ego
        wp = world.lanes.locate(ego.xy)
        fwd = np.array([math.cos(ego.yaw), math.sin(ego.yaw)])
        if fwd @ np.array([math.cos(wp.yaw), math.sin(wp.yaw)]) > 0:
            for approach in self.stops:
                if self._affected(world, approach):
                    return approach
        return None

    def update(self, world, time: float) -> str:
        if self.target is None:
            self.target = self._scan(world)
            return 'RUNNING'
        if not self.stop_completed and world.ego.speed < \
                self.SPEED_THRESHOLD:
            self.stop_completed = True
        if not self.affected_by_stop:
            centre, extent = self.trigger_box(self.target)
            if self._inside(world.ego.xy, centre, extent):
                self.affected_by_stop = True
        if not self._affected(world, self.target):
            if not self.stop_completed and self.affected_by_stop:
                stop_id = world.control_id(self.target)
                pole = world.map.boxes.centres[self.target.box - 1]
                self.events.append(infraction_event(
                    'stop_infraction', {'id': stop_id, 'x': float(pole[0]),
                                        'y': float(pole[1]), 'z': 0.0},
                    (float(world.ego.x), float(world.ego.y)), id=stop_id,
                    at=_xyz(pole[0], pole[1])))
                self.test_status = 'FAILURE'
            self.target = None
            self.stop_completed = False
            self.affected_by_stop = False
        return 'RUNNING'


class InRouteTest(Criterion):
    """Route deviation: 30 m from the route, or 30 % of it driven more
    than 15 m away (window of 5 points); ends the route."""

    MAX_ROUTE_PERCENTAGE = 30
    WINDOWS_SIZE = 5
    terminate_on_failure = True

    def __init__(self, route: Polyline, offroad_max: float = 30.0,
                 offroad_min: float = 15.0) -> None:
        super().__init__()
        self.r = _RoutePoints(route)
        self.offroad_max, self.offroad_min = offroad_max, offroad_min
        self.current_index = 0
        self.out_route_distance = 0.0
        self.in_safe_route = True

    def update(self, world, time: float) -> str:
        if self.test_status == 'FAILURE':
            return 'FAILURE'
        loc = world.ego.xy
        n = len(self.r.points)
        window = self.r.points[self.current_index:min(
            self.current_index + self.WINDOWS_SIZE + 1, n)]
        dists = np.sqrt((loc[0] - window[:, 0])**2 +
                        (loc[1] - window[:, 1])**2)
        closest = self.current_index + int(len(dists) - 1 -
                                           np.argmin(dists[::-1]))
        shortest = float(dists.min())
        off_route = True
        if shortest < self.offroad_max:
            off_route = False
            self.in_safe_route = bool(shortest < self.offroad_min)
        if self.current_index != closest:
            new_dist = float(self.r.accum[closest] -
                             self.r.accum[self.current_index])
            if not self.in_safe_route:
                self.out_route_distance += new_dist
                if 100 * self.out_route_distance / self.r.accum[-1] > \
                        self.MAX_ROUTE_PERCENTAGE:
                    off_route = True
            self.current_index = closest
        if off_route:
            x, y = float(loc[0]), float(loc[1])
            self.events.append(infraction_event(
                'route_dev', {'x': x, 'y': y, 'z': 0.0}, (x, y),
                at=_xyz(x, y)))
            self.test_status = 'FAILURE'
            return 'FAILURE'
        return 'RUNNING'


class ActorSpeedAboveThresholdTest(Criterion):
    """Agent blocked: below 0.1 m/s for more than 180 s; ends the route."""

    terminate_on_failure = True

    def __init__(self, speed_threshold: float = 0.1,
                 below_threshold_max_time: float = 180.0) -> None:
        super().__init__()
        self.speed_threshold = speed_threshold
        self.max_time = below_threshold_max_time
        self.time_last_valid_state = None

    def update(self, world, time: float) -> str:
        if world.ego.speed < self.speed_threshold and \
                self.time_last_valid_state:
            if time - self.time_last_valid_state > self.max_time:
                self.test_status = 'FAILURE'
                x, y = float(world.ego.x), float(world.ego.y)
                self.events.append(infraction_event(
                    'vehicle_blocked', {'x': x, 'y': y, 'z': 0.0}, (x, y),
                    at=_xyz(x, y)))
        else:
            self.time_last_valid_state = time
        if self.test_status == 'FAILURE':
            return 'FAILURE'
        return 'RUNNING'


class RouteCriteria:
    """All criteria of a route, in the leaderboard's order, plus the
    timeout.

    Args:
        world: the :class:`~skge_mm.datasets.synthetic.SyntheticWorld`.
        route: the dense route (1 m) the ego drives.
    """

    def __init__(self, world, route: Polyline) -> None:
        self.completion = RouteCompletionTest(route)
        self.outside_lanes = OutsideRouteLanesTest(route, world)
        self.collision = CollisionTest()
        self.criteria: List[Criterion] = [
            self.completion, self.outside_lanes, self.collision,
            RunningRedLightTest(world), RunningStopTest(world),
            InRouteTest(route), ActorSpeedAboveThresholdTest()]
        self.timeout = route_timeout(route)
        self.start_time: Optional[float] = None
        self.timed_out = False

    def tick(self, world, time: float) -> bool:
        """Update every criterion on the current state; True while the
        route goes on (the leaderboard's scenario tree is RUNNING)."""
        if self.start_time is None:
            self.start_time = time
        statuses = [c.update(world, time) for c in self.criteria]
        if time - self.start_time >= self.timeout:
            self.timed_out = True
        return not (self.timed_out or 'FAILURE' in statuses or
                    'SUCCESS' in statuses)

    def on_step(self, world, time: float) -> None:
        """Feed the contacts of the last world step to the collision test."""
        for contact in world.contacts:
            self.collision.on_collision(world, contact, time)

    def terminate(self, world) -> None:
        for criterion in self.criteria:
            criterion.terminate(world)

    def events(self) -> List[TrafficEvent]:
        """Every event, criteria in order (as the statistics manager)."""
        return [e for c in self.criteria for e in c.events]
