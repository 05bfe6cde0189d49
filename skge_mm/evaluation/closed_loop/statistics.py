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

from ...structures.infractions import (INFRACTIONS, LAYOUT_1_0, by_event,
                                       infraction_keys)
from ...utils.atomic_write import atomic_write
from ..leaderboard.results_file import parse_results, read_results_json
from . import criteria as C

#: the ``labels`` of a results file before its infractions' own
SCORE_LABELS = ('Avg. driving score', 'Avg. route completion',
                'Avg. infraction penalty')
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

# failure messages (route status ``Failed - <message>``) besides the
# infractions' own
AGENT_CRASHED = 'Agent crashed'
AGENT_SETUP_FAILED = "Agent couldn't be set up"
SENSORS_INVALID = "Agent's sensors were invalid"
SIMULATION_CRASHED = 'Simulation crashed'


def record_keys() -> tuple:
    """The infraction keys of a record: the leaderboard-1.0 ones."""
    return infraction_keys(LAYOUT_1_0)


def results_labels() -> List[str]:
    """A results file's ``labels``: the scores', then the infractions'."""
    return list(SCORE_LABELS) + [INFRACTIONS[key].label
                                 for key in record_keys()]


def empty_record(route_id: str, index: int) -> Dict:
    """A fresh RouteRecord as the leaderboard creates it."""
    return dict(route_id=route_id, index=index, status='Started',
                infractions={key: [] for key in record_keys()},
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
            timeout = INFRACTIONS['route_timeout']
            infractions[timeout.key].append(timeout.message)
            failure = timeout.failure
        for event in events:
            kind = event.type
            infraction = by_event(kind)
            if infraction is not None:
                infractions[infraction.key].append(event.message)
                score_penalty *= infraction.factor(
                    event.data.get('percentage'))
                failure = infraction.failure or failure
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
    keys = record_keys()
    out = dict(route_id=-1, index=-1, status='Completed',
               infractions={key: [] for key in keys},
               scores=dict(score_route=0, score_penalty=0,
                           score_composed=0),
               meta={})
    scores, infractions = out['scores'], out['infractions']
    for record in records:
        for key in ('score_route', 'score_penalty', 'score_composed'):
            scores[key] += record['scores'][key]
        km = max(record['scores']['score_route'] *
                 record['meta']['route_length'] / 1000.0, 0.001)
        for key in keys:
            rate = len(record['infractions'].get(key, ())) / km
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
    """Write JSON (indent 4, sorted keys) atomically (``atomic_write``)."""
    atomic_write(path, json.dumps(data, indent=4, sort_keys=True))


class ResultsFile:
    """A leaderboard-1.0 results file, rewritten after every route.

    Args:
        path: the JSON file. total_routes: N = routes × repetitions.
        resume: keep the records of an existing file; it is read and
            validated by the scorer's reader (``leaderboard.read_results_json``
            and ``parse_results``), so a broken file raises
            ``LeaderboardFormatError`` naming the file and field. Whether
            it belongs to the run is the runner's check
            (:func:`~.run_checks.check_resumable`, with :attr:`parsed`).

    Attributes:
        parsed: the validated file (``LeaderboardResults``) when one was
            resumed, else None.
        run_settings: the file's top-level ``run_settings`` (the runner's
            settings, beside the leaderboard's fields), None if it has none.
        route_subset: the file's top-level ``route_subset`` (a run of some
            routes of the file), None if it has none.
    """

    def __init__(self, path: str, total_routes: int,
                 resume: bool = False) -> None:
        self.path, self.total = path, total_routes
        self.data = default_results()
        self.parsed = None
        if resume and osp.isfile(path):
            data = read_results_json(path)
            self.parsed = parse_results(data, path)
            for key, value in default_results().items():
                data.setdefault(key, value)
            data['_checkpoint'].setdefault('global_record', {})
            data['_checkpoint'].setdefault('progress', [0, total_routes])
            self.data = data
        else:
            self.data['_checkpoint']['progress'] = [0, total_routes]

    @property
    def run_settings(self) -> Optional[Dict]:
        """The stored ``run_settings`` (None if the file has none)."""
        return self.data.get('run_settings')

    @run_settings.setter
    def run_settings(self, value: Dict) -> None:
        self.data['run_settings'] = value

    @property
    def route_subset(self) -> Optional[Dict]:
        """The top-level ``route_subset`` of a run of some routes of its
        route file (``run_checks.route_subset_record``), None for a run of
        them all."""
        return self.data.get('route_subset')

    @route_subset.setter
    def route_subset(self, value: Dict) -> None:
        self.data['route_subset'] = value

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
        """The global record, ``values``, ``labels``, entry status (a
        file of a route subset is never ``eligible``)."""
        record = global_record(self.records, self.total)
        data = self.data
        data['_checkpoint']['global_record'] = record
        scores, inf = record['scores'], record['infractions']
        data['values'] = ['{:.3f}'.format(v) for v in (
            scores['score_composed'], scores['score_route'],
            scores['score_penalty'])] + ['{:.3f}'.format(
                inf[k] if not isinstance(inf[k], list) else 0.0)
                for k in record_keys()]
        data['labels'] = results_labels()
        progress = data['_checkpoint']['progress']
        entry_status, eligible = 'Finished', True
        if len(self.records) != self.total or progress[0] != progress[1]:
            entry_status, eligible = 'Finished with missing data', False
        elif any('Agent' in r['status'] for r in self.records):
            entry_status = 'Finished with agent errors'
        if self.route_subset is not None:  # not the route file's run
            eligible = False
        data['entry_status'], data['eligible'] = entry_status, eligible
        self._write()
        return record

    def _write(self) -> None:
        write_json_atomic(self.path, self.data)
