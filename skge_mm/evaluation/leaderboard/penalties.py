"""Per-route infraction penalty (IP) recomputed from the infraction lists.

IP is a product with one factor per occurrence
(docs/evaluation.md#leaderboard-scoring): fixed factors for collisions, red
lights, stop signs (and, in 2.x, scenario timeouts and failures to yield),
``1 - p/100`` for the route's off-lane share p (percent of the completed
route, parsed from the message) and, in 2.x, ``1 - (1 - base)·(1 - q/100)``
per minimum-speed event, q being the ego's speed in percent of the
surrounding traffic's. Route deviations, timeouts and blocks end a route and
carry no factor.

The off-lane message rounds p to 2 decimals, so a recomputed IP can differ
from the stored one by a few 1e-5 (route 42 of the TransFuser sample).

Every parsed number must be finite; the off-lane share and the minimum-speed
percentage must lie in 0..100 and the off-lane distance be >= 0, else a
:class:`LeaderboardFormatError` names the message (an off-lane share of
-500 % would otherwise give IP 6).
"""
import math
import re
from dataclasses import dataclass, fields
from typing import Dict, Mapping, Optional

from .results_file import LeaderboardFormatError, RouteRecord

_NUMBER = r'[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?'
#: "... for about 38.0 meters (9.97% of the completed route)"
_PERCENT = re.compile(rf'({_NUMBER})\s*%')
_FIRST_NUMBER = re.compile(_NUMBER)


@dataclass(frozen=True)
class InfractionPenalties:
    """Penalty factors of the leaderboard (defaults: LB 1.0 and 2.x).

    Args:
        collisions_pedestrian (float): per pedestrian collision. 0.5.
        collisions_vehicle (float): per vehicle collision. 0.6.
        collisions_layout (float): per static-object collision. 0.65.
        red_light (float): per red light run. 0.7.
        stop_infraction (float): per stop sign run. 0.8 (TF-2022's local
            evaluator uses 1.0).
        scenario_timeouts (float): per scenario timeout (2.x). 0.7.
        yield_emergency_vehicle_infractions (float): per failure to yield to
            an emergency vehicle (2.x). 0.7.
        min_speed_base (float): base of the minimum-speed factor (2.x); 1.0
            disables it. 0.7.
    """

    collisions_pedestrian: float = 0.5
    collisions_vehicle: float = 0.6
    collisions_layout: float = 0.65
    red_light: float = 0.7
    stop_infraction: float = 0.8
    scenario_timeouts: float = 0.7
    yield_emergency_vehicle_infractions: float = 0.7
    min_speed_base: float = 0.7

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f'InfractionPenalties.{item.name} must be '
                                 f'in [0, 1], got {value!r}')

    @classmethod
    def build(cls, stop_penalty: float = 0.8,
              overrides: Optional[Mapping[str, float]] = None
              ) -> 'InfractionPenalties':
        """Default factors with the stop penalty and any other overrides.

        Args:
            stop_penalty (float): factor per stop infraction.
            overrides (Mapping[str, float], optional): other field values;
                the stop factor must come through ``stop_penalty``.
        """
        overrides = dict(overrides or {})
        if 'stop_infraction' in overrides:
            raise ValueError('give the stop-sign factor as stop_penalty, '
                             'not in the penalty overrides')
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f'unknown penalty names {unknown}; known: '
                             f'{sorted(known)}')
        return cls(stop_infraction=stop_penalty, **overrides)

    def fixed_factors(self) -> Dict[str, float]:
        """Infraction key → factor per occurrence (the constant ones)."""
        return {item.name: getattr(self, item.name) for item in fields(self)
                if item.name != 'min_speed_base'}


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

    Args:
        record (RouteRecord): the route.
        penalties (InfractionPenalties): the factors.
        source (str): file name for error messages.

    Raises:
        LeaderboardFormatError: an off-lane or min-speed message without
            its number.
    """
    penalty = 1.0
    for key, factor in penalties.fixed_factors().items():
        penalty *= factor**len(record.infractions.get(key, ()))
    field = f'{record.field}.infractions'
    for i, message in enumerate(record.infractions.get('outside_route_lanes',
                                                       ())):
        share = off_lane_percent(message, source,
                                 f'{field}.outside_route_lanes[{i}]')
        penalty *= 1.0 - share / 100.0
    for i, message in enumerate(record.infractions.get('min_speed_infractions',
                                                       ())):
        speed = min_speed_percent(message, source,
                                  f'{field}.min_speed_infractions[{i}]')
        factor = (1.0 - penalties.min_speed_base) * (1.0 - speed / 100.0)
        penalty *= 1.0 - factor
    return max(penalty, 0.0)
