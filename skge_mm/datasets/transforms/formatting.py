"""Packing: numpy results → the team's ``inputs`` / ``data_samples`` dict."""
from typing import Sequence

import numpy as np
import torch
from mmcv.transforms import BaseTransform
from mmseg.registry import TRANSFORMS

from ...structures import DrivingDataSample
from ..carla_io import CarlaDataError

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

    Every float input and label is checked to be finite after the cast to
    float32 (the dtype the model sees): a value that is not raises
    :class:`CarlaDataError` naming the file (from ``paths``, else the route
    and frame) and the key, which the dataset turns into a skipped sample
    (lenient) or an error (strict), see docs/data.md#bad-data.

    Args:
        meta_keys: results keys copied into the sample's metainfo.
    """

    def __init__(self, meta_keys: Sequence[str] = (
            'town', 'route', 'frame', 'paths', 'sample_idx',
            'img_shape')) -> None:
        self.meta_keys = tuple(meta_keys)

    @staticmethod
    def _finite(results: dict, key: str, modality: str,
                value: np.ndarray) -> np.ndarray:
        """``value`` (float32) if every element is finite, else an error."""
        if np.isfinite(value).all():
            return value
        paths = results.get('paths') or {}
        where = paths.get(modality) or paths.get('measurements') or (
            f"{results.get('route', '?')}/frame {results.get('frame', '?')}")
        raise CarlaDataError(where, key, 'not finite in float32',
                             f'{int((~np.isfinite(value)).sum())} of '
                             f'{value.size} values')

    def _float32(self, results: dict, key: str,
                 modality: str = 'measurements') -> np.ndarray:
        with np.errstate(over='ignore', invalid='ignore'):
            value = np.ascontiguousarray(results[key], np.float32)
        return self._finite(results, key, modality, value)

    def transform(self, results: dict) -> dict:
        inputs = {}
        if 'rgb' in results:
            rgb = np.ascontiguousarray(results['rgb'].transpose(2, 0, 1))
            inputs['rgb'] = torch.from_numpy(rgb)
        if 'depth' in results:
            inputs['depth'] = torch.from_numpy(
                self._float32(results, 'depth', 'depth'))[None]
        if 'lidar' in results:
            inputs['lidar'] = torch.from_numpy(
                self._float32(results, 'lidar', 'lidar'))
        sample = DrivingDataSample()
        if 'gt_seg' in results:
            sample.gt_seg = torch.from_numpy(
                np.ascontiguousarray(results['gt_seg'], np.int64))
        for key in ('gt_waypoints', 'target_point'):
            if key in results:
                sample.set_field(torch.from_numpy(
                    self._float32(results, key)), key)
        for key in SCALAR_KEYS:
            if key in results:
                value = results[key]
                if key == 'command':
                    sample.set_field(int(value), key)
                else:
                    self._float32(results, key)
                    sample.set_field(float(value), key)
        sample.set_metainfo({k: results[k] for k in self.meta_keys
                             if k in results})
        return dict(inputs=inputs, data_samples=sample)

    def __repr__(self) -> str:
        return f'{type(self).__name__}(meta_keys={self.meta_keys})'
