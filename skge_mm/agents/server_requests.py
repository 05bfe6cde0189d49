"""The model server's requests: errors, and what their data becomes.

:mod:`skge_mm.agents.agent_server` answers each request of the thin agent
(docs/carla.md#model-server); the data of ``set_global_plan`` and
``run_step`` becomes the agent's plan and ``input_data`` here, and the
agent's control the ``control`` reply. Every error a client can cause is
a :class:`RequestError` of one line, with peer values shown bounded.
"""
import math
from types import SimpleNamespace
from typing import Any, Dict, List, Optional, Tuple

from skge_mm.agents.remote import remote_protocol as wire
from skge_mm.datasets.route_planner import RoadOption


class RequestError(ValueError):
    """A request the server does not carry out, answered with an ``error``.

    Args:
        message: one line naming the field.
        closing: the connection is closed after the reply.
    """

    #: the ``error`` reply's ``handshake`` flag
    handshake = False

    def __init__(self, message: str, closing: bool = False) -> None:
        super().__init__(message)
        self.closing = closing


class HandshakeRefused(RequestError):
    """The hello's protocol version, token, session or sensor rig does not
    fit, or a request came before the hello."""

    handshake = True


class ServerBusy(RequestError):
    """Another connection drives the agent (the thin agent brakes and
    tries again; not a handshake refusal)."""


def _road_option(value: Any, where: str) -> Any:
    """A RoadOption int → ``RoadOption`` (unknown values kept as ints)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise RequestError(f'{where}: road option {wire.shown(value)} is '
                           'not an int')
    try:
        return RoadOption(value)
    except ValueError:
        return value  # an option this side does not name: kept as an int


def _float(value: Any) -> Optional[float]:
    """``value`` (an int or float, not a bool) as a float, else None (an
    int beyond float range too)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def _number(fields: Dict, key: str, where: str) -> float:
    """``fields[key]`` (default 0) as a float, or a RequestError."""
    value = _float(fields.get(key, 0.0))
    if value is None:
        raise RequestError(f'{where}: field {wire.shown(key)}: expected a '
                           f'number, got {wire.shown(fields[key])}')
    return value


def decode_plan(data: Dict) -> Tuple[List, List, bool]:
    """``set_global_plan`` data → (GPS plan, world plan, downsampled).

    GPS nodes become ``({'lat', 'lon', 'z'}, RoadOption)``; world nodes
    objects with ``location.x/y/z`` and ``rotation.pitch/yaw/roll``
    (what the route planner reads of a ``carla.Transform``).

    Raises:
        RequestError: naming the node and field.
    """
    gps, world = data.get('gps'), data.get('world')
    if not isinstance(gps, list) or not isinstance(world, list):
        raise RequestError('set_global_plan: fields gps and world must be '
                           'lists of [node, road option]')
    if len(gps) != len(world):
        raise RequestError(f'set_global_plan: {len(gps)} GPS nodes but '
                           f'{len(world)} world nodes')
    plan_gps, plan_world = [], []
    for i, (g, w) in enumerate(zip(gps, world)):
        for name, node in (('gps', g), ('world', w)):
            if not (isinstance(node, list) and len(node) == 2
                    and isinstance(node[0], dict)):
                raise RequestError(f'set_global_plan: {name}[{i}]: expected '
                                   '[{fields}, road option]')
        where = f'set_global_plan: gps[{i}]'
        point = {k: _number(g[0], k, where) for k in g[0]}
        for key in ('lat', 'lon'):
            if key not in point:
                raise RequestError(f'{where}: field {key} is missing')
        plan_gps.append((point, _road_option(g[1], where)))
        where = f'set_global_plan: world[{i}]'
        loc = SimpleNamespace(**{k: _number(w[0], k, where)
                                 for k in ('x', 'y', 'z')})
        rot = SimpleNamespace(**{k: _number(w[0], k, where)
                                 for k in ('pitch', 'yaw', 'roll')})
        plan_world.append((SimpleNamespace(location=loc, rotation=rot),
                           _road_option(w[1], where)))
    return plan_gps, plan_world, bool(data.get('downsampled', False))


def decode_sensors(data: Dict) -> Tuple[Dict[str, Any], float]:
    """``run_step`` data → (``input_data``, timestamp in s).

    ``input_data[id] = (frame, data)`` as the leaderboard hands it to an
    agent; what the readings hold is the served agent's to check (its
    fail-safe brakes on bad ones).

    Raises:
        RequestError: no sensors dict or no finite timestamp.
    """
    sensors, timestamp = data.get('sensors'), data.get('timestamp')
    if not isinstance(sensors, dict):
        raise RequestError('run_step: field sensors: expected an object '
                           'of sensor id → [frame, data]')
    stamp = _float(timestamp)
    if stamp is None or not math.isfinite(stamp):
        raise RequestError(f'run_step: field timestamp: expected a finite '
                           f'number, got {wire.shown(timestamp)}')
    return ({key: tuple(value) if isinstance(value, list) and
             len(value) == 2 else value for key, value in sensors.items()},
            stamp)


def control_reply(control: Any, metadata: Dict) -> Dict:
    """A vehicle control + metadata → the ``control`` reply data."""
    return dict(
        steer=float(control.steer), throttle=float(control.throttle),
        brake=float(control.brake),
        hand_brake=bool(getattr(control, 'hand_brake', False)),
        reverse=bool(getattr(control, 'reverse', False)),
        emergency_stop=bool(metadata.get('emergency_stop', False)),
        reason=metadata.get('reason'), metadata=metadata)


__all__ = ['RequestError', 'HandshakeRefused', 'ServerBusy', 'decode_plan',
           'decode_sensors', 'control_reply']
