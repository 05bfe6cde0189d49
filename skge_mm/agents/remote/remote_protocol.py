"""Wire format between the thin CARLA agent and the model server.

See docs/carla.md#model-server. One implementation for both sides: the
thin leaderboard-1.0 agent (Python 3.7, standard library + numpy) and the
model server (``skge_mm.agents.agent_server``, Python 3.11) import this
file. It needs nothing else, so it is written for the Python 3.7 grammar.

A message is one frame::

    prefix  16 bytes  '!4sIQ': magic b'SKGR', header length H, body length B
    header  H bytes   UTF-8 JSON object {"kind": str, "data": {...},
                      "arrays": [{"dtype", "shape", "offset", "nbytes"}]}
    body    B bytes   the arrays' raw C-order bytes, each at an offset
                      that is a multiple of ALIGN

Inside ``data`` an array is the placeholder ``{"__ndarray__": i}``, ``i``
indexing ``arrays``. Only numeric and boolean dtypes travel (no pickle,
no objects). The JSON may hold NaN / Infinity as Python's ``json`` writes
them (the fail-safe checks need them to arrive as they are).
"""
import json
import math
import select
import socket
import struct
import time

import numpy as np

#: version of the message set and framing; both sides must agree
PROTOCOL_VERSION = 1
#: first four bytes of every frame
MAGIC = b'SKGR'
#: magic, header length (uint32), body length (uint64), network order
PREFIX = struct.Struct('!4sIQ')
#: arrays start at multiples of this many bytes in the body
ALIGN = 64
#: largest header accepted (a route plan of ~100k nodes fits), bytes
MAX_HEADER_BYTES = 16 * 1024 * 1024
#: largest body accepted (many 4K BGRA cameras fit), bytes
MAX_BODY_BYTES = 512 * 1024 * 1024
#: dtype kinds that may travel: bool, signed / unsigned int, float
ARRAY_KINDS = 'biuf'
#: key of the array placeholder in ``data``
ARRAY_KEY = '__ndarray__'

#: requests (agent → server) and replies (server → agent)
HELLO = 'hello'
SET_GLOBAL_PLAN = 'set_global_plan'
RUN_STEP = 'run_step'
DESTROY = 'destroy'
CONTROL = 'control'
OK = 'ok'
ERROR = 'error'
REQUEST_KINDS = (HELLO, SET_GLOBAL_PLAN, RUN_STEP, DESTROY)
REPLY_KINDS = (HELLO, OK, CONTROL, ERROR)


class ProtocolError(ValueError):
    """A frame or message that breaks the wire format (one line).

    Args:
        message: what is wrong, naming the field.
        recoverable: the whole frame was read, so the stream is still in
            step and the connection may go on (False: close it).
    """

    def __init__(self, message, recoverable=False):
        super(ProtocolError, self).__init__(message)
        self.recoverable = recoverable


class UnsendableError(ProtocolError):
    """A value that cannot travel; raised before anything was sent."""

    def __init__(self, message):
        super(UnsendableError, self).__init__(message, recoverable=True)


class ConnectionClosed(ConnectionError):
    """The peer closed the connection before a frame began."""


class Message(object):
    """One decoded message.

    Attributes:
        kind: message kind, e.g. ``'run_step'``.
        data: its fields, arrays restored as numpy arrays.
        nbytes: size of the whole frame, bytes.
    """

    __slots__ = ('kind', 'data', 'nbytes')

    def __init__(self, kind, data, nbytes=0):
        self.kind, self.data, self.nbytes = kind, data, nbytes

    def __repr__(self):
        return 'Message(kind={!r}, data keys={})'.format(
            self.kind, sorted(self.data))


# --------------------------------------------------------------------------
# values <-> JSON + arrays
# --------------------------------------------------------------------------


def _where(path):
    """``data['sensors']['rgb'][1]`` of a path of nested (parent, key)."""
    keys = []
    while path is not None:
        path, key = path
        keys.append(key)
    return 'data' + ''.join('[{!r}]'.format(k) for k in reversed(keys))


