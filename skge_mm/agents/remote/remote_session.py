"""What a hello must agree on: the session token and the sensor rig.

See docs/carla.md#model-server. Shared by the thin agent (Python 3.7,
standard library only) and the model server, like ``remote_protocol.py``
beside it.

A session needs a token: the ``hello`` carries ``token``, a per-run secret
(:func:`new_token`) that the server compares in constant time
(:func:`tokens_match`); a token file, which only its owner may read, holds
it as text or as the ``token`` field of a JSON object such as the thin
agent's config (:func:`read_token_file`). Without a token the server
listens only on a loopback address (:func:`is_loopback`).
"""
import hmac
import ipaddress
import json
import math
import os
import secrets
import stat

#: random bytes of a fresh session token (:func:`new_token`: twice as many
#: hex digits)
TOKEN_BYTES = 32
#: shortest and longest token accepted, characters
MIN_TOKEN_CHARS, MAX_TOKEN_CHARS = 16, 256
#: largest token file read, bytes
MAX_TOKEN_FILE_BYTES = 64 * 1024


def is_loopback(host):
    """True when ``host`` is ``localhost`` or a loopback address (only
    this machine reaches it); a name other than ``localhost`` is not."""
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def new_token():
    """A fresh random session token (:data:`TOKEN_BYTES` bytes as hex)."""
    return secrets.token_hex(TOKEN_BYTES)


def check_token(token):
    """``token`` if it is a usable session token, else ValueError.

    A token is :data:`MIN_TOKEN_CHARS` to :data:`MAX_TOKEN_CHARS` printable
    ASCII characters without spaces (the message never shows it).
    """
    if not isinstance(token, str):
        raise ValueError('token: expected a string, got a {}'.format(
            type(token).__name__))
    if not MIN_TOKEN_CHARS <= len(token) <= MAX_TOKEN_CHARS or not all(
            '!' <= ch <= '~' for ch in token):
        raise ValueError('token: expected {} to {} printable ASCII '
                         'characters without spaces, got {} characters'
                         .format(MIN_TOKEN_CHARS, MAX_TOKEN_CHARS,
                                 len(token)))
    return token


def tokens_match(sent, expected):
    """Constant-time comparison of a client's token with the server's."""
    if not isinstance(sent, str) or len(sent) > MAX_TOKEN_CHARS:
        return False
    return hmac.compare_digest(sent.encode('utf-8', 'replace'),
                               expected.encode('utf-8'))


def read_token_file(path):
    """The session token in a file only its owner may read.

    The file holds either the token as text, or a JSON object whose
    ``token`` field is the token (e.g. the thin agent's config).

    Raises:
        OSError: the file cannot be read.
        ValueError: one line: group or others may read or write it, it is
            too large, or it holds no usable token.
    """
    # O_NONBLOCK: a FIFO must not block the open
    fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0))
    with os.fdopen(fd, 'rb') as f:
        mode = os.fstat(f.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise ValueError('not a regular file')
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise ValueError('mode {:o}: other users may read or write it; '
                             'chmod 600 it'.format(stat.S_IMODE(mode)))
        raw = f.read(MAX_TOKEN_FILE_BYTES + 1)
    if len(raw) > MAX_TOKEN_FILE_BYTES:
        raise ValueError('more than {} bytes, not a token file'.format(
            MAX_TOKEN_FILE_BYTES))
    try:
        text = raw.decode('utf-8').strip()
    except UnicodeDecodeError:
        raise ValueError('not UTF-8 text')
    if text.startswith('{'):
        try:
            values = json.loads(text)
        except (ValueError, RecursionError) as err:
            raise ValueError('not a JSON object ({})'.format(
                str(err)[:120]))
        if not isinstance(values, dict) or 'token' not in values:
            raise ValueError('field token is missing')
        text = values['token']
    return check_token(text)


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
