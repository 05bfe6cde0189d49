"""Hostile input to the agent, round 2 (issue 22, points 9 and 10).

The agent's settings are checked once, where they are set
(``AgentSettings``: in process, agent JSON, ``tools/serve_agent.py
--set``); a sensor value the agent cannot read, a route without points,
an implausible model output and a GPS jump are each an emergency stop
that leaves the controllers as they were (docs/reliability.md#agent-fail-safe).
The bad-tick cases reuse the fault-injection file's check: the next good
tick gives exactly what an agent that never saw the bad one gives.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_fault_injection_agent import (GOOD, check_bad_tick, good_input,
                                        make_agent, values)

from skge_mm.agents import AgentSettings, RoadOption, load_agent_settings
from skge_mm.datasets.route_planner import GPS_SCALE
from skge_mm.testing import load_tool

pytestmark = pytest.mark.fault

REPO = Path(__file__).resolve().parents[2]

# case: (setting, bad value, text of the one-line error)
BAD_SETTINGS = {
    'max_throttle_nan': ('max_throttle', math.nan, 'is not finite'),
    'max_throttle_5': ('max_throttle', 5, 'outside (0, 0.75]'),
    'max_throttle_0': ('max_throttle', 0.0, 'outside (0, 0.75]'),
    'max_throttle_text': ('max_throttle', 'nan', 'is not a number'),
    'min_act_thrt_above_max_throttle': ('min_act_thrt', 0.9,
                                        'outside [0, max_throttle'),
    'clip_delta_negative': ('clip_delta', -0.25, 'must be > 0'),
    'route_min_distance_negative': ('route_min_distance', -4.0,
                                    'must be > 0'),
    'route_max_distance_below_min': ('route_max_distance', 2.0,
                                     'must be > route_min_distance'),
    'route_max_distance_inf': ('route_max_distance', math.inf,
                               'is not finite'),
    'crop_size_0': ('crop_size', 0, 'not an integer in [1, 300]'),
    'crop_size_wider_than_camera': ('crop_size', 400,
                                    'not an integer in [1, 300]'),
    'crop_size_float': ('crop_size', 255.5, 'not an integer'),
    'lws_all_zero': ('lws', [0, 0, 0, 0], 'wp and steer weights both 0'),
    'lws_negative': ('lws', [1, -1, 1, 1], 'lws[1]: -1 must be >= 0'),
    'lws_nan': ('lws', [1, 1, math.nan, 1], 'lws[2]: nan is not finite'),
    'lws_three_values': ('lws', [1, 1, 1], 'is not 4 numbers'),
    'nan_compass_to_zero_text': ('nan_compass_to_zero', 'no',
                                 'is not true or false'),
    'device_number': ('device', 0, 'is not a non-empty string'),
    'checkpoint_number': ('checkpoint', 3, 'is not a non-empty string'),
}


@pytest.mark.parametrize('case', sorted(BAD_SETTINGS))
def test_settings_validated_where_they_are_set(case):
    name, value, what = BAD_SETTINGS[case]
    with pytest.raises(ValueError) as err:
        AgentSettings(config='model.py', **{name: value})
    message = str(err.value)
    assert message.startswith(f'agent settings: {name}')
    assert what in message and '\n' not in message


def test_settings_validated_where_they_are_set_crop_fits_the_camera():
    from skge_mm.agents.agent_settings import MAX_CROP_SIZE
    from skge_mm.agents.fail_safe import camera_sizes
    from skge_mm.agents.sensor_input import x13_sensor_rig
    assert MAX_CROP_SIZE == min(min(size) for size in camera_sizes(
        x13_sensor_rig()).values())
    assert AgentSettings(config='m.py', crop_size=MAX_CROP_SIZE).crop_size \
        == MAX_CROP_SIZE


def test_settings_validated_where_they_are_set_agent_json(tmp_path):
    """The agent JSON (leaderboard --agent-config, tools/run_carla_eval.sh)
    goes through the same check."""
    (tmp_path / 'model.py').write_text("model = dict(type='Nothing')\n")
    path = tmp_path / 'agent.json'
    path.write_text(json.dumps(dict(config='model.py', max_throttle=5)))
    with pytest.raises(ValueError, match=r'agent settings: max_throttle: 5 '
                       r'is outside \(0, 0.75\]'):
        load_agent_settings(str(path))
    path.write_text('{"config": "model.py", "lws": [0, 0, 0, 0]}')
    with pytest.raises(ValueError, match='agent settings: lws:'):
        load_agent_settings(str(path))
    path.write_text('["model.py"]')
    with pytest.raises(ValueError, match='expected a mapping'):
        load_agent_settings(str(path))


class ModelBuilt(Exception):
    """The model server got past its settings check (it must not)."""


def _serve_agent():
    module = load_tool('serve_agent')
    return module


@pytest.mark.parametrize('item, name', [
    ('max_throttle=nan', 'max_throttle'),   # text: not a number
    ('max_throttle=NaN', 'max_throttle'),   # JSON NaN: not finite
    ('max_throttle=5', 'max_throttle'),
    ('crop_size=0', 'crop_size'),
    ('lws=[0,0,0,0]', 'lws'),
], ids=['max_throttle_nan', 'max_throttle_json_NaN', 'max_throttle_5',
        'crop_size_0', 'lws_all_zero'])
def test_settings_validated_where_they_are_set_serve_agent(
        tmp_path, monkeypatch, capsys, item, name):
    """``serve_agent.py CONFIG none --set ...`` exits 2 with one line
    naming the setting, before the model is built."""
    import skge_mm.agents.served_agents as served

    def no_model(*args, **kwargs):
        raise ModelBuilt(item)
    monkeypatch.setattr(served, 'SKGEAgentFactory', no_model)
    cfg = tmp_path / 'model.py'
    cfg.write_text("model = dict(type='FaultInjectionDriver')\n")
    serve_agent = _serve_agent()
    base = [str(cfg), 'none', '--device', 'cpu', '--port', '0']
    assert serve_agent.main(base + ['--set', item]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f'error: agent settings: {name}: '), err
    # --set values are read as JSON first: a good number passes the check
    with pytest.raises(ModelBuilt):
        serve_agent.main(base + ['--set', 'max_throttle=0.5', 'crop_size=8'])


def _replace(role, value):
    def inject(agent, data):
        data[role] = (0, value)
    return inject


def _speed(value):
    def inject(agent, data):
        data['speed'] = (0, {'speed': value})
    return inject


# case: (injection, text of the reason); every one names its sensor
UNREADABLE = {
    'gps_ragged_list': (_replace('gps', [[0.0, 0.0], [0.0]]),
                        "sensor 'gps': field data: cannot be read"),
    'gps_strings': (_replace('gps', ['a', 'b', 'c']),
                    "sensor 'gps': field data: expected at least 2 "
                    'numbers, got text [3]'),
    'gps_number_strings': (_replace('gps', ['0.0', '0.0', '0.0']),
                           "sensor 'gps': field data"),
    'gps_string': (_replace('gps', 'abc'), "sensor 'gps': field data"),
    'imu_ragged_list': (_replace('imu', [[0.0], [1.0, 2.0]]),
                        "sensor 'imu': field data: cannot be read"),
    'compass_strings': (_replace('imu', ['x'] * 7), "sensor 'imu'"),
    'speed_ragged_list': (_speed([1.0, [2.0]]),
                          "sensor 'speed': field speed: cannot be read"),
    'speed_not_a_dict': (_replace('speed', 'fast'),
                         "sensor 'speed': field speed: expected a dict"),
    'rgb_ragged_list': (_replace('rgb', [[[0, 0, 0, 255]], [[0, 0, 0]]]),
                        "sensor 'rgb': field image: cannot be read"),
    'depth_ragged_list': (_replace('depth', [[1, 2], [3]]),
                          "sensor 'depth': field image: cannot be read"),
}


@pytest.mark.parametrize('case', sorted(UNREADABLE))
def test_unreadable_sensor_value_stops(tmp_path, reference, logs, case):
    inject, reason = UNREADABLE[case]
    check_bad_tick(tmp_path, reference, logs, inject, 'sensor input', reason)


def test_unreadable_sensor_value_stops_input_not_a_dict(tmp_path, logs):
    agent = make_agent(tmp_path)
    agent.run_step(good_input(), 0.05)
    for bad in (None, [1, 2, 3]):
        assert values(agent.run_step(bad, 0.1))[1:] == (0.0, 1.0)
        assert agent.last_emergency_reason.startswith('input_data: expected')
    assert values(agent.run_step(good_input(), 0.15))[2] == 0.0


def test_unreadable_sensor_value_stops_timestamp_not_a_number(tmp_path):
    agent = make_agent(tmp_path)
    control = agent.run_step(good_input(), 'soon')
    assert control.brake == 0.0  # a good tick: the time is only recorded
    assert math.isnan(agent.control_metadata['timestamp'])
    bad = good_input()
    bad['gps'] = (0, 'abc')
    assert values(agent.run_step(bad, None))[1:] == (0.0, 1.0)


def test_route_without_points_stops_every_tick(tmp_path, logs):
    agent = make_agent(tmp_path)
    agent.set_global_plan([], [])
    for tick in range(3):
        assert values(agent.run_step(good_input(), 0.05 * tick)) == \
            (0.0, 0.0, 1.0)
    assert agent.last_emergency_reason == 'route has no points'
    assert dict(agent.emergency_reasons) == {'route': 3}
    assert agent.control_metadata['emergency_stop'] is True
    lines = [m for m in logs if 'emergency stop' in m]
    assert len(lines) == 1 and lines[0].endswith('route has no points')
    fresh = make_agent(tmp_path)  # a plan set later is driven
    agent.set_global_plan(fresh._global_plan, fresh._global_plan_world_coord)
    assert values(agent.run_step(good_input(), 0.2))[1] > 0.2


@pytest.mark.parametrize('node, reason', [
    (dict(lat=math.nan, lon=0.0, z=0.0), 'route point 1: lat nan is not'),
    (dict(lat=0.0, z=0.0), "route point 1: expected a dict with 'lat'"),
    (dict(lat=95.0, lon=0.0, z=0.0), 'route point 1: lat 95 outside'),
], ids=['route_point_lat_nan', 'route_point_no_lon',
        'route_point_lat_95'])
def test_route_without_points_stops_malformed_point(tmp_path, node, reason):
    agent = make_agent(tmp_path)
    agent._global_plan[1] = (node, RoadOption.STRAIGHT)
    assert values(agent.run_step(good_input(), 0.05)) == (0.0, 0.0, 1.0)
    assert agent.last_emergency_reason.startswith(reason)
    assert agent.route_planner is None


# case: (model output changes, text of the reason)
IMPLAUSIBLE = {
    'steer_1e30': (dict(steer=1e30), 'pred_steer: 1e+30 outside [-100, 100]'),
    'steer_-1e30': (dict(steer=-1e30), 'pred_steer: -1e+30 outside'),
    'throttle_1e30': (dict(throttle=1e30), 'pred_throttle: 1e+30 outside'),
    'brake_1e30': (dict(brake=1e30), 'pred_brake: 1e+30 outside'),
    'throttle_-500': (dict(throttle=-500.0), 'pred_throttle: -500 outside'),
    'waypoints_shape_3x3': (dict(waypoints=[[0.5, -2.0, 0.0]] * 3),
                            'pred_waypoints: shape [3, 3], expected'),
}


@pytest.mark.parametrize('case', sorted(IMPLAUSIBLE))
def test_implausible_model_output_stops(tmp_path, reference, logs, case):
    change, reason = IMPLAUSIBLE[case]

    def inject(agent, data):
        agent.model.output = dict(GOOD, **change)
        return lambda: setattr(agent.model, 'output', dict(GOOD))
    check_bad_tick(tmp_path, reference, logs, inject, 'model output', reason)


def test_implausible_model_output_stops_steer_1e30_mlp_only(tmp_path):
    """Today: full steer and throttle 0.75; now a stop with the reason."""
    agent = make_agent(tmp_path)
    agent.configure(AgentSettings(**dict(vars(agent.settings),
                                         control_option='mlp_only')),
                    agent.model)
    agent.model.output = dict(GOOD, steer=1e30, throttle=0.9)
    assert values(agent.run_step(good_input(), 0.05)) == (0.0, 0.0, 1.0)
    assert 'pred_steer: 1e+30' in agent.last_emergency_reason
    agent.model.output = dict(GOOD, steer=8.0, throttle=0.9)  # clipped
    assert values(agent.run_step(good_input(), 0.10)) == (1.0, 0.75, 0.0)


def _gps(metres_north):
    def inject(agent, data):
        data['gps'] = (0, np.array([metres_north / GPS_SCALE[0], 0.0, 0.0]))
    return inject


@pytest.mark.parametrize('metres', [2200.0, 20.0],
                         ids=['gps_2.2km_off', 'gps_on_next_route_node'])
def test_gps_jump_is_a_bad_tick(tmp_path, reference, logs, metres):
    """One fix 2.2 km off, or exactly on the next route node (20 m ahead,
    which would pop node 0 and aim 80 m ahead), 0.05 s after a fix at 0:
    a stop, and the route keeps its nodes."""
    check_bad_tick(tmp_path, reference, logs, _gps(metres), 'gps',
                   f"sensor 'gps': field position: {metres:.1f} m from the "
                   'last good fix 0.05 s before, more than 8.0 m')


def test_gps_jump_is_a_bad_tick_until_the_speed_allows_it(tmp_path):
    """A lasting 20 m offset is accepted once 60 m/s × elapsed + 5 m
    reaches it (here after 0.25 s), measured from the last good fix."""
    agent = make_agent(tmp_path)
    agent.run_step(good_input(), 0.0)
    shifted = good_input()
    _gps(20.0)(None, shifted)
    brakes = [values(agent.run_step(shifted, 0.05 * tick))[2]
              for tick in range(1, 7)]
    assert brakes == [1.0] * 4 + [0.0] * 2
    assert agent.emergency_reasons['gps'] == 4
