"""All of x13's driving outputs from the two encoder bottlenecks."""
from typing import Dict, Optional, Sequence

from mmengine.model import BaseModule
from mmseg.registry import MODELS
from torch import Tensor

from ..necks.feature_fusion_neck import FUSION_CONV_WEIGHT, FeatureFusionNeck
from .control_mlp_head import ControlMLPHead
from .gru_waypoint_head import GRUWaypointHead
from .traffic_state_head import TrafficStateHead


@MODELS.register_module()
class MultiTaskDrivingHead(BaseModule):
    """Traffic-state head + fusion neck + GRU waypoints + control MLP.

    Data flow (docs/models.md#architecture)::

        flags, bias = traffic(rgb)                 # red light, stop sign
        h0 = fusion(rgb, bev)                      # fusion.conv: 1x1 conv
        waypoints, h = waypoint(h0, target_point, speed, bias)
        steer, throttle, brake = control(h + bias)

    The fusion conv weight is ``fusion.conv.weight`` (attribute
    :attr:`fusion_conv_weight`), one of the two layers MGN watches.

    Args:
        rgb_channels: channels of Encoder A's last map (x13: 1536).
        bev_channels: channels of Encoder B's last map (x13: 1280).
        fusion_channels: channels of the fusion 1x1 conv (384).
        hidden_channels: GRU hidden size (232).
        control_channels: first Linear of the control MLP (136).
        num_waypoints: predicted waypoints (3).
        max_throttle: throttle scale of the control MLP (0.75).
        control_out_bias: initial bias of the control MLP's last Linear
            (:class:`ControlMLPHead` ``out_bias``); None: x13's init.
        init_cfg: mmengine init config.

    Inputs of :meth:`forward`: ``rgb [B, rgb_channels, h, w]``,
    ``bev [B, bev_channels, h', w']``, ``target_point [B, 2]`` (m, ego
    frame), ``speed [B]`` (m/s). Returns a dict: ``waypoints [B, T, 2]``
    (m), ``steer``, ``throttle``, ``brake``, ``red_light``, ``stop_sign``
    (each ``[B]``; ranges in :class:`ControlMLPHead` and
    :class:`TrafficStateHead`).
    """

    fusion_conv_weight = 'fusion.' + FUSION_CONV_WEIGHT

    def __init__(self,
                 rgb_channels: int = 1536,
                 bev_channels: int = 1280,
                 fusion_channels: int = 384,
                 hidden_channels: int = 232,
                 control_channels: int = 136,
                 num_waypoints: int = 3,
                 max_throttle: float = 0.75,
                 control_out_bias: Optional[Sequence[float]] = None,
                 init_cfg: Optional[Dict] = None) -> None:
        super().__init__(init_cfg=init_cfg)
        self.traffic = TrafficStateHead(rgb_channels, hidden_channels)
        self.fusion = FeatureFusionNeck(rgb_channels + bev_channels,
                                        fusion_channels, hidden_channels)
        self.waypoint = GRUWaypointHead(hidden_channels, num_waypoints)
        self.control = ControlMLPHead(hidden_channels, control_channels,
                                      max_throttle, out_bias=control_out_bias)

    def forward(self, rgb: Tensor, bev: Tensor, target_point: Tensor,
                speed: Tensor) -> Dict[str, Tensor]:
        """Predict waypoints, controls and the traffic flags."""
        flags, bias = self.traffic(rgb)
        h0 = self.fusion(rgb, bev)
        waypoints, h = self.waypoint(h0, target_point, speed, bias)
        out = dict(waypoints=waypoints)
        out.update(self.control(h + bias))
        out.update(red_light=flags[:, 0], stop_sign=flags[:, 1])
        return out
