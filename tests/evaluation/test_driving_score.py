"""DrivingScore / compute_driving_score against hand-computed values."""
import json
import math

import pytest
from mmengine.structures import BaseDataElement
from mmseg.registry import METRICS

from skge_mm.evaluation.leaderboard import (InfractionPenalties,
                                            LeaderboardFormatError,
                                            compute_driving_score,
                                            load_results, off_lane_percent)

REAL_FILE = 'transfuser_cvpr2021_sample_result.json'
KEYS_1_0 = ('collisions_pedestrian', 'collisions_vehicle',
            'collisions_layout', 'red_light', 'stop_infraction',
            'outside_route_lanes', 'route_dev', 'route_timeout',
            'vehicle_blocked')


def off_lane(metres, percent):
    return (f'Agent went outside its route lanes for about {metres} meters '
            f'({percent}% of the completed route)')


def record(index, rc, length, ip=None, status='Completed', **counts):
    """An LB-2020 record; ``counts``: infraction key → messages or count."""
    infractions = {key: [] for key in KEYS_1_0}
    for key, value in counts.items():
        infractions[key] = (value if isinstance(value, list) else
                            [f'{key} event {i}' for i in range(value)])
    scores = dict(score_route=rc)
    if ip is not None:
        scores.update(score_penalty=ip, score_composed=rc * ip)
    return dict(index=index, route_id=f'RouteScenario_{index}', status=status,
                infractions=infractions, scores=scores,
                meta=dict(route_length=length, duration_game=1.0,
                          duration_system=1.0))


def results(records, planned=None, global_record=None):
    planned = len(records) if planned is None else planned
    return {'_checkpoint': {'global_record': global_record or {},
                            'progress': [len(records), planned],
                            'records': records},
            'entry_status': 'Finished', 'eligible': True}


def write(tmp_path, data, name='results.json'):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return path


@pytest.fixture
def three_of_four(tmp_path):
    """Routes A (red light), B (blocked), C (RC 0, vehicle) of N=4 planned."""
    return write(tmp_path, results([
        record(0, 100.0, 1000.0, 0.7, red_light=1),
        record(1, 50.0, 2000.0, 1.0, 'Failed - Agent got blocked',
               vehicle_blocked=1),
        record(2, 0.0, 500.0, 0.6, 'Failed - Agent got blocked',
               collisions_vehicle=1),
    ], planned=4))


def test_missing_route_counts_as_zero(three_of_four):
    result = compute_driving_score(three_of_four)
    assert result.num_routes == 4 and len(result.routes) == 3
    assert result.driving_score == pytest.approx((70 + 50 + 0) / 4)
    assert result.route_completion == pytest.approx(150 / 4)
    assert result.infraction_penalty == pytest.approx((0.7 + 1 + 0.6) / 4)
    assert any('1 of 4 planned routes' in note for note in result.notes)
    assert result.summary().keys() == {
        'driving_score', 'route_completion', 'infraction_penalty',
        'num_routes', 'infractions_per_km'}


@pytest.mark.parametrize('mode, red, blocked, vehicle', [
    # n / max(RC[%] * L[m] / 1000, 0.001): 1/100, 1/100, 1/0.001
    ('lb2020', 0.01, 0.01, 1000.0),
    # n / (RC/100 * L/1000), RC == 0 skipped: 1/1, 1/1, -
    ('lb1_final', 1.0, 1.0, 0.0),
    # sum n / sum km = 1/2 each (1 km + 1 km + 0 km driven)
    ('pooled', 0.5, 0.5, 0.5),
])
def test_per_km_modes(three_of_four, mode, red, blocked, vehicle):
    per_km = compute_driving_score(three_of_four, per_km=mode)
    assert per_km.km_driven == pytest.approx(2.0)
    assert per_km.infractions_per_km['red_light'] == pytest.approx(red)
    assert per_km.infractions_per_km['vehicle_blocked'] == pytest.approx(
        blocked)
    assert per_km.infractions_per_km['collisions_vehicle'] == pytest.approx(
        vehicle)
    assert per_km.infractions_per_km['collisions_pedestrian'] == 0.0
    assert tuple(per_km.infractions_per_km) == KEYS_1_0


