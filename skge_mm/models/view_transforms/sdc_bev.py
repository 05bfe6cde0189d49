"""Semantic depth cloud (SDC): front-camera seg + depth → binary BEV grid."""
import math
from typing import Optional, Tuple

import torch
from mmseg.registry import MODELS
from torch import Tensor, nn

from skge_mm.structures import NUM_SEG_CLASSES

#: x13's hard-coded focal length (a 320x240 FOV-90 camera of an earlier setup)
X13_FX = 160.0


def focal_from_fov(image_width: int, fov_deg: float) -> float:
    """Pinhole focal length in pixels: ``W / (2 tan(FOV / 2))``."""
    return image_width / (2.0 * math.tan(math.radians(fov_deg) / 2.0))


def channel_argmax(scores: Tensor) -> Tensor:
    """First index of the maximum over dim 1: ``[B, C, H, W]`` → ``[B, H, W]``.

    Same result as ``torch.max(scores, 1).indices`` (first index on ties).
    On CPU it runs as a running maximum over the C channels, each step four
    float ops vectorised over batch and pixels: torch's indexed reduction
    over a non-innermost dim is not vectorised and alone takes about 4 ms of
    the 5 ms budget at 23x256x256. Elsewhere, and when tracing or
    exporting, it uses ``torch.max``.
    """
    if (scores.device.type != 'cpu' or torch.jit.is_tracing()
            or torch.compiler.is_compiling()):
        return scores.max(dim=1).indices
    best = scores[:, 0].clone()
    index = torch.zeros_like(best)
    better = torch.empty_like(best)
    for c in range(1, scores.shape[1]):
        torch.gt(scores[:, c], best, out=better)  # 1.0 where strictly larger
        torch.maximum(best, scores[:, c], out=best)
        # weight 0 keeps index, weight 1 gives exactly c
        index.lerp_(torch.tensor(float(c), dtype=index.dtype), better)
    return index.long()


