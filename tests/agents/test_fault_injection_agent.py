"""Fault injection into SKGEAgent: bad sensors and model outputs brake.

Every case is one bad tick between good ones. The agent must return an
emergency stop for it (brake 1, throttle 0, steer held at the last good
tick's value), log one line with the reason, count it, and leave its
controllers alone: the next good tick gives exactly what an agent that
never saw the bad tick gives (docs/reliability.md#bad-input).
"""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from mmengine.model import BaseModel
from mmseg.registry import MODELS

from skge_mm.agents import RoadOption, SKGEAgent
from skge_mm.datasets.route_planner import GPS_SCALE

pytestmark = pytest.mark.fault

NAN, INF = math.nan, math.inf
#: the stand-in's good output: waypoints ahead and to the right
GOOD = dict(waypoints=[[0.5, -2.0], [1.0, -4.0], [1.5, -6.0]], steer=0.1,
            throttle=0.5, brake=0.0, red_light=0.0, stop_sign=0.0)


@MODELS.register_module()
class FaultInjectionDriver(BaseModel):
    """Predicts ``self.output`` (the dict ``GOOD`` unless a test sets it)."""

    def __init__(self) -> None:
        super().__init__(data_preprocessor=MODELS.build(dict(
            type='DrivingDataPreprocessor', normalize='none')))
        self.dummy = torch.nn.Parameter(torch.zeros(1))
        self.output = dict(GOOD)

    def forward(self, inputs, data_samples=None, mode='predict'):
        out = self.output
        for sample in data_samples:
            sample.set_data(dict(
                pred_waypoints=torch.tensor(out['waypoints'],
                                            dtype=torch.float32),
                **{f'pred_{k}': torch.tensor(float(out[k]))
                   for k in ('steer', 'throttle', 'brake', 'red_light',
                             'stop_sign')}))
        return data_samples


def good_input() -> dict:
    camera = np.zeros((300, 400, 4), np.uint8)
    camera[..., 3] = 255
    return dict(rgb=(0, camera), depth=(0, camera.copy()),
                gps=(0, np.array([0.0, 0.0, 0.0])),
                imu=(0, np.array([0.0, 0.0, 9.8, 0.0, 0.0, 0.0, 0.0])),
                speed=(0, {'speed': 3.0}))


def make_agent(tmp_path) -> SKGEAgent:
    cfg = tmp_path / 'agent_cfg.py'
    cfg.write_text("default_scope = 'mmseg'\n"
                   "model = dict(type='FaultInjectionDriver')\n"
                   "agent = dict(device='cpu')\n")
    agent = SKGEAgent(str(cfg))
    nodes = [((0.0, 0.0), RoadOption.LANEFOLLOW),
             ((20.0, 0.0), RoadOption.STRAIGHT),
             ((80.0, 0.0), RoadOption.STRAIGHT)]
    gps = [(dict(lat=x / GPS_SCALE[0], lon=y / GPS_SCALE[1], z=0.0), c)
           for (x, y), c in nodes]
    world = [(SimpleNamespace(location=SimpleNamespace(x=y, y=-x, z=0.0)),
              c) for (x, y), c in nodes]
    agent.set_global_plan(gps, world)
    return agent


def controller_state(agent):
    return (list(agent.pid.turn.window), list(agent.pid.speed.window),
            [(xy.tolist(), c) for xy, c in agent.route_planner.route])


def values(control):
    return control.steer, control.throttle, control.brake


def _set(role, index=None, value=None, **extra):
    def corrupt(data):
        frame, reading = data[role]
        if index is None:
            reading = dict(reading, **extra)
        else:
            reading = np.array(reading, dtype=np.float64)
            reading[index] = value
        data[role] = (frame, reading)
    return corrupt


def _camera(*roles, shape=(3000, 4000, 4), dtype=np.uint8):
    def corrupt(data):
        for role in roles:
            data[role] = (0, np.zeros(shape, dtype))
    return corrupt


def _drop(role):
    return lambda data: data.pop(role)


# case: (corruption of input_data, counted kind, text of the reason)
INPUT_CASES = {
    'gps_nan': (_set('gps', 0, NAN), 'gps',
                "sensor 'gps': field latitude: nan is not finite"),
    'gps_1e10': (_set('gps', 0, 1e10), 'gps',
                 'latitude: 1e+10 outside [-90, 90]'),
    'gps_lon_inf': (_set('gps', 1, INF), 'gps', 'longitude: inf is not'),
    'speed_nan': (_set('speed', speed=NAN), 'speed',
                  "sensor 'speed': field speed: nan is not finite"),
    'speed_-50': (_set('speed', speed=-50.0), 'speed',
                  'speed: -50 outside [-5, 60]'),
    'speed_string': (_set('speed', speed='3.0'), 'sensor input',
                     "field speed: expected a number, got '3.0'"),
    'compass_nan': (_set('imu', -1, NAN), 'compass',
                    "sensor 'imu': field compass: nan is not finite"),
    'compass_1e6': (_set('imu', -1, 1e6), 'compass',
                    'compass: 1e+06 outside'),
    'camera_3000x4000': (_camera('rgb', 'depth'), 'image size',
                         "sensor 'rgb': field image: 4000x3000, the sensor "
                         'rig declares 400x300'),
    'depth_camera_3000x4000': (_camera('depth'), 'image size',
                               "sensor 'depth': field image: 4000x3000"),
    'camera_not_bgra': (_camera('rgb', shape=(300, 400, 3)), 'sensor input',
                        'BGRA'),
    'camera_float': (_camera('rgb', shape=(300, 400, 4), dtype=np.float32),
                     'sensor input', 'uint8'),
    'sensor_missing': (_drop('imu'), 'sensor input',
                       "sensor 'imu': missing"),
}
# case: (decoded depth in metres, text of the reason)
DEPTH_CASES = {
    'depth_nan': (NAN, "sensor 'depth': field depth: not finite"),
    'depth_2000m': (2000.0, 'outside [0, 1000]'),
    'depth_negative': (-1.0, 'outside [0, 1000]'),
}
# case: (model output changes, text of the reason)
OUTPUT_CASES = {
    'waypoints_nan': (dict(waypoints=[[NAN, NAN]] * 3),
                      'pred_waypoints: not finite'),
    'waypoints_inf': (dict(waypoints=[[INF, -2.0], [1.0, -4.0],
                                      [1.0, -6.0]]),
                      'pred_waypoints: not finite'),
    'waypoints_1e6_m': (dict(waypoints=[[0.0, -1e6]] * 3),
                        'pred_waypoints: 1e+06 m away'),
    'steer_nan': (dict(steer=NAN), 'pred_steer: nan is not finite'),
    'steer_inf': (dict(steer=INF), 'pred_steer: inf is not finite'),
    'throttle_inf': (dict(throttle=INF), 'pred_throttle'),
    'brake_nan': (dict(brake=NAN), 'pred_brake'),
    'red_light_nan': (dict(red_light=NAN), 'pred_red_light'),
    'stop_sign_inf': (dict(stop_sign=-INF), 'pred_stop_sign'),
}


