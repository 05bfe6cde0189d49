"""x13's centre crop of the CARLA camera images.

See docs/data.md#input-normalisation.
"""
import warnings
from typing import Sequence

from mmcv.transforms import BaseTransform
from mmseg.registry import TRANSFORMS


@TRANSFORMS.register_module()
class CarlaCenterCrop(BaseTransform):
    """Exact centre crop of every image key to ``size`` × ``size``.

    Start row ``H // 2 - size // 2``, start column ``W // 2 - size // 2``:
    for x13's 400×300 images and size 256, rows 22..277 and columns
    72..327. No resizing. Works on [H, W] and [H, W, C] arrays; keys that
    are absent are skipped. Sets ``results['img_shape']``.

    Args:
        size: output side in pixels (256).
        keys: results keys to crop.
    """

    def __init__(self, size: int = 256,
                 keys: Sequence[str] = ('rgb', 'depth', 'gt_seg')) -> None:
        self.size = size
        self.keys = tuple(keys)

    def transform(self, results: dict) -> dict:
        for key in self.keys:
            if key not in results:
                continue
            img = results[key]
            height, width = img.shape[:2]
            if height < self.size or width < self.size:
                raise ValueError(f'{type(self).__name__}: {key!r} is '
                                 f'{width}x{height}, smaller than '
                                 f'{self.size}')
            top = height // 2 - self.size // 2
            left = width // 2 - self.size // 2
            results[key] = img[top:top + self.size, left:left + self.size]
            results['img_shape'] = (self.size, self.size)
        return results

    def __repr__(self) -> str:
        return f'{type(self).__name__}(size={self.size}, keys={self.keys})'


@TRANSFORMS.register_module()
class CenterCrop256(CarlaCenterCrop):
    """Deprecated name of :class:`CarlaCenterCrop` (it crops to any
    ``size``); same arguments and output. Warns once per process."""

    _warned = False

    def __init__(self, *args, **kwargs) -> None:
        if not CenterCrop256._warned:
            CenterCrop256._warned = True
            warnings.warn(
                "transform 'CenterCrop256' is deprecated: use "
                "dict(type='CarlaCenterCrop', size=...) (same arguments)",
                FutureWarning, stacklevel=2)
        super().__init__(*args, **kwargs)
