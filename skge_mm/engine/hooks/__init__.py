"""Hooks registered into mmseg's HOOKS registry."""
from .driving_visualization_hook import DrivingVisualizationHook
from .plain_checkpoint_hook import PlainCheckpointHook

__all__ = ['DrivingVisualizationHook', 'PlainCheckpointHook']
