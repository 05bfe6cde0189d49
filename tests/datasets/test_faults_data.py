"""Hostile input, round 2 (issue 22): data that never mixes drives.

The generator writes each town folder whole and refuses one that exists
(``--overwrite`` replaces it whole), the loader checks that consecutive
frames are one drive, seg tags outside the class table are bad data, and
the generator's sizes have limits (docs/data.md#bad-data,
docs/data.md#built-in-world, docs/reliability.md#data).
"""
import contextlib
import io
import json
import math
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mmseg.registry import DATASETS
from test_datasets_bad_data import ROUTE, TOWN

import skge_mm.datasets.carla_transfuser_dataset as dataset_module
import skge_mm.datasets.synthetic.writer as writer
from skge_mm.datasets import CarlaDataError
from skge_mm.datasets.carla_io import read_seg, write_png
from skge_mm.datasets.synthetic import make_synthetic_dataset
from skge_mm.datasets.synthetic_carla_dataset import check_synthetic_options
from skge_mm.testing import load_tool

pytestmark = pytest.mark.fault

REPO = Path(__file__).resolve().parents[2]
_STREAMS = []  # kept open for the loggers that hold them


def run_tool(argv):
    """``(exit status, stderr text)`` of ``make_synthetic_data.main(argv)``
    run in this process."""
    tool = load_tool('make_synthetic_data')
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            tool.main([str(a) for a in argv])
            code = 0
        except SystemExit as exc:
            code = exc.code
    _STREAMS.append((out, err))
    return code, err.getvalue()


def files(root):
    return {p.relative_to(root): p.read_bytes()
            for p in sorted(Path(root).rglob('*')) if p.is_file()}


def build(root, strict=False, routes=(TOWN, ), modalities=(), pipeline=(),
          **kwargs):
    return DATASETS.build(dict(
        type='CarlaTransFuserDataset', data_root=str(root),
        routes=list(routes), pipeline=list(pipeline), strict=strict,
        modalities=modalities, serialize_data=False, **kwargs))


@pytest.fixture
def logs(log_capture):
    return log_capture(dataset_module)


def summary(logs):
    found = [m for m in logs if 'samples from' in m]
    assert len(found) == 1
    return found[0]


# --------------------------------------------------------------------------
# 1. a regeneration never mixes two drives
# --------------------------------------------------------------------------

SMALL = ['--routes', '1', '--no-lidar']


@pytest.mark.parametrize('case', ['existing_town_refused',
                                  'overwrite_replaces_town_whole'])
def test_regenerated_data_never_mixes_drives(tmp_path, case, monkeypatch):
    monkeypatch.setenv('SKGE_MM_CACHE_DIR', str(tmp_path / 'cache'))
    out = tmp_path / 'D'
    assert run_tool([out, '--frames', 8, *SMALL])[0] == 0
    old = files(out)
    route = out / 'Synth01_tiny' / 'routes_synth01_tiny_01_01_00_00_00'
    again = [out, '--frames', 6, '--seed', 1, *SMALL]
    if case == 'existing_town_refused':
        code, err = run_tool(again)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1, err
        assert lines[0].startswith(f'error: {out / "Synth01_tiny"}: exists')
        assert '--overwrite' in lines[0]
        assert files(out) == old  # nothing written
    else:
        assert run_tool([*again, '--overwrite'])[0] == 0
        assert sorted(os.listdir(route / 'measurements')) == [
            f'{i:04d}.json' for i in range(6)]
        assert sorted(os.listdir(out)) == ['Synth01_tiny']  # no temp left
        assert len(build(out, strict=True, modalities=('rgb', ))) == 1


KILLED_WRITER = r'''
import os, signal, sys, time
from skge_mm.utils.atomic_write import atomic_folder
from skge_mm.testing import load_tool
town, when = sys.argv[1], sys.argv[2]
real_rename, renames = os.rename, []
def rename(src, dst):
    renames.append(dst)
    if when == 'between_renames' and len(renames) == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    real_rename(src, dst)
os.rename = rename
with atomic_folder(town, overwrite=True) as tmp:
    os.makedirs(os.path.join(tmp, 'route'))
    for i in range(50):
        with open(os.path.join(tmp, 'route', f'{i:04d}.json'), 'w') as f:
            f.write('new')
    if when == 'mid_write':
        os.kill(os.getpid(), signal.SIGKILL)
'''


