"""CARLA sensor readings → the model's input sample.

See docs/data.md#input-normalisation and docs/evaluation.md#driving-agent.

The leaderboard hands an agent ``input_data[sensor_id] = (frame, data)``:
cameras as uint8 BGRA ``[H, W, 4]``, GNSS as ``[lat, lon, alt]``, IMU as
``[acc_x, acc_y, acc_z, gyro_x, gyro_y, gyro_z, compass]`` and the
speedometer as ``{'speed': m/s}``. The decoding reuses the dataset's own
functions and transforms so a frame gives the same tensors online as it
does from the saved PNGs.
"""
import math
from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional

import numpy as np

from skge_mm.datasets.carla_io import decode_depth
from skge_mm.datasets.ego_frame import to_ego_frame
from skge_mm.datasets.route_planner import GPS_MEAN, GPS_SCALE, gps_to_metres
from skge_mm.datasets.transforms import CarlaCenterCrop, PackDrivingInputs

#: x13's sensor ids (see :func:`x13_sensor_rig`)
X13_SENSOR_IDS = dict(rgb='rgb', depth='depth', gps='gps', imu='imu',
                      speed='speed')


class SensorInputError(ValueError):
    """A sensor reading is missing or malformed (names sensor and field)."""


def x13_sensor_rig(ids: Mapping[str, str] = X13_SENSOR_IDS,
                   width: int = 400, height: int = 300,
                   fov: float = 100.0) -> list:
    """x13's leaderboard sensor dicts: front RGB + depth, IMU, GNSS, speed.

    Cameras at (1.3, 0, 2.3) m, no rotation, 400×300, FOV 100; IMU tick
    0.05 s, GNSS tick 0.01 s, speedometer at 20 Hz. No LiDAR.
    """
    camera = dict(x=1.3, y=0.0, z=2.3, roll=0.0, pitch=0.0, yaw=0.0,
                  width=width, height=height, fov=fov)
    origin = dict(x=0.0, y=0.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.0)
    return [
        dict(type='sensor.camera.rgb', id=ids['rgb'], **camera),
        dict(type='sensor.camera.depth', id=ids['depth'], **camera),
        dict(type='sensor.other.imu', id=ids['imu'], sensor_tick=0.05,
             **origin),
        dict(type='sensor.other.gnss', id=ids['gps'], sensor_tick=0.01,
             **origin),
        dict(type='sensor.speedometer', id=ids['speed'],
             reading_frequency=20),
    ]


def bgra_to_rgb(frame: np.ndarray) -> np.ndarray:
    """CARLA camera frame uint8 [H, W, 4] (B, G, R, A) → RGB [H, W, 3]."""
    return frame[..., 2::-1]


def bgra_depth_to_metres(frame: np.ndarray,
                         rounding: str = 'float32') -> np.ndarray:
    """CARLA depth frame uint8 [H, W, 4] (B, G, R, A) → float32 metres.

    metres = 1000 (R + 256 G + 65536 B) / (256^3 - 1), with R = channel 2
    and B = channel 0 of the BGRA frame. x13 gets there through BGRA → RGB
    → BGR and weights [B, G, R] by [65536, 256, 1]: the same value.
    ``rounding``: as in ``skge_mm.datasets.carla_io.decode_depth``
    (``'x13'``: x13's float rounding bit for bit).
    """
    return decode_depth(bgra_to_rgb(frame), rounding)


@dataclass
class SensorFrame:
    """One tick's decoded sensors (full resolution, not yet cropped).

    Attributes:
        rgb: uint8 [H, W, 3], R, G, B order.
        depth: float32 [H, W] metres.
        position: float64 [2] GNSS position in metres (x north, y east).
        compass: IMU compass, radians (0 north, clockwise).
        speed: m/s.
        compass_was_nan: the IMU gave NaN and it was replaced by 0.
    """

    rgb: np.ndarray
    depth: np.ndarray
    position: np.ndarray
    compass: float
    speed: float
    compass_was_nan: bool = False


