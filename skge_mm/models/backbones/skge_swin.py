"""``SKGESwin``: one Swin Transformer backbone over two libraries."""
from typing import Dict, List, Optional, Sequence, Tuple, Union

import torch
from mmengine.logging import print_log
from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import nn

from .swin_mmseg_impl import MMSegSwinStages
from .swin_pretrained import (TIMM_DEFAULT_NAMES, fetch_swin_weights,
                              load_swin_checkpoint, load_swin_state_dict)
from .swin_spec import SwinSpec, SwinStages
from .swin_timm_impl import TimmSwinStages

#: Swin v1 variants (Liu et al. 2021, Table 1)
SWIN_ARCHS: Dict[str, Dict[str, Tuple[int, ...]]] = {
    'tiny': dict(embed_dims=96, depths=(2, 2, 6, 2), num_heads=(3, 6, 12, 24)),
    'small': dict(embed_dims=96, depths=(2, 2, 18, 2),
                  num_heads=(3, 6, 12, 24)),
    'base': dict(embed_dims=128, depths=(2, 2, 18, 2),
                 num_heads=(4, 8, 16, 32)),
    'large': dict(embed_dims=192, depths=(2, 2, 18, 2),
                  num_heads=(6, 12, 24, 48)),
}
#: the Swin impls (:class:`~.swin_spec.SwinStages`) by ``impl`` name
_IMPLS = {cls.layout: cls for cls in (TimmSwinStages, MMSegSwinStages)}


