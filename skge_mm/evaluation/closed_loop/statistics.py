"""Route records, the global record and the results file, leaderboard 1.0.

The per-route record and the global record are computed the way the 2020
leaderboard's statistics manager computes them
(docs/evaluation.md#leaderboard-scoring): penalties multiplied in criteria
order, the status precedence (timeout first, then the criteria in order,
the last failure wins, ``Completed`` beats everything), global sums divided
by the planned route count, infractions per km as the 2020 leaderboard
(Σ n / max(RC[%]·L/1000, 0.001)). The file layout and the entry-status
rules are those of its results JSON (docs/evaluation.md#results-files);
every write is atomic (temporary file, fsync, rename).
"""
import json
import os.path as osp
from typing import Dict, List, Optional, Sequence

from skge_mm.utils.atomic_write import atomic_write
from . import criteria as C

PENALTY_COLLISION_PEDESTRIAN = 0.50
PENALTY_COLLISION_VEHICLE = 0.60
PENALTY_COLLISION_STATIC = 0.65
PENALTY_TRAFFIC_LIGHT = 0.70
PENALTY_STOP = 0.80

#: record infraction keys, in the leaderboard's order
INFRACTION_KEYS = ('collisions_pedestrian', 'collisions_vehicle',
                   'collisions_layout', 'red_light', 'stop_infraction',
                   'outside_route_lanes', 'route_dev', 'route_timeout',
                   'vehicle_blocked')
LABELS = ['Avg. driving score', 'Avg. route completion',
          'Avg. infraction penalty', 'Collisions with pedestrians',
          'Collisions with vehicles', 'Collisions with layout',
          'Red lights infractions', 'Stop sign infractions',
          'Off-road infractions', 'Route deviations', 'Route timeouts',
          'Agent blocked']
#: leaderboard icons of sensor types (the results file's ``sensors``)
SENSOR_ICONS = {
    'sensor.camera.rgb': 'carla_camera',
    'sensor.camera.semantic_segmentation': 'carla_camera',
    'sensor.camera.depth': 'carla_camera',
    'sensor.lidar.ray_cast': 'carla_lidar',
    'sensor.lidar.ray_cast_semantic': 'carla_lidar',
    'sensor.other.radar': 'carla_radar',
    'sensor.other.gnss': 'carla_gnss',
    'sensor.other.imu': 'carla_imu',
    'sensor.opendrive_map': 'carla_opendrive_map',
    'sensor.speedometer': 'carla_speedometer'}

# failure messages (route status ``Failed - <message>``)
AGENT_TIMED_OUT = 'Agent timed out'
AGENT_DEVIATED = 'Agent deviated from the route'
AGENT_BLOCKED = 'Agent got blocked'
AGENT_CRASHED = 'Agent crashed'
AGENT_SETUP_FAILED = "Agent couldn't be set up"
SENSORS_INVALID = "Agent's sensors were invalid"
SIMULATION_CRASHED = 'Simulation crashed'


def empty_record(route_id: str, index: int) -> Dict:
    """A fresh RouteRecord as the leaderboard creates it."""
    return dict(route_id=route_id, index=index, status='Started',
                infractions={key: [] for key in INFRACTION_KEYS},
                scores=dict(score_route=0, score_penalty=0,
                            score_composed=0),
                meta={})


def route_record(route_id: str, index: int,
                 events: Optional[Sequence[C.TrafficEvent]],
                 timed_out: bool, route_length: float,
                 duration_game: float, duration_system: float,
                 failure: str = '') -> Dict:
    """One route's record from its criteria events.

    Args:
        route_id: ``RouteScenario_<id>``. index: route × reps + rep.
        events: every criterion's events in criteria order; None when no
            scenario ran (agent set-up failed): RC 0, IP 1.
        timed_out: the route timeout fired.
        route_length: ``meta.route_length`` (m), through the keypoints.
        failure: a failure set before the criteria (``Agent crashed``).
    """
    record = empty_record(route_id, index)
    infractions = record['infractions']
    score_penalty, score_route, target_reached = 1.0, 0.0, False
    record['meta'].update(duration_system=duration_system,
                          duration_game=duration_game,
                          route_length=route_length)
    if events is not None:
        if timed_out:
            infractions['route_timeout'].append('Route timeout.')
            failure = AGENT_TIMED_OUT
        for event in events:
            kind = event.type
            if kind == C.COLLISION_STATIC:
                score_penalty *= PENALTY_COLLISION_STATIC
                infractions['collisions_layout'].append(event.message)
            elif kind == C.COLLISION_PEDESTRIAN:
                score_penalty *= PENALTY_COLLISION_PEDESTRIAN
                infractions['collisions_pedestrian'].append(event.message)
            elif kind == C.COLLISION_VEHICLE:
                score_penalty *= PENALTY_COLLISION_VEHICLE
                infractions['collisions_vehicle'].append(event.message)
            elif kind == C.OUTSIDE_ROUTE_LANES_INFRACTION:
                score_penalty *= (1 - event.data['percentage'] / 100)
                infractions['outside_route_lanes'].append(event.message)
            elif kind == C.TRAFFIC_LIGHT_INFRACTION:
                score_penalty *= PENALTY_TRAFFIC_LIGHT
                infractions['red_light'].append(event.message)
            elif kind == C.ROUTE_DEVIATION:
                infractions['route_dev'].append(event.message)
                failure = AGENT_DEVIATED
            elif kind == C.STOP_INFRACTION:
                score_penalty *= PENALTY_STOP
                infractions['stop_infraction'].append(event.message)
            elif kind == C.VEHICLE_BLOCKED:
                infractions['vehicle_blocked'].append(event.message)
                failure = AGENT_BLOCKED
            elif kind == C.ROUTE_COMPLETED:
                score_route = 100.0
                target_reached = True
            elif kind == C.ROUTE_COMPLETION and not target_reached:
                score_route = event.data.get('route_completed', 0) \
                    if event.data else 0
    record['scores'] = dict(score_route=score_route,
                            score_penalty=score_penalty,
                            score_composed=max(score_route * score_penalty,
                                               0.0))
    if target_reached:
        record['status'] = 'Completed'
    else:
        record['status'] = 'Failed' + (' - ' + failure if failure else '')
    return record


