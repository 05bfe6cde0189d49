"""Leaderboard Driving Score from a result file: the plain function API.

:func:`compute_driving_score` is what ``tools/eval_leaderboard.py`` and the
``DrivingScore`` metric call. By default each route's stored scores are the
truth (they carry the leaderboard's own rounding); with ``recompute=True``
each route's IP is recomputed from its infraction lists and DS = RC·IP.
"""
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

from ...structures import infractions as table
from .aggregate import (PER_KM_MODES, global_means, infraction_keys,
                        infractions_per_km, km_driven, off_lane_km)
from .penalties import STOP_KEY, InfractionPenalties, route_penalty
from .results_file import (LeaderboardFormatError, LeaderboardResults,
                           StoredGlobal, check_indexes, load_results,
                           parse_results)

ResultsLike = Union[str, Path, Mapping[str, Any], LeaderboardResults]


@dataclass(frozen=True)
class RouteScore:
    """Scores of one route.

    Attributes:
        index (int), route_id (str), status (str): from the record.
        route_completion (float): RC in percent, 0..100.
        infraction_penalty (float): IP, 0..1 (stored or recomputed).
        driving_score (float): DS = RC·IP, 0..100.
        route_length (float): metres (``meta.route_length``).
        counts (dict[str, int]): occurrences per infraction key.
        stored_penalty (float | None): the record's own IP, if any.
    """

    index: int
    route_id: str
    status: str
    route_completion: float
    infraction_penalty: float
    driving_score: float
    route_length: float
    counts: Dict[str, int]
    stored_penalty: Optional[float]


@dataclass(frozen=True)
class DrivingScoreResult:
    """Global leaderboard scores of one run.

    Attributes:
        driving_score (float): Σ DS_i / N, 0..100.
        route_completion (float): Σ RC_i / N, 0..100.
        infraction_penalty (float): Σ IP_i / N, 0..1.
        num_routes (int): planned route count N.
        infractions_per_km (dict[str, float]): per infraction key, in
            ``per_km`` mode (see :mod:`.aggregate`).
        per_km (str): ``lb2020``, ``lb1_final`` or ``pooled``.
        km_driven (float): Σ RC_i/100 · L_i/1000 over the records, km.
        off_lane_km (float | None): off-lane distance parsed from the
            messages' metres, km (``pooled`` mode only, as TF-2022 reports
            it; ``None`` otherwise).
        recomputed (bool): whether IP/DS were recomputed.
        routes (tuple[RouteScore, ...]): per route, file order.
        layout (str): ``'1.0'`` or ``'2.x'``.
        source (str): file path or label.
        stored_global (StoredGlobal | None): the file's own global values.
        entry_status (str | None), eligible (bool | None): from the file.
        notes (list[str]): remarks for the reader (e.g. missing routes).
    """

    driving_score: float
    route_completion: float
    infraction_penalty: float
    num_routes: int
    infractions_per_km: Dict[str, float]
    per_km: str
    km_driven: float
    off_lane_km: Optional[float]
    recomputed: bool
    routes: Tuple[RouteScore, ...]
    layout: str
    source: str
    stored_global: Optional[StoredGlobal]
    entry_status: Optional[str]
    eligible: Optional[bool]
    notes: List[str] = field(default_factory=list)

    @property
    def off_lane_percent(self) -> Optional[float]:
        """Off-lane distance in percent of the distance driven."""
        if self.off_lane_km is None:
            return None
        return 100.0 * self.off_lane_km / max(self.km_driven, 0.001)

    def summary(self) -> Dict[str, Any]:
        """The CLI's ``--json`` object (exactly these five keys)."""
        return dict(driving_score=self.driving_score,
                    route_completion=self.route_completion,
                    infraction_penalty=self.infraction_penalty,
                    num_routes=self.num_routes,
                    infractions_per_km=dict(self.infractions_per_km))


def _as_results(results: ResultsLike, num_routes: Optional[int],
                recompute: bool) -> LeaderboardResults:
    if isinstance(results, LeaderboardResults):
        if num_routes is None:
            return results
        if num_routes < len(results.records):
            raise LeaderboardFormatError(
                results.source, 'num_routes (argument)',
                f'{num_routes} planned routes but {len(results.records)} '
                'records')
        check_indexes(results.source, results.records, num_routes,
                      'num_routes (argument)')
        return replace(results, num_routes=num_routes)
    if isinstance(results, (str, Path)):
        return load_results(results, num_routes, require_scores=not recompute)
    return parse_results(results, '<dict>', num_routes,
                         require_scores=not recompute)


