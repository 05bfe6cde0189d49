"""CARLA leaderboard agent: sensors → driving model → PID/MLP fusion.

The route planner and GPS helpers live in ``skge_mm.datasets.route_planner``
(the synthetic world's expert uses them too); they are exported here as
well.
"""
from skge_mm.datasets.route_planner import (GPS_SCALE, RoadOption,
                                            RoutePlanner, downsample_route,
                                            gps_to_metres, road_option_value)
from .agent_settings import AgentSettings, load_agent_settings
from .control_fusion import (FUSION_MODES, X13_LWS, ControlFusion, Controls,
                             FusionResult, control_weights_from_lws,
                             prepare_mlp_controls)
from .fail_safe import (UnsafeInputError, camera_sizes, check_frame,
                        check_prediction, check_readings)
from .inference_backends import (INFERENCE_BACKENDS, PARITY_ATOL,
                                 BackendParity, BackendParityError,
                                 InferenceBackend, InferenceBackendError,
                                 batch_of, build_inference_backend,
                                 startup_sample)
from .leaderboard_base import LEADERBOARD_AVAILABLE, AutonomousAgent, Track
from .model_loading import build_driving_model
from .pid import SPEED_GAINS, TURN_GAINS, PIDController, PIDOutput, WaypointPID
from .sensor_input import (CarlaSensorDecoder, ModelInputBuilder, SensorFrame,
                           SensorInputError, bgra_depth_to_metres, bgra_to_rgb,
                           local_target, x13_sensor_rig)
from .skge_agent import SKGEAgent, get_entry_point
from .vehicle_control import (CARLA_AVAILABLE, PlainVehicleControl,
                              make_vehicle_control)

__all__ = [
    'AgentSettings', 'load_agent_settings', 'FUSION_MODES', 'X13_LWS',
    'ControlFusion', 'Controls', 'FusionResult', 'control_weights_from_lws',
    'prepare_mlp_controls', 'UnsafeInputError', 'camera_sizes',
    'check_frame', 'check_prediction', 'check_readings',
    'INFERENCE_BACKENDS', 'PARITY_ATOL', 'BackendParity',
    'BackendParityError', 'InferenceBackend', 'InferenceBackendError',
    'batch_of', 'build_inference_backend', 'startup_sample',
    'LEADERBOARD_AVAILABLE', 'AutonomousAgent',
    'Track', 'build_driving_model', 'SPEED_GAINS', 'TURN_GAINS',
    'PIDController', 'PIDOutput', 'WaypointPID', 'GPS_SCALE', 'RoadOption',
    'RoutePlanner', 'downsample_route', 'gps_to_metres', 'road_option_value',
    'CarlaSensorDecoder', 'ModelInputBuilder', 'SensorFrame',
    'SensorInputError', 'bgra_depth_to_metres', 'bgra_to_rgb', 'local_target',
    'x13_sensor_rig', 'SKGEAgent', 'get_entry_point', 'CARLA_AVAILABLE',
    'PlainVehicleControl', 'make_vehicle_control'
]
