"""x13's offline test metrics and its validation total loss.

See docs/evaluation.md#offline-metrics.
"""
import logging
from typing import Dict, List, Optional, Sequence

import numpy as np
import torch
from mmengine.evaluator import BaseMetric
from mmengine.logging import MessageHub, print_log
from mmseg.registry import METRICS
from prettytable import PrettyTable

from skge_mm.structures import (CARLA_CLASSES, OutputRanges, bounded_values,
                                sample_fields, stack_driving_targets)

#: (metric name, prediction field, target key) of the MAE tasks
_MAE_TASKS = (('wp_mae', 'pred_waypoints', 'waypoints'),
              ('steer_mae', 'pred_steer', 'steer'),
              ('throttle_mae', 'pred_throttle', 'throttle'),
              ('brake_mae', 'pred_brake', 'brake'))
#: (metric name, prediction field, target key) of the 0/1 flags
_FLAG_TASKS = (('red_light_acc', 'pred_red_light', 'red_light'),
               ('stop_sign_acc', 'pred_stop_sign', 'stop_sign'))
#: tasks of the validation total, in the order of SKGEDriver.TASKS
_LOSS_TASKS = ('seg', 'wp', 'steer', 'throttle', 'brake', 'tl', 'ss')


def _tensor(value) -> torch.Tensor:
    return torch.as_tensor(value, dtype=torch.float32)


