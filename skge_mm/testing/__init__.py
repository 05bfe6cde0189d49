"""Tiny registered components and made-up batches for tests and the demo.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.driving_batch': [
        'fake_driving_batch'],
    '.toy_driving': [
        'ToyWaypointDataset', 'ToyWaypointRegressor'],
})
