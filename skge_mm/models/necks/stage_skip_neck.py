"""``StageSkipNeck``: skip connections between backbone stage outputs."""
from typing import Dict, List, Optional, Sequence, Tuple

import torch
import torch.nn.functional as F
from mmengine.model import BaseModule
from mmseg.registry import MODELS
from timm.layers import LayerNorm2d
from torch import nn

#: resize modes of :func:`resize_to`
RESIZE_MODES = ('antialias', 'bilinear')
#: channel orders of ``fusion='concat'``
CONCAT_ORDERS = ('target_first', 'source_first')


def resize_to(x: torch.Tensor, size: Tuple[int, int],
              mode: str = 'antialias') -> torch.Tensor:
    """Resize an NCHW map to ``size``.

    Up-sampling: bilinear, ``align_corners=False`` (both modes).
    Down-sampling, ``mode='antialias'`` (without aliasing): by an integer
    factor ``avg_pool2d`` with that factor (the exact box filter; bilinear
    would average only the central 2x2 pixels of each 4x4 / 8x8 block,
    docs/models.md#skip-patterns); other factors bilinear with
    ``antialias=True``. ``mode='bilinear'``: plain ``F.interpolate``
    bilinear, ``align_corners=False``, no antialias, as the public SKGE-Swin
    code resizes its stage-1 map 64 → 8 (each output cell then reads only
    the 2x2 input pixels around its centre).
    """
    # plain ints: a tracer (ONNX export) must see constants, not graph values
    in_h, in_w = (int(s) for s in x.shape[-2:])
    size = tuple(int(s) for s in size)
    if (in_h, in_w) == size:
        return x
    if mode == 'bilinear':
        return F.interpolate(x, size=size, mode='bilinear',
                             align_corners=False)
    if in_h >= size[0] and in_w >= size[1]:
        fh, fw = in_h // size[0], in_w // size[1]
        if fh * size[0] == in_h and fw * size[1] == in_w:
            return F.avg_pool2d(x, kernel_size=(fh, fw))
        return F.interpolate(x, size=size, mode='bilinear',
                             align_corners=False, antialias=True)
    return F.interpolate(x, size=size, mode='bilinear', align_corners=False)


class StageSkip(nn.Module):
    """One skip: norm (optional), resize, 1x1 projection (optional).

    The 1x1 conv and the linear resize commute exactly (the resize weights
    sum to one), so the projection runs on the smaller of the two grids:
    after down-sampling, before up-sampling.

    Args:
        in_channels: source channels C_s.
        out_channels: projected channels, or None for no projection.
        source_norm: LayerNorm over channels of the source first.
        zero_init: start the projection at zero (the fused map then equals
            the target at step 0).
        resize_mode: ``'antialias'`` or ``'bilinear'`` (:func:`resize_to`).

    Shapes:
        [B, C_s, H_s, W_s] → [B, out_channels or C_s, *size].
    """

    def __init__(self, in_channels: int, out_channels: Optional[int],
                 source_norm: bool, zero_init: bool,
                 resize_mode: str = 'antialias') -> None:
        super().__init__()
        self.resize_mode = resize_mode
        self.norm = LayerNorm2d(in_channels) if source_norm else nn.Identity()
        self.proj = (nn.Conv2d(in_channels, out_channels, 1)
                     if out_channels is not None else nn.Identity())
        if zero_init and out_channels is not None:
            nn.init.zeros_(self.proj.weight)
            nn.init.zeros_(self.proj.bias)

    def forward(self, x: torch.Tensor, size: Tuple[int, int]) -> torch.Tensor:
        x = self.norm(x)
        if x.shape[-2] * x.shape[-1] > size[0] * size[1]:
            return self.proj(resize_to(x, size, self.resize_mode))
        return resize_to(self.proj(x), size, self.resize_mode)


