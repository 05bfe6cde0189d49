"""Fault injection into the dataset: every bad value, file and folder.

Each case is checked in both modes (docs/data.md#bad-data): strict raises
one ``CarlaDataError`` naming the file and the field; lenient leaves the
frames out and names the reason once in the summary log. The base route
has 10 frames: samples are current frames 1..5 (futures f+1..f+3), so a bad
position at frame 3 leaves 2 samples and any other bad value at frame 2
leaves 4.
"""
import json
import math
import os
import shutil

import numpy as np
import pytest
from mmseg.registry import DATASETS
from test_datasets_bad_data import ROUTE, TOWN

import skge_mm.datasets.carla_transfuser_dataset as dataset_module
from skge_mm.datasets import CarlaDataError, PackDrivingInputs
from skge_mm.datasets.carla_io import read_lidar, read_measurements
from skge_mm.datasets.route_index import RouteIndexer
from skge_mm.datasets.synthetic import make_synthetic_dataset

pytestmark = pytest.mark.fault

INF = math.inf

# name: (frame, JSON keys to set, strict reason, strict field, lenient count)
MEASUREMENT_CASES = {
    'x_1e300_inf_in_float32': (3, dict(x=1e300), 'not finite in float32',
                               'x', 2),
    'y_Infinity_token': (3, dict(y=INF), 'not finite in float32', 'y', 2),
    'x_integer_1e400': (3, dict(x=10**400), 'not finite in float32', 'x', 2),
    'x_command_1e300': (2, dict(x_command=1e300), 'not finite in float32',
                        'x_command', 4),
    'x_string_26.18': (3, dict(x='26.18'), 'wrong type', 'x', 2),
    'x_null': (3, dict(x=None), 'wrong type', 'x', 2),
    'y_out_of_range_1e8': (3, dict(y=1e8), 'out of range', 'y', 2),
    'speed_string': (2, dict(speed='3.5'), 'wrong type', 'speed', 4),
    'speed_bool_true': (2, dict(speed=True), 'wrong type', 'speed', 4),
    'speed_-50': (2, dict(speed=-50.0), 'out of range', 'speed', 4),
    'speed_nan': (2, dict(speed=math.nan), 'NaN value', 'speed', 4),
    'theta_1000_rad': (2, dict(theta=1000.0), 'out of range', 'theta', 4),
    'steer_-7': (2, dict(steer=-7.0), 'out of range', 'steer', 4),
    'throttle_1e30': (2, dict(throttle=1e30), 'out of range', 'throttle', 4),
    'throttle_1.5': (2, dict(throttle=1.5), 'out of range', 'throttle', 4),
    'command_float_1e18': (2, dict(command=1e18), 'wrong type', 'command', 4),
    'command_int_1e18': (2, dict(command=10**18), 'out of range', 'command',
                         4),
    'command_9': (2, dict(command=9), 'out of range', 'command', 4),
    'command_bool': (2, dict(command=True), 'wrong type', 'command', 4),
    'brake_string': (2, dict(brake='true'), 'wrong type', 'brake', 4),
    'brake_2': (2, dict(brake=2), 'out of range', 'brake', 4),
    'red_light_5': (2, dict(is_red_light_present=5), 'out of range',
                    'is_red_light_present', 4),
    'stop_sign_list': (2, dict(is_stop_sign_present=[1]), 'wrong type',
                       'is_stop_sign_present', 4),
}
#: values the real files hold, accepted as they are
ACCEPTED = {
    'brake_bool': dict(brake=False), 'flags_bool': dict(
        is_red_light_present=True, is_stop_sign_present=False),
    'speed_int': dict(speed=3), 'steer_edge': dict(steer=-1.0),
    'theta_2pi': dict(theta=2 * math.pi), 'command_void': dict(command=-1),
    'speed_slightly_negative': dict(speed=-0.00047),
}


@pytest.fixture
def root(synthetic_route_root):
    return synthetic_route_root


@pytest.fixture
def logs(log_capture):
    return log_capture(dataset_module)