def check_bad_tick(tmp_path, reference, logs, inject, kind, reason):
    first, second, state_after = reference
    agent = make_agent(tmp_path)
    assert values(agent.run_step(good_input(), 0.05)) == first
    before = controller_state(agent)
    data = good_input()
    restore = inject(agent, data)
    stop = values(agent.run_step(data, 0.10))
    assert stop == (first[0], 0.0, 1.0)  # steer held, full brake
    assert controller_state(agent) == before  # PID windows, route: as is
    assert agent.emergency_stops == 1
    assert dict(agent.emergency_reasons) == {kind: 1}
    assert reason in agent.last_emergency_reason
    meta = agent.control_metadata
    assert meta['emergency_stop'] is True and meta['brake'] == 1.0
    assert meta['reason'] == agent.last_emergency_reason
    lines = [m for m in logs if 'emergency stop' in m]
    assert len(lines) == 1 and reason in lines[0] and '\n' not in lines[0]
    assert 'step 1' in lines[0]
    if restore:
        restore()
    # the bad tick left no trace: the same as two good ticks in a row
    assert values(agent.run_step(good_input(), 0.15)) == second
    assert controller_state(agent) == state_after
    assert agent.control_metadata['emergency_stop'] is False
    assert agent.emergency_stops == 1


@pytest.mark.parametrize('case', sorted(INPUT_CASES))
def test_bad_sensor_input_stops(tmp_path, reference, logs, case):
    corrupt, kind, reason = INPUT_CASES[case]

    def inject(agent, data):
        corrupt(data)  # the next tick's input is a fresh, good one
    check_bad_tick(tmp_path, reference, logs, inject, kind, reason)


@pytest.mark.parametrize('case', sorted(DEPTH_CASES))
def test_depth_out_of_range_stops(tmp_path, reference, logs, case):
    metres, reason = DEPTH_CASES[case]

    def inject(agent, data):
        decode = agent.decoder

        def bad(input_data):
            frame = decode(input_data)
            depth = frame.depth.copy()
            depth[10, 10] = metres
            return dataclasses.replace(frame, depth=depth)
        agent.decoder = _Callable(decode.ids, bad)
        return lambda: setattr(agent, 'decoder', decode)
    check_bad_tick(tmp_path, reference, logs, inject, 'depth', reason)


class _Callable:
    def __init__(self, ids, fn) -> None:
        self.ids, self.fn = ids, fn

    def __call__(self, input_data):
        return self.fn(input_data)


@pytest.mark.parametrize('case', sorted(OUTPUT_CASES))
def test_bad_model_output_stops(tmp_path, reference, logs, case):
    change, reason = OUTPUT_CASES[case]

    def inject(agent, data):
        agent.model.output = dict(GOOD, **change)
        return lambda: setattr(agent.model, 'output', dict(GOOD))
    check_bad_tick(tmp_path, reference, logs, inject, 'model output', reason)


def test_a_lasting_fault_is_counted_every_tick_and_logged_each_second(
        tmp_path, logs):
    agent = make_agent(tmp_path)
    agent.run_step(good_input(), 0.05)
    bad = good_input()
    _set('gps', 0, NAN)(bad)
    for tick in range(25):
        assert values(agent.run_step(bad, 0.1 + 0.05 * tick))[1:] == (0, 1)
    assert agent.emergency_stops == 25
    assert agent.emergency_reasons['gps'] == 25
    lines = [m for m in logs if 'emergency stop' in m]
    assert len(lines) == 2 and '(21 ticks in a row)' in lines[1]
    control = agent.run_step(good_input(), 2.0)
    assert control.brake == 0.0 and control.throttle > 0.0
    assert agent.last_emergency_reason.startswith("sensor 'gps'")


def test_the_first_tick_stops_with_steer_zero(tmp_path, logs):
    agent = make_agent(tmp_path)
    bad = good_input()
    _set('speed', speed=NAN)(bad)
    assert values(agent.run_step(bad, 0.05)) == (0.0, 0.0, 1.0)
