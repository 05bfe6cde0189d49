"""The agent's fail-safe checks: sensor values and model outputs per tick.

See docs/reliability.md#agent-fail-safe. A tick whose sensor readings are
not finite, outside their physical range or not of the size the sensor rig
declares, whose GNSS fix jumped farther than the car can drive
(:class:`GpsJumpCheck`), or whose model output is missing, not finite or
implausible (waypoints absurdly far, controls beyond
:data:`CONTROL_LIMIT`), raises :class:`UnsafeInputError`;
:class:`SKGEAgent` turns that into an emergency stop for the tick (brake
1, throttle 0, steer held) without touching its controllers.
"""
import math
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from skge_mm.datasets.carla_io import DEPTH_FAR_M, MEASUREMENT_RANGES
from .sensor_input import (SensorFrame, SensorInputError, _camera, _speed,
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
#: the outputs the controllers read: a prediction without one stops
REQUIRED_OUTPUTS = ('pred_waypoints', 'pred_steer', 'pred_throttle',
                    'pred_brake')
#: plausible network controls: a trained control head stays near its
#: targets' range (steer [-1, 1], throttle and brake [0, 1]; x13's head,
#: steer = 2 relu(.) - 1 and throttle / brake relu, is unbounded above) and
#: the agent clips what is a little out as x13 does; a value two orders of
#: magnitude out (e.g. steer 1e30) is a broken model or backend, not a
#: full-lock command. Random-weight stand-ins give up to about +-10.
CONTROL_LIMIT = 100.0
CONTROL_RANGES = dict(pred_steer=(-CONTROL_LIMIT, CONTROL_LIMIT),
                      pred_throttle=(-CONTROL_LIMIT, CONTROL_LIMIT),
                      pred_brake=(-CONTROL_LIMIT, CONTROL_LIMIT))
#: GPS jump check: the fastest plausible ground speed, m/s (the
#: speedometer's limit), and what GNSS noise may add to a step, metres
MAX_GPS_SPEED_MPS = SPEED_RANGE_MPS[1]
GPS_JUMP_MARGIN_M = 5.0
#: the leaderboard's tick, s (20 Hz): the least time a tick counts for
TICK_S = 0.05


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
    _in_range('speed', f"sensor {ids['speed']!r}: field speed",
              _speed(input_data, ids['speed']), SPEED_RANGE_MPS)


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

    Every output of :data:`REQUIRED_OUTPUTS` must be there;
    ``pred_waypoints`` must be float [K >= 2, 2], finite and within
    :data:`MAX_WAYPOINT_M` of the car; every present output of
    :data:`CONTROL_OUTPUTS` must be one finite number, and steer, throttle
    and brake within :data:`CONTROL_RANGES` (inside them the agent clips
    as x13 does).

    Raises:
        UnsafeInputError: naming the output.
    """
    missing = [key for key in REQUIRED_OUTPUTS if key not in pred]
    if missing:
        raise UnsafeInputError('model output', f'model output {missing[0]}: '
                                               'missing from the prediction')
    waypoints = np.asarray(_numpy(pred.pred_waypoints), np.float64)
    if waypoints.ndim != 2 or waypoints.shape[1] != 2 or \
            waypoints.shape[0] < 2:
        raise UnsafeInputError(
            'model output', 'model output pred_waypoints: shape '
            f'{list(waypoints.shape)}, expected [K >= 2, 2]')
    if not np.isfinite(waypoints).all():
        raise UnsafeInputError('model output', 'model output '
                                               'pred_waypoints: not finite')
    far = float(np.abs(waypoints).max())
    if far > MAX_WAYPOINT_M:
        raise UnsafeInputError(
            'model output', f'model output pred_waypoints: {far:g} m away, '
            f'more than {MAX_WAYPOINT_M:g} m')
    for key in CONTROL_OUTPUTS:
        if key not in pred:
            continue
        value = np.asarray(_numpy(pred.get(key)), np.float64)
        if value.size != 1:
            raise UnsafeInputError(
                'model output', f'model output {key}: shape '
                f'{list(value.shape)}, expected one number')
        if not np.isfinite(value).all():
            raise UnsafeInputError('model output',
                                   f'model output {key}: {value.tolist()} '
                                   'is not finite')
        low, high = CONTROL_RANGES.get(key, (-math.inf, math.inf))
        number = float(value.reshape(()))
        if not low <= number <= high:
            raise UnsafeInputError(
                'model output', f'model output {key}: {number:g} outside '
                f'[{low:g}, {high:g}], beyond what a trained control head '
                'gives')


class GpsJumpCheck:
    """Refuses a GNSS fix farther from the last good one than a car drives.

    A fix more than ``max_speed × elapsed + margin`` metres from the last
    accepted fix is a bad tick; ``elapsed`` is the time since that fix:
    the timestamps' difference, but at least :data:`TICK_S` per tick. The
    next fixes are compared with the last good one, so one glitch (or a
    few) never moves the car, the route planner included; a lasting offset
    is accepted once the time allows it.

    Args:
        max_speed: fastest plausible speed, m/s (:data:`MAX_GPS_SPEED_MPS`).
        margin: GNSS noise allowed on top, metres
            (:data:`GPS_JUMP_MARGIN_M`).
        tick_s: the least time one tick counts for, s (:data:`TICK_S`).
    """

    def __init__(self, max_speed: float = MAX_GPS_SPEED_MPS,
                 margin: float = GPS_JUMP_MARGIN_M,
                 tick_s: float = TICK_S) -> None:
        self.max_speed, self.margin, self.tick_s = max_speed, margin, tick_s
        #: (position float [2] m, step, timestamp s) of the last good fix
        self.last: Optional[Tuple[np.ndarray, int, float]] = None

    def __call__(self, position: np.ndarray, step: int, timestamp: float,
                 sensor_id: str = 'gps') -> None:
        """Accept this tick's fix (metres), or raise.

        Raises:
            UnsafeInputError: ``gps``, naming the distance and the limit;
                the last good fix is kept.
        """
        position = np.asarray(position, np.float64)
        if self.last is not None:
            last, last_step, last_time = self.last
            elapsed = (step - last_step) * self.tick_s
            if math.isfinite(timestamp - last_time):
                elapsed = max(elapsed, timestamp - last_time)
            allowed = self.max_speed * elapsed + self.margin
            distance = float(np.linalg.norm(position - last))
            if not distance <= allowed:
                raise UnsafeInputError(
                    'gps', f'sensor {sensor_id!r}: field position: '
                    f'{distance:.1f} m from the last good fix '
                    f'{elapsed:.2f} s before, more than {allowed:.1f} m '
                    f'({self.max_speed:g} m/s x {elapsed:.2f} s + '
                    f'{self.margin:g} m)')
        self.last = (position.copy(), int(step), float(timestamp))


def _numpy(value: Any) -> Any:
    return value.detach().cpu().numpy() if hasattr(value, 'detach') \
        else value