def build(root, strict=False, modalities=(), pipeline=(), **kwargs):
    # serialize_data=False: mmengine's serialisation runs gc.collect(),
    # 0.5 s per build in a process holding torch
    return DATASETS.build(dict(
        type='CarlaTransFuserDataset', data_root=str(root), routes=[TOWN],
        pipeline=list(pipeline), strict=strict, modalities=modalities,
        serialize_data=False, **kwargs))


def meas_path(root, frame, route=ROUTE):
    return root / TOWN / route / 'measurements' / f'{frame:04d}.json'


def set_keys(root, frame, values):
    path = meas_path(root, frame)
    record = json.loads(path.read_text())
    record.update(values)
    path.write_text(json.dumps(record, indent=4))  # NaN / Infinity tokens
    return path


def summary(logs):
    found = [m for m in logs if 'samples from' in m]
    assert len(found) == 1
    return found[0]


@pytest.mark.parametrize('case', sorted(MEASUREMENT_CASES))
def test_bad_measurement_strict(meas_root, case):
    frame, values, reason, field, _ = MEASUREMENT_CASES[case]
    path = set_keys(meas_root, frame, values)
    with pytest.raises(CarlaDataError) as info:
        read_measurements(str(path))
    assert (info.value.reason, info.value.field) == (reason, field)
    with pytest.raises(CarlaDataError) as info:
        build(meas_root, strict=True)
    assert (info.value.reason, info.value.field) == (reason, field)
    assert info.value.path == str(path) and '\n' not in str(info.value)


@pytest.mark.parametrize('case', sorted(MEASUREMENT_CASES))
def test_bad_measurement_lenient(meas_root, case, logs):
    frame, values, reason, field, expected = MEASUREMENT_CASES[case]
    set_keys(meas_root, frame, values)
    dataset = build(meas_root)
    assert len(dataset) == expected
    assert f'  {reason}: 1 (' in summary(logs)
    for idx in range(len(dataset)):
        info = dataset.get_data_info(idx)
        for key in ('gt_waypoints', 'target_point'):
            assert info[key].dtype == np.float32
            assert np.isfinite(info[key]).all()


@pytest.mark.parametrize('case', sorted(ACCEPTED))
def test_real_file_values_are_accepted(meas_root, case):
    set_keys(meas_root, 2, ACCEPTED[case])
    assert len(build(meas_root, strict=True)) == 5


def test_deeply_nested_json_is_invalid_json(meas_root):
    meas_path(meas_root, 2).write_text('[' * 100000)
    with pytest.raises(CarlaDataError, match='invalid JSON') as info:
        build(meas_root, strict=True)
    assert info.value.field == 'file'


def _short_route(root, name='routes_short'):
    src = root / TOWN / ROUTE
    for folder in os.listdir(src):
        (root / TOWN / name / folder).mkdir(parents=True)
        for frame in range(5):  # one frame short of pred_len + 3
            for f in (src / folder).glob(f'{frame:04d}.*'):
                shutil.copy(f, root / TOWN / name / folder / f.name)


def _loop(path):
    path.unlink() if path.is_file() else shutil.rmtree(path)
    os.symlink(path.name, path)


def _stray_frame(root):
    shutil.copy(meas_path(root, 9), meas_path(root, 2000000))


def _gap(root):
    for folder in os.listdir(root / TOWN / ROUTE):
        for f in (root / TOWN / ROUTE / folder).glob('0008.*'):
            f.unlink()


RGB_3 = (TOWN, ROUTE, 'rgb_front', '0003.png')
# name: (corruption, lenient count, reason, strict field)
STRUCTURE_CASES = {
    'route_shorter_than_horizon': (_short_route, 5,
                                   'route shorter than the horizon',
                                   'frames'),
    'symlink_loop_file': (lambda r: _loop(r.joinpath(*RGB_3)), 4,
                          'symlink loop', 'file'),
    'symlink_loop_sensor_folder': (
        lambda r: _loop(r / TOWN / ROUTE / 'seg_front'), 0, 'symlink loop',
        'folder'),
    'symlink_loop_route': (lambda r: os.symlink(
        'routes_loop', r / TOWN / 'routes_loop'), 5, 'symlink loop',
        'folder'),
    'stray_frame_2000000': (_stray_frame, 5, 'missing frames', 'frames'),
    'gap_in_frame_numbers': (_gap, 3, 'missing frames', 'frames'),
}


