"""The infraction table is the one place an infraction is declared: a toy
criterion registered there, or a changed declaration, reaches the
closed-loop criteria and statistics, the results file, the leaderboard
scorer, the runner's and the scorer's tables and the recordings."""
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from skge_mm.evaluation.closed_loop import runner as R
from skge_mm.evaluation.closed_loop import statistics as S
from skge_mm.evaluation.closed_loop.criteria import (ROUTE_COMPLETION,
                                                     CollisionTest,
                                                     TrafficEvent,
                                                     infraction_event)
from skge_mm.evaluation.closed_loop.recording import RouteRecorder
from skge_mm.evaluation.leaderboard import compute_driving_score, full_report
from skge_mm.structures.infractions import (INFRACTIONS, Infraction,
                                            infraction_keys,
                                            register_infraction)

ROOT = Path(__file__).resolve().parents[2]
TOY = Infraction('toy_infractions', 'TOY_INFRACTION', 0.9,
                 'Agent was toyed with at {at}', 'Toy infractions', 'toy',
                 'toy note', failure='Agent was toyed with')


def _run_file(tmp_path, events, name='results_seed0.json'):
    """A results file of one route (RC 50 %, 1 km) written by the
    closed-loop statistics from ``events``."""
    completion = TrafficEvent(ROUTE_COMPLETION,
                              data={'route_completed': 50.0})
    record = S.route_record('RouteScenario_0', 0, [completion] + events,
                            False, 1000.0, 10.0, 1.0)
    path = str(tmp_path / name)
    results = S.ResultsFile(path, 1)
    results.save_record(record)
    results.save_global()
    with open(path) as f:
        return path, json.load(f)


def test_a_registered_criterion_reaches_every_consumer(tmp_path):
    with register_infraction(TOY):
        assert infraction_keys('1.0')[-1] == 'toy_infractions'
        event = infraction_event('toy_infractions', {'x': 1.0}, (1.0, 2.0),
                                 at='(x=1.0, y=2.0, z=0.0)')
        assert event.type == 'TOY_INFRACTION'
        assert event.message == 'Agent was toyed with at (x=1.0, y=2.0, z=0.0)'
        path, data = _run_file(tmp_path, [event])
        # (b) the closed-loop results file: key, penalty, failure, label
        record = data['_checkpoint']['records'][0]
        assert record['infractions']['toy_infractions'] == [event.message]
        assert record['scores']['score_penalty'] == 0.9
        assert record['status'] == 'Failed - Agent was toyed with'
        assert data['labels'][-1] == 'Toy infractions'
        assert len(data['values']) == len(data['labels'])
        assert 'toy_infractions' in \
            data['_checkpoint']['global_record']['infractions']
        # (a) the leaderboard scorer recomputes it with its penalty
        result = compute_driving_score(path, recompute=True)
        assert result.routes[0].infraction_penalty == pytest.approx(0.9)
        assert list(result.infractions_per_km)[-1] == 'toy_infractions'
        twice = compute_driving_score(dict(_checkpoint=dict(records=[dict(
            scores=dict(score_route=100.0), meta=dict(route_length=10.0),
            infractions=dict(toy_infractions=['a', 'b']))])), recompute=True)
        assert twice.infraction_penalty == pytest.approx(0.81)
        # (c) its short name in the scorer's and the runner's tables and
        # its note in the recordings
        assert 'toy 1' in full_report(result)
        summary = R.summarise({0: path}, 1, 1)
        assert 'toy_infractions' in summary['per_km']
        assert '| toy/km |' in R.summary_table(summary)
        recorder = RouteRecorder(str(tmp_path / 'rec'))
        recorder._new_events(SimpleNamespace(events=lambda: [event]), 3.0)
        assert recorder.notes == [(3.0, 'toy note')]
    # undone: the key scores no factor and has no column of its own
    assert 'toy_infractions' not in INFRACTIONS
    assert twice.routes[0].infraction_penalty != compute_driving_score(
        dict(_checkpoint=dict(records=[dict(
            scores=dict(score_route=100.0), meta=dict(route_length=10.0),
            infractions=dict(toy_infractions=['a', 'b']))])),
        recompute=True).infraction_penalty


def test_a_changed_declaration_changes_every_consumer(tmp_path):
    """Each fact of an existing criterion comes from its declaration: the
    detector's event type and message, the statistics' and the scorer's
    penalty, the labels, the short names and the notes."""
    changed = replace(INFRACTIONS['collisions_vehicle'], event='TOY_HIT',
                      penalty=0.25, message='hit {type} #{id} {at}',
                      label='Toy hits', short='hit', note='toy hit')
    with register_infraction(changed, replace=True):
        test = CollisionTest()
        world = SimpleNamespace(ego=SimpleNamespace(xy=np.array([1.0, 2.0])))
        test.on_collision(world, SimpleNamespace(actor_id=7,
                                                 type_id='vehicle.toy'), 0.0)
        (event, ) = test.events
        assert event.type == 'TOY_HIT'
        assert event.message == 'hit vehicle.toy #7 (x=1.0, y=2.0, z=0.0)'
        path, data = _run_file(tmp_path, [event])
        record = data['_checkpoint']['records'][0]
        assert record['infractions']['collisions_vehicle'] == [event.message]
        assert record['scores']['score_penalty'] == 0.25
        assert data['labels'][4] == 'Toy hits'
        result = compute_driving_score(path, recompute=True)
        assert result.routes[0].infraction_penalty == pytest.approx(0.25)
        assert 'hit 1' in full_report(result)
        assert '| hit/km |' in R.summary_table(R.summarise({0: path}, 1, 1))
        recorder = RouteRecorder(str(tmp_path / 'rec'))
        recorder._new_events(SimpleNamespace(events=lambda: [event]), 0.0)
        assert recorder.notes == [(0.0, 'toy hit')]
    assert INFRACTIONS['collisions_vehicle'].penalty == 0.6


def test_declarations_are_checked():
    with pytest.raises(ValueError, match='already declared'):
        with register_infraction(replace(TOY, key='red_light')):
            pass
    with pytest.raises(ValueError, match='already belongs'):
        with register_infraction(replace(TOY, event='STOP_INFRACTION')):
            pass
    with pytest.raises(ValueError, match='penalty'):
        replace(TOY, penalty=1.5)
    assert 'toy_infractions' not in INFRACTIONS


def test_the_table_and_the_scorer_import_without_torch():
    """The table (and the leaderboard scorer reading it) load no torch,
    numpy or mmengine of their own (the package roots stubbed, as they
    import the models)."""
    code = f'''
import sys, types
for name in ('skge_mm', 'skge_mm.evaluation'):
    pkg = types.ModuleType(name)
    pkg.__path__ = [{str(ROOT)!r} + '/' + name.replace('.', '/')]
    sys.modules[name] = pkg
import skge_mm.structures.infractions
heavy = [m for m in ('torch', 'numpy', 'mmengine') if m in sys.modules]
assert not heavy, heavy
import skge_mm.evaluation.leaderboard
heavy = [m for m in ('torch', 'mmengine', 'mmseg') if m in sys.modules]
assert not heavy, heavy
'''
    subprocess.run([sys.executable, '-c', code], check=True)
