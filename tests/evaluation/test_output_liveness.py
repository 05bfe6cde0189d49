"""Dead outputs: the check, DrivingMetric's warning and count.

docs/training.md#dead-outputs. The "old recipe" is a control head whose
steer unit's pre-activation is negative on every frame (bias -10), as the
main job's seed-0 init was before its control head got ``out_bias``.
"""
import logging
import math

import torch
from mmengine.evaluator import Evaluator
from mmengine.logging import MMLogger
from mmseg.registry import MODELS

from skge_mm.evaluation.metrics import driving_metric
from skge_mm.structures import (BOUNDED_OUTPUTS, DrivingDataSample,
                                OutputRanges, bounded_values)

FRAMES = 12
#: small channel counts: the head's maths, not x13's sizes
HEAD = dict(type='MultiTaskDrivingHead', rgb_channels=16, bev_channels=16,
            fusion_channels=8, hidden_channels=8, control_channels=8)


def _head(steer_bias):
    """A head whose traffic flags vary (bias +10 keeps their ReLUs on; their
    bias into the hidden state is zeroed) and whose steer unit has bias
    ``steer_bias``."""
    torch.manual_seed(0)
    head = MODELS.build(dict(HEAD, control_out_bias=(steer_bias, 0.5, 0.5)))
    with torch.no_grad():
        head.traffic.fc.bias.fill_(10.0)
        head.traffic.bias_fc.weight.zero_()
        head.traffic.bias_fc.bias.zero_()
    return head.eval()


def _samples(head):
    """Predict-mode samples of ``head`` on FRAMES random frames, with GT."""
    gen = torch.Generator().manual_seed(1)
    with torch.no_grad():
        out = head(torch.randn(FRAMES, 16, 4, 4, generator=gen),
                   torch.randn(FRAMES, 16, 2, 2, generator=gen),
                   torch.randn(FRAMES, 2, generator=gen),
                   torch.rand(FRAMES, generator=gen))
    samples = []
    for i in range(FRAMES):
        s = DrivingDataSample()
        s.gt_seg = torch.full((2, 2), 7)
        s.pred_seg = torch.full((23, 2, 2), 0.1)
        s.pred_waypoints = out['waypoints'][i]
        s.gt_waypoints = torch.zeros(3, 2)
        for name in ('steer', 'throttle', 'brake', 'red_light', 'stop_sign'):
            s.set_field(out[name][i], f'pred_{name}')
            s.set_field(float(i % 2) * 0.2, f'gt_{name}')
        samples.append(s)
    return samples


def _validate(head, monkeypatch):
    """DrivingMetric over the head's samples; returns (metrics, warnings)."""
    logged = []

    def record(msg, logger=None, level=None):
        logged.append((msg, level))

    monkeypatch.setattr(driving_metric, 'print_log', record)
    evaluator = Evaluator(dict(type='DrivingMetric'))
    samples = _samples(head)
    for start in range(0, FRAMES, 4):  # three loader batches
        evaluator.process(samples[start:start + 4])
    metrics = evaluator.evaluate(FRAMES)
    warnings = [m for m, level in logged
                if 'dead output' in m and level == logging.WARNING]
    return metrics, warnings


def test_metric_warns_on_the_old_recipe_dead_steer_unit(monkeypatch):
    metrics, warnings = _validate(_head(-10.0), monkeypatch)
    assert metrics['driving/dead_outputs'] == 1
    assert metrics['driving/steer_mae'] > 1.0
    assert len(warnings) == 1
    line = warnings[0]
    assert '\n' not in line
    assert ('dead output: head.control (ControlMLPHead) steer constant '
            f'-1.000 over {FRAMES} frames') in line
    assert 'ReLU unit 0 is zero on every frame' in line
    assert 'targets +0.000..+0.200' in line


def test_every_validation_warns_in_the_log(tmp_path):
    """mmengine's logger drops a WARNING it has logged before: the lines of
    two validations must differ to reach the log file."""
    log = tmp_path / 'run.log'
    MMLogger.get_instance(f'dead_outputs_{id(tmp_path)}', log_file=str(log))
    evaluator = Evaluator(dict(type='DrivingMetric'))
    samples = _samples(_head(-10.0))
    for _ in range(2):
        evaluator.process(samples)
        evaluator.evaluate(FRAMES)
    lines = [line for line in log.read_text().splitlines()
             if 'dead output: head.control (ControlMLPHead) steer' in line]
    assert len(lines) == 2 and lines[0] != lines[1]


def test_metric_is_silent_on_a_live_head(monkeypatch):
    metrics, warnings = _validate(_head(0.5), monkeypatch)
    assert metrics['driving/dead_outputs'] == 0
    assert warnings == []


def test_dead_means_constant_after_the_output_mapping():
    ranges = OutputRanges()
    for i in range(5):
        ranges.add(dict(pred_steer=-1.0, gt_steer=0.1 * i,
                        pred_throttle=0.3 + 1e-7 * i,  # span 4e-7 < 1e-6
                        pred_brake=0.1 * i, pred_red_light=float('nan'),
                        gt_stop_sign=0.0))
    dead = {d.output.name: d for d in ranges.dead()}
    assert sorted(dead) == ['steer', 'throttle']
    assert dead['steer'].at_floor and not dead['throttle'].at_floor
    assert dead['steer'].short() == 'steer constant -1.000 over 5 frames'
    assert dead['throttle'].target_range is None
    assert 'does not vary' in dead['throttle'].message()
    # NaN predictions are not counted; a single frame is no verdict
    assert ranges.frames('red_light') == 0
    one = OutputRanges()
    one.add(dict(pred_steer=-1.0))
    assert one.dead() == []


def test_bounded_values_reads_samples_and_their_dicts():
    s = DrivingDataSample()
    s.pred_steer = torch.tensor(-1.0)
    s.gt_steer = 0.25
    s.pred_brake = torch.tensor(float('inf'))
    values = bounded_values(s)
    assert values == dict(pred_steer=-1.0, gt_steer=0.25)
    assert bounded_values(s.to_dict()) == values
    # every bounded output names its head, ReLU unit and floor
    for out in BOUNDED_OUTPUTS:
        assert out.head in ('head.control', 'head.traffic')
        assert math.isfinite(out.floor)
    assert [o.name for o in BOUNDED_OUTPUTS] == [
        'steer', 'throttle', 'brake', 'red_light', 'stop_sign']


def test_floor_output_of_a_real_control_head():
    """The floor in BOUNDED_OUTPUTS is what the head outputs with the unit
    off: steer -1, throttle / brake 0."""
    head = MODELS.build(dict(type='ControlMLPHead', in_channels=4,
                             mid_channels=4, out_bias=(-10, -10, -10)))
    with torch.no_grad():
        out = head(torch.rand(3, 4) * 0.1)
    floors = {o.name: o.floor for o in BOUNDED_OUTPUTS}
    for name in ('steer', 'throttle', 'brake'):
        assert torch.all(out[name] == floors[name]), name
