"""Closed-loop runs in the built-in world, scored as leaderboard 1.0."""
import json
import re

import numpy as np
import pytest

from skge_mm.agents.sensor_input import (bgra_depth_to_metres, bgra_to_rgb,
                                         x13_sensor_rig)
from skge_mm.datasets.synthetic.scenarios import ScenarioSpec
from skge_mm.evaluation.closed_loop import (BrakeAgent, ExpertAgent, RouteSpec,
                                            RunSettings, ScriptedAgent,
                                            SensorRig, StraightAgent,
                                            TrafficEvent)
from skge_mm.evaluation.closed_loop import criteria as C
from skge_mm.evaluation.closed_loop import evaluate, route_record, run_route
from skge_mm.evaluation.closed_loop import runner as R
from skge_mm.evaluation.closed_loop import write_routes
from skge_mm.evaluation.closed_loop.routes import town
from skge_mm.evaluation.leaderboard import (InfractionPenalties, parse_results,
                                            route_penalty)
from skge_mm.structures.infractions import INFRACTIONS
from skge_mm.testing import load_tool

MAP_SEED = 101
XYZ = r'\(x=-?[\d.]+, y=-?[\d.]+, z=0\.0\)'


def _lanes():
    return town(MAP_SEED)[1]


def _junction(control, turn=False):
    """(u, v, w): lanes u→v→w through a junction v with ``control``,
    going straight (or turning)."""
    m = _lanes().map
    for v in m.nodes():
        if m.control[v] != control:
            continue
        for u in m.neighbours(v):
            for w in m.neighbours(v):
                d_in = np.subtract(v, u)
                d_out = np.subtract(w, v)
                straight = np.array_equal(d_in, d_out)
                if w != u and straight != turn and d_in[1] == 0:
                    return u, v, w
    raise AssertionError(f'no {control} junction in map {MAP_SEED}')


def _spec(keypoints, scenarios=(), vehicles=0, walkers=0, rid='0'):
    pts = np.array([[p[0], p[1], 0.0] for p in keypoints])
    return RouteSpec(rid, 'Synth', MAP_SEED, pts, vehicles, walkers,
                     list(scenarios))


def _on_lane(u, v, a, b):
    lanes = _lanes()
    return [lanes.lane_point(u, v, a), lanes.lane_point(u, v, b)]


def _straight_spec(**kw):
    u, v, _ = _junction('none')
    return _spec(_on_lane(u, v, 5.0, 45.0), **kw)


def _run(spec, agent, **kw):
    return run_route(spec, 0, lambda: agent, progress=False, **kw)


def _messages(record, key):
    return record['infractions'][key]


def _only(record, key):
    others = {k: v for k, v in record['infractions'].items()
              if v and k != key}
    assert not others, others
    return record['infractions'][key]


def test_expert_completes_a_tiny_route_without_infractions():
    result = _run(_straight_spec(), ExpertAgent())
    record = result.record
    assert record['status'] == 'Completed'
    assert record['scores'] == dict(score_route=100.0, score_penalty=1.0,
                                    score_composed=100.0)
    assert not any(record['infractions'].values())
    assert record['meta']['route_length'] == pytest.approx(40.0)


@pytest.mark.parametrize('kind,key,factor,type_id', [
    ('walker', 'collisions_pedestrian', 0.5, 'walker.pedestrian.0050'),
    ('vehicle', 'collisions_vehicle', 0.6, 'vehicle.synth.sedan'),
    ('obstacle', 'collisions_layout', 0.65, 'static.prop.streetbarrier')])
