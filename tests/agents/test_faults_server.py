"""Hostile and careless input to the model server (issue 22, points 1-3, 12).

Every case names the issue's case in its id. The server must answer each
bad frame with one ``error`` reply and log lines of bounded length, and
keep serving: a good thin agent drives right after it. An idle or slow
socket never holds a real client; sessions need the server's token;
``tools/serve_agent.py`` refuses a bad port, host or token file in one
line before the model is built (docs/reliability.md#model-server).
"""
import json
import logging
import os
import socket
import threading
import time
from pathlib import Path
from typing import List, Optional

import numpy as np
import pytest

import skge_mm.agents.agent_server as agent_server
from skge_mm.agents import x13_sensor_rig
from skge_mm.agents.agent_server import AgentServer
from skge_mm.agents.remote import remote_protocol as wire
from skge_mm.agents.remote.remote_agent import HandshakeError, RemoteAgent
from skge_mm.agents.served_agents import null_agent_factory
from skge_mm.testing import load_tool

pytestmark = pytest.mark.fault

REPO = Path(__file__).resolve().parents[2]
TOKEN = 'a1b2c3d4' * 8
#: longest error message the server may send, characters
MESSAGE_CHARS = 1000
#: longest log line / error reply it may write, characters
BOUND = MESSAGE_CHARS + 100
VERSION = wire.PROTOCOL_VERSION


def raw(header: bytes, body: bytes = b'') -> bytes:
    """A frame of these header and body bytes (valid prefix)."""
    return wire.PREFIX.pack(wire.MAGIC, len(header), len(body)) + header + \
        body


def frame(kind: str, data: Optional[dict] = None) -> bytes:
    """One encoded message as bytes."""
    return b''.join(bytes(b) for b in wire.encode_message(kind, data))


def hello(**fields) -> bytes:
    """A good hello (no token unless given), fields replaced."""
    data = dict(protocol=VERSION, session='s-hostile', seq=1,
                sensors=x13_sensor_rig())
    data.update(fields)
    return frame('hello', data)


def ask(port: int, *payloads: bytes, timeout: float = 5.0
        ) -> List[wire.Message]:
    """Send payloads on one connection, one reply read after each."""
    replies = []
    with socket.create_connection(('127.0.0.1', port), 2) as sock:
        for payload in payloads:
            sock.sendall(payload)
            try:
                replies.append(wire.recv_message(
                    sock, time.monotonic() + timeout))
            except (wire.ConnectionClosed, ConnectionResetError):
                break
    return replies


def remote_config(tmp_path: Path, port: int, **values) -> str:
    """The thin agent's JSON (short timeouts, no back-off)."""
    values = dict(dict(port=port, timeout_s=3.0, connect_timeout_s=1.0,
                       backoff_s=0.0, max_backoff_s=0.0), **values)
    path = tmp_path / f'remote_{port}_{len(values)}.json'
    path.write_text(json.dumps(values))
    return str(path)


class Node:
    """A world-plan node (``location`` only)."""

    def __init__(self, x: float, y: float) -> None:
        self.location = type('Location', (), dict(x=x, y=y, z=0.0))()


PLAN = ([({'lat': 0.0, 'lon': 0.0, 'z': 0.0}, 4)], [(Node(0.0, 0.0), 4)])


def plain_input() -> dict:
    """x13's sensors with small random images (NullAgent server)."""
    rng = np.random.default_rng(0)
    return dict(rgb=(3, rng.integers(0, 256, (300, 400, 4), dtype=np.uint8)),
                depth=(3, rng.integers(0, 256, (300, 400, 4),
                                       dtype=np.uint8)),
                gps=(3, np.array([1e-4, 2e-4, 0.0])),
                imu=(3, np.array([0.0] * 6 + [1.0])),
                speed=(3, {'speed': 2.0}))


def drives(tmp_path: Path, port: int, **config) -> RemoteAgent:
    """A good thin agent that drives one tick (zero controls) and ends."""
    agent = RemoteAgent(remote_config(tmp_path, port, **config))
    agent.set_global_plan(*PLAN)
    control = agent.run_step(plain_input(), 0.0)
    assert (control.steer, control.throttle, control.brake) == \
        (0.0, 0.0, 0.0), agent.last_emergency_reason
    agent.destroy()
    return agent


