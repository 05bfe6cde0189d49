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

Nothing a peer sends can make a reader raise anything but
:class:`ProtocolError`: sizes, the header's nesting depth (scanned before
it is parsed), the number, dtypes and dimensions of the arrays and the
length of ``kind`` are bounded, and every message that names a peer's
value shows a bounded excerpt of it (:func:`shown`, :func:`one_line`).
What a hello must agree on (session token, sensor rig) is
``remote_session.py`` beside this file.
"""
import json
import reprlib
import select
import socket
import struct
import time

import numpy as np

#: version of the message set and framing; both sides must agree (2: the
#: hello carries the session token)
PROTOCOL_VERSION = 2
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
#: deepest nesting of objects and lists in a header (the header object
#: itself is level 1, ``data`` level 2), levels
MAX_DEPTH = 32
#: most arrays in one message
MAX_ARRAYS = 1024
#: most dimensions of one array
MAX_NDIM = 8
#: longest dtype text of an array descriptor (e.g. ``'<f8'``), characters
MAX_DTYPE_CHARS = 16
#: longest message ``kind``, characters
MAX_KIND_CHARS = 64
#: longest error message sent or logged, characters
MAX_MESSAGE_CHARS = 1000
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
# bounded messages
# --------------------------------------------------------------------------

_SHOWN = reprlib.Repr()
_SHOWN.maxstring = _SHOWN.maxother = 60
_SHOWN.maxlevel = 3


def one_line(text, limit=MAX_MESSAGE_CHARS):
    """``text`` as one line of at most ``limit`` characters (whitespace
    runs as one space; longer text cut, ending in ``...``).

    The standalone twin of ``skge_mm.utils.errors.one_line`` (this file
    imports nothing of skge_mm).
    """
    text = ' '.join(str(text).split())
    return text if len(text) <= limit else text[:max(limit - 3, 0)] + '...'


def shown(value):
    """A bounded ``repr`` of a peer's value for a message (long strings
    and containers abbreviated with ``...``)."""
    return one_line(_SHOWN.repr(value), 200)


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


def _encode(value, arrays, path=None, depth=2):
    """JSON-ready copy of ``value``; arrays appended to ``arrays``.

    ``path`` is ``(parent path, key)`` (formatted only for an error);
    ``depth`` the header nesting level of ``value`` (``data`` is 2).
    """
    if depth > MAX_DEPTH and isinstance(value, (np.ndarray, dict, list,
                                                tuple)):
        raise UnsendableError('{}: nested deeper than the {} levels a header '
                              'may have'.format(_where(path), MAX_DEPTH))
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
                raise UnsendableError('{}: dict key {} is not a string'
                                      .format(_where(path), shown(key)))
            if key == ARRAY_KEY:
                raise UnsendableError('{}: the key {!r} is reserved'.format(
                    _where(path), ARRAY_KEY))
            out[key] = _encode(item, arrays, (path, key), depth + 1)
        return out
    if isinstance(value, (list, tuple)):
        return [_encode(item, arrays, (path, i), depth + 1)
                for i, item in enumerate(value)]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return _encode(value.item(), arrays, path, depth)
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


def _count(value, where, field):
    """``value`` is an int >= 0 (not a bool), or a recoverable error."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ProtocolError('{}: field {}: expected an integer >= 0, got {}'
                            .format(where, field, shown(value)), True)
    return value


def _array(spec, body, i):
    """The array ``arrays[i]`` describes, a view of ``body``.

    The dtype text, the number of dimensions and every size are checked
    before anything is built; the bytes must lie inside ``body``.
    """
    where = 'arrays[{}]'.format(i)
    if not isinstance(spec, dict):
        raise ProtocolError(where + ': not an object', True)
    missing = [k for k in ('dtype', 'shape', 'offset', 'nbytes')
               if k not in spec]
    if missing:
        raise ProtocolError('{}: needs dtype, shape, offset and nbytes '
                            '(missing {})'.format(where, missing), True)
    text, shape = spec['dtype'], spec['shape']
    if not isinstance(text, str) or not 0 < len(text) <= MAX_DTYPE_CHARS:
        raise ProtocolError('{}: dtype {} is not a dtype name of at most {} '
                            'characters'.format(where, shown(text),
                                                MAX_DTYPE_CHARS), True)
    try:
        dtype = np.dtype(text)
    except (TypeError, ValueError) as err:
        raise ProtocolError('{}: dtype {}: {}'.format(
            where, shown(text), one_line(err, 120)), True)
    if dtype.kind not in ARRAY_KINDS or dtype.hasobject:
        raise ProtocolError('{}: dtype {} is not allowed (numbers and '
                            'booleans only)'.format(where, dtype), True)
    if not isinstance(shape, list) or len(shape) > MAX_NDIM:
        raise ProtocolError('{}: field shape: expected a list of at most {} '
                            'sizes, got {}'.format(where, MAX_NDIM,
                                                   shown(shape)), True)
    count = 1
    for n in shape:
        if not isinstance(n, bool) and isinstance(n, int) and n < 0:
            raise ProtocolError('{}: shape {} has a negative size'.format(
                where, shown(shape)), True)
        count *= _count(n, where, 'shape')
    offset = _count(spec['offset'], where, 'offset')
    nbytes = _count(spec['nbytes'], where, 'nbytes')
    if nbytes != count * dtype.itemsize:
        raise ProtocolError('{}: nbytes {} does not match dtype {} shape {}'
                            .format(where, shown(nbytes), dtype,
                                    shown(shape)), True)
    if offset + nbytes > len(body):
        raise ProtocolError('{}: bytes {}..{} outside the {}-byte body'
                            .format(where, shown(offset),
                                    shown(offset + nbytes), len(body)), True)
    return np.frombuffer(body, dtype, count, offset).reshape(shape)


