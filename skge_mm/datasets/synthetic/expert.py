"""The TF-2021 / x13 autopilot, driving the synthetic world.

Same controller as TransFuser-2021's ``auto_pilot``
(docs/data.md#built-in-world): route planners
(``skge_mm.datasets.route_planner.RoutePlanner``) on the GPS-style measurement
frame (near node 4 m / 50 m on the dense route, far node 7.5 m / 25 m on the
sparse one), lateral PID (1.25, 0.75, 0.3, n=40) on the angle to the near node
/ 90, longitudinal PID (5.0, 0.5, 1.0, n=40) on clip(target - speed, 0, 0.25),
target speed 7 (4 when turning, 0 when braking), throttle in [0, 0.75], steer
halved when braking. Brakes for vehicles and walkers ahead, red / yellow lights
and stop signs (until stopped), using the world's privileged state.
"""
from collections import deque
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..route_planner import RoutePlanner
from .contacts import footprints_overlap
from .geometry import Polyline
from .gnss import world_to_measurement
from .traffic import GREEN, PEDESTRIAN, VEHICLE


class PIDController:
    """TF-2021's PID: integral = mean of the last ``n`` errors."""

    def __init__(self, K_P: float, K_I: float, K_D: float, n: int = 40):
        self.K_P, self.K_I, self.K_D = K_P, K_I, K_D
        self.window = deque([0.0] * n, maxlen=n)

    def step(self, error: float) -> float:
        self.window.append(error)
        integral = float(np.mean(self.window))
        derivative = self.window[-1] - self.window[-2]
        return self.K_P * error + self.K_I * integral + self.K_D * derivative


def command_nodes(route: Polyline, sample_factor: float = 50.0) -> List:
    """Indices of the expert's sparse (far-node) route.

    Keeps the first point, every option change, a point once more than
    ``sample_factor`` metres were travelled since the last kept one, and
    the last point. Not the leaderboard's ``downsample_route``
    (``skge_mm.datasets.route_planner``): the distance here includes the
    segment into the point, so on a straight 1 m route this keeps every
    51st point where the leaderboard keeps every 52nd, and there is no
    lane-change rule (the synthetic towns have no lane changes). The
    recorded datasets and the expert's closed-loop scores come from this
    one.
    """
    keep, dist = [], 0.0
    for i in range(len(route.points)):
        if i > 0:
            dist += route.seg_len[i - 1]
        changed = i == 0 or route.options[i] != route.options[i - 1]
        if changed or dist > sample_factor or i == len(route.points) - 1:
            keep.append(i)
            dist = 0.0
    return keep


def angle_to(pos: np.ndarray, theta: float, target: np.ndarray) -> float:
    """Degrees from the heading (compass ``theta``) to ``target``, + right."""
    c, s = np.cos(theta), np.sin(theta)
    aim = np.array([[c, -s], [s, c]]).T @ (target - pos)
    angle = -np.degrees(np.arctan2(-aim[1], aim[0]))
    return 0.0 if np.isnan(angle) else float(angle)


