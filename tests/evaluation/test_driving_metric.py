"""DrivingMetric against hand-computed values."""
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from mmengine.config import Config
from mmengine.evaluator import Evaluator
from mmseg.registry import MODELS

from skge_mm.models.segmentors import driving_task_losses
from skge_mm.structures import DrivingDataSample, stack_driving_targets

X13_MODEL = (Path(__file__).resolve().parents[2] /
             'configs/_base_/models/x13.py')
#: sample field → tensor-mode output name
_PRED_KEYS = dict(pred_seg='seg', pred_waypoints='waypoints',
                  pred_steer='steer', pred_throttle='throttle',
                  pred_brake='brake', pred_red_light='red_light',
                  pred_stop_sign='stop_sign')


def _with_task_losses(samples, map_extra=False):
    """Add what SKGEDriver's predict mode adds: the batch's task losses,
    by the loss modules configs/_base_/models/x13.py declares."""
    losses = {task: MODELS.build(cfg) for task, cfg in
              Config.fromfile(str(X13_MODEL)).model.losses.items()}
    preds = {out: torch.stack([s.get(field) for s in samples])
             for field, out in _PRED_KEYS.items()}
    batch = driving_task_losses(
        losses, preds, stack_driving_targets(samples, map_extra))
    for sample in samples:
        sample.task_losses = batch
    return samples


def _sample(tags, seg_probs, wp, steer, thr, brk, tl, ss, gt):
    s = DrivingDataSample()
    s.gt_seg = torch.tensor(tags)
    s.pred_seg = seg_probs
    s.pred_waypoints = torch.tensor(wp, dtype=torch.float32)
    s.gt_waypoints = torch.tensor(gt['wp'], dtype=torch.float32)
    for name, value in dict(steer=steer, throttle=thr, brake=brk,
                            red_light=tl, stop_sign=ss).items():
        s.set_field(torch.tensor(float(value)), f'pred_{name}')
        s.set_field(float(gt[name]), f'gt_{name}')
    return s


def _probs(pred_tags, high=0.9, low=0.1):
    """[23, H, W] probabilities: `high` on the predicted tag, `low` else."""
    tags = torch.tensor(pred_tags)
    probs = torch.full((23, *tags.shape), low)
    probs.scatter_(0, tags[None], high)
    return probs


GT = dict(wp=[[0, -1], [0, -2], [0, -3]], steer=0.0, throttle=0.5, brake=0.0,
          red_light=1.0, stop_sign=0.0)


def test_driving_metric_hand_computed():
    # sample A: 2x2 image, GT tags (7 road, 8 sidewalk, 7, 23=TL red) ->
    # the tag-23 pixel has an all-zero one-hot; prediction gets 3 of 4 right
    a = _sample([[7, 8], [7, 23]], _probs([[7, 8], [1, 7]]),
                wp=[[0, -1.5], [0, -2], [0.5, -3]], steer=0.1, thr=0.25,
                brk=0.0, tl=0.4, ss=0.6, gt=GT)
    # sample B: perfect seg, perfect driving
    b = _sample([[7, 7], [7, 7]], _probs([[7, 7], [7, 7]]),
                wp=GT['wp'], steer=0.0, thr=0.5, brk=0.0, tl=1.0, ss=0.0,
                gt=GT)
    evaluator = Evaluator(dict(type='DrivingMetric'))
    evaluator.process(_with_task_losses([a, b]))  # one loader batch of two
    m = evaluator.evaluate(2)
    # A: positives pred {7@00, 8@01, 1@10, 7@11}; GT {7@00, 8@01, 7@10}
    # inter = 2, union = 5 -> 0.4 ; B: 1.0
    assert m['driving/iou'] == pytest.approx((0.4 + 1.0) / 2)
    assert m['driving/wp_mae'] == pytest.approx((1.0 / 6) / 2)
    assert m['driving/steer_mae'] == pytest.approx(0.05)
    assert m['driving/throttle_mae'] == pytest.approx(0.125)
    # A: |0.4-1| = 0.6 rounds to 1 -> acc 0 ; |0.6-0| rounds to 1 -> acc 0
    assert m['driving/red_light_acc'] == pytest.approx(0.5)
    assert m['driving/stop_sign_acc'] == pytest.approx(0.5)
    total_a = (1 - 0.4) + 1.0 / 6 + 0.1 + 0.25 + 0 + 1 + 1
    assert m['driving/total_metric'] == pytest.approx(total_a / 2)
    assert m['driving/total_metric_std'] == pytest.approx(total_a / 2)
    # per class over both samples: road 7: inter A{00} + B{4} = 5,
    # union A{00,10,11} + B{4} = 7
    assert m['driving/iou_Road'] == pytest.approx(5 / 7)
    assert m['driving/iou_Sidewalk'] == pytest.approx(1.0)
    assert m['driving/iou_Building'] == pytest.approx(0.0)
    assert math.isnan(m['driving/iou_Sky'])
    # validation total loss: the batch's 7 unweighted losses, summed
    pred = torch.stack([a.pred_seg, b.pred_seg]).double()
    onehot = np.stack([(np.array([[7, 8], [7, 23]]) == c) for c in range(23)])
    gt_seg = torch.tensor(np.stack(
        [onehot, np.stack([np.full((2, 2), c == 7) for c in range(23)])]),
        dtype=torch.float64)
    bce = -(gt_seg * pred.log() + (1 - gt_seg) * (1 - pred).log()).mean()
    dice = 2 * (pred * gt_seg).sum() / (pred.sum() + gt_seg.sum())
    seg_loss = float(bce + 1 - dice)
    l1 = (1.0 / 6) / 2 + 0.05 + 0.125 + 0 + 0.3 + 0.3
    assert m['driving/val_loss_seg'] == pytest.approx(seg_loss, rel=1e-5)
    assert m['driving/val_total_loss'] == pytest.approx(seg_loss + l1,
                                                        rel=1e-5)