def test_collision_penalty_message_and_status(kind, key, factor, type_id):
    scenario = dict(
        walker=ScenarioSpec('PedestrianCrossing', 25.0,
                            dict(trigger_distance=-100.0)),
        vehicle=ScenarioSpec('LeadingVehicleBrake', 25.0,
                             dict(trigger_distance=-100.0, brake_after=5)),
        obstacle=ScenarioSpec('ObstacleInLane', 25.0))[kind]
    spec = _straight_spec(scenarios=[scenario])

    def into_the_lane(world):  # the walker stands in the ego's lane
        for walker in world.traffic.walkers:
            walker.s = walker.path.length * 0.3

    result = _run(spec, StraightAgent(),
                  setup=into_the_lane if kind == 'walker' else None)
    record = result.record
    infractions = dict(record['infractions'])
    if kind == 'walker':  # drives through: completes
        assert record['status'] == 'Completed'
    else:  # stuck against it until the timeout
        assert record['status'] == 'Failed - Agent timed out'
        assert infractions.pop('route_timeout') == ['Route timeout.']
    messages = _only(dict(infractions=infractions), key)
    assert len(messages) == 1
    assert re.fullmatch(f'Agent collided against object with type={type_id}'
                        f' and id=900 at {XYZ}', messages[0])
    assert record['scores']['score_penalty'] == factor
    assert record['scores']['score_composed'] == \
        record['scores']['score_route'] * factor


def _red(world, node, axis_x=True):
    # east-west red from t=0 to 13 s: phase (t + 11) % 24 in [11, 24)
    world.traffic.offsets[node] = 11.0 if axis_x else 23.0


def test_red_light_and_stop_sign():
    lanes = _lanes()
    for control, key, factor, pattern in (
            ('light', 'red_light', 0.7,
             rf'Agent ran a red light 10\d\d at {XYZ}'),
            ('stop', 'stop_infraction', 0.8,
             rf'Agent ran a stop with id=10\d\d at {XYZ}')):
        u, v, w = _junction(control)
        spec = _spec([lanes.lane_point(u, v, 20.0),
                      lanes.lane_point(v, w, 15.0)])
        record = _run(spec, StraightAgent(),
                      setup=lambda world: _red(world, v)).record
        messages = _only(record, key)
        assert len(messages) == 1 and re.fullmatch(pattern, messages[0])
        assert record['status'] == 'Completed'
        assert record['scores']['score_penalty'] == factor


def test_outside_route_lanes_share():
    def swerve(world, input_data, timestamp):
        """Into the oncoming lane for 4 s, then back."""
        tick = int(round(timestamp / 0.05))
        pos, heading = world.route.at(world.route_s)
        right = np.array([-np.sin(heading), np.cos(heading)])
        offset = (world.ego.xy - pos) @ right
        want = -3.5 if 20 <= tick < 100 else 0.0
        err = (world.ego.yaw - heading + np.pi) % (2 * np.pi) - np.pi
        steer = float(np.clip(0.2 * (want - offset) - 1.5 * err, -0.5, 0.5))
        return steer, 0.5, 0.0

    result = _run(_straight_spec(), ScriptedAgent(swerve))
    record = result.record
    (message, ) = _only(record, 'outside_route_lanes')
    event = [e for e in result.events
             if e.type == INFRACTIONS['outside_route_lanes'].event][0]
    pct = event.data['percentage']
    assert 0 < pct < 100
    assert message == ('Agent went outside its route lanes for about '
                       f"{round(event.data['distance'], 3)} meters "
                       f'({round(pct, 2)}% of the completed route)')
    assert record['scores']['score_penalty'] == 1 - pct / 100
    assert record['status'] == 'Completed'


def test_route_deviation_ends_the_route():
    lanes = _lanes()
    u, v, w = _junction('none', turn=True)
    spec = _spec([lanes.lane_point(u, v, 30.0),
                  lanes.lane_point(v, w, 40.0)])
    record = _run(spec, StraightAgent()).record
    assert record['status'] == 'Failed - Agent deviated from the route'
    (message, ) = record['infractions']['route_dev']
    assert re.fullmatch(f'Agent deviated from the route at {XYZ}', message)
    # a deviation carries no penalty factor of its own
    assert record['scores']['score_penalty'] == pytest.approx(
        route_penalty(parse_results(dict(_checkpoint=dict(
            records=[record]))).records[0], InfractionPenalties()), abs=1e-4)
    assert 0 < record['scores']['score_route'] < 100


