"""Packing: numpy results → the team's ``inputs`` / ``data_samples`` dict."""
from typing import Sequence

import numpy as np
import torch
from mmcv.transforms import BaseTransform
from mmseg.registry import TRANSFORMS

from ...structures import DrivingDataSample

#: scalar labels packed as Python numbers (data fields of the sample)
SCALAR_KEYS = ('speed', 'gt_steer', 'gt_throttle', 'gt_brake',
               'gt_red_light', 'gt_stop_sign', 'command')


@TRANSFORMS.register_module()
class PackDrivingInputs(BaseTransform):
    """Last pipeline step: builds ``dict(inputs=..., data_samples=...)``.

    ``inputs``: ``rgb`` uint8 Tensor [3, H, W] (0..255, not normalised: the
    model's data preprocessor does that), ``depth`` float32 [1, H, W]
    metres, and ``lidar`` float32 [2, 256, 256] when present.
    ``data_samples``: a :class:`DrivingDataSample` with ``gt_seg`` int64
    [H, W] raw tags (the only seg ground truth: the model and the metric
    make the one-hot), ``gt_waypoints`` float32 [pred_len, 2],
    ``target_point`` float32 [2], the floats ``speed``, ``gt_steer``,
    ``gt_throttle``, ``gt_brake``, ``gt_red_light``, ``gt_stop_sign`` and int
    ``command``; metainfo ``meta_keys`` (route, town, frame, paths, ...).

    Args:
        meta_keys: results keys copied into the sample's metainfo.
    """

    def __init__(self, meta_keys: Sequence[str] = (
            'town', 'route', 'frame', 'paths', 'sample_idx',
            'img_shape')) -> None:
        self.meta_keys = tuple(meta_keys)

    def transform(self, results: dict) -> dict:
        inputs = {}
        if 'rgb' in results:
            rgb = np.ascontiguousarray(results['rgb'].transpose(2, 0, 1))
            inputs['rgb'] = torch.from_numpy(rgb)
        if 'depth' in results:
            depth = np.ascontiguousarray(results['depth'], np.float32)
            inputs['depth'] = torch.from_numpy(depth)[None]
        if 'lidar' in results:
            inputs['lidar'] = torch.from_numpy(
                np.ascontiguousarray(results['lidar'], np.float32))
        sample = DrivingDataSample()
        if 'gt_seg' in results:
            sample.gt_seg = torch.from_numpy(
                np.ascontiguousarray(results['gt_seg'], np.int64))
        for key in ('gt_waypoints', 'target_point'):
            if key in results:
                sample.set_field(torch.as_tensor(
                    np.asarray(results[key], np.float32)), key)
        for key in SCALAR_KEYS:
            if key in results:
                value = results[key]
                sample.set_field(int(value) if key == 'command'
                                 else float(value), key)
        sample.set_metainfo({k: results[k] for k in self.meta_keys
                             if k in results})
        return dict(inputs=inputs, data_samples=sample)

    def __repr__(self) -> str:
        return f'{type(self).__name__}(meta_keys={self.meta_keys})'
