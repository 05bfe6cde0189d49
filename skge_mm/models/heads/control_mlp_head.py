"""Direct control MLP (docs/models.md#architecture)."""
import math
from typing import Dict, Optional, Sequence, Tuple

import torch
from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor, nn


def _out_bias(value: Optional[Sequence[float]]
              ) -> Optional[Tuple[float, float, float]]:
    """``out_bias`` checked: None or three finite numbers."""
    if value is None:
        return None
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        numbers = ()
    if len(numbers) != 3 or not all(map(math.isfinite, numbers)):
        raise ValueError(f'ControlMLPHead: out_bias must be None or three '
                         f'finite numbers (steer, throttle, brake units), '
                         f'got {value!r}')
    return numbers


@MODELS.register_module()
class ControlMLPHead(BaseModule):
    """Linear → Linear → ReLU (no activation between) → steer/throttle/brake.

    ``o = relu(fc2(fc1(h)))``; ``steer = 2 o0 - 1`` in [-1, ∞),
    ``throttle = max_throttle · o1`` in [0, ∞), ``brake = o2`` in [0, ∞).
    Nothing is clipped here (x13 clips to [-1, 1], [0, 0.75] and rounds the
    brake only in the agent).

    A unit whose pre-activation ``o_k`` is negative on every frame outputs
    its floor and gets no gradient (docs/training.md#dead-outputs).
    ``out_bias`` sets the initial bias of the last Linear so that the units
    start active: ``(0.5, 0.5, 0.5)`` centres steer at 0, throttle at
    ``max_throttle / 2`` and brake at 0.5, each the middle of its target
    range, plus the weights' term. None keeps PyTorch's default bias init,
    x13's (uniform in ±1/sqrt(mid_channels)). Setting it draws no random
    numbers, so every other weight is the same as with None under the same
    seed. It is applied at construction and again after
    :meth:`init_weights` (an ``init_cfg`` cannot undo it); loaded
    checkpoints replace it as any weight.

    Args:
        in_channels: input size, the final GRU state + bias (232).
        mid_channels: size of the first Linear (136).
        max_throttle: throttle scale (0.75).
        out_bias: initial bias ``(o0, o1, o2)`` of the last Linear, in
            pre-activation units (steer, throttle, brake), or None (x13).
        init_cfg: mmengine init config.

    Inputs: ``[B, in_channels]``. Returns a dict of ``[B]`` tensors
    ``steer``, ``throttle``, ``brake``.
    """

    def __init__(self,
                 in_channels: int = 232,
                 mid_channels: int = 136,
                 max_throttle: float = 0.75,
                 out_bias: Optional[Sequence[float]] = None,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.mlp = nn.Sequential(
            nn.Linear(in_channels, mid_channels),
            nn.Linear(mid_channels, 3), nn.ReLU())
        self.max_throttle = max_throttle
        self.out_bias = _out_bias(out_bias)
        self._set_out_bias()

    def _set_out_bias(self) -> None:
        if self.out_bias is not None:
            with torch.no_grad():
                self.mlp[1].bias.copy_(torch.tensor(self.out_bias))

    def init_weights(self) -> None:
        """mmengine's ``init_weights``, then ``out_bias`` again."""
        super().init_weights()
        self._set_out_bias()

    def forward(self, h: Tensor) -> Dict[str, Tensor]:
        """Map the hidden state to the three controls."""
        out = self.mlp(h)
        return dict(steer=out[:, 0] * 2 - 1.0,
                    throttle=out[:, 1] * self.max_throttle,
                    brake=out[:, 2])
