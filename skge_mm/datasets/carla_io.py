"""Reading and writing the TransFuser-2021 / x13 file formats.

See docs/data.md#file-formats.

Every reader raises :class:`CarlaDataError` naming the file and the field,
so the dataset can either skip the frame (lenient) or stop (strict).
The cheap header checks (:func:`png_header`, :func:`npy_header`) let the
index validate a whole dataset without decoding a single image.
"""
import errno
import json
import math
import os
import struct
from typing import Any, Dict, Optional, Tuple

import cv2
import numpy as np

from skge_mm.structures.carla_classes import MAX_SEG_TAG
from skge_mm.utils.errors import ExpectedError

#: CARLA depth code: metres = (R + 256 G + 65536 B) / (256^3 - 1) * 1000
DEPTH_CODE_MAX = 256**3 - 1
DEPTH_FAR_M = 1000.0

#: PNG colour types of the real files: 'L' seg (0), 'RGB' rgb / depth (2)
PNG_GREY, PNG_RGB, PNG_RGBA = 0, 2, 6
_PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
_PNG_IEND = b'\x00\x00\x00\x00IEND\xaeB`\x82'

#: measurement keys x13 reads (docs/data.md#file-formats), each feeding one
#: dataset field; ``x``/``y`` are the position, ``theta`` may be NaN (→ 0).
MEASUREMENT_KEYS = ('x', 'y', 'theta', 'speed', 'x_command', 'y_command',
                    'steer', 'throttle', 'brake', 'command',
                    'is_red_light_present', 'is_stop_sign_present')
POSITION_KEYS = ('x', 'y')

#: largest GNSS position, metres: latitude 90° / longitude 180° at the
#: CARLA 0.9.10 scale (``x`` north, ``y`` east, as in the measurements)
POSITION_LIMITS_M = (90 * 111324.60662786, 180 * 111319.490945)
#: physical range of every measurement key, after the float32 cast the
#: model sees (docs/data.md#bad-data); bounds are inclusive
MEASUREMENT_RANGES: Dict[str, Tuple[float, float]] = dict(
    x=(-POSITION_LIMITS_M[0], POSITION_LIMITS_M[0]),
    y=(-POSITION_LIMITS_M[1], POSITION_LIMITS_M[1]),
    x_command=(-POSITION_LIMITS_M[0], POSITION_LIMITS_M[0]),
    y_command=(-POSITION_LIMITS_M[1], POSITION_LIMITS_M[1]),
    theta=(-2 * math.pi, 2 * math.pi), speed=(-5.0, 60.0),
    steer=(-1.0, 1.0), throttle=(0.0, 1.0), brake=(0.0, 1.0),
    is_red_light_present=(0.0, 1.0), is_stop_sign_present=(0.0, 1.0))
#: keys that may be JSON booleans (``brake`` is one in the real files)
FLAG_KEYS = ('brake', 'is_red_light_present', 'is_stop_sign_present')
#: CARLA RoadOption values a ``command`` may take
COMMAND_VALUES = (-1, 1, 2, 3, 4, 5, 6)
FLOAT32_MAX = float(np.finfo(np.float32).max)


class CarlaDataError(ExpectedError, ValueError):
    """A data file is missing, unreadable or holds a bad value.

    Args:
        path: the file.
        field: the field or property that is wrong (``'file'``, ``'size'``,
            a JSON key, ...).
        reason: short reason used to group problems in the index summary
            (e.g. ``'missing file'``, ``'missing JSON key'``).
        detail: free text for the message.
    """

    def __init__(self, path: str, field: str, reason: str, detail: str = ''):
        self.path, self.field, self.reason = str(path), field, reason
        self.detail = detail
        what = f'field {field!r}: {reason}'
        super().__init__(path, f'{what} ({detail})' if detail else what)


def os_error(path: str, err: OSError,
             field: str = 'file') -> CarlaDataError:
    """The :class:`CarlaDataError` of an ``OSError`` raised on ``path``.

    Reason ``'symlink loop'`` for ``ELOOP`` (a link pointing back at
    itself), ``'unreadable file'`` otherwise.
    """
    reason = 'symlink loop' if err.errno == errno.ELOOP else \
        'unreadable file'
    return CarlaDataError(path, field, reason, str(err))


