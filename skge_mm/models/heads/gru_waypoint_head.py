"""Autoregressive GRU waypoint decoder (docs/models.md#architecture)."""
from typing import Dict, Optional, Tuple

import torch
from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor, nn


@MODELS.register_module()
class GRUWaypointHead(BaseModule):
    """GRUCell over [xy, target point, speed]; Linear predicts each step.

    Starting from xy = (0, 0) and ``h = h0``, for each of the T steps:
    ``h = GRU([xy, target_point, speed], h)``, ``xy += delta(h + bias)``.
    Ego frame (docs/data.md#ego-frame): +x right, -y forward, metres; the
    waypoints are 0.5 s apart.

    Args:
        hidden_channels: GRU hidden size (232).
        num_waypoints: T (3).
        init_cfg: mmengine init config.

    Inputs: ``h0 [B, hidden]``, ``target_point [B, 2]`` (m), ``speed [B]``
    (m/s), optional ``bias [B, hidden]``. Returns ``(waypoints [B, T, 2],
    h [B, hidden])``, h after the last step (without the bias).
    """

    def __init__(self,
                 hidden_channels: int = 232,
                 num_waypoints: int = 3,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.gru = nn.GRUCell(input_size=5, hidden_size=hidden_channels)
        self.delta = nn.Linear(hidden_channels, 2)
        self.num_waypoints = num_waypoints

    def forward(self,
                h0: Tensor,
                target_point: Tensor,
                speed: Tensor,
                bias: Optional[Tensor] = None) -> Tuple[Tensor, Tensor]:
        """Roll the GRU out for ``num_waypoints`` steps."""
        h = h0
        xy = h0.new_zeros(h0.shape[0], 2)
        route = torch.cat([target_point.to(h0), speed.to(h0).view(-1, 1)], 1)
        waypoints = []
        for _ in range(self.num_waypoints):
            h = self.gru(torch.cat([xy, route], dim=1), h)
            xy = xy + self.delta(h if bias is None else h + bias)
            waypoints.append(xy)
        return torch.stack(waypoints, dim=1), h
