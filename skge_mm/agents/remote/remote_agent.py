"""Thin leaderboard-1.0 agent that drives through a model server.

See docs/carla.md#model-server. CARLA 0.9.10.1 and leaderboard 1.0 ship a
Python 3.7 client; the driving model needs Python 3.11 and torch. This
file runs in the leaderboard's Python 3.7 with the standard library and
numpy only: each tick it sends the raw sensor arrays to
``tools/serve_agent.py`` over a local TCP socket (the framing of
``remote_protocol.py`` beside this file) and returns the server's
controls as a ``carla.VehicleControl``.

Run it with ``leaderboard_evaluator.py
--agent=skge_mm/agents/remote/remote_agent.py --agent-config=<json>``,
the JSON holding ``host``, ``port``, ``timeout_s`` and the server's
session ``token`` (or a ``token_file``; see :data:`DEFAULTS`). The
leaderboard imports this file by its path as a top-level module, so it
imports its siblings ``remote_protocol`` and ``remote_session`` either
way.

Fail-safe: no server, a refused or broken connection, no reply within
``timeout_s`` or a malformed reply make the tick an emergency brake
(steer 0, throttle 0, brake 1), logged with its reason; the agent
reconnects (and handshakes again) on later ticks, waiting
``backoff_s`` doubling up to ``max_backoff_s`` between tries.
"""
import json
import logging
import math
import os
import platform
import socket
import sys
import time
import uuid
from collections import Counter
from enum import Enum

try:  # imported as part of skge_mm
    from . import remote_protocol as wire
    from . import remote_session
except ImportError:  # the leaderboard imports this file as a top module
    _HERE = os.path.dirname(os.path.abspath(__file__))
    if _HERE not in sys.path:
        sys.path.insert(0, _HERE)
    import remote_protocol as wire
    import remote_session

try:
    import carla
except ImportError:  # no CARLA client: tests
    carla = None

try:
    from leaderboard.autoagents.autonomous_agent import AutonomousAgent, Track
    LEADERBOARD_AVAILABLE = True
except ImportError:  # no leaderboard: tests
    LEADERBOARD_AVAILABLE = False

    class Track(Enum):
        """Leaderboard tracks (sensor-only or with the map)."""

        SENSORS = 'SENSORS'
        MAP = 'MAP'

    class AutonomousAgent(object):
        """Minimal stand-in of the leaderboard-1.0 agent base.

        Its ``set_global_plan`` keeps the plan as given (the leaderboard's
        down-samples it); :class:`RemoteAgent` then lets the server's agent
        down-sample it the leaderboard's way.

        Args:
            path_to_conf_file: passed to :meth:`setup`.
        """

        def __init__(self, path_to_conf_file):
            self.track = Track.SENSORS
            self._global_plan = None
            self._global_plan_world_coord = None
            self.wallclock_t0 = None
            self.setup(path_to_conf_file)

        def setup(self, path_to_conf_file):
            """Read settings (subclasses override)."""

        def set_global_plan(self, global_plan_gps, global_plan_world_coord):
            """Keep the route plan (GPS and world), not down-sampled."""
            self._global_plan = list(global_plan_gps)
            self._global_plan_world_coord = list(global_plan_world_coord)

        def destroy(self):
            """Release resources at the end of a route."""

LOG = logging.getLogger('skge_mm.remote_agent')

#: settings of the agent-config JSON and their defaults
DEFAULTS = dict(
    host='127.0.0.1',  # the model server's address (a local socket)
    port=8765,  # its TCP port (tools/serve_agent.py --port)
    timeout_s=10.0,  # longest wait for one reply, s
    connect_timeout_s=2.0,  # longest wait to connect, s
    backoff_s=0.5,  # first wait before reconnecting after a failure, s
    max_backoff_s=5.0,  # the wait doubles per failure up to this, s
    sensors=None,  # the sensor list; None: x13's rig (x13_sensor_rig)
    token=None,  # the server's session token (tools/serve_agent.py)
    token_file=None,  # or a file holding it (relative to this config)
)
#: a reason repeated tick after tick is logged once per this many ticks
REPEAT_LOG_TICKS = 20


