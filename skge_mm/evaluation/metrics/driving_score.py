"""``DrivingScore``: CARLA leaderboard DS / RC / IP as an mmengine metric."""
import copy
from typing import Any, Dict, List, Mapping, Optional, Sequence

from mmengine.evaluator import BaseMetric
from mmengine.logging import print_log
from mmseg.registry import METRICS

from ..leaderboard import compute_driving_score, full_report


def _route_records(sample: Any) -> List[dict]:
    """Route records in one processed sample.

    Accepts a leaderboard route record (a mapping with ``scores`` /
    ``infractions``), a mapping or data element holding one under
    ``route_record``, or a whole result file (``_checkpoint.records``).
    """
    if not isinstance(sample, Mapping):
        sample = getattr(sample, 'to_dict', lambda: sample)()
    if isinstance(sample, Mapping):
        if '_checkpoint' in sample:
            return list(sample['_checkpoint'].get('records', []))
        if 'route_record' in sample:
            return [sample['route_record']]
        if 'scores' in sample or 'infractions' in sample:
            return [sample]
    raise TypeError('DrivingScore.process expects route records (mappings '
                    'with scores / infractions), samples with a '
                    f'`route_record` field or result files; got '
                    f'{type(sample).__name__}')


@METRICS.register_module()
class DrivingScore(BaseMetric):
    """CARLA leaderboard Driving Score of closed-loop runs.

    ``process`` collects route records in the leaderboard's layout (one per
    route, as a closed-loop runner writes them: ``scores.score_route`` in
    percent, ``infractions`` lists of messages, ``meta.route_length`` in
    metres, optionally ``scores.score_penalty`` / ``score_composed``);
    ``compute_metrics`` scores them with
    :func:`~skge_mm.evaluation.leaderboard.compute_driving_score`, logs the
    per-route and global tables, and returns the global values.

    Args:
        num_routes (int, optional): planned route count N; routes without a
            record count as 0. Defaults to the number of records.
        recompute (bool): recompute IP from the infraction lists instead of
            using the records' stored scores. Defaults to False.
        stop_penalty (float, optional): factor per stop infraction.
            Defaults to the infraction table's (the leaderboard's 0.8).
        per_km (str): ``'lb2020'``, ``'lb1_final'`` or ``'pooled'``.
            Defaults to ``'lb2020'``.
        penalties (dict, optional): other penalty factors to override, by
            infraction key (``InfractionPenalties``).
        collect_device (str): see :class:`mmengine.evaluator.BaseMetric`.
        prefix (str, optional): prefix of the metric names.

    Returns (from ``compute_metrics``):
        dict: ``driving_score`` (0..100), ``route_completion`` (0..100),
        ``infraction_penalty`` (0..1), ``num_routes`` and
        ``infractions_per_km/<key>`` for each infraction key.
    """

    def __init__(self, num_routes: Optional[int] = None,
                 recompute: bool = False,
                 stop_penalty: Optional[float] = None,
                 per_km: str = 'lb2020',
                 penalties: Optional[Dict[str, float]] = None,
                 collect_device: str = 'cpu',
                 prefix: Optional[str] = None) -> None:
        super().__init__(collect_device=collect_device, prefix=prefix)
        self.num_routes = num_routes
        self.recompute = recompute
        self.stop_penalty = stop_penalty
        self.per_km = per_km
        self.penalties = dict(penalties or {})

    def process(self, data_batch: Any, data_samples: Sequence[Any]) -> None:
        """Store the route records of a batch (plain-data copies)."""
        for sample in data_samples:
            self.results.extend(
                copy.deepcopy(record) for record in _route_records(sample))

    def compute_metrics(self, results: list) -> Dict[str, float]:
        """Global DS / RC / IP and infractions per km of all records."""
        records = sorted(results, key=lambda r: r.get('index', 0))
        if not records and self.num_routes is None:
            raise ValueError('DrivingScore got no route records and has no '
                             'num_routes to count them against')
        result = compute_driving_score(
            dict(_checkpoint=dict(records=records)),
            recompute=self.recompute, stop_penalty=self.stop_penalty,
            per_km=self.per_km, num_routes=self.num_routes,
            penalties=self.penalties)
        print_log('\n' + full_report(result), logger='current')
        metrics = dict(driving_score=result.driving_score,
                       route_completion=result.route_completion,
                       infraction_penalty=result.infraction_penalty,
                       num_routes=result.num_routes)
        metrics.update({f'infractions_per_km/{key}': value
                        for key, value in result.infractions_per_km.items()})
        return metrics