@pytest.mark.slow
def test_blocked_and_timeout():
    lanes = _lanes()
    u, v, w = _junction('none')
    short = _spec(_on_lane(u, v, 5.0, 45.0))
    record = _run(short, BrakeAgent()).record  # timeout 37 s < 180 s
    assert record['status'] == 'Failed - Agent timed out'
    assert record['infractions']['route_timeout'] == ['Route timeout.']
    assert record['scores'] == dict(score_route=0.0, score_penalty=1.0,
                                    score_composed=0.0)
    assert record['meta']['duration_game'] == pytest.approx(37.05)
    segs = lanes.random_segments(np.random.default_rng(0), 260.0,
                                 start=(u, v))
    long = _spec([lanes.lane_point(u, v, 5.0)] +
                 [lanes.lane_point(*seg, 3.0) for seg in segs[1:]])
    assert R.route_timeout(R.dense_route(long)) > 180  # blocked first
    record = _run(long, BrakeAgent()).record
    assert record['status'] == 'Failed - Agent got blocked'
    (message, ) = record['infractions']['vehicle_blocked']
    assert re.fullmatch(f'Agent got blocked at {XYZ}', message)
    assert record['infractions']['route_timeout'] == []
    assert record['meta']['duration_game'] == pytest.approx(180.1)


@pytest.mark.parametrize('bad', ['raise', 'nan'])
def test_a_crashing_agent_gives_agent_crashed(bad):
    def script(world, input_data, timestamp):
        if timestamp > 3.0:
            if bad == 'raise':
                raise RuntimeError('boom')
            return float('nan'), 0.5, 0.0
        return 0.0, 0.5, 0.0

    record = _run(_straight_spec(), ScriptedAgent(script)).record
    assert record['status'] == 'Failed - Agent crashed'
    assert 0 < record['scores']['score_route'] < 100


def test_status_precedence():
    def ev(kind):
        return TrafficEvent(kind, kind.lower())
    dev = INFRACTIONS['route_dev'].event
    blocked = INFRACTIONS['vehicle_blocked'].event
    status = [route_record('R', 0, events, timed_out, 10.0, 1.0, 1.0)[
        'status'] for events, timed_out in (
            ([ev(dev), ev(blocked)], True),
            ([ev(dev)], True), ([], True),
            ([ev(C.ROUTE_COMPLETED), ev(blocked)], True))]
    assert status == ['Failed - Agent got blocked',
                      'Failed - Agent deviated from the route',
                      'Failed - Agent timed out', 'Completed']
    setup = route_record('R', 0, None, False, 10.0, 0.0, 1.0,
                         "Agent couldn't be set up")
    assert setup['status'] == "Failed - Agent couldn't be set up"
    assert setup['scores']['score_penalty'] == 1.0


def test_sensor_dict_is_the_leaderboard_one():
    from skge_mm.datasets.synthetic.world import SyntheticWorld
    u, v, _ = _junction('none')
    lanes = _lanes()
    route = lanes.route_through(_on_lane(u, v, 5.0, 45.0))
    world = SyntheticWorld(seed=0, map_seed=MAP_SEED, num_vehicles=0,
                           num_walkers=0, lidar=False, route=route,
                           physics=True)
    data = SensorRig(x13_sensor_rig()).read(world)
    assert sorted(data) == sorted(s['id'] for s in x13_sensor_rig())
    obs = world.observe(render=True)
    rgb, depth = data['rgb'][1], data['depth'][1]
    assert rgb.dtype == np.uint8 and rgb.shape == (300, 400, 4)
    assert (rgb[..., 3] == 255).all()
    np.testing.assert_array_equal(bgra_to_rgb(rgb), obs.rgb)
    np.testing.assert_allclose(bgra_depth_to_metres(depth), obs.depth,
                               atol=1000 / (256**3 - 1) + 1e-4)
    assert data['gps'][1].shape == (3, ) and data['imu'][1].shape == (7, )
    assert data['imu'][1][-1] == pytest.approx(obs.compass)
    assert data['speed'][1] == {'speed': 0.0}


