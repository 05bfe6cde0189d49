"""SDCBEV: bit-exact to x13 on the real route, geometric on an analytic box."""
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from mmseg.registry import MODELS

from skge_mm.models.view_transforms import channel_argmax, focal_from_fov
from skge_mm.structures import NUM_SEG_CLASSES, tags_to_onehot

ROUTE = 'Town10_tiny/routes_town10_tiny_02_06_08_04_40'
ROWS, COLS = slice(22, 278), slice(72, 328)  # x13's 256x256 centre crop


def load_frame(root: Path, frame: int):
    """Cropped seg tags (int64) and depth in metres (float32) of one frame."""
    route = root / ROUTE
    seg = cv2.imread(str(route / 'seg_front' / f'{frame:04d}.png'),
                     cv2.IMREAD_UNCHANGED)[ROWS, COLS]
    bgr = cv2.imread(str(route / 'depth_front' / f'{frame:04d}.png'),
                     cv2.IMREAD_COLOR)[ROWS, COLS].astype(np.float64)
    metres = (bgr[..., 2] + 256 * bgr[..., 1] + 65536 * bgr[..., 0]) / (
        256**3 - 1) * 1000
    return torch.from_numpy(seg.astype(np.int64)), torch.from_numpy(
        metres.astype(np.float32))


