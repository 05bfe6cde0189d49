"""The per-tick recording of a CARLA drive (the writer).

See docs/carla.md#drive-recordings. When the agent settings name a
``save_path``, the agent gives every tick to :meth:`DriveRecorder.record`,
which writes one folder per drive (route) in the layout of
:mod:`skge_mm.visualization.drive_reading` (its reader; the video is
:mod:`skge_mm.visualization.drive_video`).

Every file is written to a temporary name and renamed
(:mod:`skge_mm.utils.atomic_write`), so a reader never sees a partial
tick; a tick that cannot be written is logged once and skipped, never
stopping the drive.
"""
import io
import json
import os
import os.path as osp
import time
import zipfile
from dataclasses import asdict, is_dataclass
from typing import Any, Dict, List, Optional

import numpy as np
from mmengine.logging import print_log

from skge_mm.utils.atomic_write import atomic_write
from skge_mm.utils.path_names import safe_name
from skge_mm.visualization.drive_reading import (DRIVE_FILE, FORMAT_VERSION,
                                                 IMAGE_FORMATS, SUMMARY_FILE,
                                                 TICKS_DIR)

WARNING = 30
#: deflate level of the tick files (1: fast; the camera is encoded already)
ZIP_LEVEL = 1


def _json_ready(value: Any) -> Any:
    """Settings, numpy scalars, tuples and objects → JSON values."""
    if is_dataclass(value) and not isinstance(value, type):
        value = asdict(value)
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, '__dict__'):
        return {k: _json_ready(v) for k, v in vars(value).items()
                if not k.startswith('_')}
    return str(value)


def _json_bytes(data: Dict) -> bytes:
    return json.dumps(_json_ready(data), indent=2, sort_keys=True,
                      allow_nan=True).encode('utf-8')


