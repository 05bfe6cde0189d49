"""A small deterministic driving simulator writing the TransFuser layout."""
from .expert import Expert, PIDController
from .renderer import Renderer
from .road_map import RoadMap
from .sensors import LidarSensor, PinholeCamera
from .vehicle import VehicleControl
from .world import Observation, SyntheticWorld
from .writer import SyntheticRoute, make_synthetic_dataset

__all__ = ['SyntheticWorld', 'Observation', 'VehicleControl', 'RoadMap',
           'Renderer', 'PinholeCamera', 'LidarSensor', 'Expert',
           'PIDController', 'SyntheticRoute',
           'make_synthetic_dataset']