def test_every_penalty_kind_recomputed(tmp_path):
    path = write(tmp_path, results([record(
        0, 50.0, 1000.0, ip=1.0, status='Failed - Agent timed out',
        collisions_pedestrian=1, collisions_vehicle=1, collisions_layout=1,
        red_light=2, stop_infraction=1, route_timeout=1, route_dev=1,
        vehicle_blocked=1, outside_route_lanes=[off_lane(25.0, 10.0)])]))
    stored = compute_driving_score(path)
    assert stored.routes[0].infraction_penalty == 1.0  # stored is the truth
    ip = 0.5 * 0.6 * 0.65 * 0.7**2 * 0.8 * 0.9  # no factor: dev/timeout/block
    result = compute_driving_score(path, recompute=True)
    assert result.routes[0].infraction_penalty == pytest.approx(ip)
    assert result.driving_score == pytest.approx(50.0 * ip)
    no_stop = compute_driving_score(path, recompute=True, stop_penalty=1.0)
    assert no_stop.infraction_penalty == pytest.approx(ip / 0.8)
    custom = compute_driving_score(path, recompute=True,
                                   penalties=dict(red_light=1.0))
    assert custom.infraction_penalty == pytest.approx(ip / 0.49)


def test_stop_penalty_without_recompute_is_noted(three_of_four):
    result = compute_driving_score(three_of_four, stop_penalty=1.0)
    assert result.driving_score == pytest.approx(30.0)
    assert any('no effect' in note for note in result.notes)


def test_off_lane_share_and_distance(tmp_path):
    # 500 m driven of 1000 m, 25 m of them off-lane = 5 % of the completed
    path = write(tmp_path, results([record(
        0, 50.0, 1000.0, ip=0.95, status='Failed - Agent got blocked',
        outside_route_lanes=[off_lane(25.0, 5.0)], vehicle_blocked=1)]))
    assert off_lane_percent(off_lane(38.0, 9.97)) == pytest.approx(9.97)
    result = compute_driving_score(path, recompute=True, per_km='pooled')
    assert result.infraction_penalty == pytest.approx(0.95)
    assert result.driving_score == pytest.approx(47.5)
    assert result.off_lane_km == pytest.approx(0.025)
    assert result.off_lane_percent == pytest.approx(5.0)
    assert result.infractions_per_km['outside_route_lanes'] == pytest.approx(
        2.0)  # occurrences: 1 / 0.5 km
    assert compute_driving_score(path).off_lane_km is None  # pooled only


def test_records_without_scores_need_recompute(tmp_path):
    path = write(tmp_path, results([record(0, 80.0, 1000.0, red_light=1)]))
    assert compute_driving_score(
        path, recompute=True).driving_score == pytest.approx(56.0)
    with pytest.raises(LeaderboardFormatError,
                       match=r'records\[0\]\.scores\.score_penalty.*'
                       'recompute'):
        compute_driving_score(path)


def test_layout_2x(tmp_path):
    rec = record(0, 100.0, 1000.0, ip=0.5, red_light=1)
    rec['route_id'] = 'RouteScenario_0_rep0'
    rec['num_infractions'] = 3
    rec['infractions'].update(
        scenario_timeouts=['Agent timed out a scenario'],
        yield_emergency_vehicle_infractions=['Agent failed to yield'],
        min_speed_infractions=[
            "Average agent speed is 80.0 of the surrounding traffic's one"])
    global_record = dict(
        index=-1, route_id=-1, status='Failed',
        scores_mean=dict(score_route=100.0, score_penalty=0.5,
                         score_composed=50.0),
        scores_std_dev=dict(score_route='NaN', score_penalty='NaN',
                            score_composed='NaN'),
        infractions=dict(red_light=1.0), meta={})
    path = write(tmp_path, results([rec], global_record=global_record))
    parsed = load_results(path)
    assert parsed.layout == '2.x'
    assert parsed.stored_global.driving_score == 50.0
    assert compute_driving_score(path).driving_score == pytest.approx(50.0)
    # red 0.7 * scenario timeout 0.7 * yield 0.7 * min speed 1 - 0.3 * 0.2
    result = compute_driving_score(path, recompute=True, per_km='pooled')
    assert result.infraction_penalty == pytest.approx(0.7**3 * 0.94)
    assert result.infractions_per_km['scenario_timeouts'] == pytest.approx(
        1.0)
    assert result.infractions_per_km['min_speed_infractions'] == 1.0
    assert load_results(write(tmp_path, results([record(0, 1.0, 1.0, 1.0)]),
                              'one.json')).layout == '1.0'


