"""Checkpoints that load with ``torch.load(weights_only=True)``.

mmengine 0.10.7 saves the message hub as :class:`HistoryBuffer` objects, which
pickle bound methods through ``builtins.getattr``; allow-listing that global
would let a checkpoint reach any attribute of anything. Instead
:func:`to_plain` turns every checkpoint into plain data before it is written
(tensors, numbers, strings, numpy arrays, and dicts / lists / tuples of
those) and :func:`from_plain` rebuilds the buffers when it is read back
(docs/reliability.md#checkpoints). Local checkpoint loading is re-registered
(:func:`load_from_local`) so it always goes through :func:`safe_torch_load`:
``weights_only=True``, a pickle that would run code refused with
:class:`UnsafeCheckpointError` naming the file and the global it asked for,
a truncated or corrupt file a :class:`CorruptCheckpointError` naming the
file.
"""
import os.path as osp
import pickle
import re
from collections import OrderedDict
from typing import Any, Callable, Union

import numpy as np
import torch
from mmengine.logging import HistoryBuffer
from mmengine.runner.checkpoint import CheckpointLoader

from skge_mm.utils.errors import ExpectedError

#: tag under which a HistoryBuffer is stored as plain data
HISTORY_BUFFER_TAG = '__mmengine.HistoryBuffer__'

_PLAIN_SCALARS = (bool, int, float, complex, str, bytes, type(None))


class UnsafeCheckpointError(ExpectedError, pickle.UnpicklingError):
    """A checkpoint whose unpickling would need a non-allow-listed global.

    Its message is ``<filename>: <reason>``.

    Attributes:
        filename (str): the refused file.
        reason (str): one line saying why, without the file name
            (``refused: ...``).
    """

    def __init__(self, filename: str, reason: str) -> None:
        self.filename, self.reason = str(filename), reason
        super().__init__(filename, reason)


class CorruptCheckpointError(ExpectedError, RuntimeError):
    """A checkpoint file that is truncated, empty or not a torch file.

    Attributes:
        filename (str): the file.
        reason (str): one line saying what is wrong, without the file name.
    """

    def __init__(self, filename: str, reason: str) -> None:
        self.filename, self.reason = filename, reason
        super().__init__(filename, reason)


#: torch's messages for a file that is cut short or not a torch file
_CORRUPT_PATTERNS = ('PytorchStreamReader', 'unexpected EOF', 'corrupt',
                     'Unsupported operand', 'truncated', 'invalid load key',
                     'Ran out of input')


def _numpy_safe_globals() -> list:
    """The numpy globals a pickled numeric ndarray needs (no code runs)."""
    try:
        from numpy._core.multiarray import _reconstruct  # numpy >= 2
    except ImportError:  # pragma: no cover - numpy 1.x
        from numpy.core.multiarray import _reconstruct
    dtype_classes = {
        type(np.dtype(t))
        for t in ('bool', 'int8', 'int16', 'int32', 'int64', 'uint8',
                  'uint16', 'uint32', 'uint64', 'float16', 'float32',
                  'float64', 'complex64', 'complex128')
    }
    return [_reconstruct, np.ndarray, np.dtype,
            *sorted(dtype_classes, key=str)]


def register_numpy_safe_globals() -> None:
    """Allow-list numeric ndarrays for ``weights_only`` loads (idempotent)."""
    torch.serialization.add_safe_globals(_numpy_safe_globals())