def test_val_losses_are_averaged_over_loader_batches():
    """Per batch as in training, then the mean over batches."""
    a = _sample([[7, 8]], _probs([[7, 1]]), wp=[[0, -1.5], [0, -2], [0, -3]],
                steer=0.1, thr=0.5, brk=0.0, tl=1.0, ss=0.0, gt=GT)
    b = _sample([[7, 7]], _probs([[7, 7]]), wp=GT['wp'], steer=0.3, thr=0.5,
                brk=1.0, tl=1.0, ss=0.0, gt=GT)
    c = _sample([[8, 8]], _probs([[8, 7]]), wp=GT['wp'], steer=-0.2,
                thr=0.1, brk=0.0, tl=0.0, ss=1.0, gt=GT)
    evaluator = Evaluator(dict(type='DrivingMetric'))
    first, second = _with_task_losses([a, b]), _with_task_losses([c])
    evaluator.process(first)
    evaluator.process(second)
    m = evaluator.evaluate(3)
    for task in ('seg', 'wp', 'steer', 'throttle', 'brake', 'tl', 'ss'):
        expected = (float(first[0].task_losses[task]) +
                    float(second[0].task_losses[task])) / 2
        assert m[f'driving/val_loss_{task}'] == pytest.approx(expected)
    # hand values: steer |0.1| and |0.3| -> 0.2 ; |-0.2| -> 0.2 ; mean 0.2
    assert m['driving/val_loss_steer'] == pytest.approx(0.2)
    # brake 0.5 then 0 ; tl 0 then 1 ; ss 0 then 1
    assert m['driving/val_loss_brake'] == pytest.approx(0.25)
    assert m['driving/val_loss_tl'] == pytest.approx(0.5)
    assert m['driving/val_total_loss'] == pytest.approx(sum(
        m[f'driving/val_loss_{t}']
        for t in ('seg', 'wp', 'steer', 'throttle', 'brake', 'tl', 'ss')))


def test_without_task_losses_only_the_val_losses_are_missing():
    s = _sample([[7]], _probs([[7]]), wp=GT['wp'], steer=0, thr=0.5, brk=0,
                tl=1, ss=0, gt=GT)
    evaluator = Evaluator(dict(type='DrivingMetric'))
    evaluator.process([s])
    m = evaluator.evaluate(1)
    assert m['driving/iou'] == 1.0 and m['driving/total_metric'] == 0.0
    assert not any(k.startswith('driving/val_') for k in m)
    # a batch with the losses on only some samples is an error
    t = _sample([[7]], _probs([[7]]), wp=GT['wp'], steer=0, thr=0.5, brk=0,
                tl=1, ss=0, gt=GT)
    t.set_metainfo(dict(route='r', frame=3))
    mixed = Evaluator(dict(type='DrivingMetric'))
    with pytest.raises(KeyError, match="route r frame 3 has no field "
                       "'task_losses'"):
        mixed.process(_with_task_losses([s]) + [t])


def test_x13_flag_accuracy_goes_negative_like_x13():
    s = _sample([[7]], _probs([[7]]), wp=GT['wp'], steer=0, thr=0.5, brk=0,
                tl=2.6, ss=0.0, gt=GT)  # |2.6 - 1| = 1.6 -> round 2
    evaluator = Evaluator(dict(type='DrivingMetric'))
    evaluator.process([s])
    assert evaluator.evaluate(1)['driving/red_light_acc'] == -1.0


def test_map_extra_tags_counts_traffic_light_pixels():
    s = _sample([[23]], _probs([[18]]), wp=GT['wp'], steer=0, thr=0.5,
                brk=0, tl=1, ss=0, gt=GT)
    x13_rule = Evaluator(dict(type='DrivingMetric'))
    x13_rule.process([s])
    mapped = Evaluator(dict(type='DrivingMetric', map_extra_tags=True))
    mapped.process([s])
    assert x13_rule.evaluate(1)['driving/iou'] == 0.0
    assert mapped.evaluate(1)['driving/iou'] == 1.0
