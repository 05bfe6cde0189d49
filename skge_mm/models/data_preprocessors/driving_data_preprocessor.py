"""Batching and normalisation of the driving model's inputs."""
from typing import Sequence

import torch
from mmengine.model import BaseDataPreprocessor
from mmseg.registry import MODELS
from torch import Tensor

from skge_mm.structures import sample_fields, stack_values

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@MODELS.register_module()
class DrivingDataPreprocessor(BaseDataPreprocessor):
    """Turn a ``pseudo_collate`` batch into the model's inputs.

    Input ``data``: ``dict(inputs=dict(rgb=[uint8 [3, H, W]] * B,
    depth=[float [1, H, W]] * B (metres), optional lidar=[[2, G, G]] * B),
    data_samples=[DrivingDataSample] * B)``; already stacked ``[B, ...]``
    tensors are accepted too.

    Output, like mmengine's preprocessors: ``dict(inputs=dict(rgb [B, 3, H,
    W] float, depth [B, 1, H, W], (lidar [B, 2, G, G]), target_point [B, 2]
    (m), speed [B] (m/s)), data_samples=[...])``, all on the model's device.
    ``target_point`` / ``speed`` come from ``inputs`` when present, else
    from the data samples. The ground truth stays in the data samples: the
    model stacks it (``skge_mm.structures.stack_driving_targets``).

    Args:
        normalize: RGB normalisation. ``'imagenet'``: /255, then ImageNet
            mean / std. ``'x13'``: ImageNet mean / std applied to the 0..255
            values without /255, as x13's released code does (see
            docs/data.md#input-normalisation). ``'none'``: only cast to
            float.
        mean: per-channel mean (in 0..1 units).
        std: per-channel std (in 0..1 units).
        non_blocking: passed to ``Tensor.to`` when moving to the device.
    """

    def __init__(self,
                 normalize: str = 'imagenet',
                 mean: Sequence[float] = IMAGENET_MEAN,
                 std: Sequence[float] = IMAGENET_STD,
                 non_blocking: bool = False) -> None:
        super().__init__(non_blocking=non_blocking)
        if normalize not in ('imagenet', 'x13', 'none'):
            raise ValueError(f"DrivingDataPreprocessor: normalize must be "
                             f"'imagenet', 'x13' or 'none', got {normalize!r}")
        self.normalize = normalize
        self.register_buffer('mean', torch.tensor(mean).view(-1, 1, 1), False)
        self.register_buffer('std', torch.tensor(std).view(-1, 1, 1), False)

    def normalize_rgb(self, rgb: Tensor) -> Tensor:
        """Cast ``[B, 3, H, W]`` 0..255 RGB to float and normalise it."""
        rgb = rgb.float()
        if self.normalize == 'imagenet':
            rgb = rgb / 255.0
        if self.normalize != 'none':
            rgb = (rgb - self.mean) / self.std
        return rgb

    def forward(self, data: dict, training: bool = False) -> dict:
        """Stack, normalise and move one batch (see the class docstring)."""
        data = self.cast_data(data)
        raw, samples = data['inputs'], data.get('data_samples')
        device = self.device
        inputs = dict(
            rgb=self.normalize_rgb(stack_values(raw['rgb'], device)),
            depth=stack_values(raw['depth'], device).float())
        if raw.get('lidar') is not None:
            inputs['lidar'] = stack_values(raw['lidar'], device).float()
        for key in ('target_point', 'speed'):
            values = raw.get(key)
            if values is None:
                if samples is None:
                    raise KeyError(f'DrivingDataPreprocessor: {key!r} is in '
                                   'neither inputs nor data_samples')
                values = sample_fields(samples, key,
                                       'DrivingDataPreprocessor')
            inputs[key] = stack_values(values, device).float()
        return dict(inputs=inputs, data_samples=samples)
