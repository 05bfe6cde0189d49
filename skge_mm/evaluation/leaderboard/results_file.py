"""Read and validate CARLA leaderboard result files (1.0 and 2.x layouts).

A result file is the JSON the leaderboard's statistics manager rewrites after
every route (docs/evaluation.md#results-files): ``_checkpoint.records`` holds
one record per finished route, ``_checkpoint.progress`` is ``[done, planned]``
and ``_checkpoint.global_record`` the leaderboard's own aggregate (``scores``
in 1.0, ``scores_mean`` in 2.x; ``{}`` until the run ends). Every problem
raises :class:`LeaderboardFormatError` naming the file and the JSON field path,
including numbers that do not fit a float (or, for counts, exceed 2**53),
nesting deeper than :data:`MAX_NESTING` levels and two records of one route
(the same ``index``, i.e. route × repetitions + repetition): a strict error,
as a duplicated record would count the route twice in every global value
(docs/evaluation.md#results-files). The leaderboard's invariants are checked
too: a key twice in one JSON object (JSON keeps the last), a record index
outside the planned routes, ``progress`` ``[done, planned]`` with ``done``
above ``planned``, a stored DS that is not RC × IP (within
:data:`DS_TOLERANCE`; only where the stored scores are used, not with
``recompute``) and fields of the wrong type (``route_id``, ``status``,
``entry_status``, ``eligible``, ``sensors``, ...).

:func:`~.results_json.read_results_json` is the one reader of the text of
a results file, and :func:`parse_results` the one validator: the scorer,
the closed-loop runner's ``--resume`` and the merge of a route-parallel run
all use them (docs/reliability.md#closed-loop-and-scorer).
"""
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Union

from ...structures.infractions import LAYOUT_1_0, LAYOUT_2_X, infractions
from .results_json import (MAX_NESTING, LeaderboardFormatError,  # noqa: F401
                           check_structure, describe_value, read_results_json)

_kind = describe_value

SCORE_KEYS = ('score_route', 'score_penalty', 'score_composed')
#: largest count accepted: integers above it lose precision as floats
MAX_COUNT = 2**53
#: largest accepted |DS - RC·IP| of a record, in DS points (0..100): the
#: leaderboard 2.x rounds its stored scores to 6 decimals, which moves
#: RC·IP by at most 5.1e-5; leaderboard 1.0 stores them unrounded
DS_TOLERANCE = 1e-3


@dataclass(frozen=True)
class RouteRecord:
    """One route's record as the leaderboard stored it.

    Attributes:
        index (int): position in the run (``route * repetitions + rep``).
        route_id (str): ``RouteScenario_<id>`` (2.x: ``..._rep<k>``).
        status (str): ``Completed``, ``Perfect`` (2.x) or ``Failed - ...``.
        infractions (dict[str, tuple[str, ...]]): messages per infraction
            key, one message per occurrence.
        route_length (float): ``meta.route_length`` in metres (the polyline
            through the XML keypoints, not the driven length).
        score_route (float): route completion RC in percent, 0..100.
        score_penalty (float | None): infraction penalty IP, 0..1 (``None``
            when the record carries none).
        score_composed (float | None): driving score RC·IP, 0..100.
        field (str): JSON path of the record, for error messages.
    """

    index: int
    route_id: str
    status: str
    infractions: Dict[str, Tuple[str, ...]]
    route_length: float
    score_route: float
    score_penalty: Optional[float]
    score_composed: Optional[float]
    field: str


@dataclass(frozen=True)
class StoredGlobal:
    """The leaderboard's own global values (``_checkpoint.global_record``).

    Attributes:
        driving_score (float): mean DS, 0..100.
        route_completion (float): mean RC, 0..100.
        infraction_penalty (float): mean IP, 0..1.
        infractions (dict[str, float]): the stored "per km" values; their
            meaning depends on the leaderboard version (see ``per_km``).
    """

    driving_score: float
    route_completion: float
    infraction_penalty: float
    infractions: Dict[str, float]