def _notes(parsed: LeaderboardResults, recompute: bool,
           stop_penalty: Optional[float]) -> List[str]:
    notes = []
    missing = parsed.num_routes - len(parsed.records)
    if missing:
        notes.append(f'{missing} of {parsed.num_routes} planned routes have '
                     'no record and count as 0')
    default = table.INFRACTIONS[STOP_KEY].penalty
    if not recompute and stop_penalty not in (None, default):
        notes.append(f'stop penalty {stop_penalty} has no effect: stored '
                     'per-route scores are used (pass recompute)')
    return notes


def compute_driving_score(results: ResultsLike, recompute: bool = False,
                          stop_penalty: Optional[float] = None,
                          per_km: str = 'lb2020',
                          num_routes: Optional[int] = None,
                          penalties: Optional[Mapping[str, float]] = None
                          ) -> DrivingScoreResult:
    """Leaderboard DS / RC / IP and infractions per km of a run.

    Args:
        results (str | Path | Mapping | LeaderboardResults): a result file,
            its loaded JSON, or an already parsed file.
        recompute (bool): recompute each route's IP from its infraction
            lists (DS = RC·IP) instead of using the stored scores. Needed
            for records without scores. Defaults to False.
        stop_penalty (float, optional): factor per stop infraction when
            recomputing. Defaults to the infraction table's (the
            leaderboard's 0.8); TF-2022 local runs used 1.0.
        per_km (str): ``'lb2020'`` (default, reproduces the files of the
            2020 leaderboard), ``'lb1_final'`` or ``'pooled'``.
        num_routes (int, optional): planned route count N; overrides the
            file's ``progress[1]``.
        penalties (Mapping[str, float], optional): other factor overrides
            by infraction key (see :class:`InfractionPenalties`).

    Returns:
        DrivingScoreResult: global and per-route values.

    Raises:
        LeaderboardFormatError: malformed input (names file and field).
        ValueError: unknown ``per_km`` mode or invalid penalties.
    """
    if per_km not in PER_KM_MODES:
        raise ValueError(f'per_km must be one of {PER_KM_MODES}, '
                         f'got {per_km!r}')
    factors = InfractionPenalties.build(stop_penalty, penalties)
    parsed = _as_results(results, num_routes, recompute)
    routes = []
    for record in parsed.records:
        if recompute:
            penalty = route_penalty(record, factors, parsed.source)
            composed = max(record.score_route * penalty, 0.0)
        elif record.score_penalty is None or record.score_composed is None:
            raise LeaderboardFormatError(
                parsed.source, f'{record.field}.scores',
                'no stored score_penalty / score_composed (recompute them)')
        else:
            penalty, composed = record.score_penalty, record.score_composed
        routes.append(
            RouteScore(index=record.index, route_id=record.route_id,
                       status=record.status,
                       route_completion=record.score_route,
                       infraction_penalty=penalty, driving_score=composed,
                       route_length=record.route_length,
                       counts={key: len(messages) for key, messages in
                               record.infractions.items()},
                       stored_penalty=record.score_penalty))
    rc, ip, ds = global_means(((r.route_completion, r.infraction_penalty,
                                r.driving_score) for r in routes),
                              parsed.num_routes)
    keys = infraction_keys(parsed.records,
                           table.infraction_keys(parsed.layout))
    return DrivingScoreResult(
        driving_score=ds, route_completion=rc, infraction_penalty=ip,
        num_routes=parsed.num_routes,
        infractions_per_km=infractions_per_km(parsed.records, keys, per_km),
        per_km=per_km,
        km_driven=sum(km_driven(record) for record in parsed.records),
        off_lane_km=(off_lane_km(parsed.records, parsed.source)
                     if per_km == 'pooled' else None),
        recomputed=recompute, routes=tuple(routes), layout=parsed.layout,
        source=parsed.source, stored_global=parsed.stored_global,
        entry_status=parsed.entry_status, eligible=parsed.eligible,
        notes=_notes(parsed, recompute, stop_penalty))
