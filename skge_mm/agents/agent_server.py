"""Model server: an SKGEAgent answering the thin CARLA agent's requests.

See docs/carla.md#model-server. ``tools/serve_agent.py`` runs it under
Python 3.11 next to the model; the leaderboard-1.0 side runs
``skge_mm/agents/remote/remote_agent.py`` under CARLA's Python 3.7. Both
use the one framing implementation, ``skge_mm.agents.remote.remote_protocol``.

Requests: ``hello`` (protocol version, the server's session ``token``, the
sensor rig, which must equal the served agent's ``sensors()``; a new
``session`` id starts a fresh agent, a known one continues it),
``set_global_plan``, ``run_step`` (answered with the controls and
``control_metadata``) and ``destroy`` (the agent is dropped, the model
kept). What it serves is a factory of agents
(:mod:`skge_mm.agents.served_agents`).

Connections: the accept loop hands each connection to its own thread, so
an idle or slow socket never holds another client. The one agent is
driven under a lock, by one session at a time: the connection that said
``hello`` for the current session (a reconnection of that session takes
it over); a hello for another session while that connection is open is
answered ``busy``. A connection must say hello within ``frame_timeout_s``
of connecting, and is closed after ``idle_timeout_s`` without a request.

Nothing a client sends stops the server: every decode, restore or handler
error is one ``error`` reply and one log line of bounded length (an
exception of the agent also logs its last frames), and the connection is
closed only when the stream is out of step.
"""
import contextlib
import platform
import socket
import threading
import time
import traceback
from typing import Any, Callable, Dict, Iterator, Optional, Tuple

from mmengine.logging import print_log

from skge_mm.agents.remote import remote_protocol as wire
from skge_mm.agents.remote import remote_session
from skge_mm.agents.server_requests import (HandshakeRefused, RequestError,
                                            ServerBusy, control_reply,
                                            decode_plan, decode_sensors)
from skge_mm.utils.errors import one_line

INFO, WARNING, ERROR = 20, 30, 40
#: longest time a started frame, or a hello after connecting, may take, s
FRAME_TIMEOUT_S = 10.0
#: a connection idle this long after its hello is closed, s (longer than a
#: leaderboard takes to load a town between hello and the route plan)
IDLE_TIMEOUT_S = 600.0
#: how often each connection looks at the stop flag and its idle time, s
POLL_S = 0.1
#: at close, bytes of an unread request still read (for at most LINGER_S)
#: so that the peer gets our last reply, not a reset (see _close)
LINGER_S, LINGER_BYTES = 1.0, 8 << 20
#: most connections open at once (then the oldest without a hello is
#: closed, or, when all have said hello, a new one is answered ``busy``)
MAX_CONNECTIONS = 16
#: largest frame before the hello handshake (any sensor rig fits), bytes
HELLO_HEADER_BYTES, HELLO_BODY_BYTES = 1024 * 1024, 64 * 1024
#: longest session id, characters
MAX_SESSION_CHARS = 128
#: stack frames logged with an exception of the agent
TRACEBACK_FRAMES = 8