@dataclass(frozen=True)
class LeaderboardResults:
    """A validated result file.

    Attributes:
        source (str): file path or label used in messages.
        layout (str): ``'1.0'`` or ``'2.x'``.
        records (tuple[RouteRecord, ...]): the finished routes, file order.
        num_routes (int): planned route count N (``progress[1]`` unless
            overridden); routes without a record count as 0.
        stored_global (StoredGlobal | None): the file's global values, or
            ``None`` while the run is unfinished.
        entry_status (str | None): e.g. ``Finished with agent errors``.
        eligible (bool | None): the leaderboard's eligibility flag.
    """

    source: str
    layout: str
    records: Tuple[RouteRecord, ...]
    num_routes: int
    stored_global: Optional[StoredGlobal]
    entry_status: Optional[str]
    eligible: Optional[bool]


class _Reader:
    """Typed look-ups that raise :class:`LeaderboardFormatError` on misuse.

    Written by hand because the leaderboard publishes no JSON schema and the
    errors must carry the field path of the file being read.
    """

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, problem: str) -> LeaderboardFormatError:
        return LeaderboardFormatError(self.source, field, problem)

    def mapping(self, value: Any, field: str) -> Mapping:
        if not isinstance(value, Mapping):
            raise self.fail(field, f'expected an object, got {_kind(value)}')
        return value

    def child(self, parent: Mapping, key: str, field: str) -> Any:
        if key not in parent:
            raise self.fail(f'{field}.{key}' if field else key, 'missing')
        return parent[key]

    def number(self, value: Any, field: str, low: float = -math.inf,
               high: float = math.inf) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(field, f'expected a number, got {_kind(value)}')
        try:
            number = float(value)
        except OverflowError:
            raise self.fail(field, f'{_kind(value)} does not fit a float'
                            ) from None
        if not math.isfinite(number) or not low <= number <= high:
            raise self.fail(field, f'{value!r} is outside [{low}, {high}]')
        return number

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f'expected a string, got {_kind(value)}')
        return value

    def integer(self, value: Any, field: str, low: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(field, f'expected an integer, got {_kind(value)}')
        if value < low:
            raise self.fail(field, f'{value} is below {low}')
        if value > MAX_COUNT:
            raise self.fail(field, f'{_kind(value)} is above 2**53')
        return value


def _read_infractions(reader: _Reader, value: Any,
                      field: str) -> Dict[str, Tuple[str, ...]]:
    """``infractions``: every value a list of message strings."""
    infractions = {}
    for key, messages in reader.mapping(value, field).items():
        if not isinstance(messages, list):
            raise reader.fail(f'{field}.{key}',
                              f'expected a list of messages, got '
                              f'{_kind(messages)}')
        for i, message in enumerate(messages):
            if not isinstance(message, str):
                raise reader.fail(f'{field}.{key}[{i}]',
                                  f'expected a message string, got '
                                  f'{_kind(message)}')
        infractions[str(key)] = tuple(messages)
    return infractions


def _check_composed(reader: _Reader, values: Mapping[str, Optional[float]],
                    field: str) -> None:
    """The leaderboard's DS = max(RC · IP, 0), within :data:`DS_TOLERANCE`."""
    route, penalty = values['score_route'], values['score_penalty']
    composed = values['score_composed']
    if route is None or penalty is None or composed is None:
        return
    product = max(route * penalty, 0.0)
    if abs(composed - product) > DS_TOLERANCE:
        raise reader.fail(
            f'{field}.score_composed',
            f'{composed!r} is not score_route x score_penalty = {route!r} x '
            f'{penalty!r} = {product:.6g} (tolerance {DS_TOLERANCE:g}); a '
            'stored DS must be RC x IP (tools/eval_leaderboard.py '
            '--recompute scores the infraction lists instead)')


def _read_record(reader: _Reader, raw: Any, position: int,
                 require_scores: bool) -> RouteRecord:
    """One entry of ``_checkpoint.records``.

    ``index`` and ``route_id`` default to the position and ``status`` to
    ``'Unknown'``, so records written by a closed-loop runner need only
    ``scores.score_route``, ``infractions`` and ``meta.route_length``.
    """
    field = f'_checkpoint.records[{position}]'
    record = reader.mapping(raw, field)
    scores = reader.mapping(reader.child(record, 'scores', field),
                            f'{field}.scores')
    bounds = dict(score_route=100.0, score_penalty=1.0, score_composed=100.0)
    values: Dict[str, Optional[float]] = {}
    for key in SCORE_KEYS:
        if key in scores:
            values[key] = reader.number(scores[key], f'{field}.scores.{key}',
                                        0.0, bounds[key])
        elif key == 'score_route' or require_scores:
            raise reader.fail(
                f'{field}.scores.{key}',
                'missing' + ('' if key == 'score_route' else
                             ' (recompute the scores from the infraction '
                             'lists instead)'))
        else:
            values[key] = None
    meta = reader.mapping(reader.child(record, 'meta', field),
                          f'{field}.meta')
    status = reader.string(record.get('status', 'Unknown'),
                           f'{field}.status')
    route_id = reader.string(
        record.get('route_id', f'RouteScenario_{position}'),
        f'{field}.route_id')
    if 'num_infractions' in record:
        reader.integer(record['num_infractions'], f'{field}.num_infractions')
    if require_scores:
        _check_composed(reader, values, f'{field}.scores')
    return RouteRecord(
        index=reader.integer(record.get('index', position), f'{field}.index'),
        route_id=route_id,
        status=status,
        infractions=_read_infractions(
            reader, reader.child(record, 'infractions', field),
            f'{field}.infractions'),
        route_length=reader.number(
            reader.child(meta, 'route_length', f'{field}.meta'),
            f'{field}.meta.route_length', 0.0),
        score_route=values['score_route'],
        score_penalty=values['score_penalty'],
        score_composed=values['score_composed'],
        field=field)


def _read_global(reader: _Reader, raw: Any) -> Optional[StoredGlobal]:
    """``_checkpoint.global_record``: ``None`` while it is still ``{}``."""
    field = '_checkpoint.global_record'
    record = reader.mapping(raw, field)
    if not record:
        return None
    key = 'scores_mean' if 'scores_mean' in record else 'scores'
    scores = reader.mapping(reader.child(record, key, field), f'{field}.{key}')
    stored = {
        name: reader.number(reader.child(scores, name, f'{field}.{key}'),
                            f'{field}.{key}.{name}')
        for name in SCORE_KEYS
    }
    infractions = reader.mapping(record.get('infractions', {}),
                                 f'{field}.infractions')
    return StoredGlobal(
        driving_score=stored['score_composed'],
        route_completion=stored['score_route'],
        infraction_penalty=stored['score_penalty'],
        infractions={
            name: reader.number(value, f'{field}.infractions.{name}')
            for name, value in infractions.items()
        })


def _detect_layout(checkpoint: Mapping, records: Tuple[RouteRecord, ...],
                   raw_records: list) -> str:
    """2.x when the global record has ``scores_mean`` or a record carries a
    2.x-only field (``num_infractions`` or a 2.x infraction key)."""
    if 'scores_mean' in (checkpoint.get('global_record') or {}):
        return LAYOUT_2_X
    only_2_x = [i.key for i in infractions() if i.layout == LAYOUT_2_X]
    for record, raw in zip(records, raw_records):
        if 'num_infractions' in raw or any(
                key in record.infractions for key in only_2_x):
            return LAYOUT_2_X
    return LAYOUT_1_0


def _read_num_routes(reader: _Reader, checkpoint: Mapping, num_records: int,
                     num_routes: Optional[int]) -> Tuple[int, str]:
    """(planned route count, the field it comes from): the override, else
    ``progress[1]``, else the number of records. ``progress`` is checked
    whenever it is there: ``[done, planned]``, integers, planned >= 1 and
    >= the records, 0 <= done <= planned."""
    planned, field, done = None, '_checkpoint.records (count)', None
    if 'progress' in checkpoint:
        progress = checkpoint['progress']
        if not (isinstance(progress, list) and len(progress) == 2):
            raise reader.fail('_checkpoint.progress',
                              f'expected [done, planned], got '
                              f'{_kind(progress)}')
        done = reader.integer(progress[0], '_checkpoint.progress[0]')
        planned = reader.integer(progress[1], '_checkpoint.progress[1]', 1)
        field = '_checkpoint.progress[1]'
        if planned < num_records:
            raise reader.fail(field, f'{planned} planned routes but '
                              f'{num_records} records')
        if done > planned:
            raise reader.fail('_checkpoint.progress[0]',
                              f'{done} routes done of {planned} planned '
                              '(expected [done, planned], done <= planned)')
    if num_routes is not None:
        planned = reader.integer(num_routes, 'num_routes (argument)', 1)
        field = 'num_routes (argument)'
    if planned is None:
        if num_records == 0:
            raise reader.fail('_checkpoint.records',
                              'no records and no planned route count')
        return num_records, field
    if planned < num_records:
        raise reader.fail(field, f'{planned} planned routes but '
                          f'{num_records} records')
    return planned, field


def check_indexes(source: str, records: Tuple['RouteRecord', ...],
                  planned: int, source_field: str) -> None:
    """Every record's ``index`` inside the run: 0 <= index < planned.

    Raises:
        LeaderboardFormatError: the first record beyond ``planned``.
    """
    for record in records:
        if record.index >= planned:
            raise LeaderboardFormatError(
                source, f'{record.field}.index',
                f'{record.index} is beyond the run: {source_field} plans '
                f'{planned} routes (indexes 0 to {planned - 1})')


def _check_unique_routes(reader: _Reader,
                         records: Tuple[RouteRecord, ...]) -> None:
    """Each route (``index`` = route × repetitions + repetition) once."""
    first: Dict[int, RouteRecord] = {}
    for record in records:
        if record.index in first:
            other = first[record.index]
            raise reader.fail(
                f'{record.field}.index',
                f'route {record.route_id} (index {record.index}) is '
                f'recorded twice, also in {other.field}; a duplicated '
                'record would count it twice: keep one')
        first[record.index] = record


def parse_results(data: Any, source: str = '<dict>',
                  num_routes: Optional[int] = None,
                  require_scores: bool = True) -> LeaderboardResults:
    """Validate an already-loaded result file.

    Args:
        data (Mapping): the JSON object (``_checkpoint`` at its top level).
        source (str): name used in error messages. Defaults to ``'<dict>'``.
        num_routes (int, optional): planned route count N; overrides
            ``_checkpoint.progress[1]``. Needed when a file has no progress.
        require_scores (bool): if False, records may lack ``score_penalty``
            and ``score_composed`` (they are recomputed). Defaults to True.

    Returns:
        LeaderboardResults: the records and the stored global values.

    Raises:
        LeaderboardFormatError: names ``source`` and the offending field.
    """
    reader = _Reader(source)
    check_structure(data, source)
    top = reader.mapping(data, '<top level>')
    checkpoint = reader.mapping(reader.child(top, '_checkpoint', ''),
                                '_checkpoint')
    raw_records = reader.child(checkpoint, 'records', '_checkpoint')
    if not isinstance(raw_records, list):
        raise reader.fail('_checkpoint.records',
                          f'expected a list, got {_kind(raw_records)}')
    records = tuple(
        _read_record(reader, raw, i, require_scores)
        for i, raw in enumerate(raw_records))
    _check_unique_routes(reader, records)
    planned, planned_field = _read_num_routes(reader, checkpoint,
                                              len(records), num_routes)
    check_indexes(reader.source, records, planned, planned_field)
    entry_status = top.get('entry_status')
    if entry_status is not None:
        reader.string(entry_status, 'entry_status')
    eligible = top.get('eligible')
    if eligible is not None and not isinstance(eligible, bool):
        raise reader.fail('eligible', f'expected true or false, got '
                          f'{_kind(eligible)}')
    for key in ('sensors', 'labels', 'values'):
        if key in top and not isinstance(top[key], list):
            raise reader.fail(key, f'expected a list, got {_kind(top[key])}')
    return LeaderboardResults(
        source=source,
        layout=_detect_layout(checkpoint, records, raw_records),
        records=records,
        num_routes=planned,
        stored_global=_read_global(reader,
                                   checkpoint.get('global_record', {})),
        entry_status=entry_status, eligible=eligible)


def load_results(path: Union[str, Path], num_routes: Optional[int] = None,
                 require_scores: bool = True) -> LeaderboardResults:
    """Read and validate a result file (see :func:`parse_results`).

    Args:
        path (str | Path): the leaderboard's JSON result file.
        num_routes (int, optional): planned route count override.
        require_scores (bool): see :func:`parse_results`.

    Raises:
        LeaderboardFormatError: unreadable, not JSON, or malformed.
    """
    return parse_results(read_results_json(path), str(path), num_routes,
                         require_scores)
