"""Red-light / stop-sign head and its hidden-state bias.

See docs/models.md#architecture.
"""
from typing import Dict, Optional, Tuple

from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor, nn


@MODELS.register_module()
class TrafficStateHead(BaseModule):
    """Global avg pool → Linear(→2) → ReLU, plus Linear(2 → hidden) bias.

    Output 0 is red light, 1 is stop sign; trained with L1 against 0/1, so
    the range is [0, ∞) (ReLU, not a sigmoid). The bias (x13's
    ``tls_biasing``) is added to the GRU hidden state before every output.

    Args:
        in_channels: channels of the RGB bottleneck (x13: 1536).
        hidden_channels: GRU hidden size (232).
        init_cfg: mmengine init config.

    Inputs: ``[B, in_channels, h, w]``. Returns ``(flags [B, 2], bias
    [B, hidden_channels])``.
    """

    def __init__(self,
                 in_channels: int = 1536,
                 hidden_channels: int = 232,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.fc = nn.Linear(in_channels, 2)
        self.bias_fc = nn.Linear(2, hidden_channels)

    def forward(self, feat: Tensor) -> Tuple[Tensor, Tensor]:
        """Predict the two flags and the hidden-state bias."""
        flags = self.fc(feat.mean(dim=(2, 3))).relu()
        return flags, self.bias_fc(flags)