@MODELS.register_module()
class StageSkipNeck(BaseModule):
    """Skip connections from source to target stages of a backbone.

    Expresses every pattern of the SKGE-Swin paper's tables with 1-based
    stage numbers: ``[(4, 1)]``, ``[(1, 4)]``, ``[(1, 4), (2, 4), (3, 4)]``,
    ``[(2, 3)]``, ``[(2, 4)]``, and ``[]`` with ``out_stage=3`` or ``4`` for
    the no-skip "stage 3" / "stage 4" variants. Skips read the backbone
    outputs (not fused maps), so their order does not matter.

    Fusion:
        ``'add'`` (paper): target + sum over its sources of the source
        resized to the target grid and projected by a 1x1 conv to the
        target's channels. ``'concat'`` (public SKGE-Swin code): target
        and each resized source concatenated along channels (no
        projection), in ``concat_order``; the public code's LayerNorm on the
        source is the backbone's output norm of that stage (or
        ``source_norm=True`` on a backbone without one).
        Resizing (``resize_mode``): ``'antialias'`` bilinear up, box filter
        (avg-pool) for integer down factors, antialiased bilinear otherwise;
        ``'bilinear'`` plain bilinear both ways, the public code's 64 → 8
        (see :func:`resize_to`).

    Args:
        in_channels: channels of each backbone output (``backbone.
            out_channels``).
        skips: ``(source_stage, target_stage)`` pairs, 1-based.
        fusion: ``'add'`` or ``'concat'``.
        out_stage: last stage used and returned; default the last input.
        in_stages: 1-based stage number of each input; default
            ``1..len(in_channels)`` (set it for a backbone whose
            ``out_indices`` skip stages, e.g. ``(1, 4)`` for ``(0, 3)``).
        source_norm: LayerNorm (over channels) on each source before resize.
        zero_init: zero-initialise the projections (``'add'`` only).
        resize_mode: ``'antialias'`` (default) or ``'bilinear'``.
        concat_order: ``'target_first'`` (default: ``[target | sources in
            skips order]``) or ``'source_first'`` (``[sources | target]``,
            the public SKGE-Swin code's ``[stage 1 | stage 4]``);
            ``fusion='concat'`` only.
        init_cfg: mmengine init config.

    Attributes:
        out_channels (List[int]): channels of each output.
        out_stages (List[int]): 1-based stage of each output.

    Raises:
        ValueError: at build time, for a pattern with a stage out of range,
            a source equal to its target, a stage the backbone does not
            output, a stage beyond ``out_stage``, or a duplicate skip; the
            message names the pattern.

    Shapes:
        inputs: sequence of [B, in_channels[k], H_k, W_k] → tuple of the maps
        of stages ``<= out_stage`` (in input order), each target replaced by
        its fused map [B, out_channels[k], H_k, W_k].
    """

    def __init__(self,
                 in_channels: Sequence[int],
                 skips: Sequence[Sequence[int]] = (),
                 fusion: str = 'add',
                 out_stage: Optional[int] = None,
                 in_stages: Optional[Sequence[int]] = None,
                 source_norm: bool = False,
                 zero_init: bool = False,
                 resize_mode: str = 'antialias',
                 concat_order: str = 'target_first',
                 init_cfg: Optional[dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        in_channels = [int(c) for c in in_channels]
        in_stages = (list(range(1, len(in_channels) + 1))
                     if in_stages is None else [int(s) for s in in_stages])
        if (not in_stages or len(in_stages) != len(in_channels)
                or sorted(set(in_stages)) != in_stages or in_stages[0] < 1):
            raise ValueError(
                f'StageSkipNeck: in_stages {in_stages} must be increasing '
                f'1-based stage numbers, one per in_channels {in_channels}')
        if fusion not in ('add', 'concat'):
            raise ValueError(f"StageSkipNeck: fusion must be 'add' or "
                             f"'concat', got {fusion!r}")
        if resize_mode not in RESIZE_MODES:
            raise ValueError(f'StageSkipNeck: resize_mode must be one of '
                             f'{RESIZE_MODES}, got {resize_mode!r}')
        if concat_order not in CONCAT_ORDERS:
            raise ValueError(f'StageSkipNeck: concat_order must be one of '
                             f'{CONCAT_ORDERS}, got {concat_order!r}')
        out_stage = in_stages[-1] if out_stage is None else int(out_stage)
        self.skips = self._check_skips(skips, in_stages, out_stage)
        self.fusion = fusion
        self.resize_mode = resize_mode
        self.concat_order = concat_order
        self.in_stages = in_stages
        self.out_stage = out_stage
        self.out_stages: List[int] = [s for s in in_stages if s <= out_stage]
        channels = dict(zip(in_stages, in_channels))
        self.fusers = nn.ModuleDict({
            f'{src}_to_{dst}': StageSkip(
                channels[src], channels[dst] if fusion == 'add' else None,
                source_norm, zero_init, resize_mode)
            for src, dst in self.skips
        })
        self.out_channels: List[int] = [
            channels[s] if fusion == 'add' else channels[s] + sum(
                channels[src] for src, dst in self.skips if dst == s)
            for s in self.out_stages
        ]

    @staticmethod
    def _check_skips(skips: Sequence[Sequence[int]], in_stages: List[int],
                     out_stage: int) -> List[Tuple[int, int]]:
        pattern = [tuple(s) for s in skips]

        def fail(why: str) -> None:
            raise ValueError(f'StageSkipNeck: impossible skip pattern '
                             f'{pattern} (out_stage={out_stage}, backbone '
                             f'stages {in_stages}): {why}')

        if out_stage not in in_stages:
            fail(f'out_stage {out_stage} is not a backbone output')
        pairs: List[Tuple[int, int]] = []
        for skip in pattern:
            if len(skip) != 2 or not all(isinstance(s, int) for s in skip):
                fail(f'{skip} is not a (source, target) pair of ints')
            src, dst = skip
            for role, stage in (('source', src), ('target', dst)):
                if not 1 <= stage <= in_stages[-1]:
                    fail(f'{role} stage {stage} of {src}->{dst} is out of '
                         f'range 1..{in_stages[-1]}')
                if stage not in in_stages:
                    fail(f'{role} stage {stage} of {src}->{dst} is not '
                         'output by the backbone')
                if stage > out_stage:
                    fail(f'{role} stage {stage} of {src}->{dst} is beyond '
                         f'out_stage {out_stage}')
            if src == dst:
                fail(f'{src}->{dst} has source == target')
            if (src, dst) in pairs:
                fail(f'{src}->{dst} is listed twice')
            pairs.append((src, dst))
        return pairs

    def forward(self, inputs: Sequence[torch.Tensor]
                ) -> Tuple[torch.Tensor, ...]:
        """Fuse the skips; see the class docstring for shapes."""
        if len(inputs) != len(self.in_stages):
            raise ValueError(f'StageSkipNeck: expected {len(self.in_stages)} '
                             f'maps (stages {self.in_stages}), got '
                             f'{len(inputs)}')
        feats: Dict[int, torch.Tensor] = dict(zip(self.in_stages, inputs))
        outs = []
        for stage in self.out_stages:
            target = feats[stage]
            size = tuple(target.shape[-2:])
            extra = [self.fusers[f'{src}_to_{dst}'](feats[src], size)
                     for src, dst in self.skips if dst == stage]
            if not extra:
                outs.append(target)
            elif self.fusion == 'add':
                outs.append(target + sum(extra))
            elif self.concat_order == 'source_first':
                outs.append(torch.cat([*extra, target], dim=1))
            else:
                outs.append(torch.cat([target, *extra], dim=1))
        return tuple(outs)
