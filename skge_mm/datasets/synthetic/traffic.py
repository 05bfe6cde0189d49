"""Moving things of the synthetic town: light phases, vehicles, walkers."""
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from .contacts import footprints_overlap
from .geometry import BoxSet, Polyline
from .road_map import Approach, RoadMap

#: CARLA TrafficLightState values
RED, YELLOW, GREEN = 0, 1, 2
VEHICLE, PEDESTRIAN = 10, 4
LIGHT_RGB = {RED: (255, 30, 30), YELLOW: (255, 200, 0), GREEN: (40, 230, 60)}
_CYCLE, _GREEN, _YELLOW = 24.0, 9.0, 2.0  # s: per axis green 9, yellow 2
#: CARLA-style actor ids / type of the traffic (collision messages)
VEHICLE_ID_BASE, WALKER_ID_BASE = 100, 400
VEHICLE_TYPE = 'vehicle.synth.sedan'
#: a vehicle that waited this long (s) for the ego alone leaves the world
#: (closed-loop physics: breaks ego / traffic deadlocks at junctions)
EGO_DEADLOCK_S = 4.0
#: closed-loop physics: a vehicle keeps its box, grown by this much (m)
#: on every side, out of the ego's box over its stopping distance plus
#: :data:`EGO_CLEARANCE` along its own path
EGO_MARGIN, EGO_CLEARANCE = 0.3, 1.0


def light_state(approach: Approach, t: float, offset: float) -> int:
    """Phase of a signalised approach at time ``t`` (s).

    East-west and north-south traffic alternate: each gets green then
    yellow in its half of a 24 s cycle, and red otherwise (1 s all-red).
    """
    phase = (t + offset) % _CYCLE
    if approach.direction[1] != 0:  # north-south runs in the second half
        phase = (phase - _CYCLE / 2) % _CYCLE
    if phase < _GREEN:
        return GREEN
    if phase < _GREEN + _YELLOW:
        return YELLOW
    return RED


@dataclass
class Mover:
    """A vehicle or walker moving along a polyline at arc length ``s``.

    Attributes:
        path: where it goes. s: arc length (m). speed: m/s. cruise: target
        speed (m/s). half: box half extents. colour: RGB. tag: 10 or 4.
        bounce: walkers turn round at the ends (else they stop there);
        wait: seconds to stand. actor_id, type_id: CARLA-style identity
        (collision messages). hold: stands still until released (scenario
        actors). forced_speed: a scenario's speed cap (m/s) or None.
        max_decel: braking limit (m/s²). ignore_lights: runs red lights.
        despawn: removed when it reaches the end of its path. ego_wait:
        seconds it has waited for the ego alone. yielded_at: traffic time
        (s) a walker last stepped back from the ego.
    """
    path: Polyline
    s: float
    speed: float
    cruise: float
    half: tuple
    colour: tuple
    tag: int
    bounce: bool = False
    direction: int = 1
    wait: float = 0.0
    actor_id: int = 0
    type_id: str = ''
    hold: bool = False
    forced_speed: Optional[float] = None
    max_decel: float = 6.0
    ignore_lights: bool = False
    despawn: bool = False
    ego_wait: float = 0.0
    yielded_at: float = -np.inf

    def pose(self):
        pos, heading = self.path.at(self.s)
        if self.direction < 0:
            heading += np.pi
        return pos, heading


