"""The synthetic driving world: map, traffic, ego, sensors, step API."""
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .contacts import Contact, static_identity, touching
from .expert import Expert
from .geometry import BoxSet, Polyline
from .gnss import compass, world_to_gnss, world_to_measurement
from .lanes import LaneGraph
from .renderer import Renderer
from .road_map import TRAFFIC_LIGHT, TRAFFIC_SIGN, RoadMap
from .scenarios import ScenarioSpec, build_scenario
from .sensors import LidarSensor, PinholeCamera
from .traffic import LIGHT_RGB, PEDESTRIAN, Traffic
from .vehicle import EgoVehicle, VehicleControl

#: extra seg ids the TF recorder writes: light state + 23, stop sign 26
LIGHT_TAG_BASE, STOP_SIGN_TAG = 23, 26
#: the fixed ClearNoon-like weather written to every measurements file
WEATHER = dict(cloudiness=15.0, precipitation=0.0,
               precipitation_deposits=0.0, wind_intensity=0.35,
               sun_azimuth_angle=0.0, sun_altitude_angle=75.0,
               fog_density=0.0, fog_distance=0.0, wetness=0.0,
               fog_falloff=0.0)


@dataclass
class Observation:
    """What the sensors give at one tick.

    Attributes:
        rgb: uint8 [300, 400, 3] (R, G, B). depth: float32 [300, 400]
        planar depth, metres (1000 = sky). seg: uint8 [300, 400] tags
        (0..27). lidar: float32 [N, 4] in the LiDAR frame, or None.
        (None for all four when not rendered.)
        gps: (lat, lon) degrees. compass: radians (0 north, clockwise).
        speed: m/s. pose: true world (x, y, yaw) of the ego. tick: index.
    """
    rgb: Optional[np.ndarray]
    depth: Optional[np.ndarray]
    seg: Optional[np.ndarray]
    lidar: Optional[np.ndarray]
    gps: Tuple[float, float]
    compass: float
    speed: float
    pose: Tuple[float, float, float]
    tick: int

    @property
    def position(self) -> np.ndarray:
        """GPS-style measurement-frame position (x north, y east), m."""
        return world_to_measurement(self.pose[0], self.pose[1])


