"""Training-loop extensions: hooks, the MGN loss balancer, checkpoints,
random states."""
from .hooks import ExactResumeHook, PlainCheckpointHook
from .mgn import MGNBalancer
from .rng_state import capture_rng_state, restore_rng_state, seed_worker
from .safe_checkpoint_load import (UnsafeCheckpointError, from_plain,
                                   safe_torch_load, to_plain)

__all__ = ['ExactResumeHook', 'MGNBalancer', 'PlainCheckpointHook',
           'UnsafeCheckpointError', 'capture_rng_state', 'from_plain',
           'restore_rng_state', 'safe_torch_load', 'seed_worker', 'to_plain']
