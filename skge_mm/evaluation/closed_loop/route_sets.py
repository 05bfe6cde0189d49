"""Generates the tracked route sets ``configs/routes/synth_*.xml``.

``python tools/make_route_sets.py configs/routes`` rewrites them (the
same files for the same code: everything is drawn from fixed seeds).
Each route is a random lane walk on its town (turns, straights, any
junction control), with keypoints at the start, 3 m after every junction
and at the end, and scenarios placed on it without overlapping
(docs/closed_loop_routes.md).
"""
from typing import List, Optional, Sequence

import numpy as np

from ...datasets.synthetic.scenarios import ScenarioSpec
from .routes import RouteFileError, RouteSpec, check_route, town

#: name → (routes, length range m, map seeds, vehicles, walkers,
#: scenarios per route)
ROUTE_SETS = {
    'synth_short': (12, (120.0, 280.0), (101, 102, 103, 104), 20, 24,
                    (1, 2)),
    'synth_long': (10, (550.0, 1300.0), (201, 202, 203, 204, 205), 32, 40,
                   (3, 5)),
}
SCENARIO_ORDER = ('PedestrianCrossing', 'LeadingVehicleBrake',
                  'RedLightRunner', 'ObstacleInLane')


def _walk(lanes, rng, length: float):
    """Segments, start / end position on them, and the dense route."""
    start_along = float(rng.uniform(3.0, 20.0))
    segs = [lanes.segments[int(rng.integers(len(lanes.segments)))]]
    while True:
        route = lanes.dense_route(segs, start_along, lanes.lane_length)
        if route.length >= length:
            break
        u, v = segs[-1]
        choices = [w for w in lanes.map.neighbours(v) if w != u]
        segs.append((v, choices[int(rng.integers(len(choices)))]))
    over = route.length - length
    end_along = float(np.clip(lanes.lane_length - over, 6.0,
                              lanes.lane_length - 3.0))
    if len(segs) == 1:
        end_along = max(end_along, start_along + 6.0)
    return segs, start_along, end_along, lanes.dense_route(
        segs, start_along, end_along)


def _arc(route, point) -> float:
    k = int(np.argmin(np.hypot(*(route.points - point).T)))
    return float(route.s[k])


def _candidates(kind: str, lanes, segs, route, start_along) -> List[float]:
    """Arc lengths on the route where a scenario of ``kind`` fits."""
    m = lanes.map
    out = []
    for k, (u, v) in enumerate(segs):
        lo = start_along if k == 0 else 0.0
        if kind == 'RedLightRunner':
            if k == len(segs) - 1 or m.control[v] != 'light' or \
                    len(m.neighbours(v)) < 4:
                continue
            out.append(_arc(route, lanes.lane_point(u, v,
                                                    lanes.lane_length)))
        else:
            for along in (18.0, 30.0):
                if along > lo + 2.0:
                    out.append(_arc(route, lanes.lane_point(u, v, along)))
    need_before = dict(PedestrianCrossing=25.0, LeadingVehicleBrake=35.0,
                       RedLightRunner=30.0, ObstacleInLane=30.0)[kind]
    need_after = dict(PedestrianCrossing=20.0, LeadingVehicleBrake=40.0,
                      RedLightRunner=20.0, ObstacleInLane=25.0)[kind]
    return [s for s in out
            if need_before <= s <= route.length - need_after]


def make_route(name: str, index: int, map_seed: int, length: float,
               vehicles: int, walkers: int, kinds: Sequence[str],
               rng: np.random.Generator) -> Optional[RouteSpec]:
    """One route with scenarios of ``kinds`` (None if they do not fit)."""
    _, lanes = town(map_seed)
    segs, start_along, end_along, route = _walk(lanes, rng, length)
    keys = [lanes.lane_point(*segs[0], start_along)]
    keys += [lanes.lane_point(*seg, 3.0) for seg in segs[1:]]
    keys.append(lanes.lane_point(*segs[-1], end_along))
    if len(segs) == 1:
        keys = [keys[0], keys[-1]]
    scenarios: List[ScenarioSpec] = []
    taken: List[float] = []
    for kind in kinds:
        options = [s for s in _candidates(kind, lanes, segs, route,
                                          start_along)
                   if all(abs(s - t) > 45.0 for t in taken)]
        if not options:
            return None
        s = options[int(rng.integers(len(options)))]
        taken.append(s)
        scenarios.append(ScenarioSpec(kind, round(s, 1)))
    scenarios.sort(key=lambda sc: sc.s)
    pts = np.array([[p[0], p[1], 0.0] for p in keys])
    return RouteSpec(str(index), f'Synth{map_seed:03d}', map_seed, pts,
                     vehicles, walkers, scenarios)


def make_route_set(name: str, seed: int = 0) -> List[RouteSpec]:
    """The routes of a named set (:data:`ROUTE_SETS`)."""
    count, (lo, hi), seeds, vehicles, walkers, (n_lo, n_hi) = \
        ROUTE_SETS[name]
    rng = np.random.default_rng([seed, len(name), count])
    specs: List[RouteSpec] = []
    turn = 0
    while len(specs) < count:
        map_seed = seeds[len(specs) % len(seeds)]
        n = int(rng.integers(n_lo, n_hi + 1))
        kinds = [SCENARIO_ORDER[(turn + k) % 4] for k in range(n)]
        spec = make_route(name, len(specs), map_seed,
                          float(rng.uniform(lo, hi)), vehicles, walkers,
                          kinds, rng)
        if spec is None:
            continue
        try:
            check_route(spec, name)
        except RouteFileError:
            continue
        turn += n
        specs.append(spec)
    return specs