def _set(path, value):
    """Return a mutator that sets ``data[path...] = value``."""
    def mutate(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return mutate


RECORD0 = ('_checkpoint', 'records', 0)


@pytest.mark.parametrize('mutate, field', [
    (lambda d: d.pop('_checkpoint'), '`_checkpoint`'),
    (_set(('_checkpoint', 'records'), {}), '_checkpoint.records'),
    (_set(RECORD0 + ('scores', 'score_route'), 'x'),
     r'_checkpoint.records\[0\].scores.score_route'),
    (_set(RECORD0 + ('scores', 'score_penalty'), 1.5),
     r'_checkpoint.records\[0\].scores.score_penalty'),
    (_set(RECORD0 + ('infractions', 'red_light'), 'boom'),
     r'_checkpoint.records\[0\].infractions.red_light'),
    (_set(RECORD0 + ('infractions', 'red_light'), [3]),
     r'_checkpoint.records\[0\].infractions.red_light\[0\]'),
    (lambda d: d['_checkpoint']['records'][0]['meta'].clear(),
     r'_checkpoint.records\[0\].meta.route_length'),
    (_set(('_checkpoint', 'progress'), [1, 0]), r'_checkpoint.progress\[1\]'),
    (_set(('_checkpoint', 'progress'), [2, 1]),
     r'_checkpoint.progress\[1\].*1 planned routes but 2 records'),
    (_set(('_checkpoint', 'progress'), 7), '_checkpoint.progress'),
    (_set(('_checkpoint', 'global_record'), dict(scores={})),
     '_checkpoint.global_record.scores.score_route'),
])
def test_malformed_file_names_file_and_field(tmp_path, mutate, field):
    data = results([record(0, 80.0, 1000.0, 0.7, red_light=1),
                    record(1, 80.0, 1000.0, 0.7, red_light=1)])
    mutate(data)
    path = write(tmp_path, data)
    with pytest.raises(LeaderboardFormatError) as err:
        compute_driving_score(path)
    assert str(path) in str(err.value)
    assert err.match(field)


def test_unreadable_and_bad_inputs(tmp_path):
    path = tmp_path / 'broken.json'
    path.write_text('{"_checkpoint": ')
    with pytest.raises(LeaderboardFormatError, match='broken.json.*JSON'):
        compute_driving_score(path)
    bad_message = write(tmp_path, results([record(
        0, 50.0, 1000.0, outside_route_lanes=['went off the lanes'])]))
    with pytest.raises(LeaderboardFormatError,
                       match=r'outside_route_lanes\[0\].*percentage'):
        compute_driving_score(bad_message, recompute=True)
    with pytest.raises(ValueError, match='per_km'):
        compute_driving_score(bad_message, per_km='per_mile')
    with pytest.raises(ValueError, match='stop_penalty'):
        InfractionPenalties.build(overrides=dict(stop_infraction=1.0))
    with pytest.raises(ValueError, match='unknown penalty'):
        InfractionPenalties.build(overrides=dict(speeding=0.9))


def test_metric_from_registry(three_of_four):
    records = json.loads(three_of_four.read_text())['_checkpoint']['records']
    metric = METRICS.build(dict(type='DrivingScore', num_routes=4,
                                per_km='pooled'))
    metric.process({}, [records[2], dict(route_record=records[0])])
    metric.process({}, [BaseDataElement(route_record=records[1])])
    values = metric.evaluate(size=3)
    assert values['driving_score'] == pytest.approx(30.0)
    assert values['route_completion'] == pytest.approx(37.5)
    assert values['infraction_penalty'] == pytest.approx(0.575)
    assert values['num_routes'] == 4
    assert values['infractions_per_km/red_light'] == pytest.approx(0.5)
    recompute = METRICS.build(dict(type='DrivingScore', recompute=True))
    recompute.process({}, [dict(_checkpoint=dict(records=records))])
    # recomputed: A 100 * 0.7, B 50 * 1, C 0 * 0.6 over N = 3 records
    assert recompute.evaluate(size=3)['driving_score'] == pytest.approx(40.0)
    with pytest.raises(TypeError, match='route records'):
        recompute.process({}, [42])


def test_real_file_reproduces_stored_globals(eval_vectors_root):
    path = eval_vectors_root / REAL_FILE
    result = compute_driving_score(path)
    stored = result.stored_global
    assert result.num_routes == 60 and result.layout == '1.0'
    assert abs(result.driving_score - stored.driving_score) < 1e-6
    assert abs(result.route_completion - stored.route_completion) < 1e-6
    assert abs(result.infraction_penalty - stored.infraction_penalty) < 1e-6
    assert result.driving_score == pytest.approx(50.753648, abs=1e-6)
    for key, value in stored.infractions.items():
        assert abs(result.infractions_per_km[key] - value) < 1e-6, key


def test_real_file_other_modes(eval_vectors_root):
    path = eval_vectors_root / REAL_FILE
    pooled = compute_driving_score(path, per_km='pooled')
    assert pooled.km_driven == pytest.approx(5.649126, abs=1e-6)
    assert pooled.off_lane_km == pytest.approx(0.058707, abs=1e-6)
    assert pooled.off_lane_percent == pytest.approx(1.039223, abs=1e-6)
    expected = dict(collisions_vehicle=1.239130, collisions_layout=1.593167,
                    red_light=5.841612, route_timeout=2.832297,
                    vehicle_blocked=2.832297)
    for key, value in expected.items():
        assert pooled.infractions_per_km[key] == pytest.approx(value,
                                                               abs=1e-6)
    final = compute_driving_score(path, per_km='lb1_final')
    expected = dict(collisions_vehicle=64.956658, collisions_layout=294.020275,
                    red_light=1093.995571, outside_route_lanes=75.422228,
                    route_timeout=279.060957, vehicle_blocked=1518.515235)
    for key, value in expected.items():
        assert final.infractions_per_km[key] == pytest.approx(value, abs=1e-6)
    recomputed = compute_driving_score(path, recompute=True)
    worst = max(abs(r.infraction_penalty - r.stored_penalty)
                for r in recomputed.routes)
    assert 0 < worst < 4e-5  # off-lane share is rounded in the message
    assert not math.isclose(recomputed.driving_score, 50.753648)


def test_metric_in_an_evaluator(three_of_four):
    """As a config's ``val_evaluator``: data samples carry route records."""
    from mmengine.evaluator import Evaluator

    from skge_mm.structures import DrivingDataSample
    records = json.loads(three_of_four.read_text())['_checkpoint']['records']
    evaluator = Evaluator([dict(type='DrivingScore', num_routes=4,
                                prefix='leaderboard')])
    evaluator.process([DrivingDataSample(route_record=r) for r in records])
    values = evaluator.evaluate(len(records))
    assert values['leaderboard/driving_score'] == pytest.approx(30.0)
    assert values['leaderboard/infractions_per_km/collisions_vehicle'] == (
        pytest.approx(1000.0))


@pytest.mark.parametrize('key, message, problem', [
    ('outside_route_lanes', off_lane(10.0, -500.0),
     r'percentage -500 is outside \[0, 100\]'),
    ('outside_route_lanes', off_lane(10.0, 150.0),
     r'percentage 150 is outside \[0, 100\]'),
    ('outside_route_lanes', off_lane(-3.0, 5.0),
     r'distance -3 is outside \[0, inf\]'),
    ('outside_route_lanes', off_lane(10.0, '1e999'), 'does not fit a float'),
    ('min_speed_infractions', "Average speed is 250.0% of the surrounding "
     "traffic's one", r'percentage 250 is outside \[0, 100\]'),
    ('min_speed_infractions', 'Average speed is -4% of the traffic\'s',
     r'percentage -4 is outside \[0, 100\]'),
])
def test_recomputed_shares_must_be_percentages(tmp_path, key, message,
                                               problem):
    """An off-lane share of -500 % would give IP 6 and DS 600."""
    path = write(tmp_path, results([record(0, 100.0, 1000.0, **{key:
                                                                [message]})]))
    with pytest.raises(LeaderboardFormatError) as err:
        compute_driving_score(path, recompute=True, per_km='pooled')
    assert err.match(rf'{key}\[0\]`: .*{problem}')
    assert str(path) in str(err.value) and '\n' not in str(err.value)


def test_in_range_shares_still_score(tmp_path):
    path = write(tmp_path, results([record(
        0, 100.0, 1000.0, outside_route_lanes=[off_lane(0.0, 0.0)],
        min_speed_infractions=["Average speed is 100.0% of the traffic's"])]))
    result = compute_driving_score(path, recompute=True)
    assert result.infraction_penalty == 1.0


def test_duplicated_route_is_an_error(tmp_path):
    """Two records of one route (index) would count it twice."""
    data = results([record(0, 100.0, 1000.0, 1.0),
                    record(1, 50.0, 1000.0, 1.0),
                    record(1, 50.0, 1000.0, 1.0)])
    with pytest.raises(LeaderboardFormatError,
                       match=r'records\[2\]\.index`: route RouteScenario_1 '
                       r'\(index 1\) is recorded twice, also in '
                       r'_checkpoint\.records\[1\]'):
        compute_driving_score(write(tmp_path, data))
    # repetitions of a route (leaderboard 1.0: one route_id) are fine
    data = results([record(0, 100.0, 1000.0, 1.0),
                    record(1, 50.0, 1000.0, 1.0)])
    data['_checkpoint']['records'][1]['route_id'] = 'RouteScenario_0'
    assert compute_driving_score(data).num_routes == 2


def test_numbers_that_do_not_fit_and_deep_nesting(tmp_path):
    text = json.dumps(results([record(0, 100.0, 1000.0, 1.0)]))
    path = tmp_path / 'huge.json'
    path.write_text(text.replace('"route_length": 1000.0',
                                 '"route_length": 1' + '0' * 400))
    with pytest.raises(LeaderboardFormatError,
                       match=r'meta\.route_length`: int 1000.* does not fit '
                       'a float'):
        compute_driving_score(path)
    path.write_text(text.replace('"route_length": 1000.0',
                                 '"route_length": 1e999'))
    with pytest.raises(LeaderboardFormatError, match=r'inf is outside'):
        compute_driving_score(path)
    path.write_text(text.replace('"route_length": 1000.0',
                                 '"route_length": ' + '9' * 5000))
    with pytest.raises(LeaderboardFormatError, match='<file>`: not valid '
                       'JSON: Exceeds the limit'):
        compute_driving_score(path)
    path.write_text(text.replace('"progress": [1, 1]',
                                 f'"progress": [1, {2**60}]'))
    with pytest.raises(LeaderboardFormatError,
                       match=r'progress\[1\]`: int \d+ is above 2\*\*53'):
        compute_driving_score(path)
    for deep in ('[' * 100000 + ']' * 100000,
                 text[:-1] + ', "x": ' + '{"a": ' * 70 + '1' + '}' * 71):
        path.write_text(deep)
        with pytest.raises(LeaderboardFormatError,
                           match='nested deeper than 64 levels'):
            compute_driving_score(path)
    nested = results([record(0, 100.0, 1000.0, 1.0)])
    node = nested
    for _ in range(70):
        node['x'] = {}
        node = node['x']
    with pytest.raises(LeaderboardFormatError, match='nested deeper'):
        compute_driving_score(nested)
