"""Direct control MLP (docs/models.md#architecture)."""
from typing import Dict, Optional

from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor, nn


@MODELS.register_module()
class ControlMLPHead(BaseModule):
    """Linear → Linear → ReLU (no activation between) → steer/throttle/brake.

    ``o = relu(fc2(fc1(h)))``; ``steer = 2 o0 - 1`` in [-1, ∞),
    ``throttle = max_throttle · o1`` in [0, ∞), ``brake = o2`` in [0, ∞).
    Nothing is clipped here (x13 clips to [-1, 1], [0, 0.75] and rounds the
    brake only in the agent).

    Args:
        in_channels: input size, the final GRU state + bias (232).
        mid_channels: size of the first Linear (136).
        max_throttle: throttle scale (0.75).
        init_cfg: mmengine init config.

    Inputs: ``[B, in_channels]``. Returns a dict of ``[B]`` tensors
    ``steer``, ``throttle``, ``brake``.
    """

    def __init__(self,
                 in_channels: int = 232,
                 mid_channels: int = 136,
                 max_throttle: float = 0.75,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.mlp = nn.Sequential(
            nn.Linear(in_channels, mid_channels),
            nn.Linear(mid_channels, 3), nn.ReLU())
        self.max_throttle = max_throttle

    def forward(self, h: Tensor) -> Dict[str, Tensor]:
        """Map the hidden state to the three controls."""
        out = self.mlp(h)
        return dict(steer=out[:, 0] * 2 - 1.0,
                    throttle=out[:, 1] * self.max_throttle,
                    brake=out[:, 2])