class AgentServer:
    """Serves one agent (a fresh one per session) over TCP.

    Args:
        factory: callable giving a fresh agent (``sensors``,
            ``set_global_plan``, ``run_step``, ``control_metadata``,
            ``destroy``); its optional ``info`` dict goes into the hello
            reply. E.g. :class:`~skge_mm.agents.served_agents.
            SKGEAgentFactory`.
        host: address to listen on (loopback by default).
        port: TCP port, 0 for a free one (see :attr:`port`).
        frame_timeout_s: longest time a started frame, or the hello after
            connecting, may take, s.
        quiet: log only warnings and errors (no connection / session
            lines).
        max_sessions: stop once this many sessions ended with
            ``destroy`` (None: serve until :meth:`stop`).
        token: the session token every hello must carry
            (:func:`~skge_mm.agents.remote.remote_session.new_token`);
            None only on a loopback ``host`` (in-process tests and
            benchmarks; ``tools/serve_agent.py`` always sets one).
        idle_timeout_s: a connection without a request this long after its
            hello is closed, s.
        max_connections: most connections open at once.

    Raises:
        ValueError: a bad ``token``, or none for a non-loopback ``host``.
        OSError: the address cannot be listened on.

    Attributes:
        ticks: ``run_step`` requests answered with controls.
        sessions: sessions started.
        finished: sessions ended with ``destroy``.
        errors: error replies sent.
    """

    def __init__(self, factory: Callable[[], Any], host: str = '127.0.0.1',
                 port: int = 0, frame_timeout_s: float = FRAME_TIMEOUT_S,
                 quiet: bool = False, max_sessions: Optional[int] = None,
                 token: Optional[str] = None,
                 idle_timeout_s: float = IDLE_TIMEOUT_S,
                 max_connections: int = MAX_CONNECTIONS) -> None:
        if token is not None:
            remote_session.check_token(token)
        elif not remote_session.is_loopback(host):
            raise ValueError(f'host {host}: not a loopback address, so the '
                             'server needs a session token')
        self.factory, self.token = factory, token
        self.quiet, self.max_sessions = quiet, max_sessions
        self.frame_timeout_s, self.idle_timeout_s = frame_timeout_s, \
            idle_timeout_s
        self.max_connections = max_connections
        self.listener = socket.create_server((host, port))
        self.host, self.port = self.listener.getsockname()[:2]
        self.agent: Optional[Any] = None
        self.session: Optional[str] = None
        self.ticks = self.sessions = self.finished = self.errors = 0
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        #: held while the agent or the session changes or drives
        self._lock = threading.Lock()
        #: the state of the connection that drives :attr:`session`
        self._owner: Optional[Dict] = None
        #: open connections → (thread, state) (under ``_conns_lock``)
        self._conns: Dict[socket.socket, Tuple[threading.Thread, Dict]] = {}
        self._conns_lock = threading.Lock()

    def _log(self, message: str, level: int = INFO) -> None:
        """One log line of bounded length (info lines unless
        :attr:`quiet`)."""
        if level > INFO or not self.quiet:
            print_log(one_line(f'agent server: {message}',
                               wire.MAX_MESSAGE_CHARS), 'current',
                      level=level)

    @property
    def address(self) -> str:
        """``host:port`` the server listens on."""
        return f'{self.host}:{self.port}'

    # -- life cycle ---------------------------------------------------------

    def serve_forever(self) -> None:
        """Accept connections until :meth:`stop`, each served in its own
        thread; then close them and drop the agent."""
        try:
            while not self._stop.is_set():
                try:
                    if not wire.wait_readable(self.listener, POLL_S):
                        continue
                    conn, peer = self.listener.accept()
                except (OSError, ValueError) as err:  # closed by kill()?
                    if self._stop.is_set() or self.listener.fileno() < 0:
                        break
                    self._log(f'cannot accept a connection ({err})',
                              WARNING)
                    time.sleep(POLL_S)  # e.g. out of file descriptors
                    continue
                try:
                    self._hand_over(conn, peer)
                except Exception as err:  # e.g. MemoryError: drop it
                    self._log(f'cannot serve a connection: '
                              f'{type(err).__name__}: {err}', ERROR)
                    conn.close()
        finally:
            self._stop.set()
            self._finish()

    def _finish(self) -> None:
        """Wait for the connections' threads, drop the agent, close."""
        deadline = time.monotonic() + self.frame_timeout_s + 1.0
        with self._conns_lock:
            threads = [thread for thread, _ in self._conns.values()]
        for thread in threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        if self._lock.acquire(timeout=max(0.0, deadline - time.monotonic())):
            self._drop_agent()
            self._lock.release()
        else:
            self._log('the agent is still busy at stop; not destroyed',
                      WARNING)
        self.listener.close()

    def start(self) -> 'AgentServer':
        """Serve in a daemon thread (tests, the benchmark); returns self."""
        self._thread = threading.Thread(target=self.serve_forever,
                                        name='agent-server', daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop serving (after the requests in progress) and close."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def kill(self) -> None:
        """Close the listener and every open connection now (a dead server,
        for tests); the serving thread then ends."""
        self._stop.set()
        with self._conns_lock:
            socks = list(self._conns)
        for sock in socks + [self.listener]:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            sock.close()
        if self._thread is not None:
            self._thread.join(5.0)

    def __enter__(self) -> 'AgentServer':
        """Start serving in a thread."""
        return self.start()

    def __exit__(self, *exc) -> None:
        """Stop serving."""
        self.stop()

    # -- connections --------------------------------------------------------

    def _hand_over(self, conn: socket.socket, peer: Any) -> None:
        """Serve ``conn`` in a thread of its own. When
        ``max_connections`` are open, the oldest one without a hello makes
        room (it is shut down); when every one has said hello, ``busy``."""
        state = dict(hello=False, session=None, open=True,
                     peer=f'{peer[0]}:{peer[1]}', since=time.monotonic())
        thread = threading.Thread(target=self._serve_connection,
                                  args=(conn, state), daemon=True,
                                  name=f'agent-server {state["peer"]}')
        with self._conns_lock:
            waiting = sorted((s['since'], id(c), c) for c, (_, s) in
                             self._conns.items() if not s['hello'])
            full = len(self._conns) >= self.max_connections
            if not full or waiting:
                self._conns[conn] = (thread, state)
        if full and waiting:
            self._log(f'{self.max_connections} connections open: closing '
                      'the oldest one without a hello', WARNING)
            with contextlib.suppress(OSError):
                waiting[0][2].shutdown(socket.SHUT_RDWR)
        if not full or waiting:
            try:
                thread.start()
                return
            except RuntimeError as err:  # no thread to be had
                with self._conns_lock:
                    self._conns.pop(conn, None)
                self._log(f'cannot serve {state["peer"]}: {err}', WARNING)
        self._reply_error(conn, f'busy: {self.max_connections} connections '
                          'are open; try again later', closing=True,
                          timeout=1.0)
        conn.close()

    def _serve_connection(self, conn: socket.socket, state: Dict) -> None:
        """Answer the requests of one connection until it closes."""
        peer = state['peer']
        self._log(f'connection from {peer}')
        try:
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._requests(conn, state)
        except Exception as err:  # a bug of ours must not end the server
            self._log(f'{peer}: {type(err).__name__}: {err}', ERROR)
        finally:
            state['open'] = False
            with self._conns_lock:
                self._conns.pop(conn, None)
            _close(conn)
            self._log(f'{peer} disconnected')

    def _requests(self, conn: socket.socket, state: Dict) -> None:
        """Read and answer requests; returns when the connection is to
        close (by the peer, a broken stream, an idle timeout, a stop)."""
        last = time.monotonic()
        while not self._stop.is_set():
            if state['hello']:  # idle since the last request
                limit, waited = self.idle_timeout_s, time.monotonic() - last
            else:  # the hello is due soon after connecting
                limit = self.frame_timeout_s
                waited = time.monotonic() - state['since']
            if waited > limit:
                self._reply_error(conn, (
                    f'no request for {limit:g} s' if state['hello'] else
                    f'no hello within {limit:g} s of connecting') +
                    '; closing the connection', closing=True)
                return
            try:
                if not wire.wait_readable(conn, POLL_S):
                    continue
            except (OSError, ValueError):  # closed by kill()
                return
            if state['hello']:
                sizes = wire.MAX_HEADER_BYTES, wire.MAX_BODY_BYTES
            else:  # no large frame before the token was checked
                sizes = HELLO_HEADER_BYTES, HELLO_BODY_BYTES
            try:
                request = wire.recv_message(
                    conn, time.monotonic() + self.frame_timeout_s, *sizes)
            except wire.ConnectionClosed:
                return
            except (wire.ProtocolError, socket.timeout) as err:
                recoverable = getattr(err, 'recoverable', False)
                message = str(err) if isinstance(
                    err, wire.ProtocolError) else (
                    f'frame not complete within {self.frame_timeout_s:g} s')
                self._reply_error(conn, f'malformed request: {message}',
                                  closing=not recoverable)
                if not recoverable:
                    return
                last = time.monotonic()
                continue
            except OSError:  # reset, or closed by kill()
                return
            except Exception as err:  # e.g. MemoryError: out of step
                self._reply_error(conn, 'malformed request: cannot decode it '
                                  f'({type(err).__name__}: {err})',
                                  closing=True)
                return
            last = time.monotonic()
            if not self._answer(conn, request, state):
                return

    def _send(self, conn: socket.socket, kind: str, data: Dict,
              timeout: Optional[float] = None) -> bool:
        """Send a reply; False when the connection failed."""
        try:
            wire.send_message(conn, kind, data, time.monotonic() + (
                timeout or self.frame_timeout_s))
            return True
        except wire.UnsendableError as err:  # nothing was sent
            if kind != wire.ERROR:
                return self._reply_error(conn, f'the {kind} reply cannot be '
                                         f'sent: {err}', data.get('seq'))
            self._log(f'cannot reply {kind!r} ({err})', ERROR)
            return False
        except (OSError, ValueError) as err:
            self._log(f'cannot reply {kind!r} ({err}); closing the '
                      'connection', WARNING)
            return False

    def _reply_error(self, conn: socket.socket, message: str,
                     seq: Any = None, closing: bool = False,
                     handshake: bool = False,
                     timeout: Optional[float] = None) -> bool:
        """Send an ``error`` (one bounded line, also logged); False when
        the connection is to close."""
        with self._conns_lock:
            self.errors += 1
        message = one_line(message, wire.MAX_MESSAGE_CHARS)
        self._log(f'error reply: {message}', WARNING)
        return self._send(conn, wire.ERROR, dict(
            message=message, seq=seq, closing=closing,
            handshake=handshake), timeout) and not closing

    def _log_failure(self, kind: str, err: Exception) -> None:
        """An exception of the agent: its last frames, bounded."""
        lines = traceback.format_exception(type(err), err, err.__traceback__,
                                           limit=-TRACEBACK_FRAMES,
                                           chain=False)
        last = one_line(lines.pop(), wire.MAX_MESSAGE_CHARS) if lines else ''
        print_log(f'agent server: {kind} failed:\n'
                  f'{"".join(lines)[-20 * wire.MAX_MESSAGE_CHARS:]}{last}',
                  'current', level=ERROR)

    # -- requests -----------------------------------------------------------

    def _answer(self, conn: socket.socket, request: wire.Message,
                state: Dict) -> bool:
        """Handle one request; False when the connection is to close."""
        kind, data = request.kind, request.data
        seq = data.get('seq')
        if isinstance(seq, bool) or not isinstance(seq, int):
            seq = None  # only a number is echoed
        try:
            if kind == wire.HELLO:
                reply_kind, reply = wire.HELLO, self._hello(data, state)
            elif kind not in wire.REQUEST_KINDS:
                raise RequestError(f'unknown request kind {kind!r}; known: '
                                   f'{list(wire.REQUEST_KINDS)}')
            elif not state['hello']:
                raise HandshakeRefused(f'{kind} before the hello handshake')
            else:
                with self._driving(state, kind):
                    reply_kind, reply = self._drive(kind, data)
        except RequestError as err:
            return self._reply_error(conn, str(err), seq, err.closing,
                                     err.handshake)
        except Exception as err:  # the agent's fault: answer, keep serving
            self._log_failure(kind, err)
            return self._reply_error(
                conn, f'{kind} failed on the server: {type(err).__name__}: '
                f'{err}', seq)
        reply['seq'] = seq
        return self._send(conn, reply_kind, reply)

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """The agent lock, or :class:`ServerBusy` after ``frame_timeout_s``."""
        if not self._lock.acquire(timeout=self.frame_timeout_s):
            raise ServerBusy(f'busy: the agent is still answering another '
                             f'request after {self.frame_timeout_s:g} s')
        try:
            yield
        finally:
            self._lock.release()

    @contextlib.contextmanager
    def _driving(self, state: Dict, kind: str) -> Iterator[None]:
        """The agent lock, if this connection drives the session."""
        with self._locked():
            if self.agent is None or state['session'] != self.session:
                raise HandshakeRefused(f'{kind} before the hello handshake')
            if self._owner is not state:
                raise HandshakeRefused(
                    f'{kind}: session {self.session[:8]} goes on on another '
                    'connection; closing this one', closing=True)
            yield

    def _drive(self, kind: str, data: Dict) -> Tuple[str, Dict]:
        """A request of the session's connection → (reply kind, data)."""
        if kind == wire.SET_GLOBAL_PLAN:
            self._set_plan(data)
        elif kind == wire.RUN_STEP:
            return wire.CONTROL, self._run_step(data)
        else:  # destroy
            self._drop_agent()
            self.finished += 1
            if self.max_sessions and self.finished >= self.max_sessions:
                self._stop.set()  # after this reply
        return wire.OK, {}

    def _hello(self, data: Dict, state: Dict) -> Dict:
        """Check version, token and rig; start or resume the session."""
        version = data.get('protocol')
        if version != wire.PROTOCOL_VERSION:
            raise HandshakeRefused(
                f'protocol version {wire.shown(version)} from the agent, '
                f'this server speaks {wire.PROTOCOL_VERSION}: use the '
                'remote_agent.py of the same skge_mm version as the server')
        sent = data.get('token')
        if self.token is not None and not remote_session.tokens_match(
                sent, self.token):
            raise HandshakeRefused(
                f'hello: {"no" if sent is None else "wrong"} session token: '
                "the thin agent's config needs the server's (field token or "
                'token_file; docs/carla.md#model-server)', closing=True)
        session = data.get('session')
        if not isinstance(session, str) or not session or \
                len(session) > MAX_SESSION_CHARS:
            raise HandshakeRefused('hello: field session: expected a '
                                   f'non-empty string of at most '
                                   f'{MAX_SESSION_CHARS} characters')
        with self._locked():
            resumed = session == self.session and self.agent is not None
            owner = self._owner
            if not resumed and self.agent is not None and owner is not None \
                    and owner['open'] and owner is not state:
                raise ServerBusy(
                    f'busy: another connection drives session '
                    f'{self.session[:8]} (one leaderboard per server); try '
                    'again once it has ended', closing=True)
            agent = self.agent if resumed else self.factory()
            problems = remote_session.rig_differences(data.get('sensors'),
                                                      agent.sensors())
            if problems:
                if not resumed:
                    agent.destroy()
                raise HandshakeRefused('sensor rig mismatch: ' +
                                       '; '.join(problems))
            if not resumed:
                self._drop_agent()
                self.agent, self.session = agent, session
                self.sessions += 1
            self._owner = state
            state.update(hello=True, session=session)
            reply = dict(
                protocol=wire.PROTOCOL_VERSION, session=session,
                resumed=resumed,
                has_plan=getattr(agent, '_global_plan', None) is not None,
                sensors=agent.sensors(),
                server=dict(getattr(self.factory, 'info', {}),
                            python=platform.python_version()))
        self._log(f'session {session[:8]} '
                  f'{"resumed" if resumed else "started"} (client '
                  f'{wire.shown(data.get("client", {}))})')
        return reply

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
        """Destroy the session's agent (the model stays); under the lock."""
        if self.agent is not None:
            try:
                self.agent.destroy()
            except Exception as err:  # a broken destroy must not stop us
                self._log(f'destroy failed: {type(err).__name__}: {err}',
                          WARNING)
        self.agent, self.session, self._owner = None, None, None


def _close(conn: socket.socket) -> None:
    """Close a connection so that the peer reads our last reply.

    Closing a socket with unread bytes (the rest of a refused 2 MiB frame)
    makes the kernel send a reset, which drops the error reply from the
    peer's receive buffer; so the write side is shut first and what the
    peer still sends is read and discarded, for at most ``LINGER_S`` and
    ``LINGER_BYTES``. A peer that has closed costs nothing.
    """
    with contextlib.suppress(OSError, ValueError):  # reset, or kill()ed
        conn.shutdown(socket.SHUT_WR)
        deadline, left = time.monotonic() + LINGER_S, LINGER_BYTES
        while left > 0 and wire.wait_readable(
                conn, max(0.0, deadline - time.monotonic())):
            chunk = conn.recv(min(left, 1 << 16))
            if not chunk:
                break
            left -= len(chunk)
    with contextlib.suppress(OSError):
        conn.close()
