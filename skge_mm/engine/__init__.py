"""Training-loop extensions: hooks, the MGN loss balancer, checkpoints."""
from .hooks import PlainCheckpointHook
from .mgn import MGNBalancer
from .plain_checkpoint import (UnsafeCheckpointError, from_plain,
                               safe_torch_load, to_plain)

__all__ = ['MGNBalancer', 'PlainCheckpointHook', 'UnsafeCheckpointError',
           'from_plain', 'safe_torch_load', 'to_plain']
