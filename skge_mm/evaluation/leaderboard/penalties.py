"""Per-route infraction penalty (IP) recomputed from the infraction lists.

IP is a product with one factor per occurrence
(docs/evaluation.md#leaderboard-scoring), each infraction's as the
infraction table declares it (``skge_mm.structures.infractions``): fixed
factors (collisions, red lights, stop signs and, in 2.x, scenario timeouts
and failures to yield), ``1 - p/100`` for the route's off-lane share p
(percent of the completed route, parsed from the message) and, in 2.x,
``1 - (1 - base)·(1 - q/100)`` per minimum-speed event, q being the ego's
speed in percent of the surrounding traffic's. Route deviations, timeouts
and blocks end a route and carry no factor.

The off-lane message rounds p to 2 decimals, so a recomputed IP can differ
from the stored one by a few 1e-5 (route 42 of the TransFuser sample).

Every parsed number must be finite; the off-lane share and the minimum-speed
percentage must lie in 0..100 and the off-lane distance be >= 0, else a
:class:`LeaderboardFormatError` names the message (an off-lane share of
-500 % would otherwise give IP 6).
"""
import math
import re
from typing import Dict, Mapping, Optional

from ...structures.infractions import FIXED, SHARE, SPEED, infractions
from .results_file import LeaderboardFormatError, RouteRecord

_NUMBER = r'[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?'
#: "... for about 38.0 meters (9.97% of the completed route)"
_PERCENT = re.compile(rf'({_NUMBER})\s*%')
_FIRST_NUMBER = re.compile(_NUMBER)
#: the stop-sign key: its factor has an option of its own (--stop-penalty)
STOP_KEY = 'stop_infraction'


class InfractionPenalties:
    """Penalty factor (or ``SPEED`` base) per infraction key.

    Defaults: each infraction's ``penalty`` in the infraction table
    (leaderboard 1.0 and 2.x); keys without one carry no factor.

    Args:
        factors (Mapping[str, float], optional): overrides, infraction key
            → factor in [0, 1].

    Raises:
        ValueError: an unknown key, a key without a factor, or a factor
            outside [0, 1].
    """

    def __init__(self, factors: Optional[Mapping[str, float]] = None
                 ) -> None:
        defaults = self.defaults()
        factors = dict(factors or {})
        unknown = sorted(set(factors) - set(defaults))
        if unknown:
            raise ValueError(f'unknown penalty names {unknown}; known: '
                             f'{sorted(defaults)}')
        for key, value in factors.items():
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'penalty {key} must be in [0, 1], got '
                                 f'{value!r}')
        self.factors: Dict[str, float] = {**defaults, **factors}

    @staticmethod
    def defaults() -> Dict[str, float]:
        """Infraction key → the table's factor (keys that have one)."""
        return {i.key: i.penalty for i in infractions()
                if i.penalty is not None}

    @classmethod
    def build(cls, stop_penalty: Optional[float] = None,
              overrides: Optional[Mapping[str, float]] = None
              ) -> 'InfractionPenalties':
        """Default factors with the stop penalty and any other overrides.

        Args:
            stop_penalty (float, optional): factor per stop infraction;
                None: the table's.
            overrides (Mapping[str, float], optional): other factors by
                infraction key; the stop factor must come through
                ``stop_penalty``.
        """
        overrides = dict(overrides or {})
        if STOP_KEY in overrides:
            raise ValueError('give the stop-sign factor as stop_penalty, '
                             'not in the penalty overrides')
        if stop_penalty is not None:
            overrides[STOP_KEY] = stop_penalty
        return cls(overrides)

    def __getitem__(self, key: str) -> float:
        return self.factors[key]

    def __eq__(self, other) -> bool:
        return isinstance(other, InfractionPenalties) and \
            self.factors == other.factors

    def __repr__(self) -> str:
        return f'InfractionPenalties({self.factors!r})'


def _parse(pattern: re.Pattern, message: str, source: str, field: str,
           what: str, low: float = -math.inf,
           high: float = math.inf) -> float:
    match = pattern.search(message)
    if match is None:
        raise LeaderboardFormatError(source, field,
                                     f'no {what} in message {message!r}')
    value = float(match.group(1) if match.groups() else match.group(0))
    if not math.isfinite(value):
        raise LeaderboardFormatError(
            source, field, f'the {what} in message {message[:80]!r} does '
            'not fit a float')
    if not low <= value <= high:
        raise LeaderboardFormatError(
            source, field, f'{what} {value:g} is outside [{low:g}, '
            f'{high:g}] in message {message[:80]!r}')
    return value


def off_lane_percent(message: str, source: str = '<dict>',
                     field: str = 'outside_route_lanes') -> float:
    """Off-lane share p in percent of the completed route, from the message.

    Raises:
        LeaderboardFormatError: the message holds no ``<number>%``.
    """
    return _parse(_PERCENT, message, source, field, 'percentage', 0.0, 100.0)


def off_lane_metres(message: str, source: str = '<dict>',
                    field: str = 'outside_route_lanes') -> float:
    """Off-lane distance in metres: the message's first number (as TF-2022)."""
    return _parse(_FIRST_NUMBER, message, source, field, 'distance', 0.0)


def min_speed_percent(message: str, source: str = '<dict>',
                      field: str = 'min_speed_infractions') -> float:
    """Ego speed in percent of the surrounding traffic's (first number)."""
    return _parse(_FIRST_NUMBER, message, source, field, 'percentage', 0.0,
                  100.0)


def route_penalty(record: RouteRecord, penalties: InfractionPenalties,
                  source: str = '<dict>') -> float:
    """Recompute one route's IP (0..1) from its infraction lists.

    Fixed factors multiply first (table order), then the off-lane and
    minimum-speed factors, one per message.

    Args:
        record (RouteRecord): the route.
        penalties (InfractionPenalties): the factors.
        source (str): file name for error messages.

    Raises:
        LeaderboardFormatError: an off-lane or min-speed message without
            its number.
    """
    penalty = 1.0
    declared = infractions()
    for infraction in declared:
        if infraction.scaling == FIXED and infraction.key in penalties.factors:
            penalty *= penalties[infraction.key]**len(
                record.infractions.get(infraction.key, ()))
    field = f'{record.field}.infractions'
    for infraction in declared:
        key = infraction.key
        if infraction.scaling == SHARE:
            parse = off_lane_percent
        elif infraction.scaling == SPEED:
            parse = min_speed_percent
        else:
            continue
        for i, message in enumerate(record.infractions.get(key, ())):
            percent = parse(message, source, f'{field}.{key}[{i}]')
            penalty *= infraction.factor(percent,
                                         penalties.factors.get(key))
    return max(penalty, 0.0)
