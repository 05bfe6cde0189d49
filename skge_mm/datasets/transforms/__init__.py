"""Pipeline transforms for the CARLA driving data (TRANSFORMS registry)."""
from .crop import CarlaCenterCrop, CenterCrop256
from .formatting import PackDrivingInputs
from .lidar_histogram import LidarToHistogram
from .loading import (LoadCarlaDepth, LoadCarlaLidar, LoadCarlaRGB,
                      LoadCarlaSemantic)

__all__ = ['LoadCarlaRGB', 'LoadCarlaDepth', 'LoadCarlaSemantic',
           'LoadCarlaLidar', 'CarlaCenterCrop', 'CenterCrop256',
           'LidarToHistogram', 'PackDrivingInputs']