@pytest.mark.parametrize('when', ['mid_write', 'between_renames'])
def test_kill_while_replacing_a_town_leaves_the_old_one(tmp_path, when):
    town = tmp_path / 'Synth01_tiny'
    (town / 'route').mkdir(parents=True)
    for i in range(3):
        (town / 'route' / f'{i:04d}.json').write_text('old')
    old = files(town)
    proc = subprocess.run([sys.executable, '-c', KILLED_WRITER, str(town),
                           when], cwd=REPO, timeout=60,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert proc.returncode == -signal.SIGKILL
    left = sorted(os.listdir(tmp_path))
    assert all(n == 'Synth01_tiny' or n.startswith('.') for n in left), left
    assert any(n.endswith('.tmp') for n in left)  # the killed run's temp
    # the next write of the town first puts the old one back, drops the
    # killed run's temp folders, and refuses to replace without overwrite
    from skge_mm.utils.atomic_write import atomic_folder
    with pytest.raises(FileExistsError):
        with atomic_folder(str(town)):
            pass
    assert sorted(os.listdir(tmp_path)) == ['Synth01_tiny']
    assert files(town) == old


def test_make_synthetic_data_shows_routes_written(tmp_path):
    code, err = run_tool([tmp_path / 'D', '--frames', 6, '--routes', 2,
                          '--no-lidar'])
    assert code == 0 and 'route 2/2' in err, err[-500:]


# --------------------------------------------------------------------------
# 2. the loader checks that consecutive frames are one drive
# --------------------------------------------------------------------------

def shift(root, frames, **deltas):
    for frame in frames:
        path = root / TOWN / ROUTE / 'measurements' / f'{frame:04d}.json'
        record = json.loads(path.read_text())
        for key, delta in deltas.items():
            record[key] = (record[key] + delta if delta is not None
                           else math.nan)
        path.write_text(json.dumps(record, indent=4))


# name: (change of frames 6..9, strict field)
BREAKS = {
    'mixed_drives_66m_jump': (dict(x=66.0), 'position'),
    'mixed_drives_heading_flip': (dict(theta=math.pi), 'theta'),
}


@pytest.mark.parametrize('mode', ['strict', 'lenient'])
@pytest.mark.parametrize('case', sorted(BREAKS))
def test_loader_refuses_a_route_mixing_two_drives(meas_root, case, mode,
                                                  logs):
    deltas, field = BREAKS[case]
    shift(meas_root, range(6, 10), **deltas)
    if mode == 'strict':
        with pytest.raises(CarlaDataError) as info:
            build(meas_root, strict=True)
        assert (info.value.reason, info.value.field) == ('drive break',
                                                         field)
        assert info.value.path.endswith(f'{ROUTE}/measurements/0006.json')
        assert '\n' not in str(info.value) and '0005' in str(info.value)
        return
    dataset = build(meas_root)
    # samples 3, 4, 5 have frame 6 in their waypoints: left out
    assert [dataset.get_data_info(i)['frame']
            for i in range(len(dataset))] == [1, 2]
    assert '  drive break: 1 (' in summary(logs)
    for i in range(len(dataset)):
        assert np.abs(dataset.get_data_info(i)['gt_waypoints']).max() < 30


def test_loader_refuses_a_regenerated_route_mix(tmp_path, monkeypatch, logs):
    """The issue's case: a new drive's frames 0..5 beside an old drive's
    6..11 (what a regeneration into the same folder left)."""
    monkeypatch.setenv('SKGE_MM_CACHE_DIR', str(tmp_path / 'cache'))
    make_synthetic_dataset(str(tmp_path / 'old'), num_routes=1,
                           frames_per_route=12, seed=0, lidar=False,
                           progress=False)
    make_synthetic_dataset(str(tmp_path / 'new'), num_routes=1,
                           frames_per_route=6, seed=1, lidar=False,
                           progress=False)
    shutil.copytree(tmp_path / 'new', tmp_path / 'old', dirs_exist_ok=True)
    root = tmp_path / 'old'
    with pytest.raises(CarlaDataError, match='drive break') as info:
        build(root, strict=True, modalities=('rgb', 'seg'))
    assert info.value.path.endswith('_00/measurements/0006.json')
    dataset = build(root, modalities=('rgb', 'seg'))
    assert [dataset.get_data_info(i)['frame']
            for i in range(len(dataset))] == [1, 2, 6, 7]


def test_nan_compass_is_not_a_heading_flip(meas_root):
    shift(meas_root, [5], theta=None)  # NaN theta becomes 0, as in x13
    assert len(build(meas_root, strict=True)) == 5


def test_real_sample_route_is_one_drive(carla_sample_root):
    from skge_mm.datasets.drive_continuity import (MAX_HEADING_CHANGE_RAD,
                                                   MAX_STEP_M, drive_breaks)
    route = next((carla_sample_root / 'Town10_tiny').iterdir())
    meas = [json.loads(p.read_text())
            for p in sorted((route / 'measurements').glob('*.json'))]
    assert len(meas) == 95
    steps = [math.hypot(b['x'] - a['x'], b['y'] - a['y'])
             for a, b in zip(meas, meas[1:])]
    turns = [abs((b['theta'] - a['theta'] + math.pi) % (2 * math.pi) -
                 math.pi) for a, b in zip(meas, meas[1:])]
    # the docs give 3.27 m and 7.9 deg: a wide margin to the limits
    assert max(steps) < MAX_STEP_M / 5
    assert max(turns) < MAX_HEADING_CHANGE_RAD / 5
    assert drive_breaks(list(range(95)), meas) == []
    assert len(build(carla_sample_root, strict=True, routes=['Town10_tiny'],
                     modalities=('rgb', 'depth', 'seg'))) == 90


# --------------------------------------------------------------------------
# 3. seg tags outside the class table
# --------------------------------------------------------------------------

SEG_PIPELINE = [dict(type='LoadCarlaSemantic')]


def _seg_path(root, frame=2):
    return root / TOWN / ROUTE / 'seg_front' / f'{frame:04d}.png'


@pytest.mark.parametrize('mode', ['strict', 'lenient'])
def test_seg_tag_200_outside_the_class_table(synthetic_route_root, mode):
    path = _seg_path(synthetic_route_root)
    tags = read_seg(str(path))
    tags[10, 20] = 200
    write_png(str(path), tags)
    dataset = build(synthetic_route_root, strict=mode == 'strict',
                    modalities=('seg', ), pipeline=SEG_PIPELINE)
    if mode == 'lenient':
        assert dataset.prepare_data(1) is None  # sample 1 = frame 2: left out
        assert dataset.prepare_data(0) is not None
        return
    with pytest.raises(CarlaDataError) as info:
        dataset.prepare_data(1)
    err = info.value
    assert (err.path, err.field) == (str(path), 'tags')
    assert err.reason == 'seg tag outside the class table'
    assert 'tag 200 at row 10, column 20' in str(err)
    assert '\n' not in str(err)


def test_recorder_extra_tags_are_in_the_class_table(synthetic_route_root):
    path = _seg_path(synthetic_route_root)
    tags = read_seg(str(path))
    tags[0, :5] = [23, 24, 25, 26, 27]
    write_png(str(path), tags)
    assert read_seg(str(path))[0, :5].tolist() == [23, 24, 25, 26, 27]


# --------------------------------------------------------------------------
# 4. sizes have limits
# --------------------------------------------------------------------------

SIZE_CASES = {
    'routes_100000000': (['--routes', 100000000], '--routes',
                         'at most 1000 routes per town'),
    'frames_1000000000': (['--frames', 1000000000], '--frames',
                          'at most 10000 frames per route'),
    'total_frames_150000': (['--towns', 'A', 'B', 'C', '--routes', 100,
                             '--frames', 500], '--frames',
                            '150000 frames, at most 100000'),
}


@pytest.fixture
def no_writing(monkeypatch):
    """record_route stubbed: records its calls instead of driving (a second
    call fails the test: the size was not refused)."""
    calls = []

    def record(route_dir, seed, map_seed, frames, *args, **kwargs):
        calls.append(frames)
        assert len(calls) == 1, 'writing started'
        return writer.SyntheticRoute(route_dir, np.zeros((0, 3)))

    monkeypatch.setattr(writer, 'record_route', record)
    return calls


@pytest.mark.parametrize('case', sorted(SIZE_CASES))
def test_generator_size_limits(tmp_path, case, no_writing):
    argv, flag, what = SIZE_CASES[case]
    code, err = run_tool([tmp_path / 'D', *argv])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err[-500:]
    assert lines[0].startswith(f'error: {flag}: ') and what in lines[0]
    assert '--no-size-limit lifts the limit' in lines[0]
    assert no_writing == [] and not (tmp_path / 'D').exists()


def test_no_size_limit_lifts_the_limits(tmp_path, no_writing):
    code, err = run_tool([tmp_path / 'D', '--frames', 10001, '--routes', 1,
                          '--no-size-limit'])
    assert code == 0, err[-500:]
    assert no_writing == [10001]


@pytest.mark.parametrize('options, field', [
    (dict(num_routes=100000000), 'num_routes'),
    (dict(frames_per_route=1000000000), 'frames_per_route'),
], ids=['config_num_routes_100000000', 'config_frames_1000000000'])
def test_synthetic_dataset_config_size_limits(options, field):
    with pytest.raises(ValueError, match=f"field '{field}': at most") as info:
        check_synthetic_options(options, 6)
    assert '--no-size-limit' in str(info.value)
