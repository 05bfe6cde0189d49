"""mmseg's Swin Transformer with the small fixes ``SKGESwin`` relies on."""
from typing import List, Tuple

import torch
from mmengine.model import constant_init, trunc_normal_init
from mmseg.models.backbones.swin import SwinTransformer, WindowMSA
from torch import nn

from .swin_spec import SwinSpec, patch_conv


class MMSegSwinStages(SwinTransformer):
    """mmseg 1.x ``SwinTransformer``, initialised like timm, chainable.

    Differences from the parent, each for one reason:

    * the constructor initialises the weights from scratch (Linear
      trunc_normal 0.02, LayerNorm 1/0 and, unlike mmseg, which never calls
      ``WindowMSA.init_weights``, the relative-position tables trunc_normal
      0.02 as timm does), so both ``SKGESwin`` impls start alike;
    * ``train()`` returns ``self`` (mmseg's returns None);
    * ``forward`` returns a tuple; freezing is left to ``SKGESwin``
      (``frozen_stages=-1`` here) so both impls freeze the same tensors.

    Every odd block shifts, including a stage whose grid equals the window.
    The shift mask is built in float32, so ``.half()`` / ``.bfloat16()``
    crash ("expected m1 and m2 to have the same dtype"); autocast works.

    Implements :class:`~.swin_spec.SwinStages`.

    Args:
        spec: the hyper-parameters (:class:`SwinSpec`); any input size runs
            (padding to a multiple of the window,
            docs/cross_library.md#window-7).

    Shapes:
        input [B, C, H, W] → tuple of [B, embed_dims * 2**i,
        H / (patch_size * 2**i), ...] for i in out_indices.
    """

    layout = 'mmseg'

    def __init__(self, spec: SwinSpec) -> None:
        super().__init__(
            pretrain_img_size=spec.img_size, in_channels=spec.in_channels,
            embed_dims=spec.embed_dims, patch_size=spec.patch_size,
            window_size=spec.window_size, mlp_ratio=spec.mlp_ratio,
            depths=spec.depths, num_heads=spec.num_heads,
            strides=(spec.patch_size, ) + (2, ) * (len(spec.depths) - 1),
            out_indices=spec.out_indices,
            attn_drop_rate=spec.attn_drop_rate,
            drop_path_rate=spec.drop_path_rate, with_cp=spec.with_cp,
            frozen_stages=-1)
        self.patch_embed.projection = patch_conv(
            spec, self.patch_embed.projection)
        self.init_from_scratch()

    def init_from_scratch(self) -> None:
        """Random initialisation (see the class docstring)."""
        for m in self.modules():
            if isinstance(m, nn.Linear):
                trunc_normal_init(m, std=.02, bias=0.)
            elif isinstance(m, nn.LayerNorm):
                constant_init(m, val=1.0, bias=0.)
            elif isinstance(m, WindowMSA):
                m.init_weights()  # rel-pos table, trunc_normal 0.02

    def init_weights(self) -> None:
        """Same as :meth:`init_from_scratch`; pretrained loading lives in
        ``SKGESwin.init_weights``."""
        self.init_from_scratch()

    def train(self, mode: bool = True) -> 'MMSegSwinStages':
        """``nn.Module.train`` (returns self, unlike mmseg's)."""
        return nn.Module.train(self, mode)

    @property
    def patch_embed_conv(self) -> nn.Conv2d:
        """The first layer: Conv2d(in_channels, embed_dims, patch, patch,
        padding=patch_padding, bias=patch_bias)."""
        return self.patch_embed.projection

    def check_input_size(self, height: int, width: int) -> None:
        """Any size runs: mmseg pads to the patch and window multiples."""

    def forward(self, x: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        """[B, C, H, W] → tuple of normalised NCHW stage maps."""
        return tuple(super().forward(x))

    def stage_modules(self, stage: int) -> List[nn.Module]:
        """Modules feature ``stage`` (0-based) adds to feature ``stage-1``:
        the merge at the end of the previous stage, the blocks, the norm."""
        mods: List[nn.Module] = [self.stages[stage].blocks]
        if stage > 0:
            mods.append(self.stages[stage - 1].downsample)
        if stage in self.out_indices:
            mods.append(getattr(self, f'norm{stage}'))
        return mods
