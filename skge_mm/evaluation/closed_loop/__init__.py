"""Closed-loop driving in the built-in world, scored as leaderboard 1.0.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`)."""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.agents': [
        'AGENT_NAMES', 'BrakeAgent', 'ExpertAgent', 'ScriptedAgent',
        'StraightAgent', 'build_agent', 'build_model_agent',
        'check_agent_setup', 'check_device'],
    '.criteria': [
        'RouteCriteria', 'TrafficEvent', 'route_timeout'],
    '.progress': [
        'RouteTicker', 'RunProgress'],
    '.routes': [
        'RouteFileError', 'RouteSpec', 'check_route', 'dense_route',
        'load_routes', 'write_routes'],
    '.run_checks': [
        'check_arguments', 'check_out_folder', 'check_record_names',
        'check_resumable', 'route_subset_record', 'run_settings_record',
        'select_routes'],
    '.runner': [
        'RouteResult', 'RunSettings', 'evaluate', 'global_plan', 'run_route'],
    '.sensor_rig': [
        'SensorRig', 'SensorSetupError'],
    '.statistics': [
        'ResultsFile', 'global_record', 'record_keys', 'route_record',
        'write_json_atomic'],
    '.summary': [
        'summarise', 'summary_table'],
})
