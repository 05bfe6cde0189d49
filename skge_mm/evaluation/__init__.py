"""skge_mm.evaluation: metrics and CARLA leaderboard scoring."""
from .leaderboard import (DrivingScoreResult, InfractionPenalties,
                          LeaderboardFormatError, compute_driving_score,
                          load_results, parse_results)
from .metrics import DrivingMetric, DrivingScore

__all__ = [
    'DrivingMetric', 'DrivingScore', 'DrivingScoreResult',
    'InfractionPenalties', 'LeaderboardFormatError', 'compute_driving_score',
    'load_results', 'parse_results'
]
