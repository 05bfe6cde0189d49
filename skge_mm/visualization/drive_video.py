"""The video of a recorded CARLA drive (docs/carla.md#drive-recordings).

The frames are the closed-loop recordings' own (:func:`~.drive_frames.
drive_frame`, docs/evaluation.md#closed-loop): the camera with time, speed
and controls, then the recorded seg and SDC BEV with the waypoints; the
notes are the agent's emergency stops and their reason. The ticks are read
through :mod:`~.drive_reading`.
"""
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .drive_frames import FrameLayers, drive_frame
from .drive_reading import (DriveFormatError, read_drive, read_tick,
                            tick_files, tick_layout, tick_step)
from .video_writer import VideoSink

#: the leaderboard's tick, s (20 Hz)
TICK_S = 0.05
#: camera size (height, width) when no tick holds a decodable camera
DEFAULT_CAMERA = (300, 400)
#: longest emergency-stop reason shown on a frame, characters
REASON_CHARS = 60


def _note(meta: Dict) -> str:
    reason = str(meta.get('reason', ''))
    if len(reason) > REASON_CHARS:
        reason = reason[:REASON_CHARS - 3] + '...'
    return 'emergency stop: ' + reason


def render_drive(folder: str, out: str, every: int = 2,
                 start: Optional[int] = None, end: Optional[int] = None,
                 scale: float = 1.0) -> Dict[str, Any]:
    """Render a recorded drive as the closed-loop ``--record`` video.

    A tick without a model output of its own shows the last one, as the
    live agent does; every frame has the size of the largest (camera plus
    the panels any tick in range has).

    Args:
        folder: one drive folder (holding ``drive.json``).
        out: ``.mp4`` or ``.gif`` file to write.
        every: keep ticks whose step is a multiple of ``every`` (2: 10
            frames/s of simulation time).
        start, end: only steps ``start <= step < end``.
        scale: resize factor of the frames (e.g. 0.5 for a small GIF).

    Returns:
        ``frames``, ``fps``, ``size`` (width, height) and ``first_step`` /
        ``last_step`` of the video.

    Raises:
        DriveFormatError: no tick in range, or a malformed tick file.
    """
    if every < 1 or scale <= 0:
        raise ValueError(f'render: every must be >= 1 and scale > 0, got '
                         f'{every} and {scale}')
    coverage = read_drive(folder).get('sdc_coverage') or 64.0
    paths: List[Tuple[int, str]] = []
    for path in tick_files(folder):
        step = tick_step(path)
        if step % every or (start is not None and step < start) or \
                (end is not None and step >= end):
            continue
        paths.append((step, path))
    if not paths:
        raise DriveFormatError(folder, f'no recorded tick with a step that '
                               f'is a multiple of {every} in the range '
                               f'[{start}, {end})')
    steps = [step for step, _ in paths]
    stride = int(np.median(np.diff(steps))) if len(steps) > 1 else every
    fps = 1.0 / (TICK_S * max(stride, 1))
    has_seg, has_bev = tick_layout([p for _, p in paths])
    first = read_tick(paths[0][1])
    cam_h, cam_w = first['rgb'].shape[:2] if first['rgb'] is not None \
        else DEFAULT_CAMERA
    size = (cam_h, cam_w + cam_h * (int(has_seg) + int(has_bev)))
    sink = VideoSink(out, fps, size, scale)
    layers: Optional[FrameLayers] = None
    notes: List[Tuple[float, str]] = []
    black = np.zeros((cam_h, cam_w, 3), np.uint8)
    try:
        for index, (step, path) in enumerate(paths):
            tick = first if index == 0 else read_tick(path)
            meta = tick['meta']
            time = float(meta.get('timestamp', step * TICK_S))
            if meta.get('emergency_stop'):
                notes.append((time, _note(meta)))
            if tick['waypoints'] is not None:
                layers = FrameLayers(tick['seg'], tick['sdc_bev'] if
                                     tick['seg'] is not None else None,
                                     tick['waypoints'], coverage)
            rgb = tick['rgb'] if tick['rgb'] is not None else black
            speed = meta.get('speed')
            sink.write(drive_frame(
                rgb, time, float('nan') if speed is None else float(speed),
                tuple(tick['control']), layers, notes))
    finally:
        sink.release()
    return dict(frames=sink.count, fps=fps, size=sink.out_size,
                first_step=steps[0], last_step=steps[-1])


__all__ = ['TICK_S', 'render_drive']
