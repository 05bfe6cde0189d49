"""Driving panels: camera / BEV geometry, palette colours, picture content."""
import math

import cv2
import numpy as np
import pytest
import torch
from mmseg.registry import MODELS

from skge_mm.datasets.synthetic.sensors import PinholeCamera
from skge_mm.structures import CARLA_PALETTE, DrivingDataSample
from skge_mm.visualization import (X13_FRONT_CAMERA, colorize_bev,
                                   colorize_scores, colorize_tags,
                                   draw_driving_panel, ego_to_bev,
                                   prediction_bev, project_to_crop, save_png,
                                   stamp_warnings)
from skge_mm.visualization.seg_colors import BEV_PAINT_ORDER

FOCAL = 400 / (2 * math.tan(math.radians(50)))  # 167.82 px
ROAD, VEHICLE, PEDESTRIAN = 7, 10, 4


def test_projection_of_points_ahead_matches_pinhole_geometry():
    # 2 m ahead of the ego: 0.7 m in front of the camera, far below the crop
    # (the crop sees the ground only from ~3 m in front of the camera)
    two_m = project_to_crop([[0.0, -2.0]])[0]
    assert two_m == pytest.approx([127.5, 127.5 + FOCAL * 2.3 / 0.7])
    assert two_m[1] == pytest.approx(678.91, abs=0.01)
    # 10 m in front of the camera and 1 m to the right: inside the crop
    u, v = project_to_crop(torch.tensor([[1.0, -11.3]]))[0]
    assert (u, v) == pytest.approx((127.5 + FOCAL * 0.1, 127.5 + FOCAL * 0.23))
    assert (u, v) == pytest.approx((144.28, 166.10), abs=0.01)
    # far away on the axis → the principal point (horizon at the centre)
    horizon = project_to_crop([[0.0, -1e6]])[0]
    assert horizon == pytest.approx([127.5, 127.5], abs=1e-3)


def test_points_behind_the_camera_are_skipped():
    uv = project_to_crop([[0.0, 0.0], [0.5, -1.35], [0.0, 5.0], [0.0, -8.0]])
    assert np.isnan(uv[:3]).all()  # ego origin is 1.3 m behind the camera
    assert np.isfinite(uv[3]).all()


def test_projection_inverts_the_synthetic_camera_rays():
    """Ground hits of the renderer's rays project back to their pixels."""
    camera = PinholeCamera()
    rows = np.array([200, 230, 277])  # full-image rows below the horizon
    cols = np.array([72, 200, 327])  # crop columns 0, 128, 255
    rays = camera.dirs[rows, cols].astype(np.float64)  # local x fwd, y right
    t = camera.mount[2] / -rays[:, 2]  # ray parameter where z = 0
    local = camera.mount + t[:, None] * rays
    ego = np.stack([local[:, 1], -local[:, 0]], axis=1)  # +x right, -y fwd
    uv = project_to_crop(ego)
    np.testing.assert_allclose(uv, np.stack([cols - 72, rows - 22], 1),
                               atol=1e-6)
    assert X13_FRONT_CAMERA.crop_offset == (22, 72)


def test_bev_pixels_follow_the_sdc_cell_formula():
    np.testing.assert_allclose(
        ego_to_bev([[0, 0], [32, -64], [-32, 0], [0, -32]]),
        [[127.5, 255], [255, 0], [0, 255], [127.5, 127.5]])
    # the same cells as SDCBEV for a ground point at depth Z, lateral X
    sdc = MODELS.build(dict(type='SDCBEV', mode='calibrated'))
    depth = torch.tensor([[[5.0, 12.5, 40.0, 63.0]]]).expand(1, 4, 4)
    row, col = sdc.cell_indices(depth.reshape(1, 1, 4, 4)[:, 0])
    x_ratio = (torch.arange(-2, 2) / sdc.fx).expand(4, 4)
    ego = torch.stack([depth[0] * x_ratio, -depth[0]], -1).reshape(-1, 2)
    expected = np.round(ego_to_bev(ego))
    np.testing.assert_array_equal(expected[:, 0], col.reshape(-1).numpy())
    np.testing.assert_array_equal(expected[:, 1], row.reshape(-1).numpy())


def test_palette_colours():
    tags = torch.tensor([[ROAD, 23, 26, 27], [0, 22, 99, VEHICLE]])
    rgb = colorize_tags(tags)
    assert rgb.dtype == np.uint8 and rgb.shape == (2, 4, 3)
    expect = [[ROAD, 18, 12, 6], [0, 22, 0, VEHICLE]]
    np.testing.assert_array_equal(rgb, np.asarray(CARLA_PALETTE)[expect])
    scores = torch.zeros(23, 2, 2)
    scores[PEDESTRIAN, 0] = 1.0
    scores[ROAD, 1] = 0.6
    np.testing.assert_array_equal(
        colorize_scores(scores)[:, 0], [CARLA_PALETTE[PEDESTRIAN],
                                        CARLA_PALETTE[ROAD]])
    with pytest.raises(ValueError, match=r'\[23, H, W\]'):
        colorize_scores(torch.zeros(3, 2, 2))


