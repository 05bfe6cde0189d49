"""Decoders and task heads of the driving model."""
from .control_mlp_head import ControlMLPHead
from .gru_waypoint_head import GRUWaypointHead
from .multitask_driving_head import MultiTaskDrivingHead
from .traffic_state_head import TrafficStateHead
from .unet_seg_decoder import UNetSegDecoder

__all__ = ['ControlMLPHead', 'GRUWaypointHead', 'MultiTaskDrivingHead',
           'TrafficStateHead', 'UNetSegDecoder']
