"""Tiny registered components and made-up batches for tests and the demo."""
from .driving_batch import fake_driving_batch
from .toy_driving import ToyWaypointDataset, ToyWaypointRegressor

__all__ = ['ToyWaypointDataset', 'ToyWaypointRegressor', 'fake_driving_batch']
