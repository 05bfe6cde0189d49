"""Shared fixtures: the mmseg default scope and the real sample data."""
import os
from pathlib import Path

import pytest

import skge_mm  # noqa: F401  (installs the mmcv._ext stand-in, registers all)

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(
    os.environ.get('SKGE_SHARED_DATA', REPO_ROOT.parent / 'shared' / 'data'))


@pytest.fixture(autouse=True)
def _mmseg_scope():
    """Build components outside a Runner the way configs do."""
    from mmengine.registry import init_default_scope
    init_default_scope('mmseg')


@pytest.fixture(scope='session')
def driving_batch():
    """:func:`skge_mm.testing.fake_driving_batch`, the shared fake batch.

    Call it: ``driving_batch(batch_size=2, size=256, seed=0, with_gt=True,
    with_lidar=False)`` returns a ``pseudo_collate``-style batch.
    """
    from skge_mm.testing import fake_driving_batch
    return fake_driving_batch


def _shared(sub: str) -> Path:
    path = SHARED_DATA / sub
    if not path.is_dir():
        pytest.skip(f'real sample data not found at {path} '
                    '(set SKGE_SHARED_DATA to its folder to run this test)')
    return path


@pytest.fixture
def carla_sample_root() -> Path:
    """``../shared/data/carla_sample`` (holds ``Town10_tiny/<route>/``)."""
    return _shared('carla_sample')


@pytest.fixture
def carla_sample_extras_root() -> Path:
    """``../shared/data/carla_sample_extras`` (frame 0010 extra modalities)."""
    return _shared('carla_sample_extras')


@pytest.fixture
def eval_vectors_root() -> Path:
    """``../shared/data/carla_eval_test_vectors`` (a real results file)."""
    return _shared('carla_eval_test_vectors')
