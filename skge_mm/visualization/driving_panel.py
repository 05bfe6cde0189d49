"""One picture per driving prediction: camera, seg, SDC BEV and controls.

Drawn with matplotlib's object API on an Agg canvas (no pyplot, no display,
safe inside training processes).
"""
from typing import Dict, Optional, Sequence, Union

import cv2
import mmcv
import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from skge_mm.structures import (CARLA_CLASSES, NUM_SEG_CLASSES,
                                DrivingDataSample, map_extra_tags)
from .drive_frames import outlined_text
from .ego_projection import (X13_FRONT_CAMERA, FrontCameraRig, ego_to_bev,
                             project_to_crop)
from .seg_colors import PALETTE, colorize_bev, colorize_scores, colorize_tags

ArrayLike = Union[np.ndarray, torch.Tensor]

#: line style of each waypoint source
_WAYPOINT_STYLE = {
    'gt': dict(color='#00e676', marker='o', label='true waypoints'),
    'pred': dict(color='#ff1744', marker='X', label='predicted waypoints'),
}
#: colour (RGB) and OpenCV font scale of the dead-output warnings
_WARNING_RGB = (255, 40, 40)
_WARNING_SCALE = 0.65
#: pixels between the warnings' baselines
_WARNING_STEP = 26
#: controls bar chart rows: label, prediction field, ground-truth field
_CONTROLS = (('steer', 'pred_steer', 'gt_steer'),
             ('throttle', 'pred_throttle', 'gt_throttle'),
             ('brake', 'pred_brake', 'gt_brake'),
             ('red light', 'pred_red_light', 'gt_red_light'),
             ('stop sign', 'pred_stop_sign', 'gt_stop_sign'))


def _numpy(value: ArrayLike) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().numpy()
    return np.asarray(value)


def _scalar(sample: DrivingDataSample, key: str) -> Optional[float]:
    """A scalar field as float, None when the sample lacks it."""
    return float(_numpy(sample.get(key))) if key in sample else None


def _two_decimals(value: float) -> str:
    """Signed, two decimals, no ``-0.00`` for tiny negative values."""
    return f'{round(value, 2) + 0.0:+.2f}'


def _rgb_hwc(rgb: ArrayLike) -> np.ndarray:
    """uint8 RGB ``[3, H, W]`` (tensor layout) or ``[H, W, 3]`` → HWC."""
    image = _numpy(rgb)
    if image.ndim == 3 and image.shape[0] == 3 and image.shape[-1] != 3:
        image = image.transpose(1, 2, 0)
    if image.ndim != 3 or image.shape[-1] != 3:
        raise ValueError(f'rgb must be [3, H, W] or [H, W, 3], got '
                         f'{image.shape}')
    return np.ascontiguousarray(image.astype(np.uint8))


def _waypoints(sample: DrivingDataSample) -> Dict[str, np.ndarray]:
    """Present waypoint sets by source (``gt``, ``pred``), ``[N, 2]``."""
    keys = dict(gt='gt_waypoints', pred='pred_waypoints')
    return {source: _numpy(sample.get(key)).reshape(-1, 2)
            for source, key in keys.items() if key in sample}


def _show(ax, image: np.ndarray, title: str) -> None:
    ax.imshow(image, interpolation='nearest')
    ax.set_title(title, fontsize=11)
    ax.set_xticks([])
    ax.set_yticks([])


