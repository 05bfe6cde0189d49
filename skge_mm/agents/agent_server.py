"""Model server: an SKGEAgent answering the thin CARLA agent's requests.

See docs/carla.md#model-server. ``tools/serve_agent.py`` runs it under
Python 3.11 next to the model; the leaderboard-1.0 side runs
``skge_mm/agents/remote/remote_agent.py`` under CARLA's Python 3.7. Both
use the one framing implementation, ``skge_mm.agents.remote.remote_protocol``.

One connection is served at a time (the leaderboard drives one agent).
Per request:

- ``hello``: protocol version and the thin agent's sensor rig, which must
  equal the served agent's ``sensors()``; a new ``session`` id starts a
  fresh agent (a new route), a known one (a reconnection) continues it.
- ``set_global_plan``: the GPS and world plans.
- ``run_step``: timestamp and every sensor's ``(frame, data)``, arrays
  raw; answered with the controls, ``control_metadata`` and the agent's
  emergency flag.
- ``destroy``: the route is over; the agent is dropped, the model kept.

What it serves is a factory of agents (:mod:`skge_mm.agents.served_agents`:
the SKGEAgent on a model built once, or the model-free ``NullAgent``).

Nothing a client sends stops the server: a malformed frame is answered
with an ``error`` (and the connection closed when the stream is out of
step), an exception of the agent is answered with an ``error`` and
logged with its traceback.
"""
import math
import platform
import socket
import threading
import time
import traceback
from types import SimpleNamespace
from typing import Any, Callable, Dict, List, Optional, Tuple

from mmengine.logging import print_log

from skge_mm.agents.remote import remote_protocol as wire
from skge_mm.datasets.route_planner import RoadOption

WARNING, ERROR = 30, 40
#: longest time a started frame may take to arrive, s
FRAME_TIMEOUT_S = 10.0
#: how often the serving loop looks at its stop flag, s
POLL_S = 0.1


class HandshakeRefused(ValueError):
    """The thin agent's protocol version or sensor rig does not fit."""


class RequestError(ValueError):
    """A well-framed request with a missing or malformed field."""


# --------------------------------------------------------------------------
# request decoding
# --------------------------------------------------------------------------


def _road_option(value: Any, where: str) -> Any:
    """A RoadOption int → ``RoadOption`` (unknown values kept as ints)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise RequestError(f'{where}: road option {value!r} is not an int')
    try:
        return RoadOption(value)
    except ValueError:
        return value  # an option this side does not name: kept as an int


def _number(fields: Dict, key: str, where: str) -> float:
    """``fields[key]`` (default 0) as a float, or a RequestError."""
    value = fields.get(key, 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RequestError(f'{where}: field {key}: expected a number, got '
                           f'{value!r}')
    return float(value)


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
    """``run_step`` data → (``input_data``, timestamp).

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
    if isinstance(timestamp, bool) or not isinstance(
            timestamp, (int, float)) or not math.isfinite(timestamp):
        raise RequestError(f'run_step: field timestamp: expected a finite '
                           f'number, got {timestamp!r}')
    return ({key: tuple(value) if isinstance(value, list) and
             len(value) == 2 else value for key, value in sensors.items()},
            float(timestamp))


def control_reply(control: Any, metadata: Dict) -> Dict:
    """A vehicle control + metadata → the ``control`` reply data."""
    return dict(
        steer=float(control.steer), throttle=float(control.throttle),
        brake=float(control.brake),
        hand_brake=bool(getattr(control, 'hand_brake', False)),
        reverse=bool(getattr(control, 'reverse', False)),
        emergency_stop=bool(metadata.get('emergency_stop', False)),
        reason=metadata.get('reason'), metadata=metadata)


# --------------------------------------------------------------------------
# the server
# --------------------------------------------------------------------------


