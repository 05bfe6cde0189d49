"""Hooks registered into mmseg's HOOKS registry."""
from .atomic_checkpoint_hook import AtomicCheckpointHook
from .driving_visualization_hook import DrivingVisualizationHook
from .exact_resume_hook import ExactResumeHook
from .nonfinite_guard_hook import NonFiniteError, NonFiniteGuardHook
from .plain_checkpoint_hook import PlainCheckpointHook

__all__ = ['AtomicCheckpointHook', 'DrivingVisualizationHook',
           'ExactResumeHook', 'NonFiniteError', 'NonFiniteGuardHook',
           'PlainCheckpointHook']
