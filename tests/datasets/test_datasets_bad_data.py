"""Every bad-data case, lenient and strict, on tiny synthetic routes.

The base route has 10 frames: samples use current frames 1..5 with futures
f+1..f+3, so a bad input file drops one sample and a bad position drops
every sample that needs it.
"""
import json
import os
import stat

import cv2
import numpy as np
import pytest
from mmseg.registry import DATASETS

from skge_mm.datasets import CarlaDataError
from skge_mm.datasets.route_index import CACHE_NAME, RouteIndexer

TOWN = 'Synth01_tiny'
ROUTE = 'routes_synth01_tiny_01_01_00_00_00'
PIPELINE = [dict(type='LoadCarlaRGB'), dict(type='LoadCarlaDepth'),
            dict(type='LoadCarlaSemantic'), dict(type='CarlaCenterCrop'),
            dict(type='PackDrivingInputs')]


@pytest.fixture
def root(synthetic_route_root):
    return synthetic_route_root


@pytest.fixture
def logs(log_capture):
    """Messages the dataset logs."""
    import skge_mm.datasets.carla_transfuser_dataset as module
    return log_capture(module)


def build(root, strict=False, **kwargs):
    return DATASETS.build(dict(
        type='CarlaTransFuserDataset', data_root=str(root), routes=[TOWN],
        pipeline=PIPELINE, strict=strict,
        modalities=('rgb', 'depth', 'seg', 'lidar'), **kwargs))


def route_file(root, folder, frame, ext):
    return root / TOWN / ROUTE / folder / f'{frame:04d}.{ext}'


def edit_json(root, frame, fn):
    path = route_file(root, 'measurements', frame, 'json')
    record = json.loads(path.read_text())
    fn(record)
    path.write_text(json.dumps(record, indent=4))  # writes NaN as NaN


def truncate(path, keep=0.5):
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])


def write_small_seg(path):
    cv2.imwrite(str(path), np.zeros((150, 200), np.uint8))


