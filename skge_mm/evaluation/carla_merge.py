"""One results file from the parts of a route-parallel CARLA run.

A route-parallel run (``skge_mm.carla_eval``, docs/carla.md#run-script)
runs one leaderboard per CARLA server, each on its part of the route file;
:func:`merge_results` maps every part's records back to the routes'
positions in the original file and writes one results file whose
``progress`` counts every planned route, so a route without a record
counts 0 (docs/evaluation.md#results-files). It lives in evaluation, not
in ``skge_mm.carla_eval``, because it reads and writes results files with
evaluation's own reader (``leaderboard.read_results_json`` and
``parse_results``) and writer
(``closed_loop.statistics.ResultsFile``); run planning sits below
evaluation and imports neither.
"""
import os.path as osp
import re
from typing import Dict, Optional, Sequence, Tuple

from skge_mm.carla_eval.errors import CarlaRunError
from skge_mm.carla_eval.plan import RunPlan
from .closed_loop.statistics import ResultsFile, write_json_atomic
from .leaderboard import parse_results, read_results_json


def _route_of(record: Dict, source: str, position: int) -> str:
    route_id = str(record.get('route_id', ''))
    match = re.fullmatch(r'RouteScenario_(.+?)(?:_rep\d+)?', route_id)
    if match is None:
        raise CarlaRunError(source, f'field `_checkpoint.records[{position}]'
                            f'.route_id`: {route_id!r} is not '
                            'RouteScenario_<id>[_rep<k>]')
    return match.group(1)


def merge_results(parts: Sequence[Tuple[str, Sequence[str]]],
                  route_ids: Sequence[str], repetitions: int,
                  out_path: str, layout: Optional[str] = None) -> Dict:
    """One results file from the results of route-parallel parts.

    Each part's record ``index`` (route position in its part × repetitions
    + repetition) becomes the index of that route in ``route_ids``; the
    merged ``progress`` is ``[next index to run, len(route_ids) ×
    repetitions]``, so routes without a record count 0 in every global
    value. Records are added with the closed-loop runner's
    ``ResultsFile``; a leaderboard-1.0 merge gets its global record from
    ``ResultsFile.save_global``, a 2.x merge (or one without any record)
    keeps ``global_record`` empty (``tools/eval_leaderboard.py`` computes
    the global values).

    Args:
        parts: (results file, that part's route ids in its file order);
            a missing file counts all its routes as missing.
        route_ids: every route id, in the original file's order.
        repetitions: repetitions per route.
        out_path: merged results file (written atomically).
        layout: ``'1.0'`` or ``'2.x'`` when no part file tells (all
            missing); default ``'1.0'``.

    Returns:
        ``records``, ``total``, ``missing_parts`` and ``layout``.

    Raises:
        CarlaRunError / LeaderboardFormatError: a malformed part file, a
            record whose route is not its part's, or a part run with
            another number of repetitions.
    """
    position = {rid: i for i, rid in enumerate(route_ids)}
    total = len(route_ids) * repetitions
    merged = ResultsFile(out_path, total)
    layouts, missing, statuses = set(), [], []
    for path, ids in parts:
        if not osp.isfile(path):
            missing.append(path)
            continue
        data = read_results_json(path)  # the scorer's reader and validator:
        parsed = parse_results(data, path)  # LeaderboardFormatError
        layouts.add(parsed.layout)
        if parsed.num_routes != len(ids) * repetitions:
            raise CarlaRunError(path, f'field `_checkpoint.progress[1]`: '
                                f'{parsed.num_routes} planned routes, '
                                f'expected {len(ids)} x {repetitions}')
        if data.get('sensors') and not merged.data['sensors']:
            merged.data['sensors'] = list(data['sensors'])
        statuses.append(str(data.get('entry_status', '')))
        for i, record in enumerate(data['_checkpoint']['records']):
            local = int(record.get('index', i))
            route_pos, rep = divmod(local, repetitions)
            rid = _route_of(record, path, i)
            if route_pos >= len(ids) or ids[route_pos] != rid:
                raise CarlaRunError(path, f'field `_checkpoint.records[{i}]`'
                                    f': route {rid!r} at index {local} is '
                                    "not this part's route there")
            merged.save_record(dict(record,
                                    index=position[rid] * repetitions + rep))
    layout = '2.x' if '2.x' in layouts else '1.0' if layouts else \
        (layout or '1.0')
    if layout == '1.0' and merged.records:
        merged.save_global()
    else:
        complete = len(merged.records) == total
        merged.data['_checkpoint']['global_record'] = {}
        merged.data['entry_status'] = 'Finished' if complete else \
            'Finished with missing data'
        for bad in ('Crashed', 'Rejected', 'Invalid'):
            if bad in statuses:
                merged.data['entry_status'] = bad
        merged.data['eligible'] = False
        write_json_atomic(out_path, merged.data)
    return dict(records=len(merged.records), total=total,
                missing_parts=missing, layout=layout)


def merge_plan(plan: RunPlan) -> Dict:
    """:func:`merge_results` of a route-parallel plan into ``results``."""
    return merge_results([(p.results, p.route_ids) for p in plan.parts],
                         plan.route_ids, plan.repetitions, plan.results,
                         '2.x' if plan.generation == 'lb2' else '1.0')


__all__ = ['merge_results', 'merge_plan']
