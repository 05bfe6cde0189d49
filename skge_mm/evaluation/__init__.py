"""skge_mm.evaluation: metrics and CARLA leaderboard scoring.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`)."""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.leaderboard': [
        'DrivingScoreResult', 'InfractionPenalties', 'LeaderboardFormatError',
        'compute_driving_score', 'load_results', 'parse_results'],
    '.metrics': [
        'DrivingMetric', 'DrivingScore'],
})
