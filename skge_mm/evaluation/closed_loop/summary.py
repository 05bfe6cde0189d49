"""A closed-loop run's summary: mean ± std over seeds × repetitions of its
results files (``summary.json`` and the table of
``tools/eval_closed_loop.py``, docs/evaluation.md#closed-loop)."""
from typing import Dict, Optional, Sequence

import numpy as np

from ...structures.infractions import short_name
from . import statistics as S


def _mean_std(values: Sequence[Optional[float]]) -> Optional[Dict]:
    """Mean and sample std of the defined values (None: not defined, e.g.
    a rate per km of a run that drove no distance); None if none is."""
    values = [v for v in values if v is not None]
    if not values:
        return None
    arr = np.asarray(values, np.float64)
    std = float(arr.std(ddof=1)) if len(arr) > 1 else 0.0
    return dict(mean=float(arr.mean()) if len(arr) else 0.0, std=std)


def summarise(files: Dict[int, str], num_routes: int,
              repetitions: int) -> Dict:
    """Mean ± sample std over seeds × repetitions of DS, RC, IP, the
    infractions per km driven and the agent's emergency-stop ticks (its
    fail-safe braking on bad input or output, ``meta.emergency_stops`` of
    each route record).

    Missing routes count 0 in DS, RC and IP (as the leaderboard's). A
    run's infractions per km are pooled over its routes: Σ count / Σ
    km driven, a route having driven RC/100 · ``meta.route_length`` / 1000
    km (the leaderboard's distance, without its 0.001 km floor). A run
    that drove no distance (every RC 0) has no rate (None, ``n/a`` in the
    table) and is left out of the rates' mean ± std. The results files'
    ``global_record`` keeps the leaderboard's own per-route formula.
    """
    from ..leaderboard.results_file import read_results_json
    keys = S.record_keys()
    per_run = []
    for seed, path in sorted(files.items()):
        records = read_results_json(path)['_checkpoint']['records']
        for rep in range(repetitions):
            recs = [r for r in records if r['index'] % repetitions == rep]
            ds = sum(r['scores']['score_composed'] for r in recs) / num_routes
            rc = sum(r['scores']['score_route'] for r in recs) / num_routes
            ip = sum(r['scores']['score_penalty'] for r in recs) / num_routes
            km = sum(r['scores']['score_route'] / 100 *
                     r['meta']['route_length'] / 1000 for r in recs)
            per_km = {k: sum(len(r['infractions'].get(k, ()))
                             for r in recs) / km if km > 0 else None
                      for k in keys}
            stops = sum(r['meta'].get('emergency_stops', 0) for r in recs)
            per_run.append(dict(seed=seed, repetition=rep, DS=ds, RC=rc,
                                IP=ip, km_driven=km, per_km=per_km,
                                emergency_stops=stops,
                                completed=sum(r['status'] == 'Completed'
                                              for r in recs)))
    out = dict(runs=per_run, num_routes=num_routes,
               repetitions=repetitions, seeds=sorted(files))
    for key in ('DS', 'RC', 'IP', 'emergency_stops'):
        out[key] = _mean_std([r[key] for r in per_run])
    out['per_km'] = {k: _mean_std([r['per_km'][k] for r in per_run])
                     for k in keys}
    return out


def summary_table(summary: Dict, label: str = '') -> str:
    """A markdown table of a summary."""
    def ms(d, fmt='{:.2f}'):
        if d is None:  # no run drove any distance
            return 'n/a'
        return f"{fmt.format(d['mean'])} ± {fmt.format(d['std'])}"
    keys = list(summary['per_km'])
    head = ['run', 'DS', 'RC', 'IP'] + [f'{short_name(k)}/km' for k in keys
                                        ] + ['e-stops']
    row = [label or '-', ms(summary['DS']), ms(summary['RC']),
           ms(summary['IP'], '{:.3f}')] + [
               ms(summary['per_km'][k]) for k in keys] + [
                   ms(summary.get('emergency_stops'), '{:.1f}')]
    lines = ['| ' + ' | '.join(head) + ' |',
             '|' + '---|' * len(head), '| ' + ' | '.join(row) + ' |']
    return '\n'.join(lines)