class AgentServer:
    """Serves one agent (a fresh one per session) over TCP.

    Args:
        factory: callable giving a fresh agent (``sensors``,
            ``set_global_plan``, ``run_step``, ``control_metadata``,
            ``destroy``); its optional ``info`` dict goes into the hello
            reply. E.g. :class:`~skge_mm.agents.served_agents.
            SKGEAgentFactory`.
        host: address to listen on (loopback by default: the protocol has
            no authentication).
        port: TCP port, 0 for a free one (see :attr:`port`).
        frame_timeout_s: longest time a started frame may take, s.
        quiet: log only warnings and errors (no connection / session
            lines).
        max_sessions: stop once this many sessions ended with
            ``destroy`` (None: serve until :meth:`stop`).

    Attributes:
        ticks: ``run_step`` requests answered with controls.
        sessions: sessions started.
        finished: sessions ended with ``destroy``.
        errors: error replies sent.
    """

    def __init__(self, factory: Callable[[], Any], host: str = '127.0.0.1',
                 port: int = 0,
                 frame_timeout_s: float = FRAME_TIMEOUT_S,
                 quiet: bool = False,
                 max_sessions: Optional[int] = None) -> None:
        self.factory = factory
        self.quiet = quiet
        self.max_sessions = max_sessions
        self.frame_timeout_s = frame_timeout_s
        self.listener = socket.create_server((host, port))
        self.host, self.port = self.listener.getsockname()[:2]
        self.agent: Optional[Any] = None
        self.session: Optional[str] = None
        self.ticks = self.sessions = self.finished = self.errors = 0
        self._stop = threading.Event()
        self._conn: Optional[socket.socket] = None
        self._thread: Optional[threading.Thread] = None

    def _info(self, message: str) -> None:
        """Log an info line unless :attr:`quiet`."""
        if not self.quiet:
            print_log(f'agent server: {message}', 'current')

    @property
    def address(self) -> str:
        """``host:port`` the server listens on."""
        return f'{self.host}:{self.port}'

    # -- life cycle ---------------------------------------------------------

    def serve_forever(self) -> None:
        """Accept and serve connections one at a time until :meth:`stop`."""
        try:
            while not self._stop.is_set():
                try:
                    if not wire.wait_readable(self.listener, POLL_S):
                        continue
                    conn, peer = self.listener.accept()
                except (OSError, ValueError):  # closed by kill()
                    if self._stop.is_set():
                        break
                    raise
                self._serve_connection(conn, peer)
        finally:
            self._drop_agent()
            self.listener.close()

    def start(self) -> 'AgentServer':
        """Serve in a daemon thread (tests, the benchmark); returns self."""
        self._thread = threading.Thread(target=self.serve_forever,
                                        name='agent-server', daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving (after the request in progress) and close."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def kill(self) -> None:
        """Close the listener and the open connection now (a dead server,
        for tests); the serving thread then ends."""
        self._stop.set()
        for sock in (self._conn, self.listener):
            if sock is None:
                continue
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            sock.close()
        if self._thread is not None:
            self._thread.join(5.0)

    def __enter__(self) -> 'AgentServer':
        """Start serving in a thread."""
        return self.start()

    def __exit__(self, *exc) -> None:
        """Stop serving."""
        self.stop()

    # -- one connection -----------------------------------------------------

    def _serve_connection(self, conn: socket.socket, peer: Any) -> None:
        """Answer the requests of one connection until it closes."""
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._conn = conn
        state = dict(hello=False, peer=f'{peer[0]}:{peer[1]}')
        self._info(f'connection from {state["peer"]}')
        try:
            while not self._stop.is_set():
                try:
                    if not wire.wait_readable(conn, POLL_S):
                        continue
                    request = wire.recv_message(
                        conn, time.monotonic() + self.frame_timeout_s)
                except wire.ConnectionClosed:
                    break
                except (wire.ProtocolError, socket.timeout) as err:
                    recoverable = getattr(err, 'recoverable', False)
                    message = str(err) if isinstance(
                        err, wire.ProtocolError) else (
                        f'frame not complete within {self.frame_timeout_s:g}'
                        ' s')
                    self._reply_error(conn, f'malformed request: {message}',
                                      closing=not recoverable)
                    if not recoverable:
                        break
                    continue
                except (OSError, ValueError):  # reset, or closed by kill()
                    break
                if not self._answer(conn, request, state):
                    break
        finally:
            self._conn = None
            try:
                conn.close()
            except OSError:
                pass
            self._info(f'{state["peer"]} disconnected')

    def _send(self, conn: socket.socket, kind: str, data: Dict) -> bool:
        """Send a reply; False when the connection failed."""
        try:
            wire.send_message(conn, kind, data,
                              time.monotonic() + self.frame_timeout_s)
            return True
        except (OSError, ValueError) as err:
            print_log(f'agent server: cannot reply {kind!r} ({err}); '
                      'closing the connection', 'current', level=WARNING)
            return False

    def _reply_error(self, conn: socket.socket, message: str,
                     seq: Any = None, closing: bool = False,
                     handshake: bool = False) -> bool:
        """Send an ``error``; False when the connection is to close."""
        self.errors += 1
        print_log(f'agent server: error reply: {message}', 'current',
                  level=WARNING)
        return self._send(conn, wire.ERROR, dict(
            message=message, seq=seq, closing=closing,
            handshake=handshake)) and not closing

    def _answer(self, conn: socket.socket, request: wire.Message,
                state: Dict) -> bool:
        """Handle one request; False when the connection is to close."""
        kind, data = request.kind, request.data
        seq = data.get('seq')
        try:
            if kind == wire.HELLO:
                reply_kind, reply = wire.HELLO, self._hello(data)
                state['hello'] = True
            elif kind not in wire.REQUEST_KINDS:
                raise RequestError(f'unknown request kind {kind!r}; known: '
                                   f'{list(wire.REQUEST_KINDS)}')
            elif not state['hello'] or self.agent is None:
                raise HandshakeRefused(f'{kind} before the hello handshake')
            elif kind == wire.SET_GLOBAL_PLAN:
                self._set_plan(data)
                reply_kind, reply = wire.OK, {}
            elif kind == wire.RUN_STEP:
                reply_kind, reply = wire.CONTROL, self._run_step(data)
            else:  # destroy
                self._drop_agent()
                self.finished += 1
                if self.max_sessions and self.finished >= self.max_sessions:
                    self._stop.set()  # after this reply
                reply_kind, reply = wire.OK, {}
        except HandshakeRefused as err:
            return self._reply_error(conn, str(err), seq, handshake=True)
        except RequestError as err:
            return self._reply_error(conn, str(err), seq)
        except Exception as err:  # the agent's fault: answer, keep serving
            print_log(f'agent server: {kind} failed:\n'
                      f'{traceback.format_exc()}', 'current', level=ERROR)
            return self._reply_error(
                conn, f'{kind} failed on the server: {type(err).__name__}: '
                f'{err}', seq)
        reply['seq'] = seq
        return self._send(conn, reply_kind, reply)

    # -- requests -----------------------------------------------------------

    def _hello(self, data: Dict) -> Dict:
        """Check version and rig; start or resume the session."""
        version = data.get('protocol')
        if version != wire.PROTOCOL_VERSION:
            raise HandshakeRefused(
                f'protocol version {version!r} from the agent, this server '
                f'speaks {wire.PROTOCOL_VERSION}: use the remote_agent.py of '
                'the same skge_mm version as the server')
        session = data.get('session')
        if not isinstance(session, str) or not session:
            raise HandshakeRefused('hello: field session: expected a '
                                   'non-empty string')
        resumed = session == self.session and self.agent is not None
        agent = self.agent if resumed else self.factory()
        problems = wire.rig_differences(data.get('sensors'), agent.sensors())
        if problems:
            if not resumed:
                agent.destroy()
            raise HandshakeRefused('sensor rig mismatch: ' +
                                   '; '.join(problems))
        if not resumed:
            self._drop_agent()
            self.agent, self.session = agent, session
            self.sessions += 1
        client = data.get('client', {})
        self._info(f'session {session[:8]} '
                   f'{"resumed" if resumed else "started"} (client {client})')
        return dict(protocol=wire.PROTOCOL_VERSION, session=session,
                    resumed=resumed,
                    has_plan=getattr(agent, '_global_plan', None) is not None,
                    sensors=agent.sensors(),
                    server=dict(getattr(self.factory, 'info', {}),
                                python=platform.python_version()))

    def _set_plan(self, data: Dict) -> None:
        """Hand the route plan to the session's agent."""
        gps, world, downsampled = decode_plan(data)
        if downsampled:  # the leaderboard's base class already did it
            self.agent._global_plan = gps
            self.agent._global_plan_world_coord = world
        else:
            self.agent.set_global_plan(gps, world)

    def _run_step(self, data: Dict) -> Dict:
        """One tick of the session's agent → the ``control`` reply."""
        input_data, timestamp = decode_sensors(data)
        started = time.perf_counter()
        control = self.agent.run_step(input_data, timestamp)
        elapsed = time.perf_counter() - started
        metadata = getattr(self.agent, 'control_metadata', None) or {}
        self.ticks += 1
        return dict(control_reply(control, metadata), server_s=elapsed)

    def _drop_agent(self) -> None:
        """Destroy the session's agent (the model stays)."""
        if self.agent is not None:
            try:
                self.agent.destroy()
            except Exception as err:  # a broken destroy must not stop us
                print_log(f'agent server: destroy failed: {err}', 'current',
                          level=WARNING)
        self.agent, self.session = None, None