def get_entry_point():
    """Name of the agent class in this module (leaderboard convention)."""
    return 'RemoteAgent'


def x13_sensor_rig():
    """x13's sensors, the same list as skge_mm's ``x13_sensor_rig()``.

    Front RGB and depth at (1.3, 0, 2.3) m, 400x300, FOV 100; IMU (tick
    0.05 s), GNSS (tick 0.01 s), speedometer at 20 Hz.
    """
    camera = dict(x=1.3, y=0.0, z=2.3, roll=0.0, pitch=0.0, yaw=0.0,
                  width=400, height=300, fov=100.0)
    origin = dict(x=0.0, y=0.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.0)
    rig = [dict(type='sensor.camera.rgb', id='rgb'),
           dict(type='sensor.camera.depth', id='depth'),
           dict(type='sensor.other.imu', id='imu', sensor_tick=0.05),
           dict(type='sensor.other.gnss', id='gps', sensor_tick=0.01),
           dict(type='sensor.speedometer', id='speed',
                reading_frequency=20)]
    for sensor in rig[:2]:
        sensor.update(camera)
    for sensor in rig[2:4]:
        sensor.update(origin)
    return rig


class HandshakeError(RuntimeError):
    """The server refused the handshake (protocol version, sensor rig)."""


class ServerError(RuntimeError):
    """The server answered a request with an error message."""


class RemoteConfigError(ValueError):
    """The agent-config JSON is unreadable or has a bad field."""


def _number(value, low):
    """``value`` is a finite int / float (not a bool) >= ``low``."""
    return (not isinstance(value, bool) and isinstance(value, (int, float))
            and -1e300 < value < 1e300 and value >= low)


def load_remote_config(path):
    """The agent-config JSON → settings dict (missing keys: :data:`DEFAULTS`).

    An empty path gives the defaults.

    Raises:
        RemoteConfigError: one line naming the file and field.
    """
    settings = dict(DEFAULTS)
    if not path:
        return settings
    try:
        with open(path, 'r') as f:
            values = json.load(f)
    except (OSError, ValueError) as err:
        raise RemoteConfigError('remote agent config {}: cannot read it as '
                                'JSON ({})'.format(path, err))
    if not isinstance(values, dict):
        raise RemoteConfigError('remote agent config {}: expected a JSON '
                                'object'.format(path))
    unknown = sorted(set(values) - set(DEFAULTS))
    if unknown:
        raise RemoteConfigError('remote agent config {}: unknown field(s) {}; '
                                'known: {}'.format(path, unknown,
                                                   sorted(DEFAULTS)))
    settings.update(values)

    def bad(field, wanted):
        """The error of one field."""
        return RemoteConfigError('remote agent config {}: field {}: {}, got '
                                 '{!r}'.format(path, field, wanted,
                                               settings[field]))

    if not isinstance(settings['host'], str) or not settings['host']:
        raise bad('host', 'expected a host name or address')
    port = settings['port']
    if isinstance(port, bool) or not isinstance(port, int) or not (
            1 <= port <= 65535):
        raise bad('port', 'expected an integer 1..65535')
    for field in ('timeout_s', 'connect_timeout_s'):
        if not _number(settings[field], 0) or settings[field] == 0:
            raise bad(field, 'expected a number > 0 (seconds)')
    for field in ('backoff_s', 'max_backoff_s'):
        if not _number(settings[field], 0):
            raise bad(field, 'expected a number >= 0 (seconds)')
    sensors = settings['sensors']
    if sensors is not None and not (isinstance(sensors, list) and all(
            isinstance(s, dict) and 'id' in s and 'type' in s
            for s in sensors)):
        raise bad('sensors', 'expected a list of sensor objects with id and '
                             'type')
    token, token_file = settings['token'], settings['token_file']
    if token is not None and token_file is not None:
        raise RemoteConfigError('remote agent config {}: fields token and '
                                'token_file: give one of them'.format(path))
    if token is not None:
        try:
            remote_session.check_token(token)
        except ValueError as err:
            raise RemoteConfigError('remote agent config {}: field {}'
                                    .format(path, err))
    elif token_file is not None:
        if not isinstance(token_file, str) or not token_file:
            raise bad('token_file', 'expected a file name')
        where = os.path.join(os.path.dirname(os.path.abspath(path)),
                             os.path.expanduser(token_file))
        try:
            settings['token'] = remote_session.read_token_file(where)
        except (OSError, ValueError) as err:
            raise RemoteConfigError('remote agent config {}: field '
                                    'token_file: {}: {}'.format(
                                        path, where, wire.one_line(
                                            getattr(err, 'strerror', None)
                                            or err, 200)))
    return settings