def _legend_below(ax) -> None:
    """Legend under the picture, so it hides none of it."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.06), ncol=2,
                  fontsize=8, frameon=False)


def _draw_camera(ax, rgb: np.ndarray, waypoints: Dict[str, np.ndarray],
                 rig: FrontCameraRig) -> None:
    height, width = rgb.shape[:2]
    _show(ax, rgb, 'camera (crop) + waypoints')
    hidden = []
    for source, points in waypoints.items():
        uv = project_to_crop(points, rig)
        ax.plot(uv[:, 0], uv[:, 1], markersize=8, markeredgecolor='white',
                linewidth=2, **_WAYPOINT_STYLE[source])
        inside = ((uv[:, 0] >= -0.5) & (uv[:, 0] <= width - 0.5) &
                  (uv[:, 1] >= -0.5) & (uv[:, 1] <= height - 0.5))
        if not inside.all():
            hidden.append(f'{source} {np.sum(~inside)}/{len(uv)}')
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    if hidden:
        ax.set_xlabel('out of view: ' + ', '.join(hidden), fontsize=8)
    _legend_below(ax)


def _draw_bev(ax, sdc: Optional[ArrayLike], sample: DrivingDataSample,
              waypoints: Dict[str, np.ndarray], coverage: float) -> None:
    if sdc is None:
        ax.set_axis_off()
        ax.text(0.5, 0.5, 'no SDC grid', ha='center', va='center',
                transform=ax.transAxes)
        return
    grid = colorize_bev(sdc)
    size = grid.shape[0]
    _show(ax, grid, f'SDC BEV ({coverage:g} m x {coverage:g} m)')
    ego = ego_to_bev([0.0, 0.0], size, coverage)[0]
    for source, points in waypoints.items():
        path = ego_to_bev(np.concatenate([[[0.0, 0.0]], points]), size,
                          coverage)
        ax.plot(path[:, 0], path[:, 1], markersize=6, linewidth=1.5,
                markeredgecolor='white', **_WAYPOINT_STYLE[source])
    if 'target_point' in sample:
        target = ego_to_bev(sample.target_point, size, coverage)[0]
        ax.plot(*target, marker='*', markersize=16, color='#00e5ff',
                markeredgecolor='black', linestyle='none',
                label='target point')
    ax.plot(*ego, marker='^', markersize=6, color='white',
            markeredgecolor='black', linestyle='none', label='ego')
    ax.set_xlim(-0.5, size - 0.5)
    ax.set_ylim(size - 0.5, -0.5)
    _legend_below(ax)


def _draw_controls(ax, sample: DrivingDataSample) -> None:
    rows = np.arange(len(_CONTROLS))
    for offset, (source, index) in zip((-0.2, 0.2), (('pred', 1), ('gt', 2))):
        values = [_scalar(sample, row[index]) for row in _CONTROLS]
        shown = [np.nan if v is None else v for v in values]
        ax.barh(rows + offset, shown, height=0.38,
                color=_WAYPOINT_STYLE[source]['color'],
                label='predicted' if source == 'pred' else 'true')
        for row, value in zip(rows, values):
            if value is not None:
                ax.text(1.02, row + offset, _two_decimals(value), va='center',
                        fontsize=8, transform=ax.get_yaxis_transform())
    ax.axvline(0.0, color='black', linewidth=0.8)
    ax.set_xlim(-1.0, 1.0)
    ax.set_yticks(rows, [row[0] for row in _CONTROLS])
    ax.invert_yaxis()
    ax.set_title('controls and flags', fontsize=11)
    ax.legend(loc='lower left', fontsize=8)


def _draw_legend(ax, classes: Sequence[int]) -> None:
    ax.set_axis_off()
    handles = [Patch(color=PALETTE[c] / 255.0, label=CARLA_CLASSES[c])
               for c in classes]
    ax.legend(handles=handles, loc='center', fontsize=8, ncol=2,
              title='classes in view', frameon=False)


def _seg_classes(sample: DrivingDataSample) -> Sequence[int]:
    """Class ids shown in the GT or predicted seg pictures, ascending."""
    present = set()
    if 'gt_seg' in sample:
        tags = map_extra_tags(_numpy(sample.gt_seg).astype(np.int64))
        present.update(np.unique(tags[tags < NUM_SEG_CLASSES]).tolist())
    if 'pred_seg' in sample:
        present.update(np.unique(
            _numpy(sample.pred_seg).argmax(axis=0)).tolist())
    return sorted(present)


def _info_text(sample: DrivingDataSample) -> str:
    meta = sample.metainfo
    lines = [f"route: {meta.get('route', '?')}",
             f"town: {meta.get('town', '?')}",
             f"frame: {meta.get('frame', '?')}"]
    speed = _scalar(sample, 'speed')
    if speed is not None:
        lines.append(f'speed: {_two_decimals(speed)} m/s')
    if 'command' in sample:
        lines.append(f'command: {int(sample.command)}')
    if 'target_point' in sample:
        x, y = _numpy(sample.target_point).reshape(2)
        lines.append(f'target point: x {x:+.1f} m, y {y:+.1f} m')
    waypoints = _waypoints(sample)
    if len(waypoints) == 2:
        errors = np.linalg.norm(waypoints['pred'] - waypoints['gt'], axis=1)
        lines.append('waypoint error (m): ' +
                     ', '.join(f'{e:.2f}' for e in errors))
    return '\n'.join(lines)


def draw_driving_panel(sample: DrivingDataSample,
                       rgb: ArrayLike,
                       sdc: Optional[ArrayLike] = None,
                       rig: FrontCameraRig = X13_FRONT_CAMERA,
                       bev_coverage: float = 64.0,
                       figsize: Sequence[float] = (16.0, 8.0),
                       dpi: int = 100) -> np.ndarray:
    """Draw one prediction as a single RGB picture.

    Layout (2 rows x 4): camera crop with the true and predicted waypoints
    projected onto the ground (:func:`project_to_crop`), true seg (tags
    23..27 shown as their base classes), predicted seg (argmax), legend of
    the classes shown; SDC BEV with waypoints, target point and ego
    (:func:`ego_to_bev`), the controls and traffic flags as bars (predicted
    vs true), sample info and waypoint errors. Fields the sample lacks are
    left out.

    Args:
        sample: data sample with the prediction fields (``pred_seg [23, H,
            W]``, ``pred_waypoints [3, 2]``, ``pred_steer``, ...) and,
            where known, the ground truth (``gt_seg [H, W]`` tags,
            ``gt_waypoints``, ``target_point``, ``gt_steer``, ...).
        rgb: uint8 camera crop, ``[3, H, W]`` or ``[H, W, 3]``.
        sdc: the SDC grid ``[C, G, G]`` the model built (C >= 23), or None.
        rig: camera geometry for the waypoint projection.
        bev_coverage: metres covered by the SDC grid side (64).
        figsize: figure size in inches.
        dpi: pixels per inch (the picture is ``figsize * dpi`` pixels).

    Returns:
        uint8 RGB ``[figsize[1] * dpi, figsize[0] * dpi, 3]``.
    """
    fig = Figure(figsize=tuple(figsize), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(2, 4)
    waypoints = _waypoints(sample)
    _draw_camera(axes[0, 0], _rgb_hwc(rgb), waypoints, rig)
    for ax, key, title, colorize in (
            (axes[0, 1], 'gt_seg', 'true seg', colorize_tags),
            (axes[0, 2], 'pred_seg', 'predicted seg (argmax)',
             colorize_scores)):
        if key in sample:
            _show(ax, colorize(sample.get(key)), title)
        else:
            ax.set_axis_off()
    _draw_legend(axes[0, 3], _seg_classes(sample))
    _draw_bev(axes[1, 0], sdc, sample, waypoints, bev_coverage)
    axes[1, 1].remove()
    axes[1, 2].remove()
    _draw_controls(fig.add_subplot(2, 4, (6, 7)), sample)
    axes[1, 3].set_axis_off()
    axes[1, 3].text(0.0, 0.95, _info_text(sample), va='top', fontsize=9,
                    family='monospace', transform=axes[1, 3].transAxes,
                    wrap=True)
    meta = sample.metainfo
    fig.suptitle(f"{meta.get('route', '')}  frame {meta.get('frame', '?')}",
                 fontsize=12)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def stamp_warnings(image: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """A copy of a picture with warning ``lines`` in red, bottom right.

    Used on panels whose model has dead outputs, e.g. ``'steer constant
    -1.000 over 35 frames'`` (docs/training.md#dead-outputs); written with
    :func:`~.drive_frames.outlined_text`, right-aligned, the last line
    ``_WARNING_STEP`` pixels above the bottom.

    Args:
        image: uint8 RGB ``[H, W, 3]`` (a :func:`draw_driving_panel`
            picture: its bottom-right corner is the empty part of the
            sample-info box, under the text, right of the controls).
        lines: the warnings, one per line.

    Returns:
        uint8 RGB ``[H, W, 3]``; ``image`` itself when there are no lines.
    """
    if not lines:
        return image
    stamped = np.ascontiguousarray(image[..., :3]).copy()
    height, width = stamped.shape[:2]
    for i, line in enumerate(lines):
        (text_w, _), _ = cv2.getTextSize(line, cv2.FONT_HERSHEY_SIMPLEX,
                                         _WARNING_SCALE, 1)
        baseline = height - _WARNING_STEP * (len(lines) - i)
        outlined_text(stamped, line, (max(width - text_w - 12, 4),
                                      max(baseline, 16)), _WARNING_SCALE,
                      _WARNING_RGB)
    return stamped


def save_png(image: np.ndarray, path: str) -> None:
    """Write a uint8 RGB picture ``[H, W, 3]`` as PNG (creates folders)."""
    if not mmcv.imwrite(np.ascontiguousarray(image[..., ::-1]), path):
        raise OSError(f'save_png: could not write {path}')
