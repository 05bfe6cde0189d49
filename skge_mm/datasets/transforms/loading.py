"""Loading transforms: one CARLA sensor file each, into a numpy array."""
from functools import partial
from typing import Callable, Optional

import numpy as np
from mmcv.transforms import BaseTransform
from mmseg.registry import TRANSFORMS

from ..carla_io import (CarlaDataError, decode_depth, read_depth, read_lidar,
                        read_rgb, read_seg)


class _LoadCarlaFile(BaseTransform):
    """Reads ``results['paths'][modality]`` into ``results[key]``.

    A bad file raises :class:`CarlaDataError` (naming file and field); the
    dataset turns it into None (lenient) or lets it through (strict).
    """

    modality = ''
    default_key = ''
    #: file reader, path → array
    reader: Callable[[str], np.ndarray] = staticmethod(read_rgb)

    def __init__(self, key: Optional[str] = None) -> None:
        self.key = key or self.default_key

    def _path(self, results: dict) -> str:
        paths = results.get('paths', {})
        if self.modality not in paths:
            raise KeyError(f'{type(self).__name__}: results["paths"] has no '
                           f'{self.modality!r} entry (dataset modalities?)')
        return paths[self.modality]

    def transform(self, results: dict) -> dict:
        path = self._path(results)
        value = self.reader(path)
        if self.modality != 'lidar':  # images of one frame share a size
            shape = results.setdefault('img_shape', value.shape[:2])
            if tuple(value.shape[:2]) != tuple(shape):
                raise CarlaDataError(path, 'size', 'wrong image size',
                                     f'{value.shape[:2]} vs {shape}')
        results[self.key] = value
        return results

    def __repr__(self) -> str:
        return f'{type(self).__name__}(key={self.key!r})'


@TRANSFORMS.register_module()
class LoadCarlaRGB(_LoadCarlaFile):
    """Front camera PNG → ``results['rgb']`` uint8 [H, W, 3], R, G, B order.

    Args:
        key: output key (default ``'rgb'``).
    """

    modality, default_key = 'rgb', 'rgb'

    reader = staticmethod(read_rgb)


@TRANSFORMS.register_module()
class LoadCarlaDepth(_LoadCarlaFile):
    """CARLA depth PNG → ``results['depth']`` float32 [H, W] in metres.

    The PNG is stored R, G, B; metres = (R + 256 G + 65536 B) / (256^3 - 1)
    * 1000 (0..1000 m, sky = 1000). x13's loader reads the file as BGR and
    weights [B, G, R] by [65536, 256, 1]: the same value.

    Args:
        key: output key (default ``'depth'``).
        rounding: ``'float32'`` (default) or ``'x13'``, x13's float rounding
            bit for bit (``skge_mm.datasets.carla_io.decode_depth``).
    """

    modality, default_key = 'depth', 'depth'

    reader = staticmethod(read_depth)

    def __init__(self, key: Optional[str] = None,
                 rounding: str = 'float32') -> None:
        super().__init__(key)
        decode_depth(np.zeros((1, 3), np.uint8), rounding)  # checks it
        self.rounding = rounding
        self.reader = partial(read_depth, rounding=rounding)


@TRANSFORMS.register_module()
class LoadCarlaSemantic(_LoadCarlaFile):
    """Seg PNG (mode 'L') → ``results['gt_seg']`` uint8 [H, W] raw tags 0..27.

    Args:
        key: output key (default ``'gt_seg'``).
    """

    modality, default_key = 'seg', 'gt_seg'

    reader = staticmethod(read_seg)


@TRANSFORMS.register_module()
class LoadCarlaLidar(_LoadCarlaFile):
    """LiDAR ``.npy`` → ``results['lidar_points']`` float32 [N, 4].

    Points are x, y, z, intensity in the sensor frame (mounted at (1.3, 0,
    2.5), yaw -90: +y forward, +x left, z up, ground near z = -2.5).

    Args:
        key: output key (default ``'lidar_points'``).
    """

    modality, default_key = 'lidar', 'lidar_points'

    reader = staticmethod(read_lidar)