@pytest.mark.parametrize('case', sorted(STRUCTURE_CASES))
def test_bad_structure(root, case, logs, monkeypatch):
    corrupt, expected, reason, field = STRUCTURE_CASES[case]
    corrupt(root)
    checked = []
    original = RouteIndexer._check_frame
    monkeypatch.setattr(RouteIndexer, '_check_frame',
                        lambda self, route, frame: checked.append(frame) or
                        original(self, route, frame))
    modalities = ('rgb', 'depth', 'seg')
    if expected == 0:  # nothing usable left: one line, not a raw error
        with pytest.raises(CarlaDataError, match='no samples') as info:
            build(root, modalities=modalities)
        assert reason in str(info.value) and '\n' not in str(info.value)
    else:
        assert len(build(root, modalities=modalities)) == expected
        assert f'  {reason}: ' in summary(logs)
    assert len(checked) <= 25  # only frames that have files are visited
    with pytest.raises(CarlaDataError) as info:
        build(root, strict=True, modalities=modalities)
    assert (info.value.reason, info.value.field) == (reason, field)
    assert '\n' not in str(info.value)


def test_stray_frame_index_lists_the_gap_once(root, logs):
    _stray_frame(root)
    build(root, modalities=('rgb', ))
    text = summary(logs)
    assert 'missing frames: 1 (' in text and '0010.json [frames]' in text
    with pytest.raises(CarlaDataError, match=r'0010\.\.1999999') as info:
        build(root, strict=True, modalities=('rgb', ))
    assert info.value.reason == 'missing frames'


def test_only_short_routes_is_one_line_not_a_raw_value_error(root, logs):
    make_synthetic_dataset(str(root), num_routes=1, frames_per_route=4,
                           seed=1, towns=('Synth02_tiny', ), progress=False)
    with pytest.raises(CarlaDataError) as info:
        DATASETS.build(dict(type='CarlaTransFuserDataset',
                            data_root=str(root), routes=['Synth02_tiny'],
                            serialize_data=False))
    message = str(info.value)
    assert info.value.reason == 'no samples' and '\n' not in message
    assert 'route shorter than the horizon: 1' in message
    assert 'needs at least 6 frames' in message


def test_lidar_not_finite_at_load_time(root, logs):
    path = root / TOWN / ROUTE / 'lidar' / '0002.npy'
    points = np.load(path).astype(np.float64)
    points[0, 0] = 1e300  # finite in float64, inf in float32
    np.save(path, points)
    with pytest.raises(CarlaDataError) as info:
        read_lidar(str(path))
    assert (info.value.reason, info.value.field) == ('not finite in float32',
                                                     'points')
    pipeline = [dict(type='LoadCarlaLidar'), dict(type='LidarToHistogram'),
                dict(type='PackDrivingInputs')]
    lenient = build(root, modalities=('lidar', ), pipeline=pipeline)
    assert lenient.prepare_data(1) is None  # sample 1 = frame 2
    strict = build(root, strict=True, modalities=('lidar', ),
                   pipeline=pipeline)
    with pytest.raises(CarlaDataError, match='0002.npy'):
        strict.prepare_data(1)


@pytest.mark.parametrize('key, value', [
    ('target_point', np.array([1e300, 0.0])),
    ('gt_waypoints', np.full((3, 2), np.nan)),
    ('speed', math.inf), ('gt_steer', math.nan),
    ('depth', np.full((4, 4), np.inf, np.float32)),
])
def test_pack_rejects_what_is_not_finite_in_float32(key, value):
    results = dict(route=ROUTE, frame=7, paths=dict(
        measurements='/d/measurements/0007.json', depth='/d/depth/0007.png'))
    results[key] = value
    with pytest.raises(CarlaDataError) as info:
        PackDrivingInputs()(results)
    assert info.value.field == key
    assert info.value.reason == 'not finite in float32'
    where = 'depth' if key == 'depth' else 'measurements'
    assert info.value.path == results['paths'][where]
    del results['paths']
    with pytest.raises(CarlaDataError, match=f'{ROUTE}/frame 7'):
        PackDrivingInputs()(results)
