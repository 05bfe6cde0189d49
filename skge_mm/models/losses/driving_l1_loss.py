"""Plain L1 for the regression / flag tasks (docs/training.md#losses)."""
import torch.nn.functional as F
from mmseg.registry import MODELS
from torch import Tensor, nn


@MODELS.register_module()
class DrivingL1Loss(nn.Module):
    """Mean absolute error over all elements, times ``loss_weight``.

    A registered wrapper of ``F.l1_loss`` because mmseg 1.2.2 has no L1 loss
    in its registry. Used for waypoints ``[B, 3, 2]`` (m), steer, throttle,
    brake and the red-light / stop-sign flags (``[B]``).

    Args:
        loss_weight: multiplies the result.

    Inputs: ``pred`` and ``target`` of the same shape. Returns a scalar.
    """

    def __init__(self, loss_weight: float = 1.0) -> None:
        super().__init__()
        self.loss_weight = loss_weight

    def forward(self, pred: Tensor, target: Tensor) -> Tensor:
        """Compute mean |pred - target|."""
        if pred.shape != target.shape:
            raise ValueError(f'DrivingL1Loss: pred {tuple(pred.shape)} and '
                             f'target {tuple(target.shape)} differ')
        return self.loss_weight * F.l1_loss(pred, target.to(pred))