def npz_bytes(arrays: Dict[str, np.ndarray], level: int = ZIP_LEVEL
              ) -> bytes:
    """``numpy.savez_compressed`` with a chosen deflate level, in memory."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, 'w', zipfile.ZIP_DEFLATED,
                         compresslevel=level) as archive:
        for key, value in arrays.items():
            with archive.open(key + '.npy', 'w', force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(value),
                                          allow_pickle=False)
    return buffer.getvalue()


def encode_image(rgb: np.ndarray, image_format: str = 'jpg',
                 quality: int = 95) -> np.ndarray:
    """uint8 [H, W, 3] RGB → encoded bytes as a uint8 [N] array."""
    import cv2
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] \
        if image_format == 'jpg' else []
    ok, data = cv2.imencode('.' + image_format,
                            np.ascontiguousarray(rgb[..., ::-1]), params)
    if not ok:
        raise ValueError(f'camera image {list(rgb.shape)}: cannot be '
                         f'encoded as {image_format}')
    return data.reshape(-1)


class DriveRecorder:
    """Writes the ticks of one drive (see the module doc).

    The folder ``save_path/<name>`` is created at the first recorded tick;
    without ``name`` it is the first free ``drive_000``, ``drive_001``, ...
    (``os.mkdir`` claims it, so processes sharing ``save_path`` never share
    a folder).

    Args:
        save_path: parent folder (``SAVE_PATH``).
        name: drive folder name (made file-name safe), e.g. the route.
        every: record every ``every``-th tick (1: all of them).
        image_format: camera encoding, ``'jpg'`` (quality 95) or ``'png'``
            (lossless; tick files about 3× larger).
    """

    def __init__(self, save_path: str, name: Optional[str] = None,
                 every: int = 1, image_format: str = 'jpg') -> None:
        if not save_path:
            raise ValueError('drive recorder: save_path is empty')
        if int(every) < 1:
            raise ValueError(f'drive recorder: every must be >= 1, got '
                             f'{every}')
        if image_format not in IMAGE_FORMATS:
            raise ValueError(f'drive recorder: image_format '
                             f'{image_format!r} is not one of '
                             f'{IMAGE_FORMATS}')
        self.save_path = str(save_path)
        self.name = name
        self.every = int(every)
        self.image_format = image_format
        self.folder: Optional[str] = None
        self.written = 0
        self.failures = 0
        self.emergency_ticks = 0
        self.closed = False
        self._seen = 0
        self._started = time.time()

    # -- folder ----------------------------------------------------------

    def _claim_folder(self) -> str:
        os.makedirs(self.save_path, exist_ok=True)
        if self.name:
            folder = osp.join(self.save_path, safe_name(self.name, 'drive'))
            os.makedirs(folder, exist_ok=True)
            return folder
        for index in range(100000):
            folder = osp.join(self.save_path, f'drive_{index:03d}')
            try:
                os.mkdir(folder)
                return folder
            except FileExistsError:
                continue
        raise OSError(f'{self.save_path}: no free drive_<n> folder name')

    def _start(self, agent: Any) -> None:
        self.folder = self._claim_folder()
        os.makedirs(osp.join(self.folder, TICKS_DIR), exist_ok=True)
        plan = getattr(agent, '_global_plan', None) or []
        sdc = getattr(getattr(agent, 'model', None), 'sdc', None)
        info = dict(
            format=FORMAT_VERSION, name=osp.basename(self.folder),
            started=time.strftime('%Y-%m-%dT%H:%M:%S'),
            every=self.every, image_format=self.image_format,
            agent=type(agent).__name__,
            settings=getattr(agent, 'settings', None),
            sensors=_safe_call(getattr(agent, 'sensors', None)),
            sdc_coverage=getattr(sdc, 'coverage', None),
            plan_gps=[[float(pos['lat']), float(pos['lon']),
                       int(getattr(cmd, 'value', cmd))]
                      for pos, cmd in plan])
        atomic_write(osp.join(self.folder, DRIVE_FILE), _json_bytes(info))

    # -- ticks -----------------------------------------------------------

    def record(self, agent: Any, input_data: Optional[Dict] = None,
               control: Any = None) -> Optional[str]:
        """Write this tick (call it at the end of ``run_step``).

        Args:
            agent: the ``SKGEAgent`` after its tick (``step``,
                ``control_metadata``, ``last_prediction``, ``model``,
                ``decoder``).
            input_data: the tick's sensor readings (for the full camera).
            control: the control returned this tick.

        Returns:
            The tick file written, or None (not a recorded tick, closed, or
            the write failed: logged once, the drive goes on).
        """
        if self.closed:
            return None
        self._seen += 1
        if (self._seen - 1) % self.every:
            return None
        try:
            if self.folder is None:
                self._start(agent)
            path = osp.join(self.folder, TICKS_DIR,
                            f'{int(getattr(agent, "step", self._seen)):05d}'
                            '.npz')
            arrays = self.tick_arrays(agent, input_data, control)
            atomic_write(path, npz_bytes(arrays))
        except Exception as err:  # recording never stops the drive
            self.failures += 1
            if self.failures == 1:
                print_log(f'DriveRecorder: tick {getattr(agent, "step", "?")}'
                          f' not recorded ({err!r}); the drive goes on, '
                          'later failures are counted in summary.json',
                          'current', level=WARNING)
            return None
        self.written += 1
        return path

    def tick_arrays(self, agent: Any, input_data: Optional[Dict] = None,
                    control: Any = None) -> Dict[str, np.ndarray]:
        """The arrays of one tick file (see the module doc)."""
        meta = dict(getattr(agent, 'control_metadata', None) or {})
        step = int(getattr(agent, 'step', -1))
        pred, sample = _fresh_prediction(agent, step)
        arrays: Dict[str, np.ndarray] = {}
        rgb = _camera(agent, input_data)
        if rgb is None and sample is not None:
            rgb = np.ascontiguousarray(
                sample['inputs']['rgb'].permute(1, 2, 0).cpu().numpy())
        if rgb is not None:
            arrays[f'rgb_{self.image_format}'] = encode_image(
                rgb, self.image_format)
        if pred is not None:
            if 'pred_seg' in pred:
                arrays['seg'] = pred.pred_seg.detach().cpu().argmax(
                    0).numpy().astype(np.uint8)
                bev = _bev(agent, pred, sample)
                if bev is not None:
                    arrays['sdc_bev'] = bev
            arrays['waypoints'] = pred.pred_waypoints.detach().cpu().numpy(
            ).astype(np.float32)
            arrays['target_point'] = np.asarray(
                sample['data_samples'].target_point, np.float32)
        values = _control_values(control, meta)
        arrays['control'] = np.asarray(values, np.float64)
        if meta.get('emergency_stop'):
            self.emergency_ticks += 1
        meta.setdefault('step', step)
        meta['speed'] = meta.get('speed', _speed(agent, input_data))
        meta['fresh'] = pred is not None
        arrays['meta'] = np.array(json.dumps(_json_ready(meta),
                                             allow_nan=True))
        return arrays

    def close(self, results: Any = None) -> Optional[str]:
        """Write ``summary.json`` (ticks written, failures, emergency
        stops, and the route's results when the leaderboard gives them);
        later calls do nothing. Returns the drive folder."""
        if self.closed:
            return self.folder
        self.closed = True
        if self.folder is None:
            return None
        summary = dict(ticks_seen=self._seen, ticks_written=self.written,
                       write_failures=self.failures,
                       emergency_stop_ticks=self.emergency_ticks,
                       wall_s=round(time.time() - self._started, 3))
        if results is not None:
            summary['results'] = results
        try:
            atomic_write(osp.join(self.folder, SUMMARY_FILE),
                         _json_bytes(summary))
        except OSError as err:
            print_log(f'DriveRecorder: {self.folder}: summary not written '
                      f'({err!r})', 'current', level=WARNING)
        return self.folder


def _safe_call(func) -> Any:
    try:
        return func() if func is not None else None
    except Exception:  # a broken sensors() must not stop the recording
        return None


def _fresh_prediction(agent: Any, step: int):
    """(pred, sample) of this very tick, or (None, None): an emergency
    stop on bad input keeps the previous tick's ``last_prediction``."""
    last = getattr(agent, 'last_prediction', None)
    if not last:
        return None, None
    pred, sample = last
    frame = sample['data_samples'].metainfo.get('frame')
    if frame is None or int(frame) != step:
        return None, None
    return pred, sample


def _camera(agent: Any, input_data: Optional[Dict]) -> Optional[np.ndarray]:
    """The front camera of ``input_data`` as RGB, None if malformed."""
    ids = getattr(getattr(agent, 'decoder', None), 'ids', None) or {}
    try:
        frame = np.asarray(input_data[ids.get('rgb', 'rgb')][1])
    except (TypeError, KeyError, IndexError, ValueError):
        return None
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] < 3:
        return None
    return np.ascontiguousarray(frame[..., 2::-1])


def _speed(agent: Any, input_data: Optional[Dict]) -> Optional[float]:
    ids = getattr(getattr(agent, 'decoder', None), 'ids', None) or {}
    try:
        return float(input_data[ids.get('speed', 'speed')][1]['speed'])
    except (TypeError, KeyError, IndexError, ValueError):
        return None


def _bev(agent: Any, pred, sample) -> Optional[np.ndarray]:
    from skge_mm.visualization.prediction_panel import prediction_bev
    model = getattr(agent, 'model', None)
    if model is None:
        return None
    grid = prediction_bev(model, pred, sample['inputs']['depth'])
    return None if grid is None else grid.numpy() > 0.5


def _control_values(control: Any, meta: Dict) -> List[float]:
    values = []
    for key in ('steer', 'throttle', 'brake'):
        value = getattr(control, key, None)
        if value is None:
            value = meta.get(key, float('nan'))
        values.append(float(value))
    return values


__all__ = ['DriveRecorder', 'encode_image', 'npz_bytes']
