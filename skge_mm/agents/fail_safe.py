"""The agent's fail-safe checks: sensor values and model outputs per tick.

See docs/reliability.md#bad-input. A tick whose sensor readings are not
finite, outside their physical range or not of the size the sensor rig
declares, or whose model output is not finite (or its waypoints absurdly
far), raises :class:`UnsafeInputError`; :class:`SKGEAgent` turns that into
an emergency stop for the tick (brake 1, throttle 0, steer held) without
touching its controllers.
"""
import math
from typing import Any, Dict, Mapping, Sequence, Tuple

import numpy as np

from skge_mm.datasets.carla_io import DEPTH_FAR_M, MEASUREMENT_RANGES
from .sensor_input import (SensorFrame, SensorInputError, _camera, _reading,
                           _vector)

#: GNSS latitude / longitude, degrees
LATITUDE_RANGE = (-90.0, 90.0)
LONGITUDE_RANGE = (-180.0, 180.0)
#: IMU compass, radians (CARLA: 0 .. 2 pi)
COMPASS_RANGE = (-2 * math.pi, 2 * math.pi)
#: speedometer, m/s (the same range as the training data's ``speed``)
SPEED_RANGE_MPS = MEASUREMENT_RANGES['speed']
#: decoded depth, metres
DEPTH_RANGE_M = (0.0, DEPTH_FAR_M)
#: farthest plausible predicted waypoint, metres (3 waypoints 0.5 s apart
#: at 60 m/s are within 90 m)
MAX_WAYPOINT_M = 100.0
#: the model's outputs that must be finite, besides the waypoints
CONTROL_OUTPUTS = ('pred_steer', 'pred_throttle', 'pred_brake',
                   'pred_red_light', 'pred_stop_sign')


class UnsafeInputError(SensorInputError):
    """A sensor value or model output is not finite or out of range.

    Args:
        kind: short group name for counting (``'gps'``, ``'compass'``,
            ``'speed'``, ``'image size'``, ``'depth'``, ``'model output'``).
        message: one line naming the sensor (or output) and field.
    """

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(message)


def camera_sizes(rig: Sequence[Mapping[str, Any]]) -> Dict[str, Tuple]:
    """Sensor id → (height, width) of every camera of a sensor rig."""
    return {s['id']: (int(s['height']), int(s['width'])) for s in rig
            if str(s.get('type', '')).startswith('sensor.camera')
            and 'width' in s and 'height' in s}


def _in_range(kind: str, where: str, value: float,
              bounds: Tuple[float, float]) -> None:
    if not math.isfinite(value):
        raise UnsafeInputError(kind, f'{where}: {value} is not finite')
    if not bounds[0] <= value <= bounds[1]:
        raise UnsafeInputError(kind, f'{where}: {value:g} outside '
                                     f'[{bounds[0]:g}, {bounds[1]:g}]')


def check_readings(input_data: Mapping[str, Any], ids: Mapping[str, str],
                   sizes: Mapping[str, Tuple[int, int]]) -> None:
    """Check one tick's raw leaderboard readings before decoding them.

    Cameras must be uint8 BGRA of the size the rig declares (``sizes``);
    GNSS latitude / longitude, the IMU compass and the speed must be finite
    and within :data:`LATITUDE_RANGE`, :data:`LONGITUDE_RANGE`,
    :data:`COMPASS_RANGE` and :data:`SPEED_RANGE_MPS`.

    Args:
        input_data: ``sensor id → (frame, data)``.
        ids: sensor id per role (``rgb``, ``depth``, ``gps``, ``imu``,
            ``speed``).
        sizes: sensor id → declared (height, width), see
            :func:`camera_sizes`.

    Raises:
        SensorInputError: a missing or malformed reading.
        UnsafeInputError: a value that is not finite, out of range or of
            the wrong size.
    """
    for role in ('rgb', 'depth'):
        sensor_id = ids[role]
        frame = _camera(input_data, sensor_id)
        want = sizes.get(sensor_id)
        if want is not None and tuple(frame.shape[:2]) != tuple(want):
            raise UnsafeInputError(
                'image size', f'sensor {sensor_id!r}: field image: '
                f'{frame.shape[1]}x{frame.shape[0]}, the sensor rig '
                f'declares {want[1]}x{want[0]}')
    gnss = _vector(input_data, ids['gps'], 2)
    _in_range('gps', f"sensor {ids['gps']!r}: field latitude",
              float(gnss[0]), LATITUDE_RANGE)
    _in_range('gps', f"sensor {ids['gps']!r}: field longitude",
              float(gnss[1]), LONGITUDE_RANGE)
    compass = float(_vector(input_data, ids['imu'], 1)[-1])
    _in_range('compass', f"sensor {ids['imu']!r}: field compass", compass,
              COMPASS_RANGE)
    speed_data = _reading(input_data, ids['speed'])
    speed = speed_data.get('speed') if isinstance(speed_data, Mapping) \
        else None
    array = np.asarray(speed) if speed is not None else None
    if array is None or array.ndim != 0 or array.dtype.kind not in 'iuf':
        raise SensorInputError(f"sensor {ids['speed']!r}: field speed: "
                               f'expected a number, got {speed!r}')
    _in_range('speed', f"sensor {ids['speed']!r}: field speed",
              float(speed), SPEED_RANGE_MPS)


def check_frame(frame: SensorFrame, depth_id: str = 'depth') -> None:
    """Check the decoded frame: depth finite and in :data:`DEPTH_RANGE_M`.

    Raises:
        UnsafeInputError: naming the sensor and field.
    """
    depth = frame.depth
    low, high = DEPTH_RANGE_M
    if not np.isfinite(depth).all():
        raise UnsafeInputError('depth', f'sensor {depth_id!r}: field depth: '
                                        'not finite')
    d_min, d_max = float(depth.min()), float(depth.max())
    if d_min < low or d_max > high:
        raise UnsafeInputError(
            'depth', f'sensor {depth_id!r}: field depth: {d_min:g}..'
            f'{d_max:g} m outside [{low:g}, {high:g}]')
    if not np.isfinite(frame.position).all():
        raise UnsafeInputError('gps', 'sensor gps: field position: not '
                                      'finite')


def check_prediction(pred: Any) -> None:
    """Check the model's output sample before the controllers see it.

    ``pred_waypoints`` must be finite and within :data:`MAX_WAYPOINT_M` of
    the car; every present output of :data:`CONTROL_OUTPUTS` must be
    finite (their ranges are the agent's to clip).

    Raises:
        UnsafeInputError: naming the output.
    """
    waypoints = np.asarray(_numpy(pred.pred_waypoints), np.float64)
    if not np.isfinite(waypoints).all():
        raise UnsafeInputError('model output', 'model output '
                                               'pred_waypoints: not finite')
    far = float(np.abs(waypoints).max()) if waypoints.size else 0.0
    if far > MAX_WAYPOINT_M:
        raise UnsafeInputError(
            'model output', f'model output pred_waypoints: {far:g} m away, '
            f'more than {MAX_WAYPOINT_M:g} m')
    for key in CONTROL_OUTPUTS:
        if key not in pred:
            continue
        value = np.asarray(_numpy(pred.get(key)), np.float64)
        if not np.isfinite(value).all():
            raise UnsafeInputError('model output',
                                   f'model output {key}: {value.tolist()} '
                                   'is not finite')


def _numpy(value: Any) -> Any:
    return value.detach().cpu().numpy() if hasattr(value, 'detach') \
        else value