@pytest.fixture
def server():
    """A NullAgent server in a thread (loopback, no token: the cases of
    points 1, 2 and 12 run the same on today's server)."""
    server = AgentServer(null_agent_factory, quiet=True).start()
    yield server
    server.kill()


# --------------------------------------------------------------------------
# point 1 / 12: no frame kills the server; messages are bounded
# --------------------------------------------------------------------------

NESTED_DICTS = '{"a":' * 900 + '{}' + '}' * 900
HOSTILE = {
    # 200 KB: a header nesting 100,000 arrays (RecursionError in json)
    'nested_arrays_header': [raw(
        b'{"kind":"hello","data":{},"arrays":' + b'[' * 100000 +
        b']' * 100000 + b'}')],
    # a hello whose data nests dicts 900 deep (RecursionError restoring
    # the arrays: the header names the placeholder key)
    'nested_dicts_hello': [raw((
        '{"kind":"hello","data":{"protocol":%d,"session":"s","seq":1,'
        '"note":"__ndarray__","sensors":%s,"client":%s}}' % (
            VERSION, json.dumps(x13_sensor_rig()), NESTED_DICTS)).encode())],
    # an array of 100 dimensions (numpy refuses: ValueError, no reply)
    'array_of_100_dims': [raw(json.dumps(dict(kind='run_step', arrays=[
        dict(dtype='|u1', shape=[1] * 100, offset=0, nbytes=1)])).encode(),
        b'\0')],
    # a dtype text of 512 KiB (numpy's message quoted it whole)
    'huge_dtype_text': [raw(json.dumps(dict(kind='run_step', arrays=[
        dict(dtype='x' * (512 << 10), shape=[1], offset=0,
             nbytes=1)])).encode(), b'\0')],
    # an 8 MiB request kind after a good hello (logged, echoed whole)
    'huge_kind': [hello(), frame('k' * (8 << 20), dict(seq=2))],
    # a 4 MiB string as a run_step field (echoed whole)
    'huge_field_value': [hello(), frame('run_step', dict(
        seq=2, timestamp='t' * (4 << 20), sensors={}))],
    # an int beyond float range as the timestamp (OverflowError)
    'int_beyond_float_timestamp': [hello(), raw(
        b'{"kind":"run_step","data":{"seq":2,"sensors":{},"timestamp":1'
        + b'0' * 400 + b'}}')],
    # a 2 MiB frame before any hello (no large frame before the token)
    'large_frame_before_hello': [raw(json.dumps(dict(
        kind='hello', data=dict(pad='p' * (2 << 20)))).encode())],
}
EXPECTED = {
    'nested_arrays_header': 'nested 100001 levels deep, at most 32',
    'nested_dicts_hello': 'nested 903 levels deep, at most 32',
    'array_of_100_dims': 'expected a list of at most 8 sizes',
    'huge_dtype_text': 'is not a dtype name of at most 16 characters',
    'huge_kind': "field 'kind': 8388608 characters, at most 64",
    'huge_field_value': 'field timestamp: expected a finite number',
    'int_beyond_float_timestamp': 'field timestamp: expected a finite',
    'large_frame_before_hello': 'more than the 1048576 / 65536 allowed',
}


@pytest.mark.parametrize('case', list(HOSTILE))
def test_server_survives(case, server, tmp_path, log_capture):
    messages = log_capture(agent_server)
    replies = ask(server.port, *HOSTILE[case])
    error = replies[-1]
    assert error.kind == 'error', [r.kind for r in replies]
    assert EXPECTED[case] in error.data['message']
    assert len(error.data['message']) <= MESSAGE_CHARS
    assert len(json.dumps(error.data)) <= BOUND
    time.sleep(0.2)
    assert server._thread.is_alive()  # still serving
    assert messages and all(len(m) <= BOUND and '\n' not in m
                            for m in messages), max(map(len, messages))
    drives(tmp_path, server.port)  # a good client gets a normal session


