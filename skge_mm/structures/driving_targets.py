"""Ground truth of a batch of data samples as the tensors the losses take.

One function for the model (training losses, the validation losses of its
predict mode) and for ``DrivingMetric``, so both read the same fields and
make the seg one-hot the same way (see docs/training.md#losses).
"""
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import torch
from mmengine.structures import BaseDataElement
from torch import Tensor

from .carla_classes import NUM_SEG_CLASSES
from .seg_tags import tags_to_onehot

#: target name → data-sample field (``seg`` is made from the raw tags)
TARGET_FIELDS = {
    'seg': 'gt_seg',
    'waypoints': 'gt_waypoints',
    'steer': 'gt_steer',
    'throttle': 'gt_throttle',
    'brake': 'gt_brake',
    'red_light': 'gt_red_light',
    'stop_sign': 'gt_stop_sign',
}

Sample = Union[BaseDataElement, Mapping[str, Any]]


def sample_name(sample: Sample) -> str:
    """``'route R frame F'`` of a data sample (or of its ``to_dict()``)."""
    meta = (sample.metainfo if isinstance(sample, BaseDataElement)
            else sample)
    return f"route {meta.get('route', '?')} frame {meta.get('frame', '?')}"


def sample_fields(samples: Sequence[Sample], name: str,
                  owner: str) -> List[Any]:
    """Field ``name`` of every sample; a missing one names the sample.

    Args:
        samples: data samples, or their ``to_dict()`` (what metrics get).
        name: the field.
        owner: who asks, for the error message.
    """
    values = []
    for sample in samples:
        if name not in sample:
            raise KeyError(f'{owner}: data sample of {sample_name(sample)} '
                           f'has no field {name!r}')
        values.append(sample.get(name))
    return values


def stack_values(values: Union[Tensor, Sequence],
                 device: Optional[Union[str, torch.device]] = None) -> Tensor:
    """Stack per-sample tensors / numbers into one ``[B, ...]`` tensor.

    An already stacked tensor passes through (moved to ``device``).
    """
    if not isinstance(values, Tensor):
        values = torch.stack([torch.as_tensor(v) for v in values])
    return values.to(device) if device is not None else values


def has_driving_gt(samples: Optional[Sequence[Sample]]) -> bool:
    """Whether the batch carries ground truth (its samples hold ``gt_seg``)."""
    return bool(samples) and 'gt_seg' in samples[0]


def stack_driving_targets(
        samples: Sequence[Sample],
        seg_map_extra: bool = False,
        num_classes: int = NUM_SEG_CLASSES,
        device: Optional[Union[str, torch.device]] = None,
        owner: str = 'stack_driving_targets') -> Dict[str, Tensor]:
    """The batch's ground truth, keys of :data:`TARGET_FIELDS`.

    Args:
        samples: data samples (or their ``to_dict()``) holding ``gt_seg``
            int [H, W] raw CARLA tags (0..27), ``gt_waypoints`` [3, 2] (m,
            ego frame) and the numbers ``gt_steer``, ``gt_throttle``,
            ``gt_brake``, ``gt_red_light``, ``gt_stop_sign``.
        seg_map_extra: one-hot rule of tags 23..27 (traffic-light states,
            stop sign, stop line). False: x13's all-zero vector; True:
            mapped to TrafficLight / TrafficSign / RoadLines first.
        num_classes: seg channels (23).
        device: where the tensors go (default: where ``gt_seg`` is).
        owner: who asks, for the error message of a missing field.

    Returns:
        ``seg`` float32 one-hot ``[B, num_classes, H, W]``, ``waypoints``
        float32 ``[B, 3, 2]`` and float32 ``[B]`` ``steer``, ``throttle``,
        ``brake``, ``red_light``, ``stop_sign``.
    """
    tags = stack_values(sample_fields(samples, 'gt_seg', owner), device)
    targets = dict(seg=tags_to_onehot(tags, map_extra=seg_map_extra,
                                      num_classes=num_classes).float())
    device = tags.device
    for key, field in TARGET_FIELDS.items():
        if key != 'seg':
            targets[key] = stack_values(sample_fields(samples, field, owner),
                                        device).float()
    return targets