def test_bev_colours_paint_important_classes_on_top():
    assert sorted(BEV_PAINT_ORDER) == list(range(1, 23))
    grid = torch.zeros(25, 2, 2)  # 23 classes + 2 LiDAR channels
    grid[[ROAD, VEHICLE], 0, 0] = 1.0
    grid[ROAD, 0, 1] = 1.0
    grid[23:, 1, 1] = 1.0  # LiDAR only: not drawn
    rgb = colorize_bev(grid)
    assert tuple(rgb[0, 0]) == CARLA_PALETTE[VEHICLE]
    assert tuple(rgb[0, 1]) == CARLA_PALETTE[ROAD]
    assert not rgb[1].any()


def make_prediction(size: int = 256) -> DrivingDataSample:
    """Road everywhere in GT, vehicles predicted, a straight drive."""
    sample = DrivingDataSample(metainfo=dict(route='route_a', town='T',
                                             frame=7, paths={}))
    pred_seg = torch.zeros(23, size, size)
    pred_seg[VEHICLE] = 0.9
    waypoints = torch.tensor([[0.0, -6.0], [0.2, -9.0], [0.5, -12.0]])
    sample.set_data(dict(
        gt_seg=torch.full((size, size), ROAD), gt_waypoints=waypoints,
        target_point=torch.tensor([3.0, -20.0]), speed=6.0, gt_steer=0.1,
        gt_throttle=0.5, gt_brake=0.0, gt_red_light=1.0, gt_stop_sign=0.0,
        command=4, pred_seg=pred_seg, pred_waypoints=waypoints + 0.5,
        pred_steer=torch.tensor(-0.3), pred_throttle=torch.tensor(0.4),
        pred_brake=torch.tensor(0.2), pred_red_light=torch.tensor(0.8),
        pred_stop_sign=torch.tensor(0.1)))
    return sample


def _count(image: np.ndarray, rgb) -> int:
    return int(np.all(image == np.asarray(rgb, np.uint8), axis=-1).sum())


@pytest.fixture(scope='module')
def panel_parts():
    sample = make_prediction()
    rgb = torch.zeros(3, 256, 256, dtype=torch.uint8)
    rgb[2] = 255  # pure blue camera picture
    sdc = MODELS.build(dict(type='SDCBEV'))
    grid = prediction_bev(torch.nn.Module(), sample, torch.ones(1, 256, 256))
    assert grid is None  # a model without an sdc module
    model = torch.nn.Module()
    model.sdc = sdc
    depth = torch.linspace(2, 60, 256).view(256, 1).expand(1, 256, 256)
    grid = prediction_bev(model, sample, depth)
    return sample, rgb, grid


def test_prediction_bev_is_the_models_sdc_grid(panel_parts):
    sample, _, grid = panel_parts
    assert grid.shape == (23, 256, 256)
    assert grid[VEHICLE].sum() > 0 and grid.sum() == grid[VEHICLE].sum()


def test_panel_size_and_regions(panel_parts, tmp_path):
    sample, rgb, grid = panel_parts
    image = draw_driving_panel(sample, rgb, grid)
    assert image.dtype == np.uint8 and image.shape == (800, 1600, 3)
    scale = (300 / 256) ** 2  # each picture is drawn about 300 px wide
    assert _count(image, (0, 0, 255)) > 0.7 * 256 * 256 * scale  # camera
    assert _count(image, CARLA_PALETTE[ROAD]) > 0.7 * 256 * 256 * scale
    # predicted seg (whole picture) + BEV cells
    assert _count(image, CARLA_PALETTE[VEHICLE]) > 0.7 * 256 * 256 * scale
    assert _count(image, (0xff, 0x17, 0x44)) > 100  # predicted wps / bars
    assert _count(image, (0x00, 0xe6, 0x76)) > 100  # true wps / bars
    assert _count(image, (0x00, 0xe5, 0xff)) > 20  # target point star
    # without the BEV grid the vehicle colour only fills the pred seg
    no_bev = draw_driving_panel(sample, rgb.permute(1, 2, 0).numpy(), None)
    assert no_bev.shape == image.shape
    assert _count(no_bev, CARLA_PALETTE[VEHICLE]) < _count(
        image, CARLA_PALETTE[VEHICLE])
    path = tmp_path / 'sub' / 'panel.png'
    save_png(image, str(path))
    np.testing.assert_array_equal(cv2.imread(str(path))[..., ::-1], image)


def test_panel_of_a_prediction_without_ground_truth():
    sample = make_prediction()
    for key in [k for k in sample.keys() if k.startswith('gt_')]:
        sample.pop(key)
    image = draw_driving_panel(sample, np.zeros((256, 256, 3), np.uint8),
                               figsize=(8, 4), dpi=50)
    assert image.shape == (200, 400, 3)


def test_stamp_warnings_writes_red_lines_bottom_right():
    image = np.full((800, 1600, 3), 255, np.uint8)
    assert stamp_warnings(image, []) is image
    lines = ['steer constant -1.000 over 35 frames',
             'brake constant +0.000 over 35 frames']
    stamped = stamp_warnings(image, lines)
    assert stamped.shape == image.shape and stamped.dtype == np.uint8
    assert (image == 255).all()  # the input is left as it was
    red = (stamped[..., 0] > 200) & (stamped[..., 1] < 90) & (
        stamped[..., 2] < 90)
    rows, cols = np.nonzero(red)
    assert len(rows) > 200
    assert rows.min() > 720 and cols.min() > 1000  # two lines, bottom right
