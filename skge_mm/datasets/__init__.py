"""skge_mm.datasets: the TransFuser / x13 CARLA data and its pipeline."""
from .carla_io import CarlaDataError
from .carla_transfuser_dataset import CarlaTransFuserDataset
from .ego_frame import to_ego_frame
from .synthetic import SyntheticWorld, make_synthetic_dataset
from .synthetic_carla_dataset import (SyntheticCarlaDataset,
                                      ensure_synthetic_data)
from .transforms import (CarlaCenterCrop, CenterCrop256, LidarToHistogram,
                         LoadCarlaDepth, LoadCarlaLidar, LoadCarlaRGB,
                         LoadCarlaSemantic, PackDrivingInputs)

__all__ = ['CarlaTransFuserDataset', 'SyntheticCarlaDataset',
           'SyntheticWorld', 'make_synthetic_dataset', 'ensure_synthetic_data',
           'CarlaDataError', 'to_ego_frame',
           'LoadCarlaRGB', 'LoadCarlaDepth', 'LoadCarlaSemantic',
           'LoadCarlaLidar', 'CarlaCenterCrop', 'CenterCrop256',
           'LidarToHistogram', 'PackDrivingInputs']