def slow_x13_sdc(labels: np.ndarray, depth: np.ndarray, fx: float = 160.0,
                 cover: float = 64.0) -> np.ndarray:
    """Pixel-by-pixel port of x13's gen_top_view_sc (float32, x13 op order).

    labels: int [B, H, W] class per pixel; depth: float32 [B, H, W] metres.
    """
    batch, h, w = labels.shape
    out = np.zeros((batch, NUM_SEG_CLASSES, h, w), np.float32)
    f32 = np.float32
    for b in range(batch):
        for v in range(h):
            for u in range(w):
                z = f32(depth[b, v, u])
                x_ratio = f32(f32(u - w // 2) / f32(fx))
                col = np.rint(f32(f32(f32(z * x_ratio) + f32(cover / 2)) *
                                  f32(w - 1)) / f32(cover))
                row = np.rint(f32(f32(z * f32(-(h - 1))) / f32(cover)) +
                              f32(h - 1))
                if 0 <= col <= w - 1 and 0 <= row <= h - 1:
                    out[b, labels[b, v, u], int(row), int(col)] = 1.0
    return out


def test_x13_mode_matches_slow_reference_on_real_route(carla_sample_root):
    frames = [load_frame(carla_sample_root, i) for i in (10, 40)]
    tags = torch.stack([f[0] for f in frames])
    depth = torch.stack([f[1] for f in frames]).unsqueeze(1)
    onehot = tags_to_onehot(tags).float()  # x13: tags 23..27 all-zero
    sdc = MODELS.build(dict(type='SDCBEV', mode='x13'))
    bev = sdc(onehot, depth)
    labels = onehot.argmax(1).numpy()
    expected = slow_x13_sdc(labels, depth[:, 0].numpy())
    assert bev.shape == (2, 23, 256, 256) and bev.dtype == torch.float32
    assert np.array_equal(bev.numpy(), expected)
    occupied = bev.amax(1).mean().item()
    print(f'SDC occupancy with GT seg, frames 10 / 40: {occupied:.4f}')
    assert 0.03 < occupied < 0.2  # docs/models.md#sdc-bev: ~9.6 % a frame
    # integer tags give the same grid as the argmax of x13's one-hot
    assert torch.equal(sdc(tags, depth), bev)
    # batching is exact: each sample alone gives its slice
    assert torch.equal(sdc(onehot[1:], depth[1:]), bev[1:])


def test_depth_scale_reproduces_x13_normalised_input(carla_sample_root):
    tags, metres = load_frame(carla_sample_root, 10)
    depth01 = (metres / 1000).view(1, 1, 256, 256)
    ours = MODELS.build(dict(type='SDCBEV', depth_scale=1000.0))
    expected = slow_x13_sdc(tags_to_onehot(tags).argmax(0)[None].numpy(),
                            (depth01 * 1000.0)[:, 0].numpy())
    assert np.array_equal(ours(tags[None], depth01).numpy(), expected)


def render_box(fx: float, x_range, z_range, rows=slice(96, 160),
               size: int = 256, box_class: int = 10, sky_class: int = 13):
    """Planar depth and tags of a camera looking at one box footprint.

    Rays of the pinhole camera (principal point at the crop centre) are
    intersected with the rectangle ``x_range`` x ``z_range`` (metres) by
    the slab method; pixels in ``rows`` that hit it see the box, every
    other pixel sees sky at 1000 m.
    """
    depth = np.full((size, size), 1000.0, np.float32)
    tags = np.full((size, size), sky_class, np.int64)
    for u in range(size):
        slope = (u - size // 2) / fx  # X / Z along the ray
        t_near, t_far = z_range  # Z is the ray parameter (d_z = 1)
        if slope != 0:
            tx = sorted(x / slope for x in x_range)
            t_near, t_far = max(t_near, tx[0]), min(t_far, tx[1])
        elif not x_range[0] <= 0 <= x_range[1]:
            continue
        if t_near <= t_far and t_near > 0:
            depth[rows, u] = t_near
            tags[rows, u] = box_class
    return torch.from_numpy(tags)[None], torch.from_numpy(depth)[None, None]


def cell_centres(bev_channel: torch.Tensor, cover: float = 64.0):
    """Ego (X, Z) in metres of the centres of the active cells."""
    rows, cols = torch.nonzero(bev_channel, as_tuple=True)
    last = bev_channel.shape[-1] - 1
    return cols.double() * cover / last - cover / 2, (
        last - rows.double()) * cover / last


def test_calibrated_mode_puts_a_box_where_the_geometry_says():
    fx = focal_from_fov(400, 100.0)
    assert fx == pytest.approx(400 / (2 * math.tan(math.radians(50))))
    assert fx == pytest.approx(167.82, abs=0.01)
    x_range, z_range = (6.0, 10.0), (20.0, 24.0)  # right of and ahead of ego
    tags, depth = render_box(fx, x_range, z_range)
    sdc = MODELS.build(dict(type='SDCBEV', mode='calibrated'))
    bev = sdc(tags, depth)
    assert bev[0, 13].sum() == 0  # sky (1000 m) falls out of the grid
    assert bev[0].sum() == bev[0, 10].sum() > 0  # only the box class
    xs, zs = cell_centres(bev[0, 10])
    half_cell = 0.5 * 64 / 255
    # every active cell lies on the visible outline of the footprint: the
    # near face Z = 20 or the inner side face X = 6 (seen from the left)
    on_near = (zs - z_range[0]).abs() <= half_cell
    on_side = (xs - x_range[0]).abs() <= half_cell
    assert bool((on_near | on_side).all())
    assert bool((xs >= x_range[0] - half_cell).all())
    assert bool((xs <= x_range[1] + half_cell).all())
    assert bool((zs <= z_range[1] + half_cell).all())
    # the near face is covered from X = 6 to 10 without gaps
    near_cols = sorted(set(
        torch.nonzero(bev[0, 10], as_tuple=True)[1][on_near].tolist()))
    col = [round((x + 32) * 255 / 64) for x in x_range]
    assert near_cols == list(range(col[0], col[1] + 1))
    # x13's fx = 160 overestimates X by 167.8 / 160: the box lands further
    # right and misses its true cells at the far edge
    x13_xs, _ = cell_centres(MODELS.build(dict(type='SDCBEV'))(tags,
                                                               depth)[0, 10])
    assert x13_xs.max() > x_range[1] + 0.3


def test_argmax_ties_lidar_and_no_gradient():
    scores = torch.zeros(2, 23, 4, 5)
    scores[:, 7, 0] = 1.0
    scores[:, 3, 1] = 1.0
    scores[:, 9, 1] = 1.0  # tie between 3 and 9: first wins
    assert torch.equal(channel_argmax(scores), scores.max(1).indices)
    assert channel_argmax(scores)[0, 1, 0] == 3
    scores = torch.rand(2, 23, 16, 16, requires_grad=True)
    depth = torch.rand(2, 1, 16, 16) * 10
    lidar = torch.rand(2, 2, 32, 32)
    sdc = MODELS.build(dict(type='SDCBEV', grid_size=32, with_lidar=True))
    out = sdc(scores, depth, lidar)
    assert out.shape == (2, 25, 32, 32) and not out.requires_grad
    assert sdc.out_channels == 25
    assert torch.equal(out[:, 23:], lidar)
    assert set(out[:, :23].unique().tolist()) <= {0.0, 1.0}
    with pytest.raises(ValueError, match='inputs.lidar'):
        sdc(scores, depth)
    with pytest.raises(ValueError, match="mode must be"):
        MODELS.build(dict(type='SDCBEV', mode='pinhole'))


def test_tags_outside_classes_count_as_class_zero():
    tags = torch.tensor([[[23, 27], [5, 22]]])
    depth = torch.full((1, 1, 2, 2), 4.0)
    sdc = MODELS.build(dict(type='SDCBEV', grid_size=8, coverage=16.0))
    expected = sdc(tags_to_onehot(tags).float(), depth)
    assert torch.equal(sdc(tags, depth), expected)
    assert expected[0, 0].sum() > 0 and expected[0, 5].sum() > 0


def test_channel_argmax_under_bf16_autocast_matches_torch_max():
    from skge_mm.models.view_transforms.sdc_bev import channel_argmax
    scores = torch.rand(2, 23, 16, 16).to(torch.bfloat16)
    with torch.autocast('cpu', dtype=torch.bfloat16):
        got = channel_argmax(scores)
    assert torch.equal(got, scores.max(dim=1).indices)