def to_plain(obj: Any, path: str = 'checkpoint') -> Any:
    """Convert ``obj`` into data that ``weights_only`` unpickling accepts.

    HistoryBuffers become tagged dicts, numpy scalars become Python numbers;
    tensors, numeric numpy arrays and containers of them are kept. Anything
    else raises ``TypeError`` naming the field, so nothing is silently lost.
    """
    if isinstance(obj, HistoryBuffer):
        log, count = obj.data
        return {
            HISTORY_BUFFER_TAG: {
                'log_history': np.asarray(log),
                'count_history': np.asarray(count),
                'max_length': int(obj.max_length),
            }
        }
    if isinstance(obj, torch.Tensor):
        return obj
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in 'biufc':
            raise TypeError(f'{path}: numpy array of dtype {obj.dtype} cannot '
                            'be stored in a weights-only checkpoint')
        return obj
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (torch.dtype, torch.device, torch.Size)):
        return obj
    if isinstance(obj, _PLAIN_SCALARS):
        return obj
    if isinstance(obj, OrderedDict):
        return OrderedDict(
            (k, to_plain(v, f'{path}.{k}')) for k, v in obj.items())
    if isinstance(obj, dict):
        return {k: to_plain(v, f'{path}.{k}') for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        items = [to_plain(v, f'{path}[{i}]') for i, v in enumerate(obj)]
        return items if isinstance(obj, list) else tuple(items)
    raise TypeError(
        f'{path}: a {type(obj).__module__}.{type(obj).__qualname__} cannot be '
        'stored in a weights-only checkpoint; store it as tensors, numbers, '
        'strings or numpy arrays')


def from_plain(obj: Any) -> Any:
    """Inverse of :func:`to_plain`: rebuild tagged HistoryBuffers."""
    if isinstance(obj, dict):
        if set(obj) == {HISTORY_BUFFER_TAG}:
            data = obj[HISTORY_BUFFER_TAG]
            return HistoryBuffer(
                log_history=list(data['log_history']),
                count_history=list(data['count_history']),
                max_length=data['max_length'])
        rebuilt = {k: from_plain(v) for k, v in obj.items()}
        return (OrderedDict(rebuilt) if isinstance(obj, OrderedDict) else
                rebuilt)
    if isinstance(obj, list):
        return [from_plain(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(from_plain(v) for v in obj)
    return obj


def safe_torch_load(filename: str,
                    map_location: Union[str, Callable, None] = None) -> Any:
    """``torch.load`` with ``weights_only=True`` and a clear refusal message.

    Raises:
        FileNotFoundError: the file does not exist.
        UnsafeCheckpointError: the pickle asks for a global outside the
            allow-list (it would run code); nothing from it is executed.
        CorruptCheckpointError: the file is empty, cut short or not a
            torch file.
    """
    filename = osp.expanduser(filename)
    if not osp.isfile(filename):
        raise FileNotFoundError(f'{filename} can not be found.')
    register_numpy_safe_globals()
    try:
        return torch.load(
            filename, map_location=map_location, weights_only=True)
    except EOFError:
        raise CorruptCheckpointError(
            filename, 'empty or truncated checkpoint file') from None
    except RuntimeError as exc:
        if not any(p in str(exc) for p in _CORRUPT_PATTERNS):
            raise
        raise CorruptCheckpointError(
            filename, 'truncated or corrupt checkpoint file (torch: '
            f'{first_line(exc)})') from None
    except pickle.UnpicklingError as exc:
        detail = _unpickler_detail(exc)
        if any(p in detail for p in _CORRUPT_PATTERNS):
            raise CorruptCheckpointError(
                filename, f'corrupt checkpoint file (torch: {detail})'
            ) from None
        reason = (
            'its pickle needs objects outside the weights-only allow-list, '
            'so loading it could run code. skge_mm checkpoints hold only '
            'tensors, numbers, strings and numpy arrays. Only if you trust '
            'the file, open it outside skge_mm and re-save its tensors. '
            f'Detail: {detail}')
        raise UnsafeCheckpointError(filename, f'refused: {reason}') from None


def first_line(exc: BaseException) -> str:
    """The first sentence of an exception's message (at most 120 chars)."""
    text = str(exc).strip()
    if not text:
        return repr(exc)
    sentence = text.splitlines()[0].split('. ')[0].rstrip('.')
    return sentence[:120]


def _unpickler_detail(exc: BaseException) -> str:
    """The line of torch's weights-only message that says what failed."""
    text = str(exc)
    match = re.search(r'WeightsUnpickler error:\s*(.+)', text)
    if match:
        return ' '.join(match.group(1).split('. Please use')[0].split())
    return first_line(exc)


@CheckpointLoader.register_scheme(prefixes='', force=True)
def load_from_local(filename: str, map_location=None) -> Any:
    """mmengine's local-file scheme, re-registered to load weights only."""
    return safe_torch_load(filename, map_location=map_location)