def png_header(path: str) -> Tuple[int, int, int]:
    """Width, height and colour type of a PNG, checked to be complete.

    Reads the 8-byte signature and the IHDR chunk at the start and the IEND
    chunk at the end, so a truncated file is caught without decoding it.

    Raises:
        CarlaDataError: missing, not a PNG, or truncated.
    """
    try:
        size = os.path.getsize(path)
        with open(path, 'rb') as f:
            head = f.read(26)
            f.seek(max(size - len(_PNG_IEND), 0))
            tail = f.read()
    except FileNotFoundError:
        raise CarlaDataError(path, 'file', 'missing file') from None
    except OSError as err:
        raise os_error(path, err) from None
    if len(head) < 26 or head[:8] != _PNG_SIGNATURE or head[12:16] != b'IHDR':
        raise CarlaDataError(path, 'file', 'unreadable file', 'not a PNG')
    if tail != _PNG_IEND:
        raise CarlaDataError(path, 'file', 'unreadable file',
                             'truncated PNG (no IEND chunk)')
    width, height = struct.unpack('>II', head[16:24])
    return width, height, head[25]


def npy_header(path: str) -> Tuple[Tuple[int, ...], np.dtype]:
    """Shape and dtype of a ``.npy`` file, checked against its size.

    Raises:
        CarlaDataError: missing, not ``.npy``, pickled object or truncated.
    """
    try:
        with open(path, 'rb') as f:
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0
                           if version == (1, 0) else
                           np.lib.format.read_array_header_2_0)
            shape, _, dtype = read_header(f)
            offset = f.tell()
        size = os.path.getsize(path)
    except FileNotFoundError:
        raise CarlaDataError(path, 'file', 'missing file') from None
    except OSError as err:
        raise os_error(path, err) from None
    except ValueError as err:
        raise CarlaDataError(path, 'file', 'unreadable file', str(err))
    if dtype.hasobject:
        raise CarlaDataError(path, 'dtype', 'unreadable file',
                             'object arrays (pickles) are not read')
    if size != offset + int(np.prod(shape)) * dtype.itemsize:
        raise CarlaDataError(path, 'file', 'unreadable file', 'truncated npy')
    return shape, dtype


def read_png(path: str, colour_type: int) -> np.ndarray:
    """Decode a PNG to a numpy array in the file's channel order.

    Args:
        path: the file.
        colour_type: expected PNG colour type, ``PNG_GREY`` (→ uint8 [H, W])
            or ``PNG_RGB`` (→ uint8 [H, W, 3], R, G, B order as stored).

    Raises:
        CarlaDataError: missing, undecodable or of another mode.
    """
    try:
        with open(path, 'rb') as f:
            buf = np.frombuffer(f.read(), np.uint8)
    except FileNotFoundError:
        raise CarlaDataError(path, 'file', 'missing file') from None
    except OSError as err:
        raise os_error(path, err) from None
    # cv2 rather than PIL: it decodes these PNGs about 2x faster
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if buf.size else None
    if img is None or img.dtype != np.uint8:
        raise CarlaDataError(path, 'file', 'unreadable file',
                             'cannot decode PNG')
    want_channels = 1 if colour_type == PNG_GREY else 3
    channels = 1 if img.ndim == 2 else img.shape[2]
    if channels != want_channels:
        raise CarlaDataError(path, 'mode', 'wrong image mode',
                             f'{channels} channels, expected {want_channels}')
    return img if channels == 1 else img[..., ::-1]  # cv2 gives BGR


def read_rgb(path: str) -> np.ndarray:
    """RGB PNG → uint8 [H, W, 3], R, G, B order."""
    return read_png(path, PNG_RGB)


def read_depth(path: str, rounding: str = 'float32') -> np.ndarray:
    """CARLA depth PNG → float32 [H, W] metres (see :func:`decode_depth`)."""
    return decode_depth(read_png(path, PNG_RGB), rounding)


