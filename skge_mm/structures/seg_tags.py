"""CARLA semantic tags → the 23-channel one-hot targets x13 trains on."""
from typing import Union

import numpy as np
import torch

from .carla_classes import EXTRA_TAG_BASE, NUM_SEG_CLASSES

ArrayLike = Union[np.ndarray, torch.Tensor]


def map_extra_tags(tags: ArrayLike) -> ArrayLike:
    """Map recorder tags 23..27 back to their base tags (18 / 12 / 6)."""
    out = tags.clone() if isinstance(tags, torch.Tensor) else tags.copy()
    for extra, base in EXTRA_TAG_BASE.items():
        out[tags == extra] = base
    return out


def tags_to_onehot(tags: ArrayLike,
                   map_extra: bool = False,
                   num_classes: int = NUM_SEG_CLASSES) -> ArrayLike:
    """One-hot encode raw tags as x13 does.

    See docs/data.md#input-normalisation.

    Args:
        tags: integer tags, shape [..., H, W] (numpy or torch).
        map_extra: if False (x13's rule), tags >= ``num_classes`` (23..27:
            traffic-light states, stop sign, stop line) get an all-zero vector;
            if True they are first mapped back to TrafficLight / TrafficSign /
            RoadLines.
        num_classes: channels of the output (23).

    Returns:
        uint8 one-hot of shape [..., num_classes, H, W], same library as input.
    """
    if map_extra:
        tags = map_extra_tags(tags)
    if isinstance(tags, torch.Tensor):
        classes = torch.arange(num_classes, device=tags.device)
        onehot = tags.unsqueeze(-3) == classes.view(-1, 1, 1)
        return onehot.to(torch.uint8)
    classes = np.arange(num_classes).reshape(-1, 1, 1)
    return (np.expand_dims(tags, -3) == classes).astype(np.uint8)
