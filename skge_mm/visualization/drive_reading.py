"""The layout of a recorded CARLA drive, and its reader.

See docs/carla.md#drive-recordings. The agent's
:class:`~skge_mm.agents.drive_recorder.DriveRecorder` writes one folder
per drive (route)::

    SAVE_PATH/<drive>/drive.json          settings, sensors, route plan
    SAVE_PATH/<drive>/ticks/00000.npz     one per recorded tick
    SAVE_PATH/<drive>/summary.json        at the end of the route

A tick file is a zip of ``.npy`` arrays (``numpy.load`` reads it, no
pickle) holding:

- ``rgb_jpg`` / ``rgb_png``: the front camera, uint8 [H, W, 3] RGB as an
  encoded image (uint8 bytes);
- ``seg``: uint8 [S, S] argmax class of the predicted seg (the model's
  256×256 crop), ``sdc_bev``: bool [C, G, G] the SDC grid the model built
  from it (C classes, 1 = present in the cell);
- ``waypoints``: float32 [N, 2] predicted waypoints and ``target_point``
  float32 [2], ego frame (+x right, -y forward), metres;
- ``control``: float64 [3] steer, throttle, brake as returned;
- ``meta``: JSON text of the agent's ``control_metadata`` plus ``speed``
  (m/s) and ``fresh`` (whether seg / waypoints are this tick's).

Ticks without a model output of their own (an emergency stop on bad
sensor input) carry the camera (when decodable), the control and the
metadata only. This module reads them (the drive video and
``tools/render_drive.py`` do).
"""
import json
import os
import os.path as osp
import zipfile
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from skge_mm.utils.errors import ExpectedError

#: version of the layout above
FORMAT_VERSION = 1
DRIVE_FILE = 'drive.json'
SUMMARY_FILE = 'summary.json'
TICKS_DIR = 'ticks'
IMAGE_FORMATS = ('jpg', 'png')


class DriveFormatError(ExpectedError, ValueError):
    """A drive folder or tick file that does not follow the layout above.

    ``str()`` is ``<file>: <what>`` (one line); ``source`` is the file.
    """

    @property
    def source(self) -> str:
        return self.where


def decode_image(data: np.ndarray, source: str = '<tick>') -> np.ndarray:
    """Encoded bytes (uint8 [N]) → uint8 [H, W, 3] RGB."""
    import cv2
    bgr = cv2.imdecode(np.asarray(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DriveFormatError(source, 'camera image cannot be decoded')
    return bgr[..., ::-1]


def list_drives(path: str) -> List[str]:
    """Drive folders at ``path``: itself when it holds ``drive.json``, else
    its sub-folders that do (sorted)."""
    if osp.isfile(osp.join(path, DRIVE_FILE)):
        return [path]
    if not osp.isdir(path):
        return []
    return [osp.join(path, name) for name in sorted(os.listdir(path))
            if osp.isfile(osp.join(path, name, DRIVE_FILE))]


def read_drive(folder: str) -> Dict:
    """``drive.json`` of a drive folder (plus ``summary.json`` if any)."""
    path = osp.join(folder, DRIVE_FILE)
    try:
        with open(path, 'r') as f:
            info = json.load(f)
    except (OSError, ValueError) as err:
        raise DriveFormatError(path, f'not readable ({err})') from None
    if info.get('format') != FORMAT_VERSION:
        raise DriveFormatError(path, f"format {info.get('format')!r}, "
                               f'expected {FORMAT_VERSION}')
    summary = osp.join(folder, SUMMARY_FILE)
    if osp.isfile(summary):
        with open(summary, 'r') as f:
            info['summary'] = json.load(f)
    return info


def tick_files(folder: str) -> List[str]:
    """The tick files of a drive, in tick order."""
    ticks = osp.join(folder, TICKS_DIR)
    if not osp.isdir(ticks):
        return []
    names = [n for n in os.listdir(ticks)
             if n.endswith('.npz') and not n.startswith('.')]
    return [osp.join(ticks, n) for n in sorted(names)]


def tick_step(path: str) -> int:
    """The step of a tick file (its name, ``00042.npz`` → 42)."""
    return int(osp.splitext(osp.basename(path))[0])


def read_tick(path: str) -> Dict[str, Any]:
    """One tick file → dict: ``rgb`` (uint8 [H, W, 3] or None), ``seg``,
    ``sdc_bev``, ``waypoints``, ``target_point`` (None when absent),
    ``control`` (3 floats) and ``meta`` (dict)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise DriveFormatError(path, f'not a tick file ({err})') from None
    for key in ('control', 'meta'):
        if key not in arrays:
            raise DriveFormatError(path, f'field {key!r} is missing')
    tick: Dict[str, Any] = dict(seg=None, sdc_bev=None, waypoints=None,
                                target_point=None, rgb=None)
    for key in ('seg', 'sdc_bev', 'waypoints', 'target_point'):
        if key in arrays:
            tick[key] = arrays[key]
    for fmt in IMAGE_FORMATS:
        if f'rgb_{fmt}' in arrays:
            tick['rgb'] = decode_image(arrays[f'rgb_{fmt}'], path)
    tick['control'] = [float(v) for v in arrays['control']]
    try:
        tick['meta'] = json.loads(str(arrays['meta']))
    except ValueError as err:
        raise DriveFormatError(path, f'field meta: not JSON ({err})'
                               ) from None
    return tick


def iter_ticks(folder: str, start: Optional[int] = None,
               end: Optional[int] = None) -> Iterator[Dict[str, Any]]:
    """:func:`read_tick` of every tick file with ``start <= step < end``."""
    for path in tick_files(folder):
        step = tick_step(path)
        if (start is not None and step < start) or \
                (end is not None and step >= end):
            continue
        tick = read_tick(path)
        tick['meta'].setdefault('step', step)
        yield tick


def tick_layout(paths: Sequence[str]) -> Tuple[bool, bool]:
    """Whether any of the tick files holds a seg / an SDC grid (read from
    the zip listings only)."""
    has_seg = has_bev = False
    for path in paths:
        try:
            with zipfile.ZipFile(path) as archive:
                names = set(archive.namelist())
        except (OSError, zipfile.BadZipFile) as err:
            raise DriveFormatError(path, f'not a tick file ({err})') from None
        has_seg = has_seg or 'seg.npy' in names
        has_bev = has_bev or 'sdc_bev.npy' in names
        if has_seg and has_bev:
            break
    return has_seg, has_bev


__all__ = ['DRIVE_FILE', 'DriveFormatError', 'FORMAT_VERSION',
           'IMAGE_FORMATS', 'SUMMARY_FILE', 'TICKS_DIR', 'decode_image',
           'iter_ticks', 'list_drives', 'read_drive', 'read_tick',
           'tick_files', 'tick_layout', 'tick_step']