def read_seg(path: str) -> np.ndarray:
    """Seg PNG (mode 'L') → uint8 [H, W] raw tags 0..``MAX_SEG_TAG`` (27).

    Raises:
        CarlaDataError: as :func:`read_png`, or a tag outside the class
            table (field ``'tags'``, reason ``'seg tag outside the class
            table'``, naming the first such tag and its pixel).
    """
    tags = read_png(path, PNG_GREY)
    bad = tags > MAX_SEG_TAG
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        raise CarlaDataError(
            path, 'tags', 'seg tag outside the class table',
            f'tag {int(tags[row, col])} at row {row}, column {col} '
            f'({int(bad.sum())} pixel(s) above {MAX_SEG_TAG}); tags are '
            f'0..{MAX_SEG_TAG} '
            '(docs/data.md#file-formats)')
    return tags


def write_png(path: str, img: np.ndarray, compression: int = 1) -> None:
    """Write uint8 [H, W] ('L') or [H, W, 3] (R, G, B order) as a PNG."""
    data = img if img.ndim == 2 else np.ascontiguousarray(img[..., ::-1])
    ok, buf = cv2.imencode('.png', data,
                           [cv2.IMWRITE_PNG_COMPRESSION, compression])
    if not ok:
        raise CarlaDataError(path, 'file', 'cannot encode PNG')
    with open(path, 'wb') as f:
        f.write(buf.tobytes())


#: float rounding of :func:`decode_depth`
DEPTH_ROUNDINGS = ('float32', 'x13')


def decode_depth(rgb: np.ndarray, rounding: str = 'float32') -> np.ndarray:
    """CARLA depth PNG (uint8 [..., 3], R, G, B order) → float32 metres.

    ``rounding='float32'``: the code times one float32 constant
    1000 / (256^3 - 1). ``'x13'``: x13's rounding, bit for bit: the code
    divided by 256^3 - 1 in float64, rounded to float32, then times 1000 in
    float32 (its loader normalises, its model multiplies); for 23 % of the
    codes this is 1 ulp away from the other (docs/data.md#file-formats).
    """
    if rounding == 'x13':
        code = rgb.astype(np.float64) @ np.array([1.0, 256.0, 65536.0])
        norm = (code / float(DEPTH_CODE_MAX)).astype(np.float32)
        return norm * np.float32(DEPTH_FAR_M)
    if rounding != 'float32':
        raise ValueError(f'decode_depth: rounding must be one of '
                         f'{DEPTH_ROUNDINGS}, got {rounding!r}')
    code = rgb.astype(np.float32) @ np.array([1.0, 256.0, 65536.0],
                                             np.float32)
    return code * np.float32(DEPTH_FAR_M / DEPTH_CODE_MAX)


def encode_depth(metres: np.ndarray) -> np.ndarray:
    """Float metres [...] → CARLA depth code uint8 [..., 3] (R, G, B)."""
    norm = np.clip(metres, 0.0, DEPTH_FAR_M) / DEPTH_FAR_M
    code = np.rint(norm * DEPTH_CODE_MAX).astype(np.uint32)
    return np.stack([code & 255, (code >> 8) & 255, code >> 16],
                    axis=-1).astype(np.uint8)


def _number(path: str, key: str, value: Any) -> float:
    """One measurement value, checked as the model sees it (float32).

    Types: ``command`` an integer; ``FLAG_KEYS`` a number or a boolean;
    every other key a number (a string such as ``"26.18"`` or a boolean is
    a wrong type). NaN is returned as NaN (the caller decides); a value
    that is infinite in float32 (e.g. ``1e300``) or outside
    :data:`MEASUREMENT_RANGES` / :data:`COMMAND_VALUES` is an error.
    """
    flag = key in FLAG_KEYS
    if key == 'command':
        ok = isinstance(value, int) and not isinstance(value, bool)
        expected = 'an integer'
    else:
        ok = isinstance(value, (int, float)) and (
            flag or not isinstance(value, bool))
        expected = 'a number or a boolean' if flag else 'a number'
    if not ok:
        raise CarlaDataError(path, key, 'wrong type',
                             f'{value!r} ({type(value).__name__}), expected '
                             f'{expected}')
    try:
        number = float(value)
    except OverflowError:  # an integer too large for a float
        number = math.inf
    if math.isnan(number):
        return number
    if not abs(number) <= FLOAT32_MAX:
        raise CarlaDataError(path, key, 'not finite in float32',
                             f'{str(value)[:40]} is inf as float32')
    if key == 'command':
        if value not in COMMAND_VALUES:
            raise CarlaDataError(path, key, 'out of range',
                                 f'{value} is not a RoadOption value '
                                 f'{COMMAND_VALUES}')
        return number
    low, high = MEASUREMENT_RANGES.get(key, (-math.inf, math.inf))
    seen = float(np.float32(number))  # bounds in float32 too (2 pi)
    if not float(np.float32(low)) <= seen <= float(np.float32(high)):
        raise CarlaDataError(path, key, 'out of range',
                             f'{seen:g} outside [{low:g}, {high:g}]')
    return number


