"""CarlaCenterCrop: x13's exact 256 centre crop, and its deprecated alias."""
import warnings

import numpy as np
import pytest
from mmseg.registry import TRANSFORMS

from skge_mm.datasets.transforms import crop


def _results():
    rgb = np.arange(300 * 400 * 3, dtype=np.int64).reshape(300, 400, 3)
    depth = np.arange(300 * 400, dtype=np.float32).reshape(300, 400)
    return dict(rgb=rgb, depth=depth)


def test_crop_takes_rows_22_to_277_and_cols_72_to_327():
    src = _results()
    out = TRANSFORMS.build(dict(type='CarlaCenterCrop'))(_results())
    assert out['rgb'].shape == (256, 256, 3)
    assert out['img_shape'] == (256, 256)
    np.testing.assert_array_equal(out['rgb'], src['rgb'][22:278, 72:328])
    np.testing.assert_array_equal(out['depth'], src['depth'][22:278, 72:328])


def test_crop_refuses_an_image_smaller_than_the_crop():
    with pytest.raises(ValueError, match="'rgb' is 100x100, smaller"):
        TRANSFORMS.build(dict(type='CarlaCenterCrop'))(
            dict(rgb=np.zeros((100, 100, 3))))


def test_old_name_warns_once_and_crops_the_same(monkeypatch):
    monkeypatch.setattr(crop.CenterCrop256, '_warned', False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        old = TRANSFORMS.build(dict(type='CenterCrop256', size=128))
        TRANSFORMS.build(dict(type='CenterCrop256'))
    deprecations = [w for w in caught if w.category is FutureWarning]
    assert len(deprecations) == 1
    assert 'CarlaCenterCrop' in str(deprecations[0].message)
    new = TRANSFORMS.build(dict(type='CarlaCenterCrop', size=128))
    np.testing.assert_array_equal(old(_results())['rgb'],
                                  new(_results())['rgb'])