class Expert:
    """Autopilot following ``route`` in ``world``.

    Args:
        world: a :class:`~.world.SyntheticWorld` (privileged hazards).
        route: dense world polyline with RoadOptions.
    """

    def __init__(self, world, route: Polyline) -> None:
        self.world = world
        dense = route.resample(1.0)  # the leaderboard's 1 m dense plan
        meas = [world_to_measurement(*p) for p in dense.points]
        self.waypoint_planner = RoutePlanner(4.0, 50.0)
        self.waypoint_planner.set_nodes(zip(meas, dense.options.tolist()))
        self.command_planner = RoutePlanner(7.5, 25.0)
        self.command_planner.set_nodes(
            (meas[i], int(dense.options[i])) for i in command_nodes(dense))
        self.turn_controller = PIDController(1.25, 0.75, 0.3, n=40)
        self.speed_controller = PIDController(5.0, 0.5, 1.0, n=40)
        self.cleared_stops: set = set()
        self._lights: List = []  # see lights_on_path
        self.route_end = dense.points[-1]

    def run_step(self, gps: np.ndarray, theta: float,
                 speed: float) -> Tuple[Dict[str, float], Dict]:
        """One control step from the measurement-frame ``gps``, compass and
        speed. Returns (control dict, the fields the recorder writes)."""
        near, command = self.waypoint_planner.run_step(gps)
        far, _ = self.command_planner.run_step(gps)
        near, bypassing = self.bypass(near)
        angle_unnorm = angle_to(gps, theta, near)
        angle = angle_unnorm / 90
        steer = round(float(np.clip(self.turn_controller.step(angle), -1, 1)),
                      3)
        angle_far = angle_to(gps, theta, far)
        should_slow = abs(angle_far) > 45.0 or abs(angle_unnorm) > 5.0 or \
            bypassing
        hazards = self.hazards(speed)
        brake = any(hazards.values())
        target_speed = 0.0 if brake else (4.0 if should_slow else 7.0)
        delta = float(np.clip(target_speed - speed, 0.0, 0.25))
        throttle = float(np.clip(self.speed_controller.step(delta), 0, 0.75))
        if brake:
            steer *= 0.5
            throttle = 0.0
        info = dict(
            target_speed=target_speed, x_command=float(far[0]),
            y_command=float(far[1]), command=int(command),
            near_node_x=float(near[0]), near_node_y=float(near[1]),
            far_node_x=float(far[0]), far_node_y=float(far[1]),
            is_vehicle_present=int(hazards['vehicle']),
            is_pedestrian_present=int(hazards['walker']),
            is_red_light_present=int(hazards['red_light']),
            is_stop_sign_present=int(hazards['stop_sign']),
            should_slow=int(should_slow), should_brake=int(brake),
            angle=angle, angle_unnorm=angle_unnorm,
            angle_far_unnorm=angle_far)
        return dict(steer=steer, throttle=throttle, brake=float(brake)), info

    def hazards(self, speed: float) -> Dict[str, bool]:
        """Which brake triggers fire (TF: vehicle, walker, light, stop)."""
        ego = self.world.ego
        fwd = np.array([np.cos(ego.yaw), np.sin(ego.yaw)])
        right = np.array([-fwd[1], fwd[0]])
        out = dict(vehicle=False, walker=False, red_light=False,
                   stop_sign=False)
        reach = max(9.0, 1.5 * speed + 6.0)
        physics = getattr(self.world, 'physics', False)
        # TF's tests along the ego's heading; with the closed-loop physics
        # not in junctions, where the heading sweeps across sidewalks while
        # turning (the route tests below cover the junction)
        rays = not (physics and self.world.traffic.in_junction(ego.xy))
        # ... and for walkers from the ego's front (one beside the ego
        # cannot be driven into: it waits, and it is not in the way)
        walker_from = ego.half[0] if physics else 0.5
        for pos, _, _, tag in self.world.traffic.actors() if rays else ():
            rel = pos - ego.xy
            ahead, lateral = rel @ fwd, abs(rel @ right)
            if tag == VEHICLE and 0.5 < ahead < reach and lateral < 2.2:
                out['vehicle'] = True
            if tag == PEDESTRIAN and walker_from < ahead < reach + 2 and \
                    lateral < 2.8:
                out['walker'] = True
        approach = self.world.map.approach_ahead(ego.xy, ego.yaw)
        if physics:
            corridor = self.route_hazards(speed, reach)
            out['vehicle'] |= corridor['vehicle'] or \
                self.crossing_vehicle(fwd, speed) or \
                self.conflicting_vehicle(speed) or \
                self.imminent_contact(fwd, speed)
            out['walker'] |= corridor['walker']
            if approach is not None and approach.control == 'light':
                dist = (approach.stop_point - ego.xy) @ fwd - ego.half[0]
                if -0.5 < dist < max(2.0, speed ** 2 / 12.0 + 1.5):
                    walker, vehicle = self.exit_blocked(dist)
                    out['walker'] |= walker
                    out['vehicle'] |= vehicle
        if physics:  # a stop sign cleared is cleared for this pass only
            ahead = None if approach is None else (approach.node,
                                                   approach.direction)
            self.cleared_stops = {k for k in self.cleared_stops
                                  if k == ahead}
        lights = self.lights_on_path(approach, fwd) if physics else [
            approach] if approach is not None else []
        for light in lights:
            dist = (light.stop_point - ego.xy) @ fwd - ego.half[0]
            state = self.world.traffic.state(light)
            # closed-loop physics: an ego standing or creeping with its
            # body still on the line waits for green there (its tail
            # crossing the line on red counts as running the light)
            lo = -tail_clear(ego) if physics and speed < 1.0 else -0.5
            if state is not None and state != GREEN and lo < dist < 8.0:
                out['red_light'] = True
        if approach is not None:
            dist = (approach.stop_point - ego.xy) @ fwd - ego.half[0]
            key = (approach.node, approach.direction)
            if approach.control == 'stop' and key not in self.cleared_stops \
                    and -0.5 < dist < 4.0:
                if speed < 0.1:
                    self.cleared_stops.add(key)
                else:
                    out['stop_sign'] = True
        return out

    def lights_on_path(self, approach, fwd: np.ndarray) -> List:
        """Signalised approaches whose stop line is ahead of the ego
        (``approach``, the one :meth:`affecting` finds) or still under its
        body: less than :func:`tail_clear` behind its front, with the ego
        heading within 30 degrees of the lane (closed-loop physics)."""
        ego = self.world.ego
        lights = [a for a in self._lights
                  if (a.stop_point - ego.xy) @ fwd - ego.half[0] >
                  -tail_clear(ego) and
                  np.dot(a.direction, fwd) > np.cos(np.radians(30.0))]
        if approach is not None and approach.control == 'light' and \
                not any(a is approach for a in lights):
            lights.append(approach)
        self._lights = lights
        return lights

    def bypass(self, near: np.ndarray) -> Tuple[np.ndarray, bool]:
        """While passing an obstacle in the ego's lane (closed-loop
        scenarios), aim 5 m ahead, 1.25 m left of the route, instead of at
        the route node ``near`` (measurement frame)."""
        world = self.world
        for s_obs, half_len in getattr(world, 'lane_obstacles', ()):
            ahead = s_obs - world.route_s
            if -(half_len + 4.0) < ahead < 13.0:
                pos, heading = world.route.at(world.route_s + 5.0)
                left = np.array([np.sin(heading), -np.cos(heading)])
                return world_to_measurement(*(pos + left * 1.25)), True
        return near, False

    def route_hazards(self, speed: float, reach: float) -> Dict[str, bool]:
        """Vehicles (now) and walkers (now and their next 1.5 s) on the
        route ahead of the ego, within 2.2 m / 2.5 m of its points."""
        world, ego = self.world, self.world.ego
        route = world.route
        lo = world.route_index
        hi = int(np.searchsorted(route.s, world.route_s + reach + 2.0))
        corridor = route.points[lo:hi + 1]
        fwd = np.array([np.cos(ego.yaw), np.sin(ego.yaw)])
        out = dict(vehicle=False, walker=False)
        if len(corridor) == 0:
            return out
        for car in world.traffic.vehicles:
            pos = car.pose()[0]
            if (pos - ego.xy) @ fwd > 0.5 and np.min(
                    np.hypot(*(corridor - pos).T)) < 2.2:
                out['vehicle'] = True
                break
        for walker in world.traffic.walkers:
            pos, heading = walker.pose()
            moving = not walker.hold and walker.wait <= 0 and \
                not _yielding(world, walker)
            step = np.array([np.cos(heading), np.sin(heading)]) * (
                walker.cruise if moving else 0.0)
            for t in (0.0, 0.5, 1.0, 1.5):
                p = pos + step * t
                if (p - ego.xy) @ fwd > ego.half[0] and np.min(
                        np.hypot(*(corridor - p).T)) < 2.5:
                    out['walker'] = True
                    break
        return out

    def crossing_vehicle(self, fwd: np.ndarray, speed: float) -> bool:
        """A moving vehicle whose next 2 s cross the ego's path ahead
        (TF-2021's walker test, applied to cross traffic)."""
        ego = self.world.ego
        a0 = ego.xy + fwd * ego.half[0]
        a1 = ego.xy + fwd * (ego.half[0] + max(10.0, 3.0 * speed))
        for car in self.world.traffic.vehicles:
            if car.speed < 0.5:
                continue
            pos, heading = car.pose()
            d = np.array([np.cos(heading), np.sin(heading)])
            if abs(d @ fwd) > 0.8:  # same or opposite direction
                continue
            b0 = pos - d * car.half[0]
            b1 = pos + d * (car.half[0] + max(2.0, 2.0 * car.speed))
            if _segments_cross(a0, a1, b0, b1):
                return True
        return False

    def exit_blocked(self, dist: float) -> Tuple[bool, bool]:
        """(walker, vehicle): whether the ego, its front ``dist`` metres
        before a signalised stop line, could have to stop before its whole
        body has passed the line (where a light turning red would count as
        run): a walker within 2.5 m of the route over the next
        2 · half length + 5 m past the line, now or in its next 3.5 s
        (walking on, or setting off when its wait is over, unless it
        stepped back from the ego lately), or a (nearly)
        standing vehicle within 2.5 m of it. The ego then waits before the
        line (closed-loop physics)."""
        world, ego = self.world, self.world.ego
        route = world.route
        s_line = world.route_s + dist + ego.half[0]
        lo = int(np.searchsorted(route.s, s_line - 1.0))
        hi = int(np.searchsorted(route.s, s_line + 2 * ego.half[0] + 5.0))
        span = route.points[lo:hi + 1]
        if len(span) == 0:
            return False, False
        walker = vehicle = False
        times = np.arange(0.0, 3.75, 0.25)
        for w in world.traffic.walkers:
            pos, heading = w.pose()
            step = np.array([np.cos(heading), np.sin(heading)]) * (
                0.0 if w.hold or _yielding(world, w) else w.cruise)
            # a standing walker sets off when its wait is over
            walked = np.clip(times - max(w.wait, 0.0), 0.0, None)
            future = pos + np.outer(walked, step)
            gaps = np.hypot(*(future[:, None] - span[None]).transpose(
                2, 0, 1))
            if gaps.min() < 2.5:
                walker = True
                break
        for car in world.traffic.vehicles:
            if car.speed < 1.0 and np.min(np.hypot(
                    *(span - car.pose()[0]).T)) < 2.5:
                vehicle = True
                break
        return walker, vehicle

    def conflicting_vehicle(self, speed: float) -> bool:
        """A vehicle whose box, moved along its own path at its speed,
        meets the ego's box (grown 0.5 m long, 0.3 m wide) moved along the
        route at max(speed, 3 m/s) within the next 2.5 s (0.25 s steps):
        turning and crossing traffic in junctions (closed-loop physics).
        Vehicles behind the ego going its way are left to keep clear."""
        world, ego = self.world, self.world.ego
        fwd = np.array([np.cos(ego.yaw), np.sin(ego.yaw)])
        times = np.arange(0.0, 2.75, 0.25)
        ego_speed = max(speed, 3.0)
        cars = []
        for car in world.traffic.vehicles:
            pos, heading = car.pose()
            if np.hypot(*(pos - ego.xy)) > 30.0:
                continue
            d = np.array([np.cos(heading), np.sin(heading)])
            if (pos - ego.xy) @ fwd < 0 and d @ fwd > 0.5:
                continue
            cars.append(car)
        if not cars:
            return False
        ego_poses = [(ego.xy, ego.yaw)] + [
            world.route.at(world.route_s + ego_speed * t) for t in times[1:]]
        half = (ego.half[0] + 0.5, ego.half[1] + 0.3)
        for car in cars:
            for t, (xy, yaw) in zip(times, ego_poses):
                pos, heading = car.path.at(car.s + car.speed * t)
                if footprints_overlap(xy, yaw, half, pos[None],
                                      np.array([heading]),
                                      np.array([car.half[:2]]))[0]:
                    return True
        return False

    def imminent_contact(self, fwd: np.ndarray, speed: float) -> bool:
        """A vehicle that the ego's box (grown 0.2 m wide), moved straight
        along its current heading ``fwd`` over its braking distance + 1 m
        (0.25 m steps), would touch (closed-loop physics). This catches
        what the route-based tests miss: the ego's own swing off the route,
        e.g. a tight right turn (sharper than the ego's turning circle)
        swinging wide into a car waiting at the opposite stop line."""
        world, ego = self.world, self.world.ego
        cars = [car for car in world.traffic.vehicles
                if np.hypot(*(car.pose()[0] - ego.xy)) < 12.0]
        if not cars:
            return False
        reach = 1.0 + speed ** 2 / 16.0 + 0.25 * speed
        steps = np.arange(0.25, reach + 0.25, 0.25)
        half = (ego.half[0], ego.half[1] + 0.2)
        poses = [car.pose() for car in cars]
        pos = np.array([p for p, _ in poses])
        heads = np.array([h for _, h in poses])
        halves = np.array([car.half[:2] for car in cars])
        return any(footprints_overlap(ego.xy + fwd * d, ego.yaw, half, pos,
                                      heads, halves).any() for d in steps)

    def affecting(self) -> Optional[object]:
        """The approach (light / stop) the ego is driving towards."""
        ego = self.world.ego
        return self.world.map.approach_ahead(ego.xy, ego.yaw)


def tail_clear(ego) -> float:
    """Metres the ego's front must be past a stop line before its tail
    is clear of it: CARLA's red-light test looks from 0.8 half lengths to
    one half length + 1 m behind the centre (5.9 m for the ego)."""
    return 2 * ego.half[0] + 1.0


#: seconds after stepping back from the ego that a walker is taken to
#: stand (it waits for the ego to pass)
YIELD_S = 5.0


def _yielding(world, walker) -> bool:
    """Whether ``walker`` stepped back from the ego in the last
    :data:`YIELD_S` seconds (then its motion is not extrapolated)."""
    return world.traffic.time - walker.yielded_at < YIELD_S


def _segments_cross(a0, a1, b0, b1) -> bool:
    """Whether segments a0-a1 and b0-b1 (world [2]) intersect."""
    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    d1, d2 = cross(b0, b1, a0), cross(b0, b1, a1)
    d3, d4 = cross(a0, a1, b0), cross(a0, a1, b1)
    return d1 * d2 < 0 and d3 * d4 < 0
