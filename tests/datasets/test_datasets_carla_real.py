"""CarlaTransFuserDataset on the real route in ../shared/data/carla_sample."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from mmengine.config import Config
from mmseg.registry import DATASETS

from skge_mm.structures import stack_driving_targets

REPO = Path(__file__).resolve().parents[2]
ROUTE = 'routes_town10_tiny_02_06_08_04_40'
FULL_PIPELINE = [
    dict(type='LoadCarlaRGB'), dict(type='LoadCarlaDepth'),
    dict(type='LoadCarlaSemantic'), dict(type='LoadCarlaLidar'),
    dict(type='LidarToHistogram'), dict(type='CarlaCenterCrop'),
    dict(type='PackDrivingInputs')]


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv('SKGE_MM_CACHE_DIR', str(tmp_path / 'cache'))


@pytest.fixture
def real_dataset(carla_sample_root):
    return DATASETS.build(dict(
        type='CarlaTransFuserDataset', data_root=str(carla_sample_root),
        routes=['Town10_tiny'], pipeline=FULL_PIPELINE,
        modalities=('rgb', 'depth', 'seg', 'lidar')))


def _x13_reference(route_dir: Path, frame: int):
    """x13's own formulas, written out independently.

    See docs/data.md#ego-frame.
    """
    def load(k):
        return json.loads((route_dir / 'measurements' / f'{k:04d}.json')
                          .read_text())
    cur = load(frame)
    theta = 0.0 if np.isnan(cur['theta']) else cur['theta']
    p_e = np.array([cur['x'], cur['y']])

    def rot(a):
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    wps = [rot(np.pi / 2 - theta) @
           (p_e - np.array([load(k)['x'], load(k)['y']]))
           for k in range(frame + 1, frame + 4)]
    cmd = np.array([cur['x_command'], cur['y_command']])
    tp = rot(np.pi / 2 + theta).T @ (cmd - p_e)
    return np.array(wps), tp, cur


def test_real_route_samples_shapes_and_dtypes(real_dataset):
    assert len(real_dataset) == 95 - 5
    for idx in (0, 45, 89):
        out = real_dataset[idx]
        inputs, sample = out['inputs'], out['data_samples']
        assert inputs['rgb'].shape == (3, 256, 256)
        assert inputs['rgb'].dtype == torch.uint8
        assert inputs['depth'].shape == (1, 256, 256)
        assert inputs['depth'].dtype == torch.float32
        assert inputs['lidar'].shape == (2, 256, 256)
        assert sample.gt_seg.shape == (256, 256)
        assert sample.gt_seg.dtype == torch.int64
        assert 'gt_seg_onehot' not in sample  # gt_seg is the only seg GT
        assert stack_driving_targets([sample])['seg'].shape == (
            1, 23, 256, 256)
        assert sample.gt_waypoints.shape == (3, 2)
        assert sample.target_point.shape == (2,)
        assert sample.frame == idx + 1 and sample.route == ROUTE
        assert set(sample.paths) == {'rgb', 'depth', 'seg', 'lidar',
                                     'measurements'}
        for key in ('speed', 'gt_steer', 'gt_throttle', 'gt_brake',
                    'gt_red_light', 'gt_stop_sign'):
            assert isinstance(getattr(sample, key), float)
        assert isinstance(sample.command, int)


def test_real_route_depth_and_tags(real_dataset):
    out = real_dataset[9]  # frame 0010
    depth = out['inputs']['depth']
    assert 1.0 < float(depth.min()) and float(depth.max()) <= 1000.0
    tags = set(out['data_samples'].gt_seg.unique().tolist())
    assert {1, 7, 13} <= tags and max(tags) <= 27  # building, road, sky
    onehot = stack_driving_targets([out['data_samples']])['seg'][0]
    assert int(onehot.sum()) == int((out['data_samples'].gt_seg < 23).sum())
    assert ((onehot.sum(0) == 1) == (out['data_samples'].gt_seg < 23)).all()


def test_real_route_depth_decoding_matches_formula(carla_sample_root):
    import cv2

    from skge_mm.datasets.carla_io import read_depth
    path = carla_sample_root / 'Town10_tiny' / ROUTE / 'depth_front/0010.png'
    bgr = cv2.imread(str(path)).astype(np.float64)  # x13 reads BGR
    x13 = bgr @ np.array([65536.0, 256.0, 1.0]) / (256**3 - 1) * 1000
    np.testing.assert_allclose(read_depth(str(path)), x13, rtol=1e-6)


def test_real_route_waypoints_and_target_point(real_dataset,
                                               carla_sample_root):
    route_dir = carla_sample_root / 'Town10_tiny' / ROUTE
    for idx in (0, 17, 40, 63, 89):
        sample = real_dataset[idx]['data_samples']
        wps, tp, cur = _x13_reference(route_dir, idx + 1)
        np.testing.assert_allclose(sample.gt_waypoints.numpy(), wps,
                                   atol=1e-5)
        np.testing.assert_allclose(sample.target_point.numpy(), tp,
                                   atol=1e-4)
        assert sample.gt_brake == float(cur['brake'])
        assert sample.command == cur['command']
        assert sample.speed == pytest.approx(cur['speed'])


def test_real_route_lidar_histogram_matches_tf2021(carla_sample_root):
    from mmseg.registry import TRANSFORMS
    points = np.load(carla_sample_root / 'Town10_tiny' / ROUTE /
                     'lidar/0010.npy')
    hist = TRANSFORMS.build(dict(type='LidarToHistogram'))(
        dict(lidar_points=points))['lidar']
    flipped = points.astype(np.float64).copy()
    flipped[:, 1] *= -1
    xbins = np.linspace(-32, 33, 257)
    ybins = np.linspace(-32, 0, 257)
    for channel, mask in enumerate((flipped[:, 2] <= -2.0,
                                    flipped[:, 2] > -2.0)):
        ref = np.histogramdd(flipped[mask, :2], bins=(xbins, ybins))[0]
        np.testing.assert_allclose(hist[channel], np.minimum(ref, 5) / 5)
    assert hist[0].sum() > 10 and hist[1].sum() > 10


def test_real_route_loads_through_config(carla_sample_root):
    cfg = Config.fromfile(str(REPO / 'configs/_base_/datasets/'
                              'carla_sample.py'))
    for split in ('train_dataloader', 'val_dataloader', 'test_dataloader'):
        loader = cfg[split]
        assert loader.collate_fn.type == 'pseudo_collate'
        dataset_cfg = loader.dataset.copy()
        dataset_cfg.data_root = str(carla_sample_root)  # cwd-independent
        dataset = DATASETS.build(dataset_cfg)
        assert len(dataset) == 90
    batch = [dataset[0], dataset[1]]
    from mmengine.dataset import pseudo_collate
    collated = pseudo_collate(batch)
    assert len(collated['inputs']['rgb']) == 2


def test_real_route_cache_written_to_fallback(carla_sample_root, tmp_path):
    DATASETS.build(dict(type='CarlaTransFuserDataset',
                        data_root=str(carla_sample_root),
                        routes=['Town10_tiny'],
                        cache_dir=str(tmp_path / 'fallback')))
    caches = list((tmp_path / 'fallback').glob('Town10_tiny-*.json'))
    assert len(caches) == 1
    assert not (carla_sample_root / 'Town10_tiny' /
                'skge_mm_index.json').exists()