def _tiny_file(tmp_path, n=3):
    u, v, _ = _junction('none')
    specs = [_spec(_on_lane(u, v, 5.0 + k, 30.0 + k), rid=str(10 + k))
             for k in range(n)]
    path = tmp_path / 'tiny.xml'
    write_routes(str(path), specs)
    return str(path), specs


def test_killed_run_resumes_at_the_next_route(tmp_path, monkeypatch):
    path, specs = _tiny_file(tmp_path)
    settings = RunSettings(path, specs, agent='brake',
                           out_dir=str(tmp_path / 'out'), progress=False)
    real, calls = R._run_task, []

    def killed_at_second(settings, seed, index, *progress):
        calls.append(index)
        if index == 1 and not settings.resume:
            raise KeyboardInterrupt  # the run is killed here
        return real(settings, seed, index, *progress)

    monkeypatch.setattr(R, '_run_task', killed_at_second)
    with pytest.raises(KeyboardInterrupt):
        evaluate(settings, log=lambda *a: None)
    results = tmp_path / 'out' / 'results_seed0.json'
    data = json.loads(results.read_text())
    assert data['_checkpoint']['progress'] == [1, 3]
    assert [r['index'] for r in data['_checkpoint']['records']] == [0]
    settings.resume = True
    evaluate(settings, log=lambda *a: None)
    assert calls == [0, 1, 1, 2]
    data = json.loads(results.read_text())
    assert data['_checkpoint']['progress'] == [3, 3]
    assert [r['route_id'] for r in data['_checkpoint']['records']] == [
        'RouteScenario_10', 'RouteScenario_11', 'RouteScenario_12']
    assert data['entry_status'] == 'Finished with agent errors'