class PlainVehicleControl(object):
    """``carla.VehicleControl``'s fields when CARLA is not importable."""

    def __init__(self, throttle=0.0, steer=0.0, brake=0.0, hand_brake=False,
                 reverse=False, manual_gear_shift=False, gear=0):
        self.throttle, self.steer, self.brake = throttle, steer, brake
        self.hand_brake, self.reverse = hand_brake, reverse
        self.manual_gear_shift, self.gear = manual_gear_shift, gear

    def __repr__(self):
        return ('PlainVehicleControl(throttle={}, steer={}, brake={}, '
                'hand_brake={}, reverse={})'.format(
                    self.throttle, self.steer, self.brake, self.hand_brake,
                    self.reverse))


def make_control(steer=0.0, throttle=0.0, brake=1.0, hand_brake=False,
                 reverse=False):
    """``carla.VehicleControl`` (or :class:`PlainVehicleControl`)."""
    fields = dict(steer=float(steer), throttle=float(throttle),
                  brake=float(brake), hand_brake=bool(hand_brake),
                  reverse=bool(reverse))
    if carla is not None:
        return carla.VehicleControl(**fields)
    return PlainVehicleControl(**fields)


def _clamped(reply, key, low):
    """``reply[key]`` as a finite float clamped to [``low``, 1]."""
    value = reply.get(key)
    try:
        number = float(value) if not isinstance(value, bool) and isinstance(
            value, (int, float)) else math.nan
    except OverflowError:  # an int beyond float range
        number = math.nan
    if not math.isfinite(number):
        raise wire.ProtocolError('reply: field {}: expected a finite '
                                 'number, got {}'.format(
                                     key, wire.shown(value)), True)
    return min(max(number, low), 1.0)


def control_of_reply(reply):
    """The server's ``control`` reply data → a vehicle control.

    steer is clamped to [-1, 1], throttle and brake to [0, 1] (as CARLA
    does); hand_brake and reverse must be booleans.

    Raises:
        ProtocolError: a missing, non-finite or mistyped field.
    """
    flags = {}
    for key in ('hand_brake', 'reverse'):
        value = reply.get(key, False)
        if not isinstance(value, bool):
            raise wire.ProtocolError('reply: field {}: expected true or '
                                     'false, got {}'.format(
                                         key, wire.shown(value)),
                                     True)
        flags[key] = value
    return make_control(_clamped(reply, 'steer', -1.0),
                        _clamped(reply, 'throttle', 0.0),
                        _clamped(reply, 'brake', 0.0), **flags)


def _transform_fields(transform):
    """``carla.Transform`` (or a location) → plain x/y/z/pitch/yaw/roll."""
    loc = getattr(transform, 'location', transform)
    rot = getattr(transform, 'rotation', None)
    out = dict(x=float(loc.x), y=float(loc.y), z=float(getattr(loc, 'z', 0)))
    for key in ('pitch', 'yaw', 'roll'):
        out[key] = float(getattr(rot, key, 0.0)) if rot is not None else 0.0
    return out


