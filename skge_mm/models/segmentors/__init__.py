"""Whole driving models."""
from .driving_encoder import DrivingEncoder
from .skge_driver import (AFTER_SDC, TASKS, TENSOR_OUTPUTS, SKGEDriver,
                          driving_task_losses)

__all__ = ['AFTER_SDC', 'DrivingEncoder', 'SKGEDriver', 'TASKS',
           'TENSOR_OUTPUTS', 'driving_task_losses']