class Traffic:
    """Traffic lights, other vehicles and pedestrians.

    Args:
        road_map: the town. rng: random generator. num_vehicles,
        num_walkers: how many of each. crossing: where walkers cross a
        road, metres past the stop line (negative: between the stop line
        and the junction).
    """

    def __init__(self, road_map: RoadMap, rng: np.random.Generator,
                 num_vehicles: int = 12, num_walkers: int = 16,
                 crossing: float = 2.0) -> None:
        self.map = road_map
        self.crossing = crossing
        self.offsets = {node: float(rng.uniform(0, _CYCLE))
                        for node in road_map.nodes()}
        self.time = 0.0
        self.ego_slots = 0
        self.ego_box: Optional[tuple] = None
        self.vehicles: List[Mover] = []
        for _ in range(num_vehicles):
            path = road_map.random_route(rng, 600.0)
            colour = tuple(int(c) for c in rng.integers(20, 235, 3))
            self.vehicles.append(Mover(path, 0.0, 0.0, rng.uniform(5.0, 7.5),
                                       (2.3, 0.95, 0.75), colour, VEHICLE))
        self.walkers: List[Mover] = [self._walker(rng)
                                     for _ in range(num_walkers)]
        for i, car in enumerate(self.vehicles):
            car.actor_id, car.type_id = VEHICLE_ID_BASE + i, VEHICLE_TYPE
        for i, walker in enumerate(self.walkers):
            walker.actor_id = WALKER_ID_BASE + i
            walker.type_id = f'walker.pedestrian.{i % 14 + 1:04d}'
        #: fixed points traffic keeps clear of (static obstacles), [K, 2]
        self.static_points = np.zeros((0, 2))

    def _walker(self, rng: np.random.Generator) -> Mover:
        m = self.map
        node = m.nodes()[rng.integers(len(m.nodes()))]
        nbr = m.neighbours(node)[rng.integers(len(m.neighbours(node)))]
        a, b = m.node_xy(node), m.node_xy(nbr)
        d = (b - a) / np.linalg.norm(b - a)
        side = np.array([-d[1], d[0]])
        walk = m.lane_width + m.sidewalk / 2
        if rng.random() < 0.35:  # crosses the road near the junction
            p = a + d * (m.junction_half + self.crossing)
            pts = [p - side * walk, p + side * walk]
        else:  # walks along the sidewalk
            sign = 1 if rng.random() < 0.5 else -1
            pts = [a + d * 8 + sign * side * walk,
                   b - d * 8 + sign * side * walk]
        path = Polyline(np.array(pts)).resample(0.5)
        colour = tuple(int(c) for c in rng.integers(30, 220, 3))
        return Mover(path, rng.uniform(0, path.length), 0.0,
                     rng.uniform(0.9, 1.5), (0.25, 0.3, 0.9), colour,
                     PEDESTRIAN, bounce=True, wait=float(rng.uniform(0, 6)))

    # -- queries -------------------------------------------------------
    def state(self, approach: Approach) -> Optional[int]:
        """Light state of an approach now, None if it has no light."""
        if approach.control != 'light':
            return None
        return light_state(approach, self.time, self.offsets[approach.node])

    def actors(self):
        """(position [2], heading, half, tag) of every vehicle / walker."""
        return [(*m.pose(), m.half, m.tag) for m in self.vehicles +
                self.walkers]

    def boxes(self) -> BoxSet:
        rows = []
        for m in self.vehicles + self.walkers:
            pos, heading = m.pose()
            rows.append((pos[0], pos[1], m.half[2], heading, *m.half, m.tag,
                         *m.colour))
        return BoxSet.from_rows(rows)

    # -- motion --------------------------------------------------------
    def step(self, dt: float, ego_xy: np.ndarray,
             ego_points: Optional[np.ndarray] = None,
             ego_box: Optional[tuple] = None) -> None:
        """Advance lights, vehicles and walkers by ``dt`` seconds.

        Vehicles stop for whatever is ahead in their lane: other movers,
        the ego (``ego_xy`` and any extra ``ego_points`` [K, 2] of its
        body) and the static obstacles in :attr:`static_points`. With
        ``ego_box`` = (xy, yaw, half) (closed-loop physics) vehicles also
        stop before their path meets the ego's box, leave at the end of
        their path, and walkers wait rather than step into the ego.
        """
        self.time += dt
        self.dt = dt
        self.ego_box = ego_box
        extra = [ego_xy] if ego_points is None else [ego_xy, *ego_points]
        self.ego_slots = 0 if ego_points is None else len(extra)
        others = np.concatenate([np.array(
            [m.pose()[0] for m in self.vehicles + self.walkers] + extra),
            self.static_points])
        for idx, car in enumerate(self.vehicles):
            if car.hold:
                car.speed = 0.0
                continue
            target = car.cruise if self._car_may_go(car, idx, others) else 0.0
            if car.forced_speed is not None:
                target = min(target, car.forced_speed)
            accel = np.clip(target - car.speed, -car.max_decel * dt, 2.5 * dt)
            car.speed = max(car.speed + accel, 0.0)
            car.s = min(car.s + car.speed * dt, car.path.length)
        # with the closed-loop physics every vehicle leaves at the end of
        # its path (else it would stand there, maybe in a junction)
        leaves = ego_box is not None
        self.vehicles = [car for car in self.vehicles
                         if not ((car.despawn or leaves) and
                                 car.s >= car.path.length)
                         and car.ego_wait < EGO_DEADLOCK_S]
        for walker in self.walkers:
            if walker.hold:
                continue
            if walker.wait > 0:
                walker.wait -= dt
                continue
            if ego_box is not None and \
                    self._walks_into(walker, dt, ego_box):
                walker.direction *= -1  # steps back from the ego
                walker.yielded_at = self.time
                continue
            walker.s += walker.direction * walker.cruise * dt
            if walker.s <= 0 or walker.s >= walker.path.length:
                walker.s = float(np.clip(walker.s, 0, walker.path.length))
                if walker.bounce:
                    walker.direction *= -1
                    walker.wait = 4.0
                else:
                    walker.hold = True

    def in_junction(self, pos: np.ndarray) -> bool:
        m = self.map
        near = np.round(pos / m.spacing) * m.spacing
        return bool(np.all(np.abs(pos - near) <= m.junction_half))

    @staticmethod
    def _walks_into(walker: Mover, dt: float, ego_box) -> bool:
        """Whether the walker's next step ends inside the ego (+0.3 m)."""
        xy, yaw, half = ego_box
        walker_s = walker.s
        walker.s += walker.direction * walker.cruise * dt
        pos = walker.pose()[0]
        walker.s = walker_s
        rel = pos - xy
        c, s = np.cos(yaw), np.sin(yaw)
        return (abs(rel[0] * c + rel[1] * s) < half[0] + 0.55 and
                abs(-rel[0] * s + rel[1] * c) < half[1] + 0.55)

    def _path_hits_ego(self, car: Mover) -> bool:
        """Whether the car's box (grown by :data:`EGO_MARGIN`), moved along
        its own path over its stopping distance plus
        :data:`EGO_CLEARANCE` (0.5 m steps), overlaps the ego's box: the
        vehicle then stops, wherever it is (lane, junction, turning)."""
        xy, yaw, half = self.ego_box
        pos = car.pose()[0]
        if np.hypot(*(pos - xy)) > 25.0:
            return False
        stop = car.speed ** 2 / (2 * car.max_decel) + car.speed * self.dt
        ahead = np.arange(0.0, stop + EGO_CLEARANCE + 0.5, 0.5)
        s = np.clip(car.s + ahead, 0.0, car.path.length)
        pts, heads = zip(*(car.path.at(float(v)) for v in s))
        halves = np.tile(np.asarray(car.half[:2]) + EGO_MARGIN,
                         (len(s), 1))
        return bool(footprints_overlap(xy, yaw, half, np.array(pts),
                                       np.array(heads), halves).any())

    def _car_may_go(self, car: Mover, idx: int, others) -> bool:
        pos, heading = car.pose()
        fwd = np.array([np.cos(heading), np.sin(heading)])
        right = np.array([-fwd[1], fwd[0]])
        rel = others - pos
        ahead, lateral = rel @ fwd, np.abs(rel @ right)
        blocked = (ahead > 0.5) & (ahead < 9.0) & (lateral < 2.0)
        blocked[idx] = False  # itself
        if self.ego_slots:
            n = len(blocked) - len(self.static_points)
            if self.in_junction(pos):  # the path test below decides
                blocked[n - self.ego_slots:n] = False
            if self.ego_box is not None and self._path_hits_ego(car):
                blocked[n - self.ego_slots] = True
            ego_only = blocked[n - self.ego_slots:n].any() and not \
                np.delete(blocked, np.s_[n - self.ego_slots:n]).any()
            car.ego_wait = car.ego_wait + self.dt if ego_only else 0.0
        if blocked.any():
            return False
        approach = None if car.ignore_lights else self.map.approach_ahead(
            pos, heading)
        if approach is not None:
            state = self.state(approach)
            dist = (approach.stop_point - pos) @ fwd
            if state is not None and state != GREEN and 0.0 < dist < 8.0:
                return False
        return True