def read_measurements(path: str,
                      keys: Tuple[str, ...] = MEASUREMENT_KEYS
                      ) -> Dict[str, Any]:
    """Read a measurements JSON and check the keys x13 reads.

    The real files may hold the non-strict JSON token ``NaN`` (for
    ``theta``); Python's json accepts it. NaN ``theta`` becomes 0 as in x13;
    a NaN in any other key is an error. Every value is checked for its type,
    for being finite in float32 and for its physical range
    (:data:`MEASUREMENT_RANGES`, docs/data.md#bad-data).

    Returns:
        dict with the requested keys as floats (``brake`` and the flags
        too), ``command`` as int, ``theta_was_nan`` (bool) added.

    Raises:
        CarlaDataError: missing or invalid file, missing key, wrong type,
            NaN, not finite in float32 or out of range; its ``field`` is the
            JSON key.
    """
    try:
        with open(path, 'r') as f:
            raw = json.load(f)
    except FileNotFoundError:
        raise CarlaDataError(path, 'file', 'missing file') from None
    except OSError as err:
        raise os_error(path, err) from None
    except (ValueError, RecursionError) as err:  # bad JSON, deep nesting
        raise CarlaDataError(path, 'file', 'invalid JSON',
                             str(err)[:200]) from None
    if not isinstance(raw, dict):
        raise CarlaDataError(path, 'file', 'invalid JSON', 'not an object')
    out: Dict[str, Any] = {}
    for key in keys:
        if key not in raw:
            raise CarlaDataError(path, key, 'missing JSON key')
        out[key] = _number(path, key, raw[key])
    out['theta_was_nan'] = 'theta' in out and math.isnan(out['theta'])
    if out['theta_was_nan']:
        out['theta'] = 0.0
    for key in keys:
        if math.isnan(out[key]):
            reason = 'NaN position' if key in POSITION_KEYS else 'NaN value'
            raise CarlaDataError(path, key, reason)
    if 'command' in out:
        out['command'] = int(out['command'])
    return out


def read_lidar(path: str) -> np.ndarray:
    """``lidar/NNNN.npy`` → float32 [N, 4] (x, y, z, intensity), sensor frame.

    Raises:
        CarlaDataError: missing, unreadable, not an [N, >=3] array, or with
            a value that is not finite in float32.
    """
    shape, _ = npy_header(path)
    if len(shape) != 2 or shape[1] < 3:
        raise CarlaDataError(path, 'shape', 'unreadable file',
                             f'shape {shape}, expected [N, 4]')
    try:
        points = np.load(path, allow_pickle=False)
    except OSError as err:
        raise os_error(path, err) from None
    except ValueError as err:
        raise CarlaDataError(path, 'file', 'unreadable file', str(err))
    with np.errstate(over='ignore', invalid='ignore'):
        points = points.astype(np.float32, copy=False)
    if not np.isfinite(points).all():
        raise CarlaDataError(path, 'points', 'not finite in float32',
                             f'{int((~np.isfinite(points)).sum())} values')
    return points


def check_png(path: str, colour_type: int,
              size: Optional[Tuple[int, int]]) -> None:
    """Header-only check of a PNG: complete, right mode, right (W, H)."""
    width, height, ctype = png_header(path)
    if ctype != colour_type:
        raise CarlaDataError(path, 'mode', 'wrong image mode',
                             f'PNG colour type {ctype}, expected '
                             f'{colour_type}')
    if size is not None and (width, height) != tuple(size):
        raise CarlaDataError(path, 'size', 'wrong image size',
                             f'{width}x{height}, expected '
                             f'{size[0]}x{size[1]}')