def _restore(value, arrays):
    """``value`` with every array placeholder replaced by its array
    (``value`` is at most :data:`MAX_DEPTH` deep)."""
    if isinstance(value, dict):
        if ARRAY_KEY in value:
            index = value[ARRAY_KEY]
            if len(value) != 1 or isinstance(index, bool) or not isinstance(
                    index, int) or not 0 <= index < len(arrays):
                raise ProtocolError('data: bad array placeholder {}'.format(
                    shown(value)), True)
            return arrays[index]
        return {k: _restore(v, arrays) for k, v in value.items()}
    if isinstance(value, list):
        return [_restore(v, arrays) for v in value]
    return value


#: bytes the nesting scan looks at: quote, backslash, brackets, braces
_SPECIAL = np.zeros(256, bool)
_SPECIAL[list(bytearray(b'"\\[]{}'))] = True


def nesting_depth(text):
    """Deepest nesting of ``[`` / ``{`` in JSON ``text`` (bytes), string
    contents skipped, without parsing it (vectorised: the 12 MB header of
    a 100k-node route plan takes ~0.3 s, less than ``json.loads``).

    For valid JSON it is the document's depth; for invalid JSON it counts
    at least as deep as a parser would get before failing.
    """
    a = np.frombuffer(bytes(text), np.uint8)
    pos = np.flatnonzero(_SPECIAL[a])
    if not len(pos):
        return 0
    c = a[pos]
    slash = c == 92
    # a quote is escaped by an odd run of backslashes right before it
    after_slash = np.zeros(len(c), bool)
    after_slash[1:] = slash[:-1] & (pos[1:] == pos[:-1] + 1)
    index = np.arange(len(c))
    run_start = np.maximum.accumulate(np.where(slash & ~after_slash, index,
                                               0))
    run = np.zeros(len(c), np.int64)
    run[1:] = np.where(after_slash[1:], index[:-1] - run_start[:-1] + 1, 0)
    quote = (c == 34) & (run % 2 == 0)
    step = ((c == 91) | (c == 123)).astype(np.int32) - (
        (c == 93) | (c == 125)).astype(np.int32)
    step[np.cumsum(quote) % 2 == 1] = 0  # inside a string
    return int(np.cumsum(step).max())


def decode_message(header, body, max_depth=MAX_DEPTH):
    """Header bytes + body → :class:`Message` (arrays view ``body``).

    The header's nesting depth is scanned before it is parsed (at most
    ``max_depth`` levels), then its fields and arrays are checked.

    Raises:
        ProtocolError: (recoverable) the header is not the expected JSON,
            too deep, has a bad field, or an array is malformed or lies
            outside the body.
    """
    header = bytes(header)
    opens = header.count(b'[') + header.count(b'{')  # bounds the depth
    depth = nesting_depth(header) if opens > max_depth else 0
    if depth > max_depth:
        raise ProtocolError('header: nested {} levels deep, at most {} '
                            'allowed'.format(depth, max_depth), True)
    try:
        head = json.loads(header.decode('utf-8'))
    except (UnicodeDecodeError, ValueError) as err:
        raise ProtocolError('header: not UTF-8 JSON ({})'.format(
            one_line(str(err).splitlines()[0] if str(err) else err, 120)),
            True)
    except (RecursionError, MemoryError) as err:  # a backstop
        raise ProtocolError('header: cannot be parsed ({})'.format(
            type(err).__name__), True)
    if not isinstance(head, dict):
        raise ProtocolError('header: not a JSON object', True)
    kind, data = head.get('kind'), head.get('data', {})
    specs = head.get('arrays', [])
    if not isinstance(kind, str) or not kind:
        raise ProtocolError("header: field 'kind' is not a string", True)
    if len(kind) > MAX_KIND_CHARS:
        raise ProtocolError("header: field 'kind': {} characters, at most {} "
                            "allowed".format(len(kind), MAX_KIND_CHARS), True)
    if not isinstance(data, dict):
        raise ProtocolError("header: field 'data' is not an object", True)
    if not isinstance(specs, list):
        raise ProtocolError("header: field 'arrays' is not a list", True)
    if len(specs) > MAX_ARRAYS:
        raise ProtocolError("header: field 'arrays': {} arrays, at most {} "
                            "allowed".format(len(specs), MAX_ARRAYS), True)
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
