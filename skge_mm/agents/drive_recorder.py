"""Per-tick recordings of a CARLA drive, and their video.

See docs/carla.md#drive-recordings.

When the agent settings name a ``save_path``, the agent gives every tick
to :meth:`DriveRecorder.record`, which writes one file per tick into a
folder per drive (route)::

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
metadata only. Every file is written to a temporary name and renamed, so a
reader never sees a partial tick; a tick that cannot be written is logged
once and skipped, never stopping the drive.
"""
import io
import json
import os
import os.path as osp
import re
import time
import zipfile
from dataclasses import asdict, is_dataclass
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
from mmengine.logging import print_log

from skge_mm.utils.atomic_write import atomic_write

WARNING = 30
#: version of the layout above
FORMAT_VERSION = 1
DRIVE_FILE = 'drive.json'
SUMMARY_FILE = 'summary.json'
TICKS_DIR = 'ticks'
IMAGE_FORMATS = ('jpg', 'png')
#: deflate level of the tick files (1: fast; the camera is encoded already)
ZIP_LEVEL = 1
_NAME = re.compile(r'[^A-Za-z0-9_.-]+')


class DriveFormatError(ValueError):
    """A drive folder or tick file that does not follow the layout above.

    ``str()`` is ``<file>: <what>`` (one line).
    """

    def __init__(self, source: str, what: str) -> None:
        self.source, self.what = source, what
        super().__init__(f'{source}: {what}')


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


def safe_name(text: str) -> str:
    """A folder-name-safe version of ``text`` (no separators, no ``..``)."""
    name = _NAME.sub('-', str(text)).strip('-.')
    return name or 'drive'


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


