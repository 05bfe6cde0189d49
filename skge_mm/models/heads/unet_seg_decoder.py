"""UNet-like semantic-segmentation decoder of x13.

See docs/models.md#architecture.
"""
from typing import Dict, Optional, Sequence, Tuple

import torch
import torch.nn.functional as F
from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor, nn
from torchvision.ops import Conv2dNormActivation

from skge_mm.structures import NUM_SEG_CLASSES
from .x13_init import kaiming_normal_weights


def conv_bn_relu(in_channels: int, out_channels: int) -> nn.Module:
    """Conv3x3 (stride 1, padding 1, with bias) → BatchNorm → ReLU."""
    return Conv2dNormActivation(in_channels, out_channels, kernel_size=3,
                                bias=True)


@MODELS.register_module()
class UNetSegDecoder(BaseModule):
    """Upsample-and-concat decoder with a sigmoid output per class.

    From the deepest feature map up: bilinearly upsample (align_corners
    True) to the next skip's size, concatenate the skip, and run two
    ConvBNReLU; finally upsample to the output size and run ConvBNReLU →
    Conv1x1 → sigmoid. With x13's EfficientNet-B3 taps
    ``in_channels=(24, 32, 48, 136, 1536)`` and ``channels=(40, 32, 48,
    136)`` this is x13's ``conv3_ss_f .. final_ss_f``; any encoder giving
    shallow→deep NCHW maps (Swin stages, a neck's outputs) plugs in by
    setting the channels.

    Args:
        in_channels: channels of the encoder maps, shallow → deep (N maps).
        channels: decoder channels after each skip, shallow → deep (N - 1);
            ``channels[0]`` also feeds the final block.
        num_classes: output channels (23).
        align_corners: of the bilinear upsampling (x13: True).
        kaiming: x13's kaiming-normal init of the conv weights.
        init_cfg: mmengine init config.

    Inputs of :meth:`forward`: the N maps ``[B, in_channels[i], h_i, w_i]``
    and ``out_size`` (H, W), by default twice the shallowest map's size.
    Returns float ``[B, num_classes, H, W]`` independent per-class
    probabilities (no softmax).
    """

    def __init__(self,
                 in_channels: Sequence[int] = (24, 32, 48, 136, 1536),
                 channels: Sequence[int] = (40, 32, 48, 136),
                 num_classes: int = NUM_SEG_CLASSES,
                 align_corners: bool = True,
                 kaiming: bool = True,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        if len(channels) != len(in_channels) - 1:
            raise ValueError(
                f'UNetSegDecoder: channels needs one entry per skip '
                f'(len(in_channels) - 1 = {len(in_channels) - 1}), got '
                f'{len(channels)}')
        self.in_channels = tuple(in_channels)
        self.channels = tuple(channels)
        self.num_classes = num_classes
        self.align_corners = align_corners
        deeper = list(channels[1:]) + [in_channels[-1]]
        self.blocks = nn.ModuleList(
            nn.Sequential(conv_bn_relu(up + skip, out),
                          conv_bn_relu(out, out))
            for skip, up, out in zip(in_channels[:-1], deeper, channels))
        self.final = nn.Sequential(
            conv_bn_relu(channels[0], channels[0]),
            nn.Conv2d(channels[0], num_classes, kernel_size=1))
        if kaiming:
            kaiming_normal_weights(self)

    def _up(self, x: Tensor, size: Tuple[int, int]) -> Tensor:
        return F.interpolate(x, size=size, mode='bilinear',
                             align_corners=self.align_corners)

    def forward(self,
                feats: Sequence[Tensor],
                out_size: Optional[Tuple[int, int]] = None) -> Tensor:
        """Decode the encoder maps into per-class probabilities."""
        if len(feats) != len(self.in_channels):
            raise ValueError(f'UNetSegDecoder: expected '
                             f'{len(self.in_channels)} feature maps, got '
                             f'{len(feats)}')
        x = feats[-1]
        for i in reversed(range(len(self.blocks))):
            skip = feats[i]
            x = self.blocks[i](torch.cat(
                [self._up(x, skip.shape[-2:]), skip], dim=1))
        if out_size is None:
            out_size = (2 * x.shape[-2], 2 * x.shape[-1])
        return torch.sigmoid(self.final(self._up(x, tuple(out_size))))