CASES = {
    # name: (corruption, lenient sample count, strict reason, strict field)
    'truncated_png': (lambda r: truncate(route_file(r, 'rgb_front', 3,
                                                    'png')),
                      4, 'unreadable file', 'file'),
    'truncated_npy': (lambda r: truncate(route_file(r, 'lidar', 2, 'npy')),
                      4, 'unreadable file', 'file'),
    'missing_file': (lambda r: route_file(r, 'depth_front', 4,
                                          'png').unlink(),
                     4, 'missing file', 'file'),
    'missing_json': (lambda r: route_file(r, 'measurements', 6,
                                          'json').unlink(),
                     2, 'missing file', 'file'),
    'missing_key_theta': (lambda r: edit_json(r, 2, lambda j: j.pop(
        'theta')), 4, 'missing JSON key', 'theta'),
    'missing_key_x': (lambda r: edit_json(r, 4, lambda j: j.pop('x')),
                      1, 'missing JSON key', 'x'),
    'nan_x': (lambda r: edit_json(r, 3, lambda j: j.update(x=float('nan'))),
              2, 'NaN position', 'x'),
    'invalid_json': (lambda r: route_file(r, 'measurements', 5,
                                          'json').write_text('{"x": 1,'),
                     1, 'invalid JSON', 'file'),
    'wrong_image_size': (lambda r: write_small_seg(route_file(
        r, 'seg_front', 2, 'png')), 4, 'wrong image size', 'size'),
    'empty_route_folder': (lambda r: (r / TOWN / 'routes_empty').mkdir(),
                           5, 'empty route', 'frames'),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_bad_data_lenient_leaves_frames_out(root, case, logs):
    corrupt, expected, reason, _ = CASES[case]
    corrupt(root)
    dataset = build(root)
    assert len(dataset) == expected
    summaries = [m for m in logs if 'samples from' in m]
    assert len(summaries) == 1 and reason in summaries[0]
    for idx in range(len(dataset)):
        assert dataset[idx]['inputs']['rgb'].shape == (3, 256, 256)


@pytest.mark.parametrize('case', sorted(CASES))
def test_bad_data_strict_raises_naming_file_and_field(root, case):
    corrupt, _, reason, field = CASES[case]
    corrupt(root)
    with pytest.raises(CarlaDataError) as info:
        build(root, strict=True)
    assert info.value.reason == reason and info.value.field == field
    assert str(root / TOWN) in info.value.path
    assert field in str(info.value) and info.value.path in str(info.value)


@pytest.mark.parametrize('strict', [False, True])
def test_nan_theta_becomes_zero(root, strict):
    edit_json(root, 2, lambda j: j.update(theta=float('nan')))
    assert 'NaN' in route_file(root, 'measurements', 2, 'json').read_text()
    dataset = build(root, strict=strict)
    assert len(dataset) == 5
    info = dataset.get_data_info(1)  # current frame 2
    cur = json.loads(route_file(root, 'measurements', 2, 'json').read_text())
    nxt = json.loads(route_file(root, 'measurements', 3, 'json').read_text())
    d = np.array([nxt['x'] - cur['x'], nxt['y'] - cur['y']])
    # theta = 0: Rot(pi/2)^T d = (d_y, -d_x)
    np.testing.assert_allclose(info['gt_waypoints'][0], [d[1], -d[0]],
                               atol=1e-5)


@pytest.mark.parametrize('strict', [False, True])
def test_stray_files_are_ignored(root, strict):
    (root / TOWN / 'x13_rgb_dep_vel_nxr_ctrl_ts_1_3.npy').write_bytes(b'x')
    (root / TOWN / 'notes.txt').write_text('hello')
    (root / TOWN / ROUTE / 'rgb_front' / '.DS_Store').write_bytes(b'\0')
    (root / TOWN / ROUTE / 'rgb_front' / 'old 0001.png').write_bytes(b'')
    (root / TOWN / ROUTE / 'topdown').mkdir()
    assert len(build(root, strict=strict)) == 5


def test_corrupt_at_load_time_returns_none_and_refetches(root, logs):
    dataset = build(root)
    strict = build(root, strict=True)
    assert len(dataset) == len(strict) == 5
    bad = route_file(root, 'rgb_front', 3, 'png')  # sample index 2
    bad.write_bytes(b'\x89PNG\r\n\x1a\n' + b'\0' * 64)
    assert dataset.prepare_data(2) is None
    assert dataset.prepare_data(2) is None
    assert dataset[2]['data_samples'].frame != 3  # mmengine refetched
    assert len([m for m in logs if str(bad) in m]) == 1  # logged once
    with pytest.raises(CarlaDataError, match='0003.png'):
        strict.prepare_data(2)


def test_corrupt_at_load_time_in_test_mode_gives_next(root):
    dataset = build(root, test_mode=True)
    route_file(root, 'rgb_front', 3, 'png').write_bytes(b'junk')
    assert dataset[2]['data_samples'].frame == 4


def test_cache_reused_then_rebuilt_when_route_changes(root, monkeypatch):
    assert len(build(root)) == 5
    assert (root / TOWN / CACHE_NAME).is_file()

    def no_build(self, routes):
        raise AssertionError('index rebuilt although nothing changed')
    with monkeypatch.context() as patch:
        patch.setattr(RouteIndexer, '_build', no_build)
        assert len(build(root)) == 5
    route_file(root, 'seg_front', 5, 'png').unlink()
    assert len(build(root)) == 4


def test_read_only_data_root_caches_elsewhere(root, tmp_path):
    town = root / TOWN
    mode = town.stat().st_mode
    os.chmod(town, stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    try:
        assert len(build(root, cache_dir=str(tmp_path / 'fallback'))) == 5
        assert not (town / CACHE_NAME).exists()
        assert len(list((tmp_path / 'fallback').glob('*.json'))) == 1
    finally:
        os.chmod(town, mode)


def test_missing_town_folder(root):
    dataset = DATASETS.build(dict(type='CarlaTransFuserDataset',
                                  data_root=str(root),
                                  routes=[TOWN, 'Town99_long']))
    assert len(dataset) == 5
    with pytest.raises(CarlaDataError, match='Town99_long'):
        DATASETS.build(dict(type='CarlaTransFuserDataset',
                            data_root=str(root), routes=['Town99_long'],
                            strict=True))
