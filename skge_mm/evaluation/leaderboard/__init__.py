"""CARLA leaderboard scoring: result files, per-route IP, global DS/RC/IP."""
from .aggregate import PER_KM_MODES, global_means, infractions_per_km
from .driving_score import (DrivingScoreResult, RouteScore,
                            compute_driving_score)
from .penalties import (InfractionPenalties, min_speed_percent,
                        off_lane_metres, off_lane_percent, route_penalty)
from .report import full_report, global_table, route_table
from .results_file import (LeaderboardFormatError, LeaderboardResults,
                           RouteRecord, StoredGlobal, load_results,
                           parse_results, read_results_json)

__all__ = [
    'PER_KM_MODES', 'global_means', 'infractions_per_km',
    'DrivingScoreResult', 'RouteScore', 'compute_driving_score',
    'InfractionPenalties', 'min_speed_percent', 'off_lane_metres',
    'off_lane_percent', 'route_penalty', 'full_report', 'global_table',
    'route_table', 'LeaderboardFormatError', 'LeaderboardResults',
    'RouteRecord', 'StoredGlobal', 'load_results', 'parse_results',
    'read_results_json'
]
