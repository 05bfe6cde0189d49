"""The infraction table: every fact of every leaderboard infraction, once.

One :class:`Infraction` per results-file infraction key, in the
leaderboard's order (docs/evaluation.md#adding-an-infraction-criterion):
the closed-loop criteria take their event type and message from it, the
closed-loop statistics its key, penalty, route failure and label, the
recordings its note, the runner's and the scorer's tables its short name,
and the scorer its penalty and layout. Only a criterion's detector (the
class that watches the world, ``evaluation/closed_loop/criteria.py``)
lives elsewhere.

Penalties are the leaderboard's (1.0, and 2.x for its extra keys): a
factor per occurrence (``FIXED``), ``1 - p/100`` with p the off-lane share
in percent (``SHARE``), or ``1 - (1 - penalty)·(1 - q/100)`` with q the
ego's speed in percent of the surrounding traffic's (``SPEED``).

Pure Python: importing it loads neither numpy nor torch.
"""
import contextlib
from dataclasses import dataclass
from typing import Dict, Iterator, Optional, Tuple

#: record layouts: leaderboard 1.0 and 2.x (2.x adds keys)
LAYOUT_1_0 = '1.0'
LAYOUT_2_X = '2.x'
#: how a penalty applies (see the module notes)
FIXED, SHARE, SPEED = 'fixed', 'share', 'speed'


@dataclass(frozen=True)
class Infraction:
    """One infraction criterion's facts (all but its detector).

    Attributes:
        key (str): results-file infraction key, e.g. ``collisions_vehicle``.
        event (str): type of its criterion events (CARLA's
            ``TrafficEventType`` name, e.g. ``COLLISION_VEHICLE``); ``''``
            when no event carries it (the route timeout, 2.x-only keys).
        penalty (float | None): factor per occurrence (``FIXED``), base of
            the ``SPEED`` factor, or None: no factor.
        message (str): the record's message, a ``str.format`` template
            whose fields the detector fills; ``''`` when no criterion here
            writes it.
        label (str): its entry in a results file's ``labels``.
        short (str): its column in the runner's and the scorer's tables.
        note (str): what a recording writes where it happened.
        scaling (str): ``FIXED``, ``SHARE`` (factor from the event's
            ``data['percentage']`` / the message's ``<p>%``) or ``SPEED``.
        failure (str): route status ``Failed - <failure>`` when it ends the
            route; ``''`` when it does not.
        layout (str): the first record layout carrying the key.
    """

    key: str
    event: str
    penalty: Optional[float]
    message: str
    label: str
    short: str
    note: str
    scaling: str = FIXED
    failure: str = ''
    layout: str = LAYOUT_1_0

    def __post_init__(self) -> None:
        if self.scaling not in (FIXED, SHARE, SPEED):
            raise ValueError(f'infraction {self.key}: scaling must be '
                             f'{FIXED}, {SHARE} or {SPEED}, got '
                             f'{self.scaling!r}')
        if self.penalty is not None and not 0.0 <= self.penalty <= 1.0:
            raise ValueError(f'infraction {self.key}: penalty must be in '
                             f'[0, 1], got {self.penalty!r}')
        if self.layout not in (LAYOUT_1_0, LAYOUT_2_X):
            raise ValueError(f'infraction {self.key}: layout must be '
                             f'{LAYOUT_1_0} or {LAYOUT_2_X}, got '
                             f'{self.layout!r}')

    def factor(self, percent: Optional[float] = None,
               penalty: Optional[float] = None) -> float:
        """The IP factor of one occurrence (1.0 when it has none).

        Args:
            percent (float, optional): p (``SHARE``) or q (``SPEED``).
            penalty (float, optional): a factor in place of ``penalty``.
        """
        base = self.penalty if penalty is None else penalty
        if self.scaling == SHARE:
            return 1 - percent / 100
        if base is None:
            return 1.0
        if self.scaling == SPEED:
            return 1.0 - (1.0 - base) * (1.0 - percent / 100.0)
        return base


_COLLISION = ('Agent collided against object with type={type} and id={id} '
              'at {at}')

