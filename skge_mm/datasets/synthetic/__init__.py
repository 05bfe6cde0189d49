"""A small deterministic driving simulator writing the TransFuser layout.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.expert': [
        'Expert', 'PIDController'],
    '.renderer': [
        'Renderer'],
    '.road_map': [
        'RoadMap'],
    '.sensors': [
        'LidarSensor', 'PinholeCamera'],
    '.vehicle': [
        'VehicleControl'],
    '.world': [
        'Observation', 'SyntheticWorld'],
    '.writer': [
        'SyntheticRoute', 'make_synthetic_dataset'],
})
