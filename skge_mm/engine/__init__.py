"""Training-loop extensions: hooks, the MGN loss balancer, checkpoints,
random states.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.hooks': [
        'ExactResumeHook', 'PlainCheckpointHook'],
    'skge_mm.models.losses.mgn': [
        'MGNBalancer'],
    'skge_mm.utils.safe_checkpoint_load': [
        'UnsafeCheckpointError', 'from_plain', 'safe_torch_load', 'to_plain'],
    '.rng_state': [
        'capture_rng_state', 'restore_rng_state', 'seed_worker'],
})
