"""x13's segmentation loss on probabilities (docs/training.md#losses)."""
import math

import torch
import torch.nn.functional as F
from mmseg.registry import MODELS
from torch import Tensor, nn


@MODELS.register_module()
class BCEDiceLoss(nn.Module):
    """Global BCE mean + (1 - global Dice), on sigmoid probabilities.

    ``BCE = mean(-(t log p + (1 - t) log(1 - p)))`` over all B·C·H·W
    elements (torch clamps each log at -100), and one Dice over the whole
    flattened batch: ``(2 Σ p t + s) / (Σ p + Σ t + s)``. ``pred`` is used
    as given: no second sigmoid.

    Args:
        smooth: Dice smoothing s (x13: 1e-7).
        loss_weight: multiplies the result.

    Inputs: ``pred`` float ``[B, C, H, W]`` in [0, 1]; ``target`` of the
    same shape, 0/1 (any dtype). Returns a scalar.

    A NaN / inf in ``pred`` (a diverged model) gives a NaN loss, not the
    exception (CPU) or device assert (CUDA) of ``binary_cross_entropy``,
    so ``NonFiniteGuardHook`` handles the step as a non-finite loss
    (docs/reliability.md#training-guard). No host sync: the check is a
    tensor ``where``.
    """

    def __init__(self, smooth: float = 1e-7, loss_weight: float = 1.0) -> None:
        super().__init__()
        self.smooth = smooth
        self.loss_weight = loss_weight

    def forward(self, pred: Tensor, target: Tensor) -> Tensor:
        """Compute BCE + 1 - Dice."""
        if pred.shape != target.shape:
            raise ValueError(f'BCEDiceLoss: pred {tuple(pred.shape)} and '
                             f'target {tuple(target.shape)} differ')
        target = target.to(pred)
        finite = torch.isfinite(pred)
        pred = pred.masked_fill(~finite, 0.5)  # only read if all finite
        bce = F.binary_cross_entropy(pred, target)
        dice = (2 * (pred * target).sum() + self.smooth) / (
            pred.sum() + target.sum() + self.smooth)
        loss = self.loss_weight * (bce + 1 - dice)
        return torch.where(finite.all(), loss, loss.new_tensor(math.nan))