@MODELS.register_module()
class SDCBEV(nn.Module):
    """Semantic depth cloud bird's-eye view, no gradient.

    See docs/models.md#sdc-bev.

    Every pixel of the front camera is dropped onto the ground plane at
    ``Z = depth`` (forward) and ``X = Z (u - W/2) / fx`` (right), whatever its
    class and height, and marks its class channel in the cell it lands in::

        col = round((X + A/2) (G-1) / A)     X = -A/2 → col 0 (left)
        row = round(Z (-(G-1)) / A + (G-1))  Z = 0 → row G-1 (ego, bottom)

    with ``A = coverage`` metres, ``G = grid_size`` cells and ``round``
    half-to-even (``torch.round``). Points with a row or column outside
    ``[0, G-1]`` are dropped (the sky at 1000 m falls out). The class of a
    pixel is the argmax over the C seg channels. The grid is fully
    vectorised over batch and pixels (flat index arithmetic + one
    ``index_fill_``) with static shapes, so it traces for ONNX export.

    Modes:
        ``'x13'``: ``fx = 160`` exactly as x13's code (bit-exact to
        ``gen_top_view_sc`` for the same metric depth and seg).
        ``'calibrated'``: ``fx`` from the real camera,
        ``image_width / (2 tan(fov / 2))`` = 167.82 px for 400 px and 100°.
        Both put the principal point at the crop centre (column ``u - W/2``).

    Args:
        mode: ``'x13'`` or ``'calibrated'``.
        num_classes: seg channels C (23).
        grid_size: output cells per side G (256; x13 uses the input size).
        coverage: side of the square covered, metres (64).
        image_width: width of the uncropped camera image, pixels (400),
            for ``'calibrated'``.
        fov_deg: horizontal field of view of that camera, degrees (100).
        fx: explicit focal length in pixels; overrides ``mode``'s value.
        depth_scale: multiplies the depth input; 1 for metres (the team's
            data contract), 1000 for x13's normalised 0..1 depth.
        with_lidar: concatenate a LiDAR histogram ``[B, 2, G, G]`` after the
            C channels (output C + 2 channels); it must then be given.

    Inputs of :meth:`forward`:
        seg: float ``[B, C, H, W]`` per-class scores / probabilities, or
            integer tags ``[B, H, W]`` (tests with ground truth: a tag >= C
            counts as class 0, like the argmax of x13's all-zero one-hot).
        depth: float ``[B, 1, H, W]`` planar depth (metres × 1/depth_scale).
        lidar: optional float ``[B, 2, G, G]``.

    Returns:
        float32 ``[B, C(+2), G, G]``, 1.0 where at least one pixel of that
        class lands in the cell (several channels may be active per cell).
    """

    def __init__(self,
                 mode: str = 'x13',
                 num_classes: int = NUM_SEG_CLASSES,
                 grid_size: int = 256,
                 coverage: float = 64.0,
                 image_width: int = 400,
                 fov_deg: float = 100.0,
                 fx: Optional[float] = None,
                 depth_scale: float = 1.0,
                 with_lidar: bool = False) -> None:
        super().__init__()
        if mode not in ('x13', 'calibrated'):
            raise ValueError(f"SDCBEV: mode must be 'x13' or 'calibrated', "
                             f'got {mode!r}')
        if fx is None:
            fx = X13_FX if mode == 'x13' else focal_from_fov(
                image_width, fov_deg)
        self.mode = mode
        self.num_classes = num_classes
        self.grid_size = grid_size
        self.coverage = float(coverage)
        self.fx = float(fx)
        self.depth_scale = float(depth_scale)
        self.with_lidar = with_lidar

    @property
    def out_channels(self) -> int:
        """Channels of the output grid (C, or C + 2 with LiDAR)."""
        return self.num_classes + (2 if self.with_lidar else 0)

    def cell_indices(self, depth: Tensor) -> Tuple[Tensor, Tensor]:
        """Grid row and column of every pixel, before the range check.

        Args:
            depth: ``[B, H, W]`` (or ``[B, 1, H, W]``) planar depth.

        Returns:
            ``(row, col)``, float tensors of depth's shape holding whole
            numbers (x13's exact float32 operation order).
        """
        z = depth * self.depth_scale if self.depth_scale != 1.0 else depth
        width = z.shape[-1]
        x_ratio = torch.arange(
            -width / 2, width / 2, device=z.device, dtype=z.dtype) / self.fx
        last = self.grid_size - 1
        col = torch.round((z * x_ratio + self.coverage / 2) * last /
                          self.coverage)
        row = torch.round((z * -last / self.coverage) + last)
        return row, col

    def labels(self, seg: Tensor) -> Tensor:
        """Class index per pixel ``[B, H, W]`` (argmax or tags)."""
        if seg.dim() == 3 and not seg.is_floating_point():
            return torch.where(seg < self.num_classes, seg.long(), 0)
        if seg.dim() != 4 or seg.shape[1] != self.num_classes:
            raise ValueError(
                f'SDCBEV: seg must be [B, {self.num_classes}, H, W] scores or '
                f'[B, H, W] integer tags, got {tuple(seg.shape)} {seg.dtype}')
        return channel_argmax(seg)

    @torch.no_grad()
    def forward(self,
                seg: Tensor,
                depth: Tensor,
                lidar: Optional[Tensor] = None) -> Tensor:
        """Project seg + depth to the BEV grid (see the class docstring)."""
        seg = seg.detach()
        depth = depth.detach().float()
        if depth.dim() == 4:
            depth = depth[:, 0]
        labels = self.labels(seg)
        if labels.shape != depth.shape:
            raise ValueError(f'SDCBEV: seg {tuple(labels.shape)} and depth '
                             f'{tuple(depth.shape)} differ in [B, H, W]')
        batch = labels.shape[0]
        grid, classes = self.grid_size, self.num_classes
        row, col = self.cell_indices(depth)
        row_in, col_in = row.clamp(0, grid - 1), col.clamp(0, grid - 1)
        inside = (row_in == row) & (col_in == col)  # NaN depth is outside
        sample = torch.arange(batch, device=labels.device).view(-1, 1, 1)
        # the cell offset stays exact in float32 for grids up to 4096
        flat = (sample * classes + labels) * (grid * grid) + (
            row_in * grid + col_in).long()
        # points outside the grid go to one spare cell that is cut off below
        spare = batch * classes * grid * grid
        flat = torch.where(inside, flat, spare)
        cells = torch.zeros(spare + 1, device=labels.device)
        cells.index_fill_(0, flat.reshape(-1), 1.0)
        bev = cells[:spare].view(batch, classes, grid, grid)
        return self._with_lidar(bev, lidar)

    def _with_lidar(self, bev: Tensor, lidar: Optional[Tensor]) -> Tensor:
        if not self.with_lidar:
            return bev
        expected = (bev.shape[0], 2, self.grid_size, self.grid_size)
        if lidar is None or tuple(lidar.shape) != expected:
            got = None if lidar is None else tuple(lidar.shape)
            raise ValueError(f'SDCBEV(with_lidar=True): inputs.lidar must be '
                             f'{expected}, got {got}')
        return torch.cat([bev, lidar.detach().to(bev)], dim=1)

    def extra_repr(self) -> str:
        return (f'mode={self.mode}, fx={self.fx:.3f}, grid={self.grid_size}, '
                f'coverage={self.coverage} m, with_lidar={self.with_lidar}')