#: key → declaration, in the leaderboard's order (records, labels, values)
INFRACTIONS: Dict[str, Infraction] = {i.key: i for i in (
    Infraction('collisions_pedestrian', 'COLLISION_PEDESTRIAN', 0.5,
               _COLLISION, 'Collisions with pedestrians', 'ped',
               'pedestrian collision'),
    Infraction('collisions_vehicle', 'COLLISION_VEHICLE', 0.6, _COLLISION,
               'Collisions with vehicles', 'veh', 'vehicle collision'),
    Infraction('collisions_layout', 'COLLISION_STATIC', 0.65, _COLLISION,
               'Collisions with layout', 'layout', 'layout collision'),
    Infraction('red_light', 'TRAFFIC_LIGHT_INFRACTION', 0.7,
               'Agent ran a red light {id} at {at}',
               'Red lights infractions', 'red', 'red light'),
    Infraction('stop_infraction', 'STOP_INFRACTION', 0.8,
               'Agent ran a stop with id={id} at {at}',
               'Stop sign infractions', 'stop', 'stop sign'),
    Infraction('outside_route_lanes', 'OUTSIDE_ROUTE_LANES_INFRACTION', None,
               'Agent went outside its route lanes for about {distance} '
               'meters ({percentage}% of the completed route)',
               'Off-road infractions', 'off-lane', 'off lane',
               scaling=SHARE),
    Infraction('route_dev', 'ROUTE_DEVIATION', None,
               'Agent deviated from the route at {at}', 'Route deviations',
               'dev', 'route deviation',
               failure='Agent deviated from the route'),
    Infraction('route_timeout', '', None, 'Route timeout.',
               'Route timeouts', 'timeout', 'route timeout',
               failure='Agent timed out'),
    Infraction('vehicle_blocked', 'VEHICLE_BLOCKED', None,
               'Agent got blocked at {at}', 'Agent blocked', 'blocked',
               'blocked', failure='Agent got blocked'),
    Infraction('min_speed_infractions', 'MIN_SPEED_INFRACTION', 0.7, '',
               'Min speed infractions', 'min-speed', 'min speed',
               scaling=SPEED, layout=LAYOUT_2_X),
    Infraction('yield_emergency_vehicle_infractions',
               'YIELD_TO_EMERGENCY_VEHICLE', 0.7, '',
               'Yield emergency vehicles infractions', 'yield',
               'no yield', layout=LAYOUT_2_X),
    Infraction('scenario_timeouts', 'SCENARIO_TIMEOUT', 0.7, '',
               'Scenario timeouts', 'scen-timeout', 'scenario timeout',
               layout=LAYOUT_2_X),
)}


def infractions(layout: Optional[str] = None) -> Tuple[Infraction, ...]:
    """The declarations a record of ``layout`` carries (None: all), in
    table order. 1.0 records carry the 1.0 keys, 2.x records all."""
    return tuple(i for i in INFRACTIONS.values()
                 if layout in (None, LAYOUT_2_X) or i.layout == layout)


def infraction_keys(layout: Optional[str] = None) -> Tuple[str, ...]:
    """The keys of :func:`infractions`."""
    return tuple(i.key for i in infractions(layout))


def by_event(event_type: str) -> Optional[Infraction]:
    """The declaration whose criterion events have ``event_type``."""
    for infraction in INFRACTIONS.values():
        if infraction.event and infraction.event == event_type:
            return infraction
    return None


def short_name(key: str) -> str:
    """The table column of ``key`` (the key itself when undeclared)."""
    infraction = INFRACTIONS.get(key)
    return infraction.short if infraction else key


def event_note(event_type: str) -> str:
    """A recording's note for an event (its type when undeclared)."""
    infraction = by_event(event_type)
    return infraction.note if infraction else event_type


@contextlib.contextmanager
def register_infraction(infraction: Infraction,
                        replace: bool = False) -> Iterator[Infraction]:
    """Declare ``infraction`` for the ``with`` block, then undo it.

    A new key goes after the others; with ``replace`` an existing key's
    declaration is swapped in place and restored afterwards.

    Raises:
        ValueError: the key (without ``replace``) or the event type is
            already declared.
    """
    old = INFRACTIONS.get(infraction.key)
    if old is not None and not replace:
        raise ValueError(f'infraction {infraction.key!r} is already '
                         'declared (pass replace=True)')
    other = by_event(infraction.event) if infraction.event else None
    if other is not None and other.key != infraction.key:
        raise ValueError(f'event {infraction.event!r} already belongs to '
                         f'infraction {other.key!r}')
    saved = dict(INFRACTIONS)
    INFRACTIONS[infraction.key] = infraction
    try:
        yield infraction
    finally:
        INFRACTIONS.clear()
        INFRACTIONS.update(saved)


__all__ = ['Infraction', 'INFRACTIONS', 'LAYOUT_1_0', 'LAYOUT_2_X', 'FIXED',
           'SHARE', 'SPEED', 'infractions', 'infraction_keys', 'by_event',
           'short_name', 'event_note', 'register_infraction']