def _encode(value, arrays, path=None):
    """JSON-ready copy of ``value``; arrays appended to ``arrays``.

    ``path`` is ``(parent path, key)`` (formatted only for an error).
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in ARRAY_KINDS or value.dtype.hasobject:
            raise UnsendableError(
                '{}: arrays of dtype {} cannot be sent (numbers and booleans '
                'only)'.format(_where(path), value.dtype))
        arrays.append(value)
        return {ARRAY_KEY: len(arrays) - 1}
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise UnsendableError('{}: dict key {!r} is not a string'
                                      .format(_where(path), key))
            if key == ARRAY_KEY:
                raise UnsendableError('{}: the key {!r} is reserved'.format(
                    _where(path), ARRAY_KEY))
            out[key] = _encode(item, arrays, (path, key))
        return out
    if isinstance(value, (list, tuple)):
        return [_encode(item, arrays, (path, i))
                for i, item in enumerate(value)]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return _encode(value.item(), arrays, path)
    raise UnsendableError(
        '{}: a {} cannot be sent (numbers, strings, lists, dicts and numpy '
        'arrays only)'.format(_where(path), type(value).__name__))


def _aligned(offset):
    """``offset`` rounded up to a multiple of :data:`ALIGN`."""
    return (offset + ALIGN - 1) // ALIGN * ALIGN


def encode_message(kind, data=None):
    """Frame of one message as a list of byte buffers to send in order.

    Args:
        kind: message kind (a str).
        data: dict of JSON values and numpy arrays (arrays anywhere
            inside, copied only if not C-contiguous).

    Returns:
        ``[prefix + header, array bytes / padding, ...]`` (buffers).

    Raises:
        UnsendableError: a value that cannot travel (names its place).
    """
    arrays = []
    body = _encode(data or {}, arrays)
    buffers, specs, offset = [], [], 0
    for array in arrays:
        start = _aligned(offset)
        if start > offset:
            buffers.append(bytes(start - offset))
        flat = np.ascontiguousarray(array).reshape(-1).view(np.uint8)
        specs.append(dict(dtype=array.dtype.str, shape=list(array.shape),
                          offset=start, nbytes=int(flat.nbytes)))
        buffers.append(memoryview(flat))
        offset = start + flat.nbytes
    header = json.dumps(dict(kind=kind, data=body, arrays=specs),
                        separators=(',', ':')).encode('utf-8')
    if len(header) > MAX_HEADER_BYTES or offset > MAX_BODY_BYTES:
        raise UnsendableError(
            'message {!r}: {} header / {} body bytes, more than the {} / {} '
            'allowed'.format(kind, len(header), offset, MAX_HEADER_BYTES,
                             MAX_BODY_BYTES))
    prefix = PREFIX.pack(MAGIC, len(header), offset)
    return [prefix + header] + buffers


def _array(spec, body, i):
    """The array ``arrays[i]`` describes, a view of ``body``."""
    where = 'arrays[{}]'.format(i)
    if not isinstance(spec, dict):
        raise ProtocolError(where + ': not an object', True)
    try:
        dtype = np.dtype(str(spec['dtype']))
        shape = tuple(int(n) for n in spec['shape'])
        offset, nbytes = int(spec['offset']), int(spec['nbytes'])
    except (KeyError, TypeError, ValueError) as err:
        raise ProtocolError('{}: needs dtype, shape, offset and nbytes '
                            '({}: {})'.format(where, type(err).__name__,
                                              err), True)
    if dtype.kind not in ARRAY_KINDS or dtype.hasobject:
        raise ProtocolError('{}: dtype {} is not allowed (numbers and '
                            'booleans only)'.format(where, dtype), True)
    count = 1
    for n in shape:
        if n < 0:
            raise ProtocolError('{}: shape {} has a negative size'.format(
                where, list(shape)), True)
        count *= n
    if nbytes != count * dtype.itemsize:
        raise ProtocolError('{}: nbytes {} does not match dtype {} shape {}'
                            .format(where, nbytes, dtype, list(shape)), True)
    if offset < 0 or offset + nbytes > len(body):
        raise ProtocolError('{}: bytes {}..{} outside the {}-byte body'
                            .format(where, offset, offset + nbytes,
                                    len(body)), True)
    return np.frombuffer(body, dtype, count, offset).reshape(shape)


def _restore(value, arrays):
    """``value`` with every array placeholder replaced by its array."""
    if isinstance(value, dict):
        if ARRAY_KEY in value:
            index = value[ARRAY_KEY]
            if len(value) != 1 or isinstance(index, bool) or not isinstance(
                    index, int) or not 0 <= index < len(arrays):
                raise ProtocolError('data: bad array placeholder {!r}'.format(
                    value), True)
            return arrays[index]
        return {k: _restore(v, arrays) for k, v in value.items()}
    if isinstance(value, list):
        return [_restore(v, arrays) for v in value]
    return value


def decode_message(header, body):
    """Header bytes + body → :class:`Message` (arrays view ``body``).

    Raises:
        ProtocolError: (recoverable) the header is not the expected JSON
            or an array lies outside the body.
    """
    try:
        head = json.loads(bytes(header).decode('utf-8'))
    except (UnicodeDecodeError, ValueError) as err:
        raise ProtocolError('header: not UTF-8 JSON ({})'.format(
            str(err).splitlines()[0][:120]), True)
    if not isinstance(head, dict):
        raise ProtocolError('header: not a JSON object', True)
    kind, data = head.get('kind'), head.get('data', {})
    specs = head.get('arrays', [])
    if not isinstance(kind, str) or not kind:
        raise ProtocolError("header: field 'kind' is not a string", True)
    if not isinstance(data, dict):
        raise ProtocolError("header: field 'data' is not an object", True)
    if not isinstance(specs, list):
        raise ProtocolError("header: field 'arrays' is not a list", True)
    arrays = [_array(spec, body, i) for i, spec in enumerate(specs)]
    if ARRAY_KEY.encode() in header:  # else there is no placeholder
        data = _restore(data, arrays)
    return Message(kind, data, PREFIX.size + len(header) + len(body))


# --------------------------------------------------------------------------
# sockets
# --------------------------------------------------------------------------


def _remaining(deadline):
    """Seconds until ``deadline`` (monotonic) or None; times out at 0."""
    if deadline is None:
        return None
    left = deadline - time.monotonic()
    if left <= 0:
        raise socket.timeout('timed out')
    return left


def send_message(sock, kind, data=None, deadline=None):
    """Encode and send one message, all of it before ``deadline``.

    Args:
        sock: a connected stream socket.
        kind, data: see :func:`encode_message`.
        deadline: ``time.monotonic()`` limit, None to wait for ever.

    Raises:
        UnsendableError: ``data`` cannot travel (nothing was sent).
        socket.timeout: the deadline passed (the frame may be partly sent).
        OSError: the connection failed.
    """
    buffers = [memoryview(b).cast('B') for b in encode_message(kind, data)]
    while buffers:
        sock.settimeout(_remaining(deadline))
        sent = sock.sendmsg(buffers)
        while buffers and sent >= len(buffers[0]):
            sent -= len(buffers[0])
            buffers.pop(0)
        if sent:
            buffers[0] = buffers[0][sent:]


def _recv_into(sock, view, deadline, first=False):
    """Fill ``view`` from ``sock`` before ``deadline``; ``first``: an
    EOF before any byte is :class:`ConnectionClosed`."""
    got = 0
    while got < len(view):
        sock.settimeout(_remaining(deadline))
        n = sock.recv_into(view[got:])
        if n == 0:
            if first and got == 0:
                raise ConnectionClosed('the peer closed the connection')
            raise ProtocolError('connection closed inside a frame ({} of {} '
                                'bytes read)'.format(got, len(view)))
        got += n


def recv_message(sock, deadline=None, max_header=MAX_HEADER_BYTES,
                 max_body=MAX_BODY_BYTES):
    """Read one whole frame and decode it.

    Args:
        sock: a connected stream socket.
        deadline: ``time.monotonic()`` limit for the whole frame.
        max_header, max_body: largest sizes accepted, bytes.

    Raises:
        ConnectionClosed: the peer closed before the frame began.
        ProtocolError: bad magic or sizes (``recoverable`` False: close the
            connection), or a bad header / array (``recoverable`` True).
        socket.timeout: the deadline passed.
    """
    prefix = bytearray(PREFIX.size)
    _recv_into(sock, memoryview(prefix), deadline, first=True)
    magic, header_len, body_len = PREFIX.unpack(bytes(prefix))
    if magic != MAGIC:
        raise ProtocolError('frame: starts with {!r}, not the magic {!r} '
                            '(not this protocol)'.format(bytes(magic),
                                                         MAGIC))
    if header_len > max_header or body_len > max_body:
        raise ProtocolError('frame: {} header / {} body bytes, more than '
                            'the {} / {} allowed'.format(
                                header_len, body_len, max_header, max_body))
    header = bytearray(header_len)
    body = bytearray(body_len)
    _recv_into(sock, memoryview(header), deadline)
    _recv_into(sock, memoryview(body), deadline)
    return decode_message(header, body)


def wait_readable(sock, timeout):
    """True when ``sock`` has data (or EOF) within ``timeout`` seconds."""
    readable, _, _ = select.select([sock], [], [], timeout)
    return bool(readable)


def connect(host, port, timeout):
    """TCP connection to the server with Nagle's algorithm off.

    Raises:
        OSError: refused, unreachable or timed out (``socket.timeout``).
    """
    sock = socket.create_connection((host, port), timeout=timeout)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return sock


# --------------------------------------------------------------------------
# sensor rigs
# --------------------------------------------------------------------------


def _same(a, b):
    """Equal sensor field values (numbers by value, NaN equals NaN)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def rig_differences(sent, expected):
    """What differs between two leaderboard sensor lists (one line each).

    Sensors are matched by ``id``; every field of each sensor must be
    equal (numbers compared by value: 400 equals 400.0).

    Args:
        sent: the thin agent's ``sensors()``.
        expected: the served agent's ``sensors()``.

    Returns:
        A list of lines, empty when the rigs are the same.
    """
    def by_id(rig, who):
        """Sensor id → sensor, and the problems found."""
        if not isinstance(rig, (list, tuple)):
            return None, ['{}: sensors is not a list'.format(who)]
        out, problems = {}, []
        for i, sensor in enumerate(rig):
            if not isinstance(sensor, dict) or 'id' not in sensor:
                problems.append('{}: sensor {} has no id'.format(who, i))
                continue
            if sensor['id'] in out:
                problems.append('{}: sensor id {!r} twice'.format(
                    who, sensor['id']))
            out[sensor['id']] = sensor
        return out, problems

    mine, problems = by_id(sent, 'agent')
    theirs, more = by_id(expected, 'server')
    problems += more
    if mine is None or theirs is None:
        return problems
    for sid in sorted(set(theirs) - set(mine), key=str):
        problems.append('sensor {!r}: the server expects it, the agent does '
                        'not send it'.format(sid))
    for sid in sorted(set(mine) - set(theirs), key=str):
        problems.append('sensor {!r}: the agent sends it, the server does '
                        'not expect it'.format(sid))
    for sid in sorted(set(mine) & set(theirs), key=str):
        a, b = mine[sid], theirs[sid]
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b or not _same(a[key], b[key]):
                problems.append('sensor {!r}: field {}: the agent sends {!r}, '
                                'the server expects {!r}'.format(
                                    sid, key, a.get(key, '<none>'),
                                    b.get(key, '<none>')))
    return problems
