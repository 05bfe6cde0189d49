"""timm's Swin Transformer as a stage-feature extractor, mmseg semantics."""
from typing import List, Tuple

import torch
from timm.models.swin_transformer import SwinTransformer
from torch import nn

from .swin_spec import SwinSpec, patch_conv


class TimmSwinStages(nn.Module):
    """timm 1.x Swin body returning mmseg-style NCHW stage outputs.

    Keeps timm's ``patch_embed`` and ``layers`` (so the state dict has timm
    key names) and adds one LayerNorm ``norm{i}`` per output like mmseg's
    ``SwinTransformer``; timm's final ``norm`` and ``head`` are dropped.
    Built with ``always_partition=True``: every odd block shifts, even where
    the stage grid equals the window (stage 4 at 256/window 8), which is
    mmseg's behaviour (docs/cross_library.md#numeric-agreement). Implements
    :class:`~.swin_spec.SwinStages`; only ``img_size`` x ``img_size``
    inputs run (timm's patch embedding and attention masks are built for
    that grid).

    Args:
        spec: the hyper-parameters (:class:`SwinSpec`).

    Shapes:
        input [B, C, img_size, img_size] → tuple of [B, embed_dims * 2**i,
        img_size / (patch_size * 2**i), ...] for i in out_indices.
    """

    layout = 'timm'

    def __init__(self, spec: SwinSpec) -> None:
        super().__init__()
        full = SwinTransformer(
            img_size=spec.img_size, patch_size=spec.patch_size,
            in_chans=spec.in_channels, num_classes=0,
            embed_dim=spec.embed_dims, depths=spec.depths,
            num_heads=spec.num_heads, window_size=spec.window_size,
            always_partition=True, mlp_ratio=spec.mlp_ratio,
            attn_drop_rate=spec.attn_drop_rate,
            drop_path_rate=spec.drop_path_rate)
        full.set_grad_checkpointing(spec.with_cp)
        self.img_size = spec.img_size
        self.patch_embed = full.patch_embed
        self.patch_embed.proj = patch_conv(spec, self.patch_embed.proj)
        self.layers = full.layers
        self.out_indices = spec.out_indices
        for i in self.out_indices:
            self.add_module(f'norm{i}', nn.LayerNorm(spec.embed_dims * 2**i))

    @property
    def patch_embed_conv(self) -> nn.Conv2d:
        """The first layer: Conv2d(in_channels, embed_dims, patch, patch,
        padding=patch_padding, bias=patch_bias)."""
        return self.patch_embed.proj

    def check_input_size(self, height: int, width: int) -> None:
        """Only ``img_size`` x ``img_size`` runs (ValueError otherwise)."""
        if (int(height), int(width)) != (self.img_size, self.img_size):
            raise ValueError(f'SKGESwin (timm): input must be '
                             f'{self.img_size}x{self.img_size} (img_size), '
                             f'got {[int(height), int(width)]}')

    def forward(self, x: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        """[B, C, H, W] → tuple of normalised NCHW stage maps."""
        x = self.patch_embed(x)  # NHWC
        outs = []
        for i, layer in enumerate(self.layers):
            x = layer(x)  # merge (stages 1..3), then blocks
            if i in self.out_indices:
                out = getattr(self, f'norm{i}')(x)
                outs.append(out.permute(0, 3, 1, 2).contiguous())
        return tuple(outs)

    def stage_modules(self, stage: int) -> List[nn.Module]:
        """Modules feature ``stage`` (0-based) adds to feature ``stage-1``:
        ``layers[stage]`` (it starts with the merge feeding it), the norm."""
        mods: List[nn.Module] = [self.layers[stage]]
        if stage in self.out_indices:
            mods.append(getattr(self, f'norm{stage}'))
        return mods