@MODELS.register_module()
class SKGESwin(BaseModule):
    """Swin Transformer backbone built from timm or mmseg, same semantics.

    Both impls return a tuple of NCHW maps with identical channels, sizes and
    meaning: feature i is stage i after its blocks and before the next patch
    merge, passed through a per-output LayerNorm ``norm{i}`` (mmseg style;
    added on the timm side). Every odd block shifts its windows, also in a
    stage whose grid equals the window (stage 4 at 256 / window 8): timm is
    built with ``always_partition=True`` to match stock mmseg. With the same
    weights (see ``skge_mm.models.utils.swin_convert``) the impls agree to
    ~5e-6 at window 8.

    Window 7 at 256 is allowed for fidelity to the paper, but no stage grid
    (64/32/16/8) divides by 7 and the libraries then diverge by O(0.1-1) per
    stage: mmseg pads each stage to a multiple of 7 and then shifts, timm
    shifts and then pads, so its mask misses the wrap-around seam
    (huggingface/pytorch-image-models#2438, docs/cross_library.md#window-7).
    Window 8 is also cheaper (Swin-T 5.9 vs 7.3 GMACs).

    The mmseg impl crashes under ``.half()`` / ``.bfloat16()`` (its shift
    mask is float32); use autocast (``AmpOptimWrapper``) for both impls. The
    timm impl only accepts ``img_size`` x ``img_size`` inputs; mmseg pads
    other sizes. Each impl owns such library details behind
    :class:`~.swin_spec.SwinStages` (patch embedding, input sizes, stage
    modules); this class holds none.

    Stages after ``max(out_indices)`` are not built.

    Args:
        impl: ``'timm'`` (timm 1.x, the official PyTorch Swin) or
            ``'mmseg'`` (mmsegmentation 1.x).
        arch: ``'tiny'``, ``'small'``, ``'base'`` or ``'large'``; ignored
            for the fields given explicitly below.
        embed_dims: stage-1 width (stage i: ``embed_dims * 2**i``).
        depths: blocks per stage.
        num_heads: attention heads per stage.
        in_channels: input channels (3 RGB, 23 seg BEV, 25 with LiDAR).
        img_size: input side in pixels (256).
        patch_size: patch-embedding stride (4).
        window_size: attention window (8 at 256; 7 diverges, see above).
        mlp_ratio: MLP hidden width / channels.
        out_indices: 0-based stages to return.
        attn_drop_rate: attention dropout.
        drop_path_rate: stochastic depth, linear over the built blocks.
        frozen_stages: -1 none; 0 the patch embedding; k > 0 also everything
            computing features 0..k-1 (blocks, the merges feeding them and
            their output norms): eval mode and ``requires_grad=False``.
        with_cp: gradient checkpointing.
        patch_padding: zero padding of the 4x4 patch conv (0; 1 in the
            public SKGE-Swin code: the grid stays img_size / 4, the conv
            skips the last input row and column). At most
            ``(patch_size - 1) // 2``.
        patch_bias: the patch conv has a bias (True; False in the public
            SKGE-Swin code).
        pretrained: ImageNet weights loaded by :meth:`init_weights` (i.e.
            when training starts, never at build): ``None`` / ``False``
            none; ``True`` timm's default weights for ``arch``
            (``'swin_tiny_patch4_window7_224'`` ...); a timm model name,
            optionally with a tag (``'swin_base_patch4_window7_224.
            ms_in22k_ft_in1k'``; timm's download into the Hugging Face hub
            cache); an http(s) URL (torch hub cache); or a local file.
            Adapted like ``init_cfg``; offline, the error names the file to
            place and where.
        init_cfg: ``None`` (random init, done at construction for both
            impls) or ``dict(type='Pretrained', checkpoint=<local file>,
            prefix=<optional key prefix>)`` with timm, official or mmseg
            keys; 3-channel patch weights are adapted to ``in_channels``
            with ``timm.models.adapt_input_conv`` and rel-pos tables resized
            once (timm's resize) when the window differs. Not together with
            ``pretrained``.

    Attributes:
        out_channels (List[int]): channels of each output.
        strides (List[int]): input pixels per output cell (4, 8, 16, 32).
        feature_info (List[dict]): timm-style, one per output:
            ``dict(num_chs=channels, reduction=stride, module=name)`` with
            ``name`` the module producing it (``'swin.norm{i}'``).

    Shapes:
        input [B, in_channels, img_size, img_size] (float) → tuple of
        [B, out_channels[k], img_size / strides[k], img_size / strides[k]].
    """

    def __init__(self,
                 impl: str = 'timm',
                 arch: str = 'tiny',
                 embed_dims: Optional[int] = None,
                 depths: Optional[Sequence[int]] = None,
                 num_heads: Optional[Sequence[int]] = None,
                 in_channels: int = 3,
                 img_size: int = 256,
                 patch_size: int = 4,
                 window_size: int = 8,
                 mlp_ratio: float = 4.,
                 out_indices: Sequence[int] = (0, 1, 2, 3),
                 attn_drop_rate: float = 0.,
                 drop_path_rate: float = 0.1,
                 frozen_stages: int = -1,
                 with_cp: bool = False,
                 patch_padding: int = 0,
                 patch_bias: bool = True,
                 pretrained: Optional[Union[bool, str]] = None,
                 init_cfg: Optional[Union[dict, List[dict]]] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        if pretrained and init_cfg is not None:
            raise ValueError('SKGESwin: give pretrained or init_cfg, not '
                             'both')
        if not (pretrained is None or isinstance(pretrained, (bool, str))):
            raise ValueError(f'SKGESwin: pretrained must be None, a bool or '
                             f'a str, got {pretrained!r}')
        if impl not in _IMPLS:
            raise ValueError(f'SKGESwin: impl must be one of {list(_IMPLS)}, '
                             f'got {impl!r}')
        if arch not in SWIN_ARCHS:
            raise ValueError(f'SKGESwin: arch must be one of '
                             f'{list(SWIN_ARCHS)}, got {arch!r}')
        spec = dict(SWIN_ARCHS[arch])
        spec.update({k: v for k, v in dict(
            embed_dims=embed_dims, depths=depths,
            num_heads=num_heads).items() if v is not None})
        out_indices = tuple(out_indices)
        num_all = len(spec['depths'])
        if (len(spec['num_heads']) != num_all or not out_indices
                or sorted(set(out_indices)) != list(out_indices)
                or out_indices[0] < 0 or out_indices[-1] >= num_all):
            raise ValueError(
                f'SKGESwin: out_indices {out_indices} must be increasing '
                f'0-based stages of the {num_all} in depths {spec["depths"]} '
                f'(num_heads {spec["num_heads"]})')
        if not -1 <= frozen_stages <= out_indices[-1] + 1:
            raise ValueError(f'SKGESwin: frozen_stages {frozen_stages} '
                             f'outside -1..{out_indices[-1] + 1}')
        num_stages = out_indices[-1] + 1
        self.impl = impl
        self.in_channels = in_channels
        self.img_size = img_size
        self.window_size = window_size
        self.out_indices = out_indices
        self.frozen_stages = frozen_stages
        self.arch = arch
        self.pretrained = (TIMM_DEFAULT_NAMES[arch] if pretrained is True
                           else pretrained or None)
        self.out_channels: List[int] = [
            spec['embed_dims'] * 2**i for i in out_indices]
        self.strides: List[int] = [patch_size * 2**i for i in out_indices]
        self.feature_info: List[Dict] = [
            dict(num_chs=ch, reduction=stride, module=f'swin.norm{i}')
            for ch, stride, i in zip(self.out_channels, self.strides,
                                     out_indices)]
        self.swin: SwinStages = _IMPLS[impl](SwinSpec(
            in_channels=in_channels, img_size=img_size,
            patch_size=patch_size, embed_dims=spec['embed_dims'],
            depths=tuple(spec['depths'][:num_stages]),
            num_heads=tuple(spec['num_heads'][:num_stages]),
            window_size=window_size, mlp_ratio=mlp_ratio,
            attn_drop_rate=attn_drop_rate, drop_path_rate=drop_path_rate,
            out_indices=out_indices, with_cp=with_cp,
            patch_padding=patch_padding, patch_bias=patch_bias))
        self._freeze_stages()

    def init_weights(self) -> None:
        """Load ``pretrained`` or ``init_cfg``'s checkpoint; random init
        happened at build."""
        cfg = self.init_cfg
        if self.pretrained:
            load_swin_state_dict(
                self.swin, fetch_swin_weights(self.pretrained),
                self.pretrained, in_channels=self.in_channels,
                window_size=self.window_size)
        elif isinstance(cfg, dict) and cfg.get('type') == 'Pretrained':
            load_swin_checkpoint(
                self.swin, cfg['checkpoint'],
                in_channels=self.in_channels, window_size=self.window_size,
                prefix=cfg.get('prefix'))
        elif cfg is not None:
            raise ValueError(f'SKGESwin: init_cfg must be None or '
                             f'dict(type="Pretrained", checkpoint=...), got '
                             f'{cfg!r}')
        else:
            print_log(f'SKGESwin ({self.impl}): random initialisation',
                      logger='current')
        self._is_init = True

    @property
    def patch_embed_conv(self) -> nn.Conv2d:
        """The first layer: Conv2d(in_channels, embed_dims, patch, patch,
        padding=patch_padding, bias=patch_bias)."""
        return self.swin.patch_embed_conv

    def _frozen_modules(self) -> List[nn.Module]:
        if self.frozen_stages < 0:
            return []
        mods: List[nn.Module] = [self.swin.patch_embed]
        for stage in range(self.frozen_stages):
            mods += self.swin.stage_modules(stage)
        return mods

    def _freeze_stages(self) -> None:
        for module in self._frozen_modules():
            module.eval()
            for param in module.parameters():
                param.requires_grad = False

    def train(self, mode: bool = True) -> 'SKGESwin':
        """Set train / eval mode, keeping frozen stages in eval; returns
        ``self`` for both impls."""
        super().train(mode)
        self._freeze_stages()
        return self

    def forward(self, x: torch.Tensor) -> Tuple[torch.Tensor, ...]:
        """[B, in_channels, H, W] → tuple of NCHW stage maps."""
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f'SKGESwin: expected input [B, '
                             f'{self.in_channels}, H, W], got '
                             f'{list(x.shape)}')
        self.swin.check_input_size(*x.shape[-2:])
        return self.swin(x)
