"""What both Swin impls of ``SKGESwin`` share: the hyper-parameters they are
built from (:class:`SwinSpec`) and the small interface ``SKGESwin`` uses
(:class:`SwinStages`), so that no library branch leaks into it."""
from dataclasses import dataclass
from typing import List, Protocol, Tuple

from torch import Tensor, nn


@dataclass(frozen=True)
class SwinSpec:
    """Swin Transformer hyper-parameters, library-neutral.

    Args:
        in_channels: input channels C.
        img_size: input side (the timm impl accepts only img_size x
            img_size inputs; mmseg pads any size, see
            :meth:`SwinStages.check_input_size`).
        patch_size: patch-embedding stride.
        embed_dims: stage-1 width; stage i has embed_dims * 2**i channels.
        depths: blocks per built stage.
        num_heads: attention heads per built stage.
        window_size: attention window side, all stages.
        mlp_ratio: MLP hidden width / channels.
        attn_drop_rate: attention dropout.
        drop_path_rate: stochastic depth, linear over all built blocks.
        out_indices: 0-based stages to return.
        with_cp: gradient checkpointing of the blocks.
        patch_padding: zero padding of the patch-embedding conv (0; the
            public SKGE-Swin code uses 1, which at 256 still gives a 64x64
            grid: the conv then skips the last input row and column).
        patch_bias: whether the patch-embedding conv has a bias (True; the
            public SKGE-Swin code has none).
    """

    in_channels: int
    img_size: int
    patch_size: int
    embed_dims: int
    depths: Tuple[int, ...]
    num_heads: Tuple[int, ...]
    window_size: int
    mlp_ratio: float
    attn_drop_rate: float
    drop_path_rate: float
    out_indices: Tuple[int, ...]
    with_cp: bool
    patch_padding: int = 0
    patch_bias: bool = True


class SwinStages(Protocol):
    """The interface of one Swin impl (``TimmSwinStages``,
    ``MMSegSwinStages``) as ``SKGESwin`` uses it.

    Feature i is the output of stage i's blocks passed through the module
    ``norm{i}`` (both impls name their output norms alike).

    Attributes:
        layout: ``'timm'`` or ``'mmseg'``: the state-dict key layout
            (``skge_mm.models.utils.swin_convert``).
        patch_embed: the patch embedding (frozen with ``frozen_stages=0``).
        out_indices: 0-based stages returned.
    """

    layout: str
    patch_embed: nn.Module
    out_indices: Tuple[int, ...]

    @property
    def patch_embed_conv(self) -> nn.Conv2d:
        """The first layer: Conv2d(in_channels, embed_dims, patch, patch,
        padding=patch_padding, bias=patch_bias)."""

    def check_input_size(self, height: int, width: int) -> None:
        """Raise ValueError (naming the impl) for an input size the impl
        cannot run; do nothing otherwise."""

    def stage_modules(self, stage: int) -> List[nn.Module]:
        """Modules that feature ``stage`` (0-based) adds to feature
        ``stage - 1``: the merge feeding it, its blocks, its output norm."""

    def __call__(self, x: Tensor) -> Tuple[Tensor, ...]:
        """[B, C, H, W] → tuple of normalised NCHW stage maps."""


def patch_conv(spec: SwinSpec, conv: nn.Conv2d) -> nn.Conv2d:
    """``conv`` (a library's patch-embedding conv, padding 0 with bias) or,
    when ``spec`` asks for other padding / bias, a freshly initialised
    replacement ``Conv2d(in, out, patch, patch, padding, bias)``."""
    if spec.patch_padding == 0 and spec.patch_bias:
        return conv
    if not 0 <= 2 * spec.patch_padding < spec.patch_size:
        raise ValueError(
            f'SKGESwin: patch_padding {spec.patch_padding} must be in '
            f'0..{(spec.patch_size - 1) // 2} (patch_size '
            f'{spec.patch_size}); more padding adds a row of patches')
    return nn.Conv2d(conv.in_channels, conv.out_channels,
                     kernel_size=conv.kernel_size, stride=conv.stride,
                     padding=spec.patch_padding, bias=spec.patch_bias)
