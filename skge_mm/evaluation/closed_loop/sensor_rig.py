"""The world's sensors as the dict a leaderboard-1.0 run hands an agent.

``input_data[sensor_id] = (frame, data)`` for every sensor of the agent's
``sensors()``: cameras as uint8 BGRA ``[H, W, 4]`` (RGB; depth with CARLA's
24-bit code, R + 256 G + 65536 B over 256³ - 1 of 1000 m; semantic
segmentation with the tag in R), LiDAR float32 ``[N, 4]``, GNSS
``[lat, lon, alt]``, IMU ``[acc x, y, z, gyro x, y, z, compass]`` and the
speedometer ``{'speed': m/s}`` (docs/evaluation.md#closed-loop).
"""
import math
from typing import Dict, List, Sequence, Tuple

import numpy as np

from ...datasets.carla_io import encode_depth
from ...datasets.synthetic.gnss import compass, world_to_gnss
from ...datasets.synthetic.renderer import Renderer
from ...datasets.synthetic.sensors import LidarSensor, PinholeCamera

CAMERA_TYPES = ('sensor.camera.rgb', 'sensor.camera.depth',
                'sensor.camera.semantic_segmentation')
OTHER_TYPES = ('sensor.lidar.ray_cast', 'sensor.other.gnss',
               'sensor.other.imu', 'sensor.speedometer')


class SensorSetupError(ValueError):
    """The agent asked for a sensor the world cannot provide."""


def _bgra(rgb: np.ndarray) -> np.ndarray:
    alpha = np.full(rgb.shape[:2] + (1, ), 255, np.uint8)
    return np.ascontiguousarray(np.concatenate([rgb[..., ::-1], alpha], -1))


class SensorRig:
    """Builds ``input_data`` from the world, for the agent's sensors.

    Args:
        sensors: the agent's ``sensors()`` list of dicts.
    """

    def __init__(self, sensors: Sequence[Dict]) -> None:
        self.sensors = list(sensors)
        self.cameras: Dict[Tuple, Tuple[Renderer, Tuple]] = {}
        self.lidar = None
        ids = [s.get('id') for s in self.sensors]
        if len(set(ids)) != len(ids) or None in ids:
            raise SensorSetupError(f'sensor ids must be unique, got {ids}')
        for s in self.sensors:
            kind = s.get('type')
            if kind in CAMERA_TYPES:
                if s.get('pitch', 0.0) or s.get('roll', 0.0):
                    raise SensorSetupError(f'sensor {s["id"]!r}: pitch and '
                                           'roll must be 0')
                key = self._camera_key(s)
                if key not in self.cameras:
                    cam = PinholeCamera(int(s.get('width', 800)),
                                        int(s.get('height', 600)),
                                        float(s.get('fov', 90.0)),
                                        (0.0, 0.0, float(s.get('z', 0.0))))
                    self.cameras[key] = Renderer(cam)
            elif kind == 'sensor.lidar.ray_cast':
                self.lidar = Renderer(PinholeCamera(4, 3), LidarSensor(
                    mount=(s.get('x', 0.0), s.get('y', 0.0),
                           s.get('z', 0.0))))
            elif kind not in OTHER_TYPES:
                raise SensorSetupError(f'sensor {s.get("id")!r}: type '
                                       f'{kind!r} is not available')
        self._prev = None

    @staticmethod
    def _camera_key(s: Dict) -> Tuple:
        return tuple(float(s.get(k, d)) for k, d in (
            ('x', 0.0), ('y', 0.0), ('z', 0.0), ('yaw', 0.0),
            ('width', 800), ('height', 600), ('fov', 90.0)))

    @property
    def needs_render(self) -> bool:
        return bool(self.cameras) or self.lidar is not None

    def types(self) -> List[str]:
        return [s['type'] for s in self.sensors]

    def read(self, world) -> Dict:
        """This tick's ``input_data`` (and :attr:`last_rgb` of the first
        RGB camera, for recording)."""
        ego = world.ego
        frame = world.tick
        out: Dict = {}
        images = {}
        boxes = tags = None
        if self.needs_render:
            boxes, tags = world.scene()
        for key, renderer in self.cameras.items():
            x, y, z, yaw = key[:4]
            c, s = math.cos(ego.yaw), math.sin(ego.yaw)
            pose = (ego.x + c * x - s * y, ego.y + s * x + c * y,
                    ego.yaw + math.radians(yaw))
            images[key] = renderer.render_camera(
                pose, boxes, world.map.ground_tags, tags)
        lat, lon = world_to_gnss(ego.x, ego.y)
        yaw_rate = accel = 0.0
        if self._prev is not None:
            accel = (ego.speed - self._prev[0]) / world.dt
            yaw_rate = math.remainder(ego.yaw - self._prev[1],
                                      2 * math.pi) / world.dt
        self._prev = (ego.speed, ego.yaw)
        self.last_rgb = None
        for s in self.sensors:
            kind, sid = s['type'], s['id']
            if kind in CAMERA_TYPES:
                rgb, depth, seg = images[self._camera_key(s)]
                if kind == 'sensor.camera.rgb':
                    data = _bgra(rgb)
                    if self.last_rgb is None:
                        self.last_rgb = rgb
                elif kind == 'sensor.camera.depth':
                    data = _bgra(encode_depth(depth))
                else:
                    zeros = np.zeros_like(seg)
                    data = _bgra(np.stack([seg, zeros, zeros], -1))
            elif kind == 'sensor.lidar.ray_cast':
                data = self.lidar.render_lidar((ego.x, ego.y, ego.yaw),
                                               boxes)
            elif kind == 'sensor.other.gnss':
                data = np.array([lat, lon, 0.0])
            elif kind == 'sensor.other.imu':
                data = np.array([accel, ego.speed * yaw_rate, 9.81, 0.0,
                                 0.0, yaw_rate, compass(ego.yaw)])
            else:
                data = {'speed': float(ego.speed)}
            out[sid] = (frame, data)
        return out
