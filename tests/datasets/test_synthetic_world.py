"""The synthetic world: geometry of the renders, sensors, step API, files."""
import json

import numpy as np
import pytest

from skge_mm.datasets.carla_io import (decode_depth, encode_depth, png_header,
                                       read_depth, read_seg)
from skge_mm.datasets.synthetic import (LidarSensor, PinholeCamera, Renderer,
                                        SyntheticWorld, make_synthetic_dataset)
from skge_mm.datasets.synthetic.geometry import BoxSet
from skge_mm.datasets.synthetic.renderer import _GROUND_RGB

REAL_KEYS = [
    'x', 'y', 'theta', 'speed', 'target_speed', 'x_command', 'y_command',
    'command', 'steer', 'throttle', 'brake', 'weather', 'weather_id',
    'near_node_x', 'near_node_y', 'far_node_x', 'far_node_y',
    'is_vehicle_present', 'is_pedestrian_present', 'is_red_light_present',
    'is_stop_sign_present', 'should_slow', 'should_brake', 'angle',
    'angle_unnorm', 'angle_far_unnorm']


def _ground(x, y):
    """Road (7) for |y| < 3.5 m, sidewalk (8) elsewhere."""
    return np.where(np.abs(y) < 3.5, 7, 8).astype(np.uint8)


@pytest.fixture(scope='module')
def renderer():
    return Renderer(PinholeCamera(), LidarSensor())


@pytest.fixture(scope='module')
def one_box():
    # a 2 m cube, front face 19 m ahead of the ego origin, on the ground
    return BoxSet.from_rows([(20.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 10,
                              0, 0, 200)])


def test_camera_intrinsics():
    cam = PinholeCamera()
    assert cam.focal == pytest.approx(400 / (2 * np.tan(np.radians(50))))
    assert cam.dirs.shape == (300, 400, 3)


def test_box_pixel_has_geometric_depth_and_tag(renderer, one_box):
    rgb, depth, tags = renderer.render_camera((0.0, 0.0, 0.0), one_box,
                                              _ground)
    cam = renderer.camera
    # camera at x = 1.3: front face at planar depth 17.7 m; the ray through
    # row v meets it at height 2.3 - (v + 0.5 - 150) / f * 17.7
    v = int(150 + cam.focal * 1.3 / 17.7)
    assert depth[v, 199] == pytest.approx(17.7, abs=1e-3)
    assert tags[v, 199] == 10
    assert tuple(rgb[v, 199]) != tuple(rgb[v, 10])


def test_ground_pixel_has_geometric_depth_and_tag(renderer, one_box):
    rgb, depth, tags = renderer.render_camera((5.0, 2.0, 0.3), one_box,
                                              _ground)
    cam = renderer.camera
    for v, u in ((250, 50), (290, 380), (200, 200)):
        z = 2.3 * cam.focal / (v + 0.5 - 150)  # planar depth of the ground
        right = z * (u + 0.5 - 200) / cam.focal
        fwd = 1.3 + z
        c, s = np.cos(0.3), np.sin(0.3)
        wx, wy = 5.0 + c * fwd - s * right, 2.0 + s * fwd + c * right
        assert depth[v, u] == pytest.approx(z, rel=1e-5)
        assert tags[v, u] == _ground(np.array(wx), np.array(wy))
        haze = min(z / 400.0, 0.65)
        expected = _GROUND_RGB[tags[v, u]] * (1 - haze) + haze * np.array(
            [190, 205, 225])
        np.testing.assert_allclose(rgb[v, u], expected, atol=1)
    assert depth[0, 0] == 1000.0 and tags[0, 0] == 13  # sky


def test_depth_code_round_trip():
    metres = np.array([0.5, 2.25, 17.7, 300.0, 1000.0], np.float32)
    np.testing.assert_allclose(decode_depth(encode_depth(metres)), metres,
                               atol=1000 / (256**3 - 1))


def test_lidar_hits_ground_and_box(renderer, one_box):
    points = renderer.render_lidar((0.0, 0.0, 0.0), one_box)
    assert points.dtype == np.float32 and points.shape[1] == 4
    assert (points[:, 1] >= -1e-4).all()  # front half: sensor y ahead
    ground = np.abs(points[:, 2] + 2.5) < 1e-3
    assert ground.mean() > 0.5
    # box front face at 19 m, LiDAR at x = 1.3: sensor y = 17.7
    face = (np.abs(points[:, 1] - 17.7) < 1e-3) & (np.abs(points[:, 0]) < 1)
    assert face.sum() > 5
    rng = np.linalg.norm(points[:, :3], axis=1)
    np.testing.assert_allclose(points[:, 3], np.exp(-0.004 * rng), rtol=1e-5)


def test_step_api_drives_with_external_controls():
    world = SyntheticWorld(seed=1, lidar=False)
    obs = world.observe(render=False)
    x0 = obs.pose
    for _ in range(40):
        obs = world.step(dict(steer=0.0, throttle=0.6, brake=0.0),
                         render=False)
    assert obs.speed > 3.0 and obs.tick == 40
    moved = np.hypot(obs.pose[0] - x0[0], obs.pose[1] - x0[1])
    assert moved > 4.0
    for _ in range(40):
        obs = world.step((0.0, 0.0, 1.0), render=False)
    assert obs.speed == 0.0
    obs = world.step((0.0, 0.0, 0.0), render=True)
    assert obs.rgb.shape == (300, 400, 3) and obs.seg.shape == (300, 400)
    assert obs.lidar is None
    control, record = world.expert_control(obs)
    assert list(record) == REAL_KEYS
    assert set(control) == {'steer', 'throttle', 'brake'}


def test_written_files_match_real_formats(tmp_path):
    routes = make_synthetic_dataset(str(tmp_path), num_routes=1,
                                    frames_per_route=3, seed=2,
                                    progress=False)
    route = routes[0].path
    assert png_header(f'{route}/rgb_front/0001.png') == (400, 300, 2)
    assert png_header(f'{route}/depth_front/0001.png') == (400, 300, 2)
    assert png_header(f'{route}/seg_front/0001.png') == (400, 300, 0)
    lidar = np.load(f'{route}/lidar/0002.npy')
    assert lidar.dtype == np.float32 and lidar.shape[1] == 4
    with open(f'{route}/measurements/0002.json') as f:
        record = json.load(f)
    assert list(record) == REAL_KEYS
    assert isinstance(record['brake'], bool)
    assert record['weather_id'] is None
    assert read_seg(f'{route}/seg_front/0001.png').max() <= 27
    assert read_depth(f'{route}/depth_front/0001.png').max() <= 1000.0


def test_json_keys_equal_the_real_files(carla_sample_root):
    real = (carla_sample_root / 'Town10_tiny' /
            'routes_town10_tiny_02_06_08_04_40/measurements/0010.json')
    assert list(json.loads(real.read_text())) == REAL_KEYS


def test_same_seed_writes_identical_files(tmp_path):
    def files(root):
        return {p.relative_to(root): p.read_bytes()
                for p in sorted(root.rglob('*')) if p.is_file()}
    for name in ('a', 'b'):
        make_synthetic_dataset(str(tmp_path / name), num_routes=1,
                               frames_per_route=4, seed=7, progress=False)
    make_synthetic_dataset(str(tmp_path / 'c'), num_routes=1,
                           frames_per_route=4, seed=8, progress=False)
    a, b, c = (files(tmp_path / n) for n in 'abc')
    assert len(a) == 4 * 5 and a == b
    assert a != c