def test_thin_agent_bounds_what_a_server_says(tmp_path, caplog):
    """Case 12 from the other side: a server's 8 MiB, many-line error
    message and a reply nested 100,000 deep brake in one bounded line."""
    caplog.set_level(logging.WARNING, 'skge_mm.remote_agent')
    huge = frame('error', dict(seq=2, message='GPU\non fire ' * (1 << 19)))
    deep = raw(b'{"kind":"control","data":{"x":' + b'[' * 100000 +
               b']' * 100000 + b'}}')
    for reply, kind in ((huge, 'server error'), (deep, 'protocol')):
        listener = socket.create_server(('127.0.0.1', 0))

        def serve(listener=listener, reply=reply):
            conn, _ = listener.accept()
            with conn:
                message = wire.recv_message(conn, time.monotonic() + 5)
                conn.sendall(frame('hello', dict(
                    protocol=VERSION, seq=message.data['seq'],
                    has_plan=True, sensors=x13_sensor_rig())))
                wire.recv_message(conn, time.monotonic() + 5)
                conn.sendall(reply)
                time.sleep(0.5)

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        try:
            agent = RemoteAgent(remote_config(
                tmp_path, listener.getsockname()[1]))
            control = agent.run_step(plain_input(), 0.0)
        finally:
            thread.join(5)
            listener.close()
        assert control.brake == 1.0 and agent.emergency_reasons[kind] == 1
        reason = agent.last_emergency_reason
        assert len(reason) <= BOUND and '\n' not in reason, len(reason)
    assert all(len(r.getMessage()) <= 2 * BOUND for r in caplog.records)


# --------------------------------------------------------------------------
# point 2: an idle or slow connection never blocks another client
# --------------------------------------------------------------------------


@pytest.mark.parametrize('case', ['idle_socket_open', 'half_sent_frame',
                                  'many_idle_sockets'])
def test_idle_connection_does_not_block(case, server, tmp_path):
    stuck = [socket.create_connection(('127.0.0.1', server.port), 2)
             for _ in range(20 if case == 'many_idle_sockets' else 1)]
    try:
        if case == 'half_sent_frame':
            stuck[0].sendall(hello()[:40])
        time.sleep(0.2)  # the stuck sockets are being served
        started = time.monotonic()
        drives(tmp_path, server.port, timeout_s=2.0)
        assert time.monotonic() - started < 5.0
    finally:
        for sock in stuck:
            sock.close()


@pytest.mark.parametrize('case', ['no_hello', 'idle_after_hello'])
def test_idle_timeout_closes_the_connection(case, tmp_path):
    kwargs = dict(frame_timeout_s=0.3) if case == 'no_hello' else dict(
        idle_timeout_s=0.3)
    with AgentServer(null_agent_factory, quiet=True, **kwargs) as server:
        with socket.create_connection(('127.0.0.1', server.port), 2) as sock:
            if case == 'idle_after_hello':
                sock.sendall(hello())
                assert wire.recv_message(sock, time.monotonic() + 5).kind \
                    == 'hello'
            reply = wire.recv_message(sock, time.monotonic() + 5)
            assert reply.kind == 'error' and reply.data['closing']
            assert ('no hello within 0.3 s' if case == 'no_hello' else
                    'no request for 0.3 s') in reply.data['message']
            with pytest.raises(wire.ConnectionClosed):
                wire.recv_message(sock, time.monotonic() + 5)
        drives(tmp_path, server.port)


def test_second_session_is_busy_not_blocked(server, tmp_path):
    """Case second_session_busy: while one thin agent drives, another
    session is told ``busy`` at once (it brakes, and tries again)."""
    first = RemoteAgent(remote_config(tmp_path, server.port))
    first.set_global_plan(*PLAN)
    assert first.run_step(plain_input(), 0.0).brake == 0.0
    started = time.monotonic()
    second = RemoteAgent(remote_config(tmp_path, server.port,
                                       timeout_s=2.0))
    second.set_global_plan(*PLAN)
    control = second.run_step(plain_input(), 0.0)
    assert time.monotonic() - started < 5.0
    assert control.brake == 1.0 and 'busy' in second.last_emergency_reason
    assert first.run_step(plain_input(), 0.05).brake == 0.0  # undisturbed
    first.destroy()
    assert second.run_step(plain_input(), 0.05).brake == 0.0  # its turn
    second.destroy()


# --------------------------------------------------------------------------
# point 3: sessions need a token
# --------------------------------------------------------------------------


