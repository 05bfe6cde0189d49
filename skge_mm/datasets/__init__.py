"""skge_mm.datasets: the TransFuser / x13 CARLA data and its pipeline.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.carla_io': [
        'CarlaDataError'],
    '.carla_transfuser_dataset': [
        'CarlaTransFuserDataset'],
    '.ego_frame': [
        'to_ego_frame'],
    '.synthetic': [
        'SyntheticWorld', 'make_synthetic_dataset'],
    '.synthetic_carla_dataset': [
        'SyntheticCarlaDataset', 'ensure_synthetic_data'],
    '.transforms': [
        'CarlaCenterCrop', 'CenterCrop256', 'LidarToHistogram',
        'LoadCarlaDepth', 'LoadCarlaLidar', 'LoadCarlaRGB',
        'LoadCarlaSemantic', 'PackDrivingInputs'],
})