@METRICS.register_module()
class DrivingMetric(BaseMetric):
    """Offline driving metrics of x13's ``predict_expert.py``, one table.

    Per sample (x13 tests with batch size 1, so its per-batch values are
    per-sample values here, whatever the loader's batch size):

    - ``iou``: global binary IoU, ``pred_seg > 0.5`` against the one-hot GT
      (> 0.5) over all 23 channels and pixels;
    - ``wp_mae`` (m), ``steer_mae``, ``throttle_mae``, ``brake_mae``: L1;
    - ``red_light_acc``, ``stop_sign_acc``: ``1 - round(|pred - gt|)``
      exactly as x13 (it goes negative for ``|pred - gt| >= 1.5``);
    - ``total_metric = (1 - iou) + wp + steer + throttle + brake
      + (1 - red_light_acc) + (1 - stop_sign_acc)``, mean and std.

    Over the dataset: ``iou_<Class>``, the IoU of each class (intersections
    and unions summed over all pixels of all samples), and
    ``val_loss_<task>`` / ``val_total_loss``, the model's unweighted task
    losses of each loader batch (the samples' ``task_losses``, computed by
    ``SKGEDriver``'s predict mode with its own loss modules, as in
    training) averaged over batches, and their sum: x13's model-selection
    criterion. Samples without ``task_losses`` (a model that does not
    attach them) get every metric but these.

    ``dead_outputs``: how many bounded outputs (steer, throttle, brake, red
    light, stop sign) are constant over the whole set, ``max - min < 1e-6``
    after the head's output mapping
    (:class:`~skge_mm.structures.OutputRanges`); each one also gets a
    warning line naming the head and the output
    (docs/training.md#dead-outputs).

    Inputs (``process``): data samples from ``SKGEDriver`` predict mode,
    holding ``pred_seg [23, H, W]`` probabilities, ``pred_waypoints [3, 2]``
    (m, ego frame), 0-d ``pred_steer / pred_throttle / pred_brake /
    pred_red_light / pred_stop_sign``, ``task_losses`` and the GT fields
    ``gt_seg [H, W]`` (raw tags), ``gt_waypoints``, ``gt_steer`` ...
    ``gt_stop_sign``, read with
    :func:`~skge_mm.structures.stack_driving_targets` as the model reads
    them.

    Args:
        map_extra_tags: one-hot rule for GT tags 23..27 (False: x13's
            all-zero vectors; True: mapped back to TrafficLight /
            TrafficSign / RoadLines); set it as the model's
            ``seg_map_extra``.
        collect_device: ``'cpu'`` or ``'gpu'`` (distributed gathering).
        prefix: metric-name prefix, ``'driving'`` by default.
    """

    default_prefix = 'driving'

    def __init__(self,
                 map_extra_tags: bool = False,
                 collect_device: str = 'cpu',
                 prefix: Optional[str] = None) -> None:
        super().__init__(collect_device=collect_device, prefix=prefix)
        self.map_extra_tags = map_extra_tags
        self._evaluations = 0

    @staticmethod
    def _batch_losses(data_samples: Sequence[dict]
                      ) -> Optional[Dict[str, float]]:
        """The loader batch's task losses (the same on all its samples)."""
        with_losses = ['task_losses' in s for s in data_samples]
        if not any(with_losses):
            return None
        if not all(with_losses):
            sample_fields(data_samples, 'task_losses', 'DrivingMetric')
        losses = data_samples[0]['task_losses']
        missing = [t for t in _LOSS_TASKS if t not in losses]
        if missing:
            raise KeyError(f'DrivingMetric: task_losses has no tasks '
                           f'{missing}')
        return {task: float(losses[task]) for task in _LOSS_TASKS}

    def process(self, data_batch, data_samples: Sequence[dict]) -> None:
        """One result per sample; the first of a batch holds its losses.

        (mmengine truncates ``results`` to the dataset size, so every entry
        must be a sample.)
        """
        targets = stack_driving_targets(
            data_samples, seg_map_extra=self.map_extra_tags, device='cpu',
            owner='DrivingMetric')
        first = len(self.results)
        for i, sample in enumerate(data_samples):
            pred_seg = _tensor(sample['pred_seg']).cpu()
            gt_seg = targets['seg'][i]
            pred_pos, gt_pos = pred_seg > 0.5, gt_seg > 0.5
            inter = (pred_pos & gt_pos).flatten(1).sum(1)
            union = (pred_pos | gt_pos).flatten(1).sum(1)
            entry = dict(
                batch_losses=None,
                iou=float(inter.sum() / union.sum().clamp(min=1)),
                class_inter=inter.numpy(), class_union=union.numpy())
            for name, pred_key, key in _MAE_TASKS:
                entry[name] = float(
                    (_tensor(sample[pred_key]).cpu() -
                     targets[key][i]).abs().mean())
            for name, pred_key, key in _FLAG_TASKS:
                diff = (_tensor(sample[pred_key]).cpu() -
                        targets[key][i]).abs()
                entry[name] = float(1 - torch.round(diff))
            entry['bounded'] = bounded_values(sample)
            self.results.append(entry)
        self.results[first]['batch_losses'] = self._batch_losses(
            data_samples)

    def compute_metrics(self, results: List[dict]) -> Dict[str, float]:
        """Reduce the per-sample and per-batch entries (see class doc)."""
        samples = results
        batches = [r['batch_losses'] for r in results if r['batch_losses']]
        if not samples:
            raise ValueError('DrivingMetric: no samples were processed')
        metrics = {}
        for name in ('iou', *(t[0] for t in _MAE_TASKS),
                     *(t[0] for t in _FLAG_TASKS)):
            metrics[name] = float(np.mean([s[name] for s in samples]))
        per_sample_total = [
            (1 - s['iou']) + sum(s[t[0]] for t in _MAE_TASKS) +
            sum(1 - s[t[0]] for t in _FLAG_TASKS) for s in samples
        ]
        metrics['total_metric'] = float(np.mean(per_sample_total))
        metrics['total_metric_std'] = float(np.std(per_sample_total))
        if batches:
            for task in _LOSS_TASKS:
                metrics[f'val_loss_{task}'] = float(
                    np.mean([b[task] for b in batches]))
            metrics['val_total_loss'] = float(
                sum(metrics[f'val_loss_{t}'] for t in _LOSS_TASKS))
        else:
            print_log('DrivingMetric: no sample holds task_losses (the '
                      "model's predict mode adds them), so there is no "
                      'val_total_loss', logger='current',
                      level=logging.WARNING)
        metrics['dead_outputs'] = float(self._dead_outputs(samples))
        inter = np.sum([s['class_inter'] for s in samples], axis=0)
        union = np.sum([s['class_union'] for s in samples], axis=0)
        for name, i, u in zip(CARLA_CLASSES, inter, union):
            # a class absent from prediction and GT has no IoU (NaN)
            metrics[f'iou_{name}'] = float(i / u) if u else float('nan')
        self._log_table(metrics, num_samples=len(samples))
        return metrics

    def _evaluation_name(self) -> str:
        """``'after epoch E (iteration I)'`` in a training run, else
        ``'evaluation N'``: mmengine's logger drops a WARNING whose text it
        has logged before, so each evaluation's lines must differ."""
        self._evaluations += 1
        try:
            info = MessageHub.get_current_instance().runtime_info
        except RuntimeError:  # no message hub was ever created
            info = {}
        if info.get('epoch') is not None and info.get('iter') is not None:
            return (f'after epoch {info["epoch"] + 1} (iteration '
                    f'{info["iter"] + 1})')
        return f'evaluation {self._evaluations}'

    def _dead_outputs(self, samples: List[dict]) -> int:
        """Warn once per bounded output constant over ``samples``."""
        ranges = OutputRanges()
        for sample in samples:
            ranges.add(sample.get('bounded', {}))
        dead = ranges.dead()
        when = self._evaluation_name() if dead else ''
        for output in dead:
            print_log(f'DrivingMetric {when}: {output.message()}',
                      logger='current', level=logging.WARNING)
        return len(dead)

    @staticmethod
    def _log_table(metrics: Dict[str, float], num_samples: int) -> None:
        table = PrettyTable(['metric', 'value'])
        table.align['metric'] = 'l'
        for key, value in metrics.items():
            if not key.startswith('iou_'):
                table.add_row([key, f'{value:.4f}'])
        classes = PrettyTable(['class', 'IoU'])
        classes.align['class'] = 'l'
        for key, value in metrics.items():
            if key.startswith('iou_') and not np.isnan(value):
                classes.add_row([key[4:], f'{value:.4f}'])
        print_log(f'DrivingMetric over {num_samples} samples:\n{table}\n'
                  f'per-class IoU (classes present):\n{classes}',
                  logger='current')