@pytest.mark.parametrize('case', ['no_token', 'wrong_token', 'right_token',
                                  'token_file'])
def test_session_token(case, tmp_path, monkeypatch):
    from skge_mm.agents.remote import remote_session
    compared = []
    real = remote_session.hmac.compare_digest
    monkeypatch.setattr(remote_session.hmac, 'compare_digest',
                        lambda a, b: compared.append(1) or real(a, b))
    config = dict(no_token={}, wrong_token=dict(token='f' * 64),
                  right_token=dict(token=TOKEN),
                  token_file=dict(token_file='serve.token'))[case]
    (tmp_path / 'serve.token').write_text(TOKEN + '\n')
    (tmp_path / 'serve.token').chmod(0o600)
    with AgentServer(null_agent_factory, quiet=True, token=TOKEN) as server:
        if case in ('no_token', 'wrong_token'):
            with pytest.raises(HandshakeError, match=(
                    f'{case.split("_")[0]} session token')):
                RemoteAgent(remote_config(tmp_path, server.port, **config))
            assert server.sessions == 0
            replies = ask(server.port, hello(token='f' * 64),
                          frame('run_step', dict(seq=2)))
            assert len(replies) == 1 and replies[0].data['closing']
        drives(tmp_path, server.port, token=TOKEN)
        if case in ('right_token', 'token_file'):
            drives(tmp_path, server.port, **config)
    assert compared  # constant-time comparison


def test_remote_host_needs_a_token():
    with pytest.raises(ValueError, match='needs a session token'):
        AgentServer(null_agent_factory, host='0.0.0.0')


def test_run_writes_a_fresh_private_token(tmp_path):
    """Case run_token: each run's thin-agent config holds a fresh secret,
    mode 600, that the server reads from the same file."""
    from skge_mm.agents.remote import remote_agent, remote_session
    from skge_mm.carla_eval.agent_config import write_remote_json
    tokens = []
    for k in range(2):
        path = write_remote_json(str(tmp_path / f'remote{k}.json'),
                                 '127.0.0.1', 8765, 10.0)
        assert os.stat(path).st_mode & 0o777 == 0o600
        settings = remote_agent.load_remote_config(path)
        assert remote_session.read_token_file(path) == settings['token']
        tokens.append(settings['token'])
    assert tokens[0] != tokens[1] and len(tokens[0]) == 64


# --------------------------------------------------------------------------
# point 3 / 9: tools/serve_agent.py refuses before the model is built
# --------------------------------------------------------------------------


def _serve_agent():
    module = load_tool('serve_agent')
    return module


@pytest.mark.parametrize('case, extra, message', [
    ('port_70000', ['--port', '70000'],
     "error: --port: must be a TCP port 0..65535, got '70000'"),
    ('port_negative', ['--port=-1'],
     "error: --port: must be a TCP port 0..65535, got '-1'"),
    ('remote_host_without_allow_remote', ['--host', '0.0.0.0'],
     'error: --host 0.0.0.0: not a loopback address'),
    ('allow_remote_without_token_file',
     ['--host', '0.0.0.0', '--allow-remote'],
     'error: --allow-remote: needs --token-file'),
    ('token_file_readable_by_others', ['--token-file', 'open.token'],
     'open.token: mode 644: other users may read or write it'),
    ('token_file_without_token', ['--token-file', 'empty.token'],
     'empty.token: token: expected 16 to 256 printable ASCII'),
])
def test_serve_agent_refuses_before_building(case, extra, message, tmp_path,
                                             monkeypatch, capsys):
    serve_agent = _serve_agent()

    def no_build(*args, **kwargs):
        raise AssertionError('the model was built')

    monkeypatch.setattr(serve_agent, 'build_server', no_build)
    monkeypatch.chdir(tmp_path)
    (tmp_path / 'open.token').write_text(TOKEN)
    (tmp_path / 'open.token').chmod(0o644)
    (tmp_path / 'empty.token').write_text('short\n')
    (tmp_path / 'empty.token').chmod(0o600)
    try:
        code = serve_agent.main([str(REPO / 'configs' / 'x13' / 'x13.py'),
                                 'none'] + extra)
    except SystemExit as exit_:  # argparse's errors
        code = exit_.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert message in err[0]
    assert TOKEN not in err[0]
