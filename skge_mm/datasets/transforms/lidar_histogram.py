"""TransFuser-2021's LiDAR bird's-eye-view histogram.

See docs/data.md#file-formats.
"""
import numpy as np
from mmcv.transforms import BaseTransform
from mmseg.registry import TRANSFORMS


@TRANSFORMS.register_module()
class LidarToHistogram(BaseTransform):
    """``results['lidar_points']`` [N, >=3] → ``results['lidar']`` float32
    [2, 256, 256].

    As TF-2021 ``lidar_to_histogram_features``: sensor y is flipped (so
    ahead is -y), points are counted in 256 x-bins over [-32, 33] m (TF's
    ``2 * 16 + 1`` upper edge kept) by 256 y-bins over [-32, 0] m (0..32 m
    ahead), separately for z <= -2.0 (channel 0, near the ground; the sensor
    is 2.5 m up) and z > -2.0 (channel 1), clipped at 5 and divided by 5.
    Array axis 1 indexes x (lateral), axis 2 indexes y, as in TF.

    Args:
        pixels_per_metre: 8. x_max: 16 (half lateral range / 2 as in TF).
        y_max: 32 (metres ahead). split_z: -2.0. max_per_cell: 5.
        flip_y: flip sensor y first (TF does).
    """

    def __init__(self, pixels_per_metre: int = 8, x_max: float = 16,
                 y_max: float = 32, split_z: float = -2.0,
                 max_per_cell: float = 5.0, flip_y: bool = True,
                 key: str = 'lidar_points', out_key: str = 'lidar') -> None:
        self.pixels_per_metre, self.x_max, self.y_max = (pixels_per_metre,
                                                         x_max, y_max)
        self.split_z, self.max_per_cell, self.flip_y = (split_z,
                                                        max_per_cell, flip_y)
        self.key, self.out_key = key, out_key
        self.xbins = np.linspace(-2 * x_max, 2 * x_max + 1,
                                 int(2 * x_max * pixels_per_metre) + 1)
        self.ybins = np.linspace(-y_max, 0, int(y_max * pixels_per_metre) + 1)

    def _splat(self, xy: np.ndarray) -> np.ndarray:
        hist = np.histogram2d(xy[:, 0], xy[:, 1],
                              bins=(self.xbins, self.ybins))[0]
        return np.minimum(hist, self.max_per_cell) / self.max_per_cell

    def transform(self, results: dict) -> dict:
        points = np.asarray(results[self.key], np.float64)
        xy = points[:, :2] * (1.0, -1.0 if self.flip_y else 1.0)
        below = points[:, 2] <= self.split_z
        results[self.out_key] = np.stack(
            [self._splat(xy[below]), self._splat(xy[~below])]).astype(
                np.float32)
        return results

    def __repr__(self) -> str:
        return (f'{type(self).__name__}(pixels_per_metre='
                f'{self.pixels_per_metre}, x_max={self.x_max}, y_max='
                f'{self.y_max}, split_z={self.split_z}, max_per_cell='
                f'{self.max_per_cell}, flip_y={self.flip_y})')