class SyntheticWorld:
    """A deterministic town with traffic, driven at 20 Hz.

    ``step(control)`` applies a steer / throttle / brake control to the
    ego for one 0.05 s tick and returns the new :class:`Observation`, so
    an agent can drive it closed-loop; :meth:`expert_control` gives the
    autopilot's control and the fields of a measurements file.

    Args:
        seed: seeds the route, the traffic and the control noise.
        map_seed: seeds the town layout (default: ``seed``).
        num_vehicles, num_walkers: other traffic.
        route_length: metres of route for the ego.
        lidar: also render the LiDAR.
        dt: tick length (s).
        route: the ego's dense route (world polyline with RoadOptions);
            default a random one of ``route_length`` metres.
        scenarios: :class:`~.scenarios.ScenarioSpec` on the route.
        physics: closed-loop physics (docs/evaluation.md#closed-loop): the
            ego stops against solid boxes (layout, vehicles) instead of
            passing through them, :attr:`contacts` lists what it touches
            every tick, and traffic keeps clear of the ego's whole body.
            Off by default, which keeps the recorded datasets unchanged.
    """

    def __init__(self, seed: int = 0, map_seed: Optional[int] = None,
                 num_vehicles: int = 10, num_walkers: int = 14,
                 route_length: float = 400.0, lidar: bool = True,
                 dt: float = 0.05, route: Optional[Polyline] = None,
                 scenarios: Sequence[ScenarioSpec] = (),
                 physics: bool = False) -> None:
        self.rng = np.random.default_rng(seed)
        self.map = RoadMap(np.random.default_rng(
            seed if map_seed is None else map_seed))
        self.route = route if route is not None else \
            self.map.random_route(self.rng, route_length)
        start, heading = self.route.at(0.0)
        self.ego = EgoVehicle(float(start[0]), float(start[1]), heading)
        self.traffic = Traffic(self.map, self.rng, num_vehicles, num_walkers)
        self.traffic.vehicles = [  # keep the ego's start free
            v for v in self.traffic.vehicles
            if np.linalg.norm(v.pose()[0] - start) > 15.0]
        self.renderer = Renderer(PinholeCamera(),
                                 LidarSensor() if lidar else None)
        self.dt, self.tick = dt, 0
        self.physics = physics
        self._lanes: Optional[LaneGraph] = None
        #: ego progress along :attr:`route`: dense index and metres
        self.route_index, self.route_s = 0, 0.0
        #: static scenario obstacles, their ids and type ids
        self.obstacles = BoxSet.empty()
        self.obstacle_ids: List[int] = []
        self.obstacle_types: List[str] = []
        #: (route s, half length) of obstacles in the ego's lane
        self.lane_obstacles: List[Tuple[float, float]] = []
        #: what the ego touched in the last step
        self.contacts: List[Contact] = []
        self.static_ids, self.static_types = static_identity(
            self.map.boxes, [a.box for a in self.map.approaches.values()
                             if a.box >= 0])
        self.scenarios = [build_scenario(spec, self, k)
                          for k, spec in enumerate(scenarios)]
        self.expert = Expert(self, self.route)

    @property
    def lanes(self) -> LaneGraph:
        """Lane geometry of the map (built on first use)."""
        if self._lanes is None:
            self._lanes = LaneGraph(self.map)
        return self._lanes

    def add_obstacle(self, boxes: BoxSet, actor_id: int,
                     type_id: str) -> None:
        """Place static boxes (one actor) that the traffic keeps clear of."""
        self.obstacles = self.obstacles.concat(boxes)
        self.obstacle_ids += [actor_id] * len(boxes)
        self.obstacle_types += [type_id] * len(boxes)
        self.traffic.static_points = np.concatenate(
            [self.traffic.static_points, boxes.centres[:, :2]])

    def control_id(self, approach) -> int:
        """CARLA-style actor id of an approach's light or stop sign."""
        return int(self.static_ids[approach.box])

    # -- scene ---------------------------------------------------------
    def scene(self) -> Tuple[BoxSet, np.ndarray]:
        """All boxes now, and the seg tag of each (with the recorder's
        extra ids for the light / stop sign the ego drives towards)."""
        static = self.map.boxes
        colours = static.colours.copy()
        for approach in self.map.approaches.values():
            state = self.traffic.state(approach)
            if state is not None:
                colours[approach.box] = LIGHT_RGB[state]
        boxes = BoxSet(static.centres, static.yaws, static.half, static.tags,
                       colours).concat(self.traffic.boxes())
        if len(self.obstacles):
            boxes = boxes.concat(self.obstacles)
        tags = boxes.tags.copy()
        approach = self.expert.affecting()
        if approach is not None and approach.box >= 0:
            dist = np.linalg.norm(approach.stop_point - self.ego.xy)
            state = self.traffic.state(approach)
            if tags[approach.box] == TRAFFIC_LIGHT and dist < 30.0:
                tags[approach.box] = LIGHT_TAG_BASE + state
            elif tags[approach.box] == TRAFFIC_SIGN and dist < 20.0:
                tags[approach.box] = STOP_SIGN_TAG
        return boxes, tags

    def observe(self, render: bool = True) -> Observation:
        """Sensor readings now (images only when ``render``)."""
        pose = (self.ego.x, self.ego.y, self.ego.yaw)
        rgb = depth = seg = lidar = None
        if render:
            boxes, tags = self.scene()
            rgb, depth, seg = self.renderer.render_camera(
                pose, boxes, self.map.ground_tags, tags)
            if self.renderer.lidar is not None:
                lidar = self.renderer.render_lidar(pose, boxes)
        return Observation(rgb, depth, seg, lidar,
                           world_to_gnss(self.ego.x, self.ego.y),
                           compass(self.ego.yaw), self.ego.speed, pose,
                           self.tick)

    # -- stepping ------------------------------------------------------
    def step(self, control, render: bool = True) -> Observation:
        """Apply ``control`` (VehicleControl, dict or (steer, throttle,
        brake)) for one tick, move the traffic, and observe."""
        ego = self.ego
        before = (ego.x, ego.y, ego.yaw)
        ego.step(VehicleControl.coerce(control), self.dt)
        if self.physics:
            self.contacts = self.ego_contacts()
            if any(c.blocking for c in self.contacts):  # it does not pass
                ego.x, ego.y, ego.yaw = before
                ego.speed = 0.0
            self.traffic.step(self.dt, ego.xy, self.ego_body_points(),
                              (ego.xy, ego.yaw, ego.half))
        else:
            self.traffic.step(self.dt, ego.xy)
        for scenario in self.scenarios:
            scenario.tick(self)
        self.tick += 1
        self._advance_route()
        return self.observe(render)

    # -- closed-loop queries ---------------------------------------------
    def ego_body_points(self) -> np.ndarray:
        """Front and rear of the ego, world [2, 2] (what traffic avoids)."""
        fwd = np.array([np.cos(self.ego.yaw), np.sin(self.ego.yaw)])
        return self.ego.xy + np.outer([1.0, -1.0], fwd) * (
            self.ego.half[0] - 0.4)

    def ego_contacts(self) -> List[Contact]:
        """Every box the ego footprint overlaps now (map, traffic,
        obstacles), one :class:`Contact` per actor, ordered by id."""
        ego = self.ego
        found: Dict[int, Contact] = {}
        statics = touching(ego.xy, ego.yaw, ego.half, self.map.boxes)
        for k in statics:
            key = -1 - int(k) if self.static_ids[k] == 0 else \
                int(self.static_ids[k])
            found.setdefault(key, Contact(int(self.static_ids[k]),
                                          self.static_types[k], True))
        movers = self.traffic.vehicles + self.traffic.walkers
        for k in touching(ego.xy, ego.yaw, ego.half, self.traffic.boxes()):
            m = movers[k]
            found.setdefault(m.actor_id, Contact(m.actor_id, m.type_id,
                                                 m.tag != PEDESTRIAN))
        for k in touching(ego.xy, ego.yaw, ego.half, self.obstacles):
            found.setdefault(self.obstacle_ids[k], Contact(
                self.obstacle_ids[k], self.obstacle_types[k], True))
        return [found[key] for key in sorted(found, key=lambda c: (
            found[c].actor_id, c))]

    def _advance_route(self) -> None:
        """Move :attr:`route_index` to the route point nearest the ego
        (searching a window ahead of the last one)."""
        pts = self.route.points
        lo = max(self.route_index - 5, 0)
        hi = min(self.route_index + 60, len(pts))
        d = np.hypot(*(pts[lo:hi] - self.ego.xy).T)
        self.route_index = lo + int(np.argmin(d))
        self.route_s = float(self.route.s[self.route_index])

    def expert_control(self, obs: Observation) -> Tuple[Dict, Dict]:
        """The autopilot's control for ``obs`` and the measurements record
        (every key of the real files, in their order)."""
        gps = obs.position
        control, info = self.expert.run_step(gps, obs.compass, obs.speed)
        record = dict(x=float(gps[0]), y=float(gps[1]), theta=obs.compass,
                      speed=obs.speed, target_speed=info['target_speed'],
                      x_command=info['x_command'],
                      y_command=info['y_command'], command=info['command'],
                      steer=control['steer'], throttle=control['throttle'],
                      brake=bool(control['brake']), weather=dict(WEATHER),
                      weather_id=None)
        record.update({k: info[k] for k in (
            'near_node_x', 'near_node_y', 'far_node_x', 'far_node_y',
            'is_vehicle_present', 'is_pedestrian_present',
            'is_red_light_present', 'is_stop_sign_present', 'should_slow',
            'should_brake', 'angle', 'angle_unnorm', 'angle_far_unnorm')})
        return control, record

    def noisy(self, control: Dict) -> Dict:
        """The expert's applied control: steer + 0.01 N(0, 1) as in TF."""
        return dict(control, steer=control['steer'] +
                    0.01 * float(self.rng.standard_normal()))