def decode_image(data: np.ndarray, source: str = '<tick>') -> np.ndarray:
    """Encoded bytes (uint8 [N]) → uint8 [H, W, 3] RGB."""
    import cv2
    bgr = cv2.imdecode(np.asarray(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DriveFormatError(source, 'camera image cannot be decoded')
    return bgr[..., ::-1]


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
            folder = osp.join(self.save_path, safe_name(self.name))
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


# -- reading ---------------------------------------------------------------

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
        step = int(osp.splitext(osp.basename(path))[0])
        if (start is not None and step < start) or \
                (end is not None and step >= end):
            continue
        tick = read_tick(path)
        tick['meta'].setdefault('step', step)
        yield tick


# -- video -----------------------------------------------------------------

#: the leaderboard's tick, s (20 Hz)
TICK_S = 0.05


def _tick_layout(paths: Sequence[str]) -> Tuple[bool, bool]:
    """Whether any tick holds a seg / an SDC grid (zip listings only)."""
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


class _FrameSink:
    """The recorder's video writer: pads every frame to one size (a tick
    without a model output has fewer panels), scales it and writes MP4
    (OpenCV ``mp4v``) or collects GIF frames."""

    def __init__(self, path: str, fps: float, size: Tuple[int, int],
                 scale: float) -> None:
        import cv2
        self.path, self.fps, self.scale = path, fps, scale
        self.height, self.width = size
        self.out_size = (max(1, int(round(self.width * scale))),
                         max(1, int(round(self.height * scale))))
        self.gif = path.lower().endswith('.gif')
        self.frames: List[Any] = []
        self.count = 0
        self.video = None if self.gif else cv2.VideoWriter(
            path, cv2.VideoWriter_fourcc(*'mp4v'), fps, self.out_size)
        if self.video is not None and not self.video.isOpened():
            raise OSError(f'{path}: OpenCV cannot write an mp4v video here')

    def write(self, img: np.ndarray) -> None:
        """Add one BGR frame."""
        import cv2
        h, w = img.shape[:2]
        canvas = np.zeros((self.height, self.width, 3), np.uint8)
        canvas[:min(h, self.height), :min(w, self.width)] = \
            img[:self.height, :self.width]
        if self.scale != 1.0:
            canvas = cv2.resize(canvas, self.out_size,
                                interpolation=cv2.INTER_AREA)
        self.count += 1
        if self.gif:
            from PIL import Image
            self.frames.append(Image.fromarray(canvas[..., ::-1]).convert(
                'P', palette=Image.ADAPTIVE))
        else:
            self.video.write(canvas)

    def release(self) -> None:
        """Finish the file."""
        if self.video is not None:
            self.video.release()
        elif self.frames:
            self.frames[0].save(self.path, save_all=True,
                                append_images=self.frames[1:],
                                duration=int(round(1000 / self.fps)),
                                loop=0)


def render_drive(folder: str, out: str, every: int = 2,
                 start: Optional[int] = None, end: Optional[int] = None,
                 scale: float = 1.0) -> Dict[str, Any]:
    """Render a recorded drive as the closed-loop ``--record`` video.

    The frames are composed by the closed-loop evaluation's own
    ``RouteRecorder.frame`` (docs/evaluation.md#closed-loop): the camera,
    then the predicted seg and the SDC BEV with the waypoints, the time,
    speed and controls, and the notes of the last second (here: the
    agent's emergency stops and their reason). A tick without a model
    output of its own shows the last one, as the live agent does.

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
    from types import SimpleNamespace

    import torch

    from skge_mm.evaluation.closed_loop.recording import RouteRecorder
    from skge_mm.structures import NUM_SEG_CLASSES, DrivingDataSample
    if every < 1 or scale <= 0:
        raise ValueError(f'render: every must be >= 1 and scale > 0, got '
                         f'{every} and {scale}')
    coverage = read_drive(folder).get('sdc_coverage') or 64.0
    paths = []
    for path in tick_files(folder):
        step = int(osp.splitext(osp.basename(path))[0])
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
    has_seg, has_bev = _tick_layout([p for _, p in paths])
    first = read_tick(paths[0][1])
    cam_h, cam_w = first['rgb'].shape[:2] if first['rgb'] is not None \
        else (300, 400)
    size = (cam_h, cam_w + cam_h * (int(has_seg) + int(has_bev)))
    sink = _FrameSink(out, fps, size, scale)
    recorder = RouteRecorder(osp.splitext(out)[0], every=1)
    recorder.writer = sink  # frames go to the sink, not to <stem>.mp4
    holder = SimpleNamespace(last_prediction=None,
                             model=SimpleNamespace(sdc=None))
    recorder.agent = holder
    events: List[Any] = []
    criteria = SimpleNamespace(events=lambda: events)
    black = np.zeros((cam_h, cam_w, 3), np.uint8)
    try:
        for index, (step, path) in enumerate(paths):
            tick = first if index == 0 else read_tick(path)
            meta = tick['meta']
            if meta.get('emergency_stop'):
                reason = str(meta.get('reason', ''))
                events.append(SimpleNamespace(
                    type='emergency stop: ' + (reason[:57] + '...'
                                               if len(reason) > 60
                                               else reason)))
            if tick['waypoints'] is not None:
                pred = DrivingDataSample()
                pred.pred_waypoints = torch.as_tensor(tick['waypoints'])
                depth = None
                if tick['seg'] is not None:
                    seg = np.asarray(tick['seg'], np.int64)
                    onehot = np.eye(NUM_SEG_CLASSES, dtype=np.float32)[
                        np.clip(seg, 0, NUM_SEG_CLASSES - 1)]
                    pred.pred_seg = torch.from_numpy(
                        onehot.transpose(2, 0, 1).copy())
                    depth = torch.zeros((1, ) + seg.shape)
                holder.last_prediction = (pred, {'inputs': {'depth': depth}})
                grid = tick['sdc_bev']
                holder.model = SimpleNamespace(
                    sdc=None if grid is None else _StoredGrid(grid,
                                                              coverage))
            rgb = tick['rgb'] if tick['rgb'] is not None else black
            speed = meta.get('speed')
            world = SimpleNamespace(tick=step, ego=SimpleNamespace(
                speed=float('nan') if speed is None else float(speed)))
            recorder.frame(world, SimpleNamespace(last_rgb=rgb), holder,
                           tuple(tick['control']), criteria,
                           float(meta.get('timestamp', step * TICK_S)))
    finally:
        sink.release()
    return dict(frames=sink.count, fps=fps, size=sink.out_size,
                first_step=steps[0], last_step=steps[-1])


class _StoredGrid:
    """Stands for the model's ``sdc``: returns the recorded grid (the
    recorder's BEV panel calls ``model.sdc(seg, depth, lidar)``) and has
    its ``coverage`` (metres)."""

    def __init__(self, grid: np.ndarray, coverage: float = 64.0) -> None:
        import torch
        self.grid = torch.from_numpy(np.asarray(grid, np.float32))[None]
        self.coverage = float(coverage)

    def __call__(self, *args, **kwargs):
        return self.grid


__all__ = ['DriveRecorder', 'DriveFormatError', 'FORMAT_VERSION',
           'IMAGE_FORMATS', 'decode_image', 'encode_image', 'iter_ticks',
           'list_drives', 'npz_bytes', 'read_drive', 'read_tick',
           'render_drive', 'safe_name', 'tick_files']
