"""Tiny registered components, made-up batches and the tools as modules,
for tests and the demo.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.driving_batch': [
        'fake_driving_batch'],
    '.tool_modules': [
        'load_tool', 'tools_dir'],
    '.toy_driving': [
        'ToyWaypointDataset', 'ToyWaypointRegressor'],
})
