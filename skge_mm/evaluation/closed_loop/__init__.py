"""Closed-loop driving in the built-in world, scored as leaderboard 1.0."""
from .agents import (AGENT_NAMES, BrakeAgent, ExpertAgent, ScriptedAgent,
                     StraightAgent, build_agent, build_model_agent)
from .criteria import RouteCriteria, TrafficEvent, route_timeout
from .routes import (RouteFileError, RouteSpec, check_route, dense_route,
                     load_routes, write_routes)
from .runner import (RouteResult, RunSettings, evaluate, global_plan,
                     run_route, summarise, summary_table)
from .sensor_rig import SensorRig, SensorSetupError
from .statistics import (ResultsFile, global_record, record_keys, route_record,
                         write_json_atomic)

__all__ = [
    'AGENT_NAMES', 'BrakeAgent', 'ExpertAgent', 'ScriptedAgent',
    'StraightAgent', 'build_agent', 'build_model_agent', 'RouteCriteria',
    'TrafficEvent', 'route_timeout', 'RouteFileError', 'RouteSpec',
    'check_route', 'dense_route', 'load_routes', 'write_routes',
    'RouteResult', 'RunSettings', 'evaluate', 'global_plan', 'run_route',
    'summarise', 'summary_table', 'SensorRig', 'SensorSetupError',
    'record_keys', 'ResultsFile', 'global_record', 'route_record',
    'write_json_atomic'
]