def test_cli_results_round_trip_and_bad_routes(tmp_path, capsys):
    from pathlib import Path
    closed_loop, leaderboard = load_tool('eval_closed_loop'), \
        load_tool('eval_leaderboard')
    path, _ = _tiny_file(tmp_path, 2)
    out = tmp_path / 'out'
    assert closed_loop.main(['--routes', path, '--agent', 'expert',
                             '--repetitions', '2', '--out', str(out),
                             '--no-progress']) == 0
    results = out / 'results_seed0.json'
    data = json.loads(results.read_text())
    glob = data['_checkpoint']['global_record']
    assert data['_checkpoint']['progress'] == [4, 4]
    assert [r['index'] for r in data['_checkpoint']['records']] == [0, 1, 2,
                                                                    3]
    assert data['entry_status'] == 'Finished' and data['eligible'] is True
    assert data['sensors'] == ['carla_imu', 'carla_gnss',
                               'carla_speedometer']
    capsys.readouterr()
    assert leaderboard.main([str(results), '--json']) == 0
    scored = json.loads(capsys.readouterr().out.splitlines()[0])
    for key, name in (('driving_score', 'score_composed'),
                      ('route_completion', 'score_route'),
                      ('infraction_penalty', 'score_penalty')):
        assert abs(scored[key] - glob['scores'][name]) <= 1e-9
    for key, value in scored['infractions_per_km'].items():
        assert abs(value - glob['infractions'][key]) <= 1e-9
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['DS'] == dict(mean=100.0, std=0.0)

    bad = tmp_path / 'bad.xml'
    bad.write_text('<routes><route id="0" map_seed="101">'
                   '<waypoint x="1" y="2"/></route>')
    assert closed_loop.main(['--routes', str(bad), '--out',
                             str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f'error: {bad}: ') and '\n' not in err
    off = tmp_path / 'off.xml'
    off.write_text('<routes><route id="7" map_seed="101">'
                   '<waypoint x="30" y="30"/><waypoint x="30" y="40"/>'
                   '</route></routes>')
    assert closed_loop.main(['--routes', str(off), '--out',
                             str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f'error: {off}: route 7: keypoint') and \
        'not on a lane' in err
    config = str(Path(__file__).resolve().parents[2] / 'configs/x13/x13.py')
    for extra, message in (
            ([], '--backend onnx needs --onnx FILE'),
            (['--onnx', str(tmp_path / 'no.onnx')],
             f'error: {tmp_path / "no.onnx"}: ONNX file not found')):
        assert closed_loop.main([config, 'none', '--routes', path,
                                 '--backend', 'onnx', *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and '\n' not in err
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    assert closed_loop.main(['--routes', path, '--agent', 'expert',
                             '--out', str(blocker / 'out'),
                             '--no-progress']) == 2  # before any driving
    err = capsys.readouterr().err.strip()
    assert err == (f'error: --out {blocker / "out"}: cannot create it: '
                   f'{blocker} is not a folder')


def test_model_agent_gets_the_runs_backend_and_control_option(monkeypatch):
    from skge_mm.agents import skge_agent
    from skge_mm.apis import driver_builder
    from skge_mm.evaluation.closed_loop import agents
    from skge_mm.evaluation.closed_loop.runner import RunSettings, _factory
    seen = []
    monkeypatch.setattr(agents, '_MODELS', {})
    monkeypatch.setattr(agents, '_BACKENDS', {})
    monkeypatch.setattr(driver_builder, 'build_driver',
                        lambda *args: 'the model')

    def configure(self, settings, model=None, inference=None):
        seen.append((settings, model, inference))
        self.inference = inference or f'backend {len(seen)}'

    monkeypatch.setattr(skge_agent.SKGEAgent, 'configure', configure)
    settings = RunSettings(routes_file='r.xml', specs=[], agent='model',
                           config='configs/x13/x13.py', backend='onnx',
                           onnx_path='x13.onnx', control_option='pid_only')
    _factory(settings)()  # the agent's constructor calls setup
    (agent_settings, model, inference), = seen
    assert (agent_settings.backend, agent_settings.onnx_path,
            agent_settings.control_option, model, inference) == (
        'onnx', 'x13.onnx', 'pid_only', 'the model', None)
    # the next route's agent shares the backend set up (and checked) once
    _factory(settings)()
    assert seen[1][1:] == ('the model', 'backend 1')
    assert RunSettings(routes_file='r.xml', specs=[]).backend == 'auto'


def test_same_seed_same_record():
    spec = _straight_spec(vehicles=6, walkers=6)
    a = _run(spec, ExpertAgent()).record
    b = _run(spec, ExpertAgent()).record
    a['meta'].pop('duration_system'), b['meta'].pop('duration_system')
    assert a == b


@pytest.mark.slow
def test_record_writes_a_video_and_a_top_down_png(tmp_path):
    from skge_mm.evaluation.closed_loop.recording import RouteRecorder
    spec = _straight_spec(scenarios=[ScenarioSpec('ObstacleInLane', 25.0)])
    recorder = RouteRecorder(str(tmp_path / 'route'), every=4)
    result = _run(spec, StraightAgent(), recorder=recorder,
                  max_ticks=200)
    assert result.record['infractions']['collisions_layout']
    video, png = tmp_path / 'route.mp4', tmp_path / 'route_topdown.png'
    assert video.stat().st_size > 1000 and png.stat().st_size > 1000


def test_record_names_stay_inside_the_record_folder(tmp_path, monkeypatch):
    """A route id that climbs folders (``/../../../../escaped``) names
    its video and PNG inside OUT/record, made file-name safe."""
    import functools
    import os
    spec = _straight_spec()
    spec.route_id = '/../../../../escaped'
    out = tmp_path / 'a' / 'b' / 'out'  # 4 levels up would be tmp_path/a
    settings = RunSettings('r.xml', [spec], agent='brake', out_dir=str(out),
                           record=True, progress=False)
    monkeypatch.setattr(R, 'run_route',
                        functools.partial(R.run_route, max_ticks=4))
    R._run_task(settings, 0, 0)
    written = sorted(os.path.relpath(os.path.join(root, name), tmp_path)
                     for root, _, names in os.walk(tmp_path)
                     for name in names)
    assert written == [
        f'a/b/out/record/seed0_RouteScenario_-..-..-..-..-escaped_rep0{end}'
        for end in ('.mp4', '_topdown.png')]


def test_summary_rates_are_per_km_driven(tmp_path):
    """Per km driven, pooled over a run's routes: Σ n / Σ RC/100 · L/1000;
    a run that drove nothing has no rate (None, 'n/a' in the table)."""
    def record(index, rc, length, vehicle_hits):
        rec = route_record(f'RouteScenario_{index}', index, [], False,
                           length, 1.0, 1.0)
        rec['scores'] = dict(score_route=rc, score_penalty=1.0,
                             score_composed=rc)
        rec['infractions']['collisions_vehicle'] = ['hit'] * vehicle_hits
        return rec
    files = {}
    for seed, recs in ((0, [record(0, 50.0, 1000.0, 1),
                            record(1, 100.0, 500.0, 2)]),
                       (1, [record(0, 0.0, 1000.0, 0),
                            record(1, 0.0, 500.0, 0)])):
        path = tmp_path / f'results_seed{seed}.json'
        path.write_text(json.dumps({'_checkpoint': {'records': recs}}))
        files[seed] = str(path)
    summary = R.summarise(files, 2, 1)
    runs = summary['runs']
    assert runs[0]['km_driven'] == 1.0
    assert runs[0]['per_km']['collisions_vehicle'] == 3.0
    assert runs[1]['km_driven'] == 0.0
    assert all(v is None for v in runs[1]['per_km'].values())
    assert summary['per_km']['collisions_vehicle'] == dict(mean=3.0,
                                                           std=0.0)
    assert summary['DS'] == dict(mean=37.5, std=float(np.std(
        [75.0, 0.0], ddof=1)))
    brake = R.summarise({1: files[1]}, 2, 1)
    assert brake['per_km']['collisions_vehicle'] is None
    assert '| n/a |' in R.summary_table(brake, 'brake')


def test_vehicles_never_drive_into_a_standing_ego():
    """Closed-loop physics: cars from behind and from the side, on paths
    straight through the ego, stop short of it (no contact ever)."""
    from skge_mm.datasets.synthetic.geometry import Polyline
    from skge_mm.datasets.synthetic.traffic import VEHICLE, Mover
    from skge_mm.datasets.synthetic.world import SyntheticWorld
    world = SyntheticWorld(seed=0, map_seed=101, num_vehicles=0,
                           num_walkers=0, lidar=False, route_length=80.0,
                           physics=True)
    ego = world.ego
    fwd = np.array([np.cos(ego.yaw), np.sin(ego.yaw)])
    side = np.array([-fwd[1], fwd[0]])
    for k, d in enumerate((fwd, side, -side)):
        path = Polyline(np.array([ego.xy - 25 * d, ego.xy + 25 * d]))
        world.traffic.vehicles.append(Mover(
            path.resample(0.5), 0.0, 7.0, 7.0, (2.3, 0.95, 0.75),
            (200, 0, 0), VEHICLE, actor_id=100 + k, type_id='vehicle.x'))
    stopped = set()
    for _ in range(160):  # 8 s
        world.step((0.0, 0.0, 1.0), render=False)
        assert not world.contacts
        stopped |= {car.actor_id for car in world.traffic.vehicles
                    if car.speed == 0.0 and car.s > 5.0}
    assert stopped == {100, 101, 102}


def test_route_record_and_summary_count_emergency_stops(tmp_path):
    """The agent's fail-safe braking ticks reach the route record (meta)
    and the summary over runs."""
    class FailSafeCounting(ScriptedAgent):
        def run_step(self, input_data, timestamp):
            control = super().run_step(input_data, timestamp)
            if 1.0 < timestamp <= 1.5:  # ten ticks of garbage, say
                self.emergency_stops = getattr(self, 'emergency_stops',
                                               0) + 1
                self.emergency_reasons = {'gps': self.emergency_stops}
            return control

    agent = FailSafeCounting(lambda world, data, t: (0.0, 0.5, 0.0))
    record = _run(_straight_spec(), agent).record
    assert record['meta']['emergency_stops'] == 10
    assert record['meta']['emergency_stop_reasons'] == {'gps': 10}
    assert _run(_straight_spec(), BrakeAgent(),
                max_ticks=5).record['meta']['emergency_stops'] == 0
    path = tmp_path / 'results_seed0.json'
    path.write_text(json.dumps({'_checkpoint': {'records': [record]}}))
    summary = R.summarise({0: str(path)}, 1, 1)
    assert summary['runs'][0]['emergency_stops'] == 10
    assert summary['emergency_stops']['mean'] == 10
    assert R.summary_table(summary).rstrip().endswith('| 10.0 ± 0.0 |')


def test_an_obstacle_counts_on_every_pass_of_the_route():
    """A route that drives the same lane twice meets an ObstacleInLane
    twice: the expert must know both passes (else it hits it the second
    time)."""
    from skge_mm.datasets.synthetic.geometry import Polyline
    from skge_mm.datasets.synthetic.scenarios import _passes
    square = np.array([[0, 0], [20, 0], [20, 20], [0, 20], [0, 0],
                       [20, 0], [20, 5]], float)
    route = Polyline(square).resample(1.0)
    assert _passes(route, np.array([10.0, 0.0])) == pytest.approx(
        [10.0, 90.0])
    assert _passes(route, np.array([10.0, 10.0])) == []


def test_leading_vehicle_leaves_before_an_obstacle_in_its_lane():
    """LeadingVehicleBrake's vehicle leaves the world 8 m before an
    obstacle on its path (traffic does not steer round obstacles) and at
    most 40 m after its braking point."""
    worlds = []
    spec = _straight_spec(scenarios=[
        ScenarioSpec('LeadingVehicleBrake', 5.0, dict(brake_after=5.0)),
        ScenarioSpec('ObstacleInLane', 35.0)])
    _run(spec, BrakeAgent(), setup=worlds.append, max_ticks=2)
    lead = worlds[0].scenarios[0].car
    assert not lead.hold and lead.despawn
    assert lead.path.length == pytest.approx(35.0 - 0.5 - 8.0 - 5.0,
                                             abs=1.0)
    spec = _straight_spec(scenarios=[
        ScenarioSpec('LeadingVehicleBrake', 2.0, dict(brake_after=1.0))])
    _run(spec, BrakeAgent(), setup=worlds.append, max_ticks=2)
    length = worlds[1].route.length  # the path ends with the route
    assert worlds[1].scenarios[0].car.path.length == pytest.approx(
        min(2.0 + 1.0 + 40.0, length) - 2.0, abs=1.0)


def test_recorded_waypoints_are_drawn_where_the_sdc_has_them():
    """A waypoint 32 m ahead on a 64 m SDC grid is drawn at mid height."""
    from types import SimpleNamespace

    import torch

    from skge_mm.visualization.drive_frames import draw_waypoints
    img = np.zeros((128, 128, 3), np.uint8)
    pred = SimpleNamespace(pred_waypoints=torch.tensor([[0.0, -32.0]]))
    draw_waypoints(img, pred.pred_waypoints, 256, 64.0)
    rows, cols = np.nonzero(img[..., 0])
    assert abs(rows.mean() - 64) < 1.5 and abs(cols.mean() - 64) < 1.5


@pytest.mark.slow
def test_make_route_sets_rewrites_the_tracked_set(tmp_path, capsys):
    from pathlib import Path
    repo = Path(__file__).resolve().parents[2]
    tool = load_tool('make_route_sets')
    assert tool.main([str(tmp_path), '--sets', 'synth_short']) == 0
    assert (tmp_path / 'synth_short.xml').read_bytes() == \
        (repo / 'configs/routes/synth_short.xml').read_bytes()
    assert capsys.readouterr().out.startswith(
        f'{tmp_path / "synth_short.xml"}: 12 routes, dense length 124-269 m')
