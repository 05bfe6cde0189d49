"""Synthetic data through the real loader: waypoints vs the true poses."""
from pathlib import Path

import numpy as np
import pytest
from mmengine.config import Config
from mmseg.registry import DATASETS

from skge_mm.datasets.synthetic import make_synthetic_dataset

REPO = Path(__file__).resolve().parents[2]
PIPELINE = [dict(type='LoadCarlaRGB'), dict(type='LoadCarlaDepth'),
            dict(type='LoadCarlaSemantic'), dict(type='LoadCarlaLidar'),
            dict(type='LidarToHistogram'), dict(type='CarlaCenterCrop'),
            dict(type='PackDrivingInputs')]


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv('SKGE_MM_CACHE_DIR', str(tmp_path / 'cache'))


def _true_ego_frame(poses: np.ndarray, frame: int, k: int) -> np.ndarray:
    """Future world position in the ego frame from the simulator's own
    pose: (right, -forward)."""
    x, y, yaw = poses[frame]
    d = poses[frame + k, :2] - (x, y)
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    right = np.array([-np.sin(yaw), np.cos(yaw)])
    return np.array([d @ right, -(d @ fwd)])


@pytest.mark.slow
def test_dataset_waypoints_equal_true_future_positions(tmp_path):
    routes = make_synthetic_dataset(str(tmp_path), num_routes=1,
                                    frames_per_route=14, seed=3,
                                    progress=False)
    dataset = DATASETS.build(dict(
        type='CarlaTransFuserDataset', data_root=str(tmp_path),
        routes=['Synth01_tiny'], pipeline=PIPELINE,
        modalities=('rgb', 'depth', 'seg', 'lidar')))
    assert len(dataset) == 14 - 5
    poses = routes[0].poses
    moved = 0.0
    for idx in range(len(dataset)):
        sample = dataset[idx]['data_samples']
        truth = np.stack([_true_ego_frame(poses, sample.frame, k)
                          for k in (1, 2, 3)])
        np.testing.assert_allclose(sample.gt_waypoints.numpy(), truth,
                                   atol=0.01)
        moved = max(moved, float(np.abs(truth).max()))
        assert np.isfinite(sample.target_point.numpy()).all()
    assert moved > 1.0  # the ego really drove


@pytest.mark.slow
def test_synthetic_dataset_generates_when_missing(tmp_path):
    root = tmp_path / 'synthetic'
    dataset = DATASETS.build(dict(
        type='SyntheticCarlaDataset', data_root=str(root),
        routes=['Synth09_tiny'], pipeline=PIPELINE[:3] + PIPELINE[-2:],
        synthetic=dict(num_routes=2, frames_per_route=8, seed=1,
                       lidar=False)))
    assert len(dataset) == 2 * (8 - 5)
    assert (root / 'Synth09_tiny').is_dir()
    out = dataset[0]
    assert out['inputs']['rgb'].shape == (3, 256, 256)
    assert out['inputs']['depth'].shape == (1, 256, 256)
    assert 'lidar' not in out['inputs']


def test_synthetic_config_builds(tmp_path):
    cfg = Config.fromfile(str(REPO / 'configs/_base_/datasets/'
                              'synthetic_world.py'))
    dataset_cfg = cfg.val_dataloader.dataset.copy()
    dataset_cfg.data_root = str(tmp_path)
    dataset_cfg.synthetic = dict(num_routes=1, frames_per_route=7, seed=0,
                                 lidar=False)
    dataset = DATASETS.build(dataset_cfg)
    assert len(dataset) == 2 and dataset.test_mode
    assert cfg.train_dataloader.collate_fn.type == 'pseudo_collate'
    assert cfg.train_dataloader.dataset.type == 'SyntheticCarlaDataset'