def _option(command):
    """RoadOption (CARLA's, skge_mm's) or int → its int value."""
    return int(getattr(command, 'value', command))


def encode_plan(global_plan_gps, global_plan_world_coord):
    """The leaderboard's route plans → JSON lists.

    GPS nodes ``[{lat, lon, z}, option]``, world nodes ``[{x, y, z, pitch,
    yaw, roll}, option]``, options as RoadOption ints.
    """
    gps = [[dict((k, float(v)) for k, v in node.items()), _option(cmd)]
           for node, cmd in global_plan_gps]
    world = [[_transform_fields(tf), _option(cmd)]
             for tf, cmd in global_plan_world_coord]
    return gps, world


class RemoteAgent(AutonomousAgent):
    """Forwards each tick to the model server; brakes when it cannot.

    Attributes:
        settings: the agent-config values (see :data:`DEFAULTS`).
        control_metadata: the last tick's details: the server agent's
            ``control_metadata`` or, on a local brake, ``emergency_stop``,
            ``remote_error`` True and ``reason``.
        emergency_stops: ticks braked here (server's own stops excluded).
        emergency_reasons: those per kind (``'connection'``, ``'timeout'``,
            ``'protocol'``, ``'server error'``, ``'handshake'``,
            ``'input'``).
        last_emergency_reason: the last local brake's reason.
        last_round_trip_s: the last tick's send → reply time, s.
        last_server_s: the server's time for that tick's ``run_step``, s.
    """

    def setup(self, path_to_conf_file):
        """Read the agent-config JSON and connect to the server.

        A server that is not up yet is not an error (the ticks brake until
        it is); a server that answers but refuses the handshake is.

        Raises:
            RemoteConfigError: bad agent-config file.
            HandshakeError: protocol version or sensor rig mismatch.
        """
        self.track = Track.SENSORS
        self.settings = load_remote_config(path_to_conf_file)
        self.session = uuid.uuid4().hex
        self.step = -1
        self.control_metadata = {}
        self.emergency_stops = 0
        self.emergency_reasons = Counter()
        self.last_emergency_reason = None
        self.last_round_trip_s = self.last_server_s = None
        self._sock = None
        self._seq = 0
        self._plan = None
        self._failures = 0
        self._next_try = 0.0
        self._last_error = 'not connected yet'
        #: (kind, reason) of the last failure; repeated while waiting
        self._last_fault = ('connection', 'not connected yet')
        self._repeats = 0
        self._previous_reason = None
        try:
            self._connect()
        except HandshakeError:
            raise
        except (OSError, wire.ProtocolError, ServerError) as err:
            self._failed(err)
            self._last_fault = ('connection', 'connect to model server {}: '
                                '{}'.format(self._address(),
                                            self._last_error))
            LOG.warning('RemoteAgent: model server %s not reachable at '
                        'setup (%s); braking until it is', self._address(),
                        self._last_error)

    def sensors(self):
        """The agent-config's ``sensors`` or x13's rig."""
        rig = self.settings.get('sensors') if hasattr(self, 'settings') \
            else None
        return [dict(s) for s in rig] if rig else x13_sensor_rig()

    # -- connection ---------------------------------------------------------

    def _address(self):
        """``host:port`` of the server."""
        return '{}:{}'.format(self.settings['host'], self.settings['port'])

    def _close(self):
        """Close the connection (if any), never raising."""
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
        self._sock = None

    def _failed(self, err):
        """Close, and wait before the next try (bounded doubling)."""
        self._close()
        self._last_error = self._describe(err)
        self._failures += 1
        delay = min(self.settings['max_backoff_s'],
                    self.settings['backoff_s'] * 2 ** (self._failures - 1))
        self._next_try = time.monotonic() + delay

    def _request(self, kind, data, timeout=None):
        """Send one request, return the reply's data; checks kind / seq.

        Raises:
            socket.timeout, OSError, ProtocolError, HandshakeError.
        """
        self._seq += 1
        data = dict(data, seq=self._seq)
        deadline = time.monotonic() + (timeout or self.settings['timeout_s'])
        wire.send_message(self._sock, kind, data, deadline)
        reply = wire.recv_message(self._sock, deadline)
        if reply.kind == wire.ERROR:
            message = wire.one_line(reply.data.get('message', '(no message)'))
            if reply.data.get('closing'):
                self._close()
            if reply.data.get('handshake'):
                raise HandshakeError('model server {}: {}'.format(
                    self._address(), message))
            raise ServerError(message)
        if reply.data.get('seq') != self._seq:
            raise wire.ProtocolError('reply: seq {}, expected {} (a late '
                                     'reply?)'.format(
                                         wire.shown(reply.data.get('seq')),
                                         self._seq))
        return reply

    def _connect(self):
        """Connect, handshake, and hand over the plan if the server has
        none (a restarted server)."""
        self._sock = wire.connect(self.settings['host'],
                                  self.settings['port'],
                                  self.settings['connect_timeout_s'])
        try:
            reply = self._request(wire.HELLO, dict(
                protocol=wire.PROTOCOL_VERSION, session=self.session,
                token=self.settings['token'], sensors=self.sensors(),
                client=dict(python=platform.python_version(),
                            leaderboard=LEADERBOARD_AVAILABLE,
                            carla=carla is not None)))
            if reply.kind != wire.HELLO:
                raise wire.ProtocolError('handshake: reply {!r}, expected '
                                         '{!r}'.format(reply.kind,
                                                       wire.HELLO))
            version = reply.data.get('protocol')
            if version != wire.PROTOCOL_VERSION:
                raise HandshakeError(
                    'model server {}: speaks protocol version {}, this '
                    'agent {}'.format(self._address(), wire.shown(version),
                                      wire.PROTOCOL_VERSION))
            problems = remote_session.rig_differences(
                self.sensors(), reply.data.get('sensors'))
            if problems:
                raise HandshakeError(wire.one_line(
                    'model server {}: sensor rig mismatch: {}'.format(
                        self._address(), '; '.join(problems))))
            if self._plan is not None and not reply.data.get('has_plan'):
                self._request(wire.SET_GLOBAL_PLAN, self._plan)
        except BaseException:
            self._close()
            raise
        self._failures = 0
        LOG.info('RemoteAgent: connected to model server %s (%s)',
                 self._address(), wire.shown(reply.data.get('server', {})))

    # -- leaderboard interface ---------------------------------------------

    def set_global_plan(self, global_plan_gps, global_plan_world_coord):
        """Keep the plan and hand it to the server.

        With the leaderboard installed the server gets the plan its base
        class down-sampled (``downsampled`` True); without it, the full
        plan, which the server's agent down-samples the same way. A send
        that fails is retried at the next (re)connection.
        """
        super(RemoteAgent, self).set_global_plan(global_plan_gps,
                                                 global_plan_world_coord)
        gps, world = encode_plan(self._global_plan,
                                 self._global_plan_world_coord)
        self._plan = dict(gps=gps, world=world,
                          downsampled=LEADERBOARD_AVAILABLE)
        if self._sock is None:
            return
        try:
            self._request(wire.SET_GLOBAL_PLAN, self._plan)
        except (OSError, wire.ProtocolError, ServerError,
                HandshakeError) as err:
            self._failed(err)
            LOG.warning('RemoteAgent: could not send the route plan to %s '
                        '(%s); retrying at the next connection',
                        self._address(), self._describe(err))

    def run_step(self, input_data, timestamp):
        """One tick: the sensors to the server, its controls back.

        Never raises for a server fault: see the module docstring.
        """
        self.step += 1
        if self._sock is None:
            if time.monotonic() < self._next_try:  # backing off
                kind, reason = self._last_fault
                return self.emergency_brake(kind, reason, timestamp)
            try:
                self._connect()
            except Exception as err:  # never crash: brake and say why
                return self._fault(err, timestamp, 'connect to')
        try:
            data = dict(timestamp=timestamp, sensors=input_data)
            started = time.monotonic()
            reply = self._request(wire.RUN_STEP, data)
            self.last_round_trip_s = time.monotonic() - started
            if reply.kind != wire.CONTROL:
                raise wire.ProtocolError('reply {!r} to run_step, expected '
                                         '{!r}'.format(reply.kind,
                                                       wire.CONTROL), True)
            control = control_of_reply(reply.data)
        except Exception as err:  # never crash: brake and say why
            return self._fault(err, timestamp, 'run_step on')
        metadata = reply.data.get('metadata')
        self.control_metadata = metadata if isinstance(metadata, dict) \
            else {}
        self.last_server_s = reply.data.get('server_s')
        self._repeats, self._previous_reason = 0, None
        return control

    def _describe(self, err):
        """One line saying what went wrong."""
        if isinstance(err, socket.timeout):
            return 'no reply within {:g} s'.format(self.settings['timeout_s'])
        if isinstance(err, ConnectionRefusedError):
            return 'connection refused (is tools/serve_agent.py running?)'
        if isinstance(err, wire.ConnectionClosed):
            return 'the server closed the connection'
        text = wire.one_line(err) or type(err).__name__
        if isinstance(err, (wire.ProtocolError, ServerError, HandshakeError)):
            return text
        return wire.one_line('{}: {}'.format(type(err).__name__, text))

    def _fault(self, err, timestamp, action):
        """Brake for a failed request; drop the connection unless the
        stream is still in step (a whole reply read, or nothing sent)."""
        if isinstance(err, ServerError):
            kind = 'server error'
        elif isinstance(err, HandshakeError):
            kind = 'handshake'
        elif isinstance(err, socket.timeout):
            kind = 'timeout'
        elif isinstance(err, wire.UnsendableError):
            kind = 'input'
        elif isinstance(err, wire.ProtocolError):
            kind = 'protocol'
        elif isinstance(err, OSError):
            kind = 'connection'
        else:
            kind = 'agent bug'
        keep = isinstance(err, ServerError) or (
            isinstance(err, wire.ProtocolError) and err.recoverable)
        reason = '{} model server {}: {}'.format(action, self._address(),
                                                 self._describe(err))
        if not keep or self._sock is None:
            self._failed(err)
            self._last_fault = (kind, reason)
        return self.emergency_brake(kind, reason, timestamp)

    def emergency_brake(self, kind, reason, timestamp):
        """This tick's fail-safe control: steer 0, throttle 0, brake 1.

        Logged (a repeated reason once per :data:`REPEAT_LOG_TICKS` ticks)
        and counted in :attr:`emergency_stops` / :attr:`emergency_reasons`.
        """
        self.emergency_stops += 1
        self.emergency_reasons[kind] += 1
        self._repeats = self._repeats + 1 \
            if reason == self._previous_reason else 1
        self.last_emergency_reason = self._previous_reason = reason
        if self._repeats % REPEAT_LOG_TICKS == 1 or REPEAT_LOG_TICKS == 1:
            again = ' ({} ticks in a row)'.format(self._repeats) \
                if self._repeats > 1 else ''
            LOG.warning('RemoteAgent: emergency brake at step %d (steer 0, '
                        'throttle 0, brake 1): %s%s', self.step, reason,
                        again)
        self.control_metadata = dict(
            step=self.step, timestamp=timestamp, emergency_stop=True,
            remote_error=True, kind=kind, reason=reason, steer=0.0,
            throttle=0.0, brake=1.0)
        return make_control(0.0, 0.0, 1.0)

    def destroy(self):
        """Tell the server the route is over and close the connection."""
        if self._sock is not None:
            try:
                self._request(wire.DESTROY, {},
                              timeout=min(self.settings['timeout_s'], 2.0))
            except Exception as err:  # never crash
                LOG.warning('RemoteAgent: destroy on %s: %s',
                            self._address(), self._describe(err))
        self._close()
        super(RemoteAgent, self).destroy()