def global_record(records: Sequence[Dict], total_routes: int) -> Dict:
    """The leaderboard-2020 global record over ``records`` (N planned)."""
    out = dict(route_id=-1, index=-1, status='Completed',
               infractions={key: [] for key in INFRACTION_KEYS},
               scores=dict(score_route=0, score_penalty=0,
                           score_composed=0),
               meta={})
    scores, infractions = out['scores'], out['infractions']
    for record in records:
        for key in ('score_route', 'score_penalty', 'score_composed'):
            scores[key] += record['scores'][key]
        km = max(record['scores']['score_route'] *
                 record['meta']['route_length'] / 1000.0, 0.001)
        for key in INFRACTION_KEYS:
            rate = len(record['infractions'][key]) / km
            if isinstance(infractions[key], list):
                infractions[key] = rate
            else:
                infractions[key] += rate
        if record['status'] != 'Completed':
            out['status'] = 'Failed'
            out['meta'].setdefault('exceptions', []).append(
                (record['route_id'], record['index'], record['status']))
    for key in scores:
        scores[key] /= float(total_routes)
    return out


def default_results() -> Dict:
    """The leaderboard's empty results message."""
    return {'_checkpoint': {'global_record': {}, 'progress': [],
                            'records': []},
            'entry_status': 'Started', 'eligible': False, 'labels': [],
            'sensors': [], 'values': []}


def write_json_atomic(path: str, data: Dict) -> None:
    """Write JSON (indent 4, sorted keys) via tmp file + fsync + rename
    (``skge_mm.utils.atomic_write``)."""
    atomic_write(path, json.dumps(data, indent=4, sort_keys=True))


class ResultsFile:
    """A leaderboard-1.0 results file, rewritten after every route.

    Args:
        path: the JSON file. total_routes: N = routes × repetitions.
        resume: keep the records of an existing file with the same N.
    """

    def __init__(self, path: str, total_routes: int,
                 resume: bool = False) -> None:
        self.path, self.total = path, total_routes
        self.data = default_results()
        if resume and osp.isfile(path):
            with open(path) as f:
                data = json.load(f)
            progress = data.get('_checkpoint', {}).get('progress', [])
            if len(progress) == 2 and progress[1] == total_routes:
                self.data = data
        self.data['_checkpoint']['progress'] = [self.done, total_routes]

    @property
    def records(self) -> List[Dict]:
        return self.data['_checkpoint']['records']

    @property
    def done(self) -> int:
        """``progress[0]``: the index of the next route to run."""
        progress = self.data['_checkpoint']['progress']
        return progress[0] if len(progress) == 2 else 0

    def done_indices(self) -> set:
        return {record['index'] for record in self.records}

    def save_sensors(self, sensor_types: Sequence[str]) -> None:
        if not self.data['sensors']:
            self.data['sensors'] = [SENSOR_ICONS.get(t, t)
                                    for t in sensor_types]
        self._write()

    def save_record(self, record: Dict, entry_status: str = 'Started'
                    ) -> None:
        """Add (or replace) a route record, keep them ordered by index,
        set progress to the next index to run and the entry status."""
        records = [r for r in self.records if r['index'] != record['index']]
        records.append(record)
        records.sort(key=lambda r: r['index'])
        self.data['_checkpoint']['records'] = records
        indices = {r['index'] for r in records}
        nxt = 0
        while nxt in indices:
            nxt += 1
        self.data['_checkpoint']['progress'] = [nxt, self.total]
        self.data['entry_status'] = entry_status
        self.data['eligible'] = False
        self._write()

    def save_global(self) -> Dict:
        """The global record, ``values``, ``labels``, entry status."""
        record = global_record(self.records, self.total)
        data = self.data
        data['_checkpoint']['global_record'] = record
        scores, inf = record['scores'], record['infractions']
        data['values'] = ['{:.3f}'.format(v) for v in (
            scores['score_composed'], scores['score_route'],
            scores['score_penalty'])] + ['{:.3f}'.format(
                inf[k] if not isinstance(inf[k], list) else 0.0)
                for k in INFRACTION_KEYS]
        data['labels'] = list(LABELS)
        progress = data['_checkpoint']['progress']
        entry_status, eligible = 'Finished', True
        if len(self.records) != self.total or progress[0] != progress[1]:
            entry_status, eligible = 'Finished with missing data', False
        elif any('Agent' in r['status'] for r in self.records):
            entry_status = 'Finished with agent errors'
        data['entry_status'], data['eligible'] = entry_status, eligible
        self._write()
        return record

    def _write(self) -> None:
        write_json_atomic(self.path, self.data)
