"""One frame of a driving video: camera, predicted seg, SDC BEV, text.

The closed-loop recordings (docs/evaluation.md#closed-loop) and the videos
of recorded CARLA drives (docs/carla.md#drive-recordings) show the same
frame: the front camera with the time, speed and controls written on it,
then, when the model predicted them, its seg (argmax classes) and the SDC
BEV grid with the predicted waypoints, each as a square panel of the
camera's height; notes (infractions, emergency stops) are written for
:data:`NOTE_S` seconds after they happen.
"""
from typing import List, NamedTuple, Optional, Sequence, Tuple

import cv2
import numpy as np

from .ego_projection import ego_to_bev
from .seg_colors import PALETTE, colorize_bev

#: how long a note stays on the frames, seconds
NOTE_S = 1.0


class FrameLayers(NamedTuple):
    """The model's part of a frame.

    Attributes:
        seg: int [S, S] predicted class per pixel, or None.
        bev: [C, G, G] SDC grid (1 / True = class present), or None.
        waypoints: float [N, 2] ego frame (+x right, -y forward), metres.
        coverage: side of the square the grid covers, metres.
    """
    seg: Optional[np.ndarray]
    bev: Optional[np.ndarray]
    waypoints: Optional[np.ndarray]
    coverage: float = 64.0


def prediction_layers(model, pred, sample) -> FrameLayers:
    """The layers of a model prediction: argmax of ``pred.pred_seg``
    [23, S, S], the SDC grid rebuilt from it and ``sample['inputs']
    ['depth']`` (:func:`~.prediction_panel.prediction_bev`), the
    ``pred_waypoints`` and the coverage of ``model.sdc``."""
    from .prediction_panel import prediction_bev
    waypoints = pred.pred_waypoints.detach().cpu().numpy()
    coverage = getattr(getattr(model, 'sdc', None), 'coverage', 64.0)
    if 'pred_seg' not in pred:
        return FrameLayers(None, None, waypoints, coverage)
    seg = pred.pred_seg.detach().cpu().numpy().argmax(axis=0)
    bev = prediction_bev(model, pred, sample['inputs']['depth'])
    return FrameLayers(seg, None if bev is None else bev.numpy(), waypoints,
                       coverage)


def outlined_text(img: np.ndarray, text: str, org: Tuple[int, int],
                  scale: float = 0.45,
                  colour: Tuple[int, int, int] = (255, 255, 255)) -> None:
    """Write ``text`` on ``img`` (in place) with a 1-pixel black outline.

    The outline is the same 1-pixel-thick string drawn at the 8
    neighbouring offsets: OpenCV advances each glyph by the stroke
    thickness, so a thicker outline string would run wider than the text
    and look doubled.
    """
    x, y = org
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                cv2.putText(img, text, (x + dx, y + dy),
                            cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 1,
                            cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1,
                cv2.LINE_AA)


def draw_waypoints(img: np.ndarray, waypoints, grid: int,
                   coverage: float) -> None:
    """Waypoints (ego frame, +x right, -y forward, metres; [N, 2]) as
    white dots on the SDC BEV picture ``img`` (in place; ``grid`` cells
    covering ``coverage`` metres, ego at the bottom centre, resized to
    ``img``)."""
    h, w = img.shape[:2]
    for col, row in ego_to_bev(waypoints, grid, coverage):
        u, v = int(col * w / grid), int(row * h / grid)
        cv2.circle(img, (u, v), 4, (255, 255, 255), -1)


def model_panels(layers: FrameLayers, height: int) -> List[np.ndarray]:
    """uint8 RGB [height, height, 3] panels: the seg, then the BEV with the
    waypoints (none without a seg; no BEV without a grid)."""
    out = []
    if layers.seg is None:
        return out
    seg = PALETTE[np.clip(np.asarray(layers.seg, np.int64), 0,
                          len(PALETTE) - 1)]
    out.append(cv2.resize(seg, (height, height),
                          interpolation=cv2.INTER_NEAREST))
    if layers.bev is not None:
        bev = np.asarray(layers.bev)
        img = cv2.resize(colorize_bev(bev), (height, height),
                         interpolation=cv2.INTER_NEAREST)
        if layers.waypoints is not None:
            draw_waypoints(img, layers.waypoints, bev.shape[-1],
                           layers.coverage)
        out.append(img)
    return [np.ascontiguousarray(p, dtype=np.uint8) for p in out]


def drive_frame(rgb: np.ndarray, time: float, speed: float,
                control: Sequence[float],
                layers: Optional[FrameLayers] = None,
                notes: Sequence[Tuple[float, str]] = ()) -> np.ndarray:
    """Compose one video frame.

    Args:
        rgb: uint8 [H, W, 3] RGB front camera.
        time: simulation time, s. speed: ego speed, m/s.
        control: (steer, throttle, brake).
        layers: the model's seg, BEV and waypoints (None: the camera only).
        notes: (time s, text) of events; those of the last :data:`NOTE_S`
            seconds before ``time`` are written in red.

    Returns:
        uint8 [H, W + H * panels, 3] BGR frame (for :class:`~.video_writer.
        VideoSink`).
    """
    panels = [rgb]
    if layers is not None:
        panels += model_panels(layers, rgb.shape[0])
    img = np.ascontiguousarray(np.concatenate(panels, 1)[..., ::-1])
    steer, throttle, brake = control
    outlined_text(img, f't {time:6.2f} s  v {speed:4.1f} m/s', (8, 18))
    outlined_text(img, f'steer {steer:+.2f} throttle {throttle:.2f} brake '
                  f'{brake:.2f}', (8, 38))
    y = 60
    for t, note in notes:
        if time - t < NOTE_S:
            outlined_text(img, f'! {note}', (8, y), 0.6, (60, 60, 255))
            y += 22
    return img


__all__ = ['FrameLayers', 'NOTE_S', 'draw_waypoints', 'drive_frame',
           'model_panels', 'outlined_text', 'prediction_layers']
