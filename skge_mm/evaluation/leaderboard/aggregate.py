"""Global aggregation of per-route scores and infractions per km.

Global DS / RC / IP follow LB-2020 (docs/evaluation.md#leaderboard-scoring):
the sum over the records divided by the *planned* route count N, so a missing
route counts as 0 in all three (IP included). DS is the mean of the per-route
products, not mean(RC)·mean(IP). Sums run in record order, as the
leaderboard's do, so the stored values are reproduced to the last bit.

Infractions per km, with RC_i in percent and L_i = ``meta.route_length`` in
metres, n_ik the number of messages of key k in route i:

* ``lb2020``: Σ_i n_ik / max(RC_i·L_i/1000, 0.001). The leaderboard of 2020
  (TransFuser-2021, InterFuser, x13, SKGE) forgot the /100, so the values
  are 100× too small and are sums of per-route rates. Reproduces their files.
* ``lb1_final``: Σ_{i: RC_i>0} n_ik / (RC_i/100·L_i/1000) (leaderboard-1.0
  branch, 2023).
* ``pooled``: Σ_i n_ik / max(Σ_i RC_i/100·L_i/1000, 0.001), the TF-2022
  result parser's and leaderboard 2.x's pooled rate.

``outside_route_lanes`` counts occurrences (at most one per route) in every
mode; :func:`off_lane_km` gives the off-lane distance for the pooled report.
"""
from typing import Callable, Dict, Iterable, Sequence, Tuple

from .penalties import off_lane_metres
from .results_file import RouteRecord

PER_KM_MODES = ('lb2020', 'lb1_final', 'pooled')


def global_means(values: Iterable[Tuple[float, float, float]],
                 num_routes: int) -> Tuple[float, float, float]:
    """(Σ RC / N, Σ IP / N, Σ DS / N) over per-route ``(RC, IP, DS)``."""
    route = penalty = composed = 0.0
    for rc, ip, ds in values:
        route += rc
        penalty += ip
        composed += ds
    return route / num_routes, penalty / num_routes, composed / num_routes


def km_driven(record: RouteRecord) -> float:
    """Completed distance of a route in km: RC/100 · route_length/1000."""
    return record.score_route / 100.0 * record.route_length / 1000.0


def infraction_keys(records: Sequence[RouteRecord],
                    default: Sequence[str]) -> Tuple[str, ...]:
    """``default`` keys, then any other key the records carry (sorted)."""
    extra = sorted({key for record in records for key in record.infractions}
                   - set(default))
    return tuple(default) + tuple(extra)


def _sum_of_rates(records: Sequence[RouteRecord], keys: Sequence[str],
                  rate: Callable[[RouteRecord, int], float]
                  ) -> Dict[str, float]:
    totals = dict.fromkeys(keys, 0.0)
    for record in records:
        for key in keys:
            totals[key] += rate(record, len(record.infractions.get(key, ())))
    return totals


def infractions_per_km(records: Sequence[RouteRecord], keys: Sequence[str],
                       mode: str = 'lb2020') -> Dict[str, float]:
    """Infractions per km of every key in ``keys`` (see the module notes).

    Args:
        records (Sequence[RouteRecord]): the routes present in the file.
        keys (Sequence[str]): infraction keys to report.
        mode (str): ``'lb2020'``, ``'lb1_final'`` or ``'pooled'``.

    Returns:
        dict[str, float]: key → value (1/km, ``lb2020``: 1/(100 km)).
    """
    if mode == 'lb2020':
        return _sum_of_rates(
            records, keys, lambda r, n: n / max(
                r.score_route * r.route_length / 1000.0, 0.001))
    if mode == 'lb1_final':
        return _sum_of_rates(
            [r for r in records if r.score_route > 0 and r.route_length > 0],
            keys, lambda r, n: n / km_driven(r))
    if mode == 'pooled':
        km = max(sum(km_driven(r) for r in records), 0.001)
        counts = _sum_of_rates(records, keys, lambda r, n: float(n))
        return {key: count / km for key, count in counts.items()}
    raise ValueError(f'per-km mode must be one of {PER_KM_MODES}, '
                     f'got {mode!r}')


def off_lane_km(records: Sequence[RouteRecord],
                source: str = '<dict>') -> float:
    """Total off-lane distance in km, parsed from the messages' metres."""
    metres = 0.0
    for record in records:
        field = f'{record.field}.infractions.outside_route_lanes'
        for i, message in enumerate(
                record.infractions.get('outside_route_lanes', ())):
            metres += off_lane_metres(message, source, f'{field}[{i}]')
    return metres / 1000.0
