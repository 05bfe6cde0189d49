"""CARLA leaderboard agent: sensors → driving model → PID/MLP fusion.

The route planner and GPS helpers live in ``skge_mm.datasets.route_planner``
(the synthetic world's expert uses them too) and are exported here too.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`)."""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    'skge_mm.datasets.route_planner': [
        'GPS_SCALE', 'RoadOption', 'RoutePlanner', 'downsample_route',
        'gps_to_metres', 'road_option_value'],
    '.agent_settings': [
        'AgentSettings', 'load_agent_settings'],
    '.control_fusion': [
        'FUSION_MODES', 'X13_LWS', 'ControlFusion', 'Controls', 'FusionResult',
        'control_weights_from_lws', 'prepare_mlp_controls'],
    '.fail_safe': [
        'UnsafeInputError', 'camera_sizes', 'check_frame', 'check_prediction',
        'check_readings'],
    '.leaderboard_base': [
        'LEADERBOARD_AVAILABLE', 'AutonomousAgent', 'Track'],
    '.pid': [
        'SPEED_GAINS', 'TURN_GAINS', 'PIDController', 'PIDOutput',
        'WaypointPID'],
    '.sensor_input': [
        'CarlaSensorDecoder', 'ModelInputBuilder', 'SensorFrame',
        'SensorInputError', 'bgra_depth_to_metres', 'bgra_to_rgb',
        'local_target', 'startup_sample', 'x13_sensor_rig'],
    '.skge_agent': [
        'SKGEAgent', 'get_entry_point'],
    '.vehicle_control': [
        'CARLA_AVAILABLE', 'PlainVehicleControl', 'make_vehicle_control'],
})
