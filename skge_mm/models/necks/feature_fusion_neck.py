"""Fusion of the RGB and BEV bottlenecks into the GRU state.

See docs/models.md#architecture.
"""
from typing import Dict, Optional

import torch
import torch.nn.functional as F
from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor, nn

#: name of the fusion conv weight inside this module; MGN watches it
FUSION_CONV_WEIGHT = 'conv.weight'


@MODELS.register_module()
class FeatureFusionNeck(BaseModule):
    """concat(RGB, BEV) → Conv1x1 (``conv``) → global avg pool → Linear.

    x13's ``necks_net``: 1536 + 1280 = 2816 → 384 → 232. The output is the
    initial GRU hidden state, with no activation. When the BEV map's size
    differs from the RGB map's, it is bilinearly resized to it first.

    Args:
        in_channels: RGB channels + BEV channels (x13: 2816).
        mid_channels: channels of the 1x1 conv (384).
        out_channels: hidden-state size (232).
        init_cfg: mmengine init config.

    Inputs: rgb ``[B, Cr, h, w]``, bev ``[B, Cb, h', w']`` with
    ``Cr + Cb = in_channels``. Returns ``[B, out_channels]``.
    """

    def __init__(self,
                 in_channels: int = 2816,
                 mid_channels: int = 384,
                 out_channels: int = 232,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.conv = nn.Conv2d(in_channels, mid_channels, kernel_size=1)
        self.fc = nn.Linear(mid_channels, out_channels)
        self.out_channels = out_channels

    def forward(self, rgb: Tensor, bev: Tensor) -> Tensor:
        """Fuse the two bottlenecks into ``[B, out_channels]``."""
        if bev.shape[-2:] != rgb.shape[-2:]:
            bev = F.interpolate(bev, size=rgb.shape[-2:], mode='bilinear',
                                align_corners=False)
        x = self.conv(torch.cat([rgb, bev], dim=1))
        return self.fc(x.mean(dim=(2, 3)))