def _brief(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (log lines stay short)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _reading(input_data: Mapping[str, Any], sensor_id: str) -> Any:
    if not isinstance(input_data, Mapping):
        raise SensorInputError('input_data: expected a dict sensor id -> '
                               f'(frame, data), got '
                               f'{type(input_data).__name__}')
    if sensor_id not in input_data:
        raise SensorInputError(
            f'sensor {sensor_id!r}: missing from input_data (keys: '
            f'{_brief(sorted(map(str, input_data)), 200)}); is it in '
            'sensors()?')
    reading = input_data[sensor_id]
    if not (isinstance(reading, (tuple, list)) and len(reading) == 2):
        raise SensorInputError(f'sensor {sensor_id!r}: expected a (frame, '
                               f'data) pair, got {type(reading).__name__}')
    return reading[1]


def _array(value: Any, sensor_id: str, field: str) -> np.ndarray:
    """``np.asarray(value)``; a value numpy cannot read as one array (a
    ragged list, an object that fails) is a :class:`SensorInputError`."""
    try:
        return np.asarray(value)
    except Exception as err:  # whatever the value is, it is not readable
        reason = ' '.join(str(err).split())
        if len(reason) > 80:
            reason = reason[:77] + '...'
        raise SensorInputError(
            f'sensor {sensor_id!r}: field {field}: cannot be read as an '
            f'array ({type(value).__name__}: {reason})') from None


#: what a reading that is not numbers holds, by numpy dtype kind
_NOT_NUMBERS = dict(U='text', S='bytes', O='objects', b='bools',
                    c='complex numbers', M='dates', m='time spans',
                    V='raw bytes')


def _contents(values: np.ndarray) -> str:
    """``float64 [3]``, or ``text [3]`` for strings (for messages)."""
    kind = _NOT_NUMBERS.get(values.dtype.kind, values.dtype.name)
    return f'{kind} {list(values.shape)}'


def _camera(input_data: Mapping[str, Any], sensor_id: str) -> np.ndarray:
    frame = _array(_reading(input_data, sensor_id), sensor_id, 'image')
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 4:
        raise SensorInputError(
            f'sensor {sensor_id!r}: field image: expected uint8 [H, W, 4] '
            f'BGRA, got {_contents(frame)}')
    return frame


def _vector(input_data: Mapping[str, Any], sensor_id: str,
            min_len: int) -> np.ndarray:
    """The reading as float64 [N >= min_len]; it must hold real numbers
    (ints or floats: not strings, bools or objects)."""
    values = _array(_reading(input_data, sensor_id), sensor_id, 'data')
    if values.ndim != 1 or len(values) < min_len or \
            values.dtype.kind not in 'iuf':
        raise SensorInputError(
            f'sensor {sensor_id!r}: field data: expected at least '
            f'{min_len} number{"s" if min_len > 1 else ""}, got '
            f'{_contents(values)}')
    return values.astype(np.float64)


def _speed(input_data: Mapping[str, Any], sensor_id: str) -> float:
    """The speedometer's ``{'speed': m/s}`` as a float (one real number)."""
    data = _reading(input_data, sensor_id)
    if not isinstance(data, Mapping) or 'speed' not in data:
        raise SensorInputError(f'sensor {sensor_id!r}: field speed: '
                               "expected a dict with key 'speed', got "
                               f'{_brief(data)}')
    speed = data['speed']
    array = _array(speed, sensor_id, 'speed')
    if array.ndim != 0 or array.dtype.kind not in 'iuf':
        raise SensorInputError(f'sensor {sensor_id!r}: field speed: '
                               f'expected a number, got {_brief(speed)}')
    return float(array)


class CarlaSensorDecoder:
    """Leaderboard ``input_data`` → :class:`SensorFrame`.

    Args:
        ids: sensor id per role (``rgb``, ``depth``, ``gps``, ``imu``,
            ``speed``), as in :func:`x13_sensor_rig`.
        gps_mean: GPS reference, degrees (CARLA 0.9.10: 0, 0).
        gps_scale: metres per degree (lat, lon) for CARLA 0.9.10.
        nan_compass_to_zero: replace a NaN compass by 0, as the training
            loader does with NaN ``theta``. x13's agent does not; set False
            to reproduce it exactly (a NaN then reaches the target point).
        depth_rounding: ``'float32'`` or ``'x13'``, as the training
            pipeline's ``LoadCarlaDepth(rounding=...)``.
    """

    def __init__(self, ids: Mapping[str, str] = X13_SENSOR_IDS,
                 gps_mean=GPS_MEAN, gps_scale=GPS_SCALE,
                 nan_compass_to_zero: bool = True,
                 depth_rounding: str = 'float32') -> None:
        self.depth_rounding = depth_rounding
        self.ids = dict(X13_SENSOR_IDS, **ids)
        self.gps_mean, self.gps_scale = gps_mean, gps_scale
        self.nan_compass_to_zero = nan_compass_to_zero

    def __call__(self, input_data: Mapping[str, Any]) -> SensorFrame:
        ids = self.ids
        rgb = bgra_to_rgb(_camera(input_data, ids['rgb']))
        depth = bgra_depth_to_metres(_camera(input_data, ids['depth']),
                                     self.depth_rounding)
        if rgb.shape[:2] != depth.shape:
            raise SensorInputError(
                f"sensors {ids['rgb']!r} / {ids['depth']!r}: field image: "
                f'sizes differ, {rgb.shape[:2]} vs {depth.shape}')
        gnss = _vector(input_data, ids['gps'], 2)
        compass = float(_vector(input_data, ids['imu'], 1)[-1])
        was_nan = math.isnan(compass) and self.nan_compass_to_zero
        return SensorFrame(
            rgb=rgb, depth=depth,
            position=gps_to_metres(gnss, self.gps_mean, self.gps_scale),
            compass=0.0 if was_nan else compass,
            speed=_speed(input_data, ids['speed']), compass_was_nan=was_nan)


def local_target(target_xy: np.ndarray, frame: SensorFrame) -> np.ndarray:
    """Route node (metres, GPS frame) → ego frame, float32 [2].

    x13's "90 + θ" rotation: ``Rot(compass + pi/2)^T (target - position)``,
    +x right, -y forward; the same frame as the training target point.
    """
    return to_ego_frame(np.asarray(target_xy, np.float64), frame.position,
                        frame.compass).astype(np.float32)


class ModelInputBuilder:
    """:class:`SensorFrame` + route node → one sample of the data contract.

    Crops RGB and depth with the dataset's ``CarlaCenterCrop`` and packs them
    with ``PackDrivingInputs``, giving ``dict(inputs=dict(rgb=uint8 [3, S,
    S], depth=float32 [1, S, S] metres), data_samples=DrivingDataSample)``
    with ``target_point`` float32 [2], ``speed`` and ``command``.

    Args:
        crop_size: centre-crop side S in pixels (256).
    """

    def __init__(self, crop_size: int = 256) -> None:
        self.crop = CarlaCenterCrop(size=crop_size, keys=('rgb', 'depth'))
        self.pack = PackDrivingInputs(meta_keys=('frame', 'img_shape'))

    def __call__(self, frame: SensorFrame, target_xy: np.ndarray,
                 command: int = 4, step: Optional[int] = None) -> Dict:
        """Build the sample.

        Args:
            frame: this tick's decoded sensors.
            target_xy: next route node in metres (GPS frame).
            command: RoadOption value of that node.
            step: tick index, stored as metainfo ``frame``.
        """
        results = dict(rgb=frame.rgb, depth=frame.depth,
                       target_point=local_target(target_xy, frame),
                       speed=frame.speed, command=int(command))
        if step is not None:
            results['frame'] = step
        return self.pack(self.crop(results))


#: seed of the built-in world whose first frame the parity check uses
STARTUP_WORLD_SEED = 0


def startup_sample(crop_size: int = 256,
                   seed: int = STARTUP_WORLD_SEED) -> Dict:
    """The parity check's input: one frame of the built-in world, packed.

    The world (``skge_mm.datasets.synthetic.SyntheticWorld``, no LiDAR) is
    rendered at its first tick with x13's camera (400×300, FOV 100); the
    RGB and planar depth (m), the ego's GNSS position and compass, its speed
    (0 m/s: routes start standing) and the expert's next route node go
    through the agent's own :class:`ModelInputBuilder`. A
    road scene rather than uniform noise: a trained network's features
    explode on noise, and float32 rounding differences with them
    (docs/deployment.md#parity).

    Args:
        crop_size: the agent's centre crop, pixels.
        seed: the world's seed.

    Returns:
        ``dict(inputs=dict(rgb=uint8 [3, S, S], depth=float32 [1, S, S]),
        data_samples=DrivingDataSample)`` with ``target_point`` float32
        [2] (m, ego frame: +x right, -y forward), ``speed`` and
        ``command``.
    """
    from skge_mm.datasets.synthetic import SyntheticWorld
    world = SyntheticWorld(seed=seed, lidar=False)
    obs = world.observe()
    _, record = world.expert_control(obs)
    frame = SensorFrame(rgb=obs.rgb, depth=obs.depth, position=obs.position,
                        compass=obs.compass, speed=float(obs.speed))
    target = [record['x_command'], record['y_command']]
    return ModelInputBuilder(crop_size)(frame, target, record['command'], 0)
