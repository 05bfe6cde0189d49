"""Checkpoints that load with ``torch.load(weights_only=True)`` and survive
a kill.

mmengine 0.10.7 saves the message hub as :class:`HistoryBuffer` objects, which
pickle bound methods through ``builtins.getattr``; allow-listing that global
would let a checkpoint reach any attribute of anything. Instead we turn every
checkpoint into plain data before it is written (tensors, numbers, strings,
numpy arrays, and dicts / lists / tuples of those) and rebuild the buffers when
it is read back. Local checkpoint loading is re-registered so it always passes
``weights_only=True`` and refuses a pickle that would run code with an error
naming the file and the global it asked for; a truncated or corrupt file is a
:class:`CorruptCheckpointError` naming the file.

The files of a work dir (docs/reliability.md#checkpoints):

* :func:`atomic_write_bytes` writes a temporary file in the same folder,
  fsyncs it and renames it over the target, so a kill leaves the old file or
  the new one, never a partial one (``AtomicLocalBackend`` is mmengine's
  local file backend doing so);
* :func:`write_last_checkpoint` / :func:`read_last_checkpoint`: the
  ``last_checkpoint`` marker holds the path relative to the work dir (a
  copied work dir resumes from its own files; the old absolute form is read
  too);
* :func:`find_resume_checkpoint`: the checkpoint ``--resume`` continues
  from, falling back to the newest loadable one when the latest is
  truncated or corrupt;
* :class:`WorkDirLock`: one training per work dir.
"""
import errno
import json
import os
import os.path as osp
import pickle
import re
import socket
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable, List, Optional, Tuple, Union

import numpy as np
import torch
from mmengine.fileio import LocalBackend, register_backend
from mmengine.logging import HistoryBuffer
from mmengine.runner.checkpoint import CheckpointLoader

#: tag under which a HistoryBuffer is stored as plain data
HISTORY_BUFFER_TAG = '__mmengine.HistoryBuffer__'

_PLAIN_SCALARS = (bool, int, float, complex, str, bytes, type(None))


class UnsafeCheckpointError(pickle.UnpicklingError):
    """A checkpoint whose unpickling would need a non-allow-listed global.

    Attributes:
        filename (str): the refused file.
        reason (str): one line saying why, without the file name.
    """

    filename = ''
    reason = ''


class CorruptCheckpointError(RuntimeError):
    """A checkpoint file that is truncated, empty or not a torch file.

    Attributes:
        filename (str): the file.
        reason (str): one line saying what is wrong, without the file name.
    """

    def __init__(self, filename: str, reason: str) -> None:
        self.filename, self.reason = filename, reason
        super().__init__(f'{filename}: {reason}')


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
            f'{_first_line(exc)})') from None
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
        err = UnsafeCheckpointError(
            f'Refused to load checkpoint {filename!r}: {reason}')
        err.filename, err.reason = filename, f'refused: {reason}'
        raise err from None


def _first_line(exc: BaseException) -> str:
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
    return _first_line(exc)


@CheckpointLoader.register_scheme(prefixes='', force=True)
def load_from_local(filename: str, map_location=None) -> Any:
    """mmengine's local-file scheme, re-registered to load weights only."""
    return safe_torch_load(filename, map_location=map_location)


# --------------------------------------------------------------------------
# Files that survive a kill: atomic writes and the last_checkpoint marker
# --------------------------------------------------------------------------

#: name of the marker mmengine's CheckpointHook keeps in the work dir
LAST_CHECKPOINT = 'last_checkpoint'
#: ``.<name>.<pid>.tmp``: a file being written by :func:`atomic_write_bytes`
_TMP_NAME = re.compile(r'^\.(?P<name>.+)\.(?P<pid>\d+)\.tmp$')
#: checkpoints ``--resume`` may continue from, newest step first
_STEP_CHECKPOINT = re.compile(r'^(?P<kind>epoch|iter)_(?P<step>\d+)\.pth$')


def _fsync_dir(folder: str) -> None:
    """Make a rename in ``folder`` durable (no-op where unsupported)."""
    try:
        fd = os.open(folder or '.', os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(data: bytes, path: str) -> None:
    """Write ``data`` to ``path`` so that a reader never sees a partial file.

    The bytes go to ``.<name>.<pid>.tmp`` in the same folder, are fsynced,
    and the file is renamed over ``path`` (atomic on POSIX); the folder is
    fsynced too. If anything fails the temporary file is removed and
    ``path`` keeps its old content. Creates the folder if needed.
    """
    folder = osp.dirname(osp.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = osp.join(folder, f'.{osp.basename(path)}.{os.getpid()}.tmp')
    try:
        with open(tmp, 'wb') as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if osp.lexists(tmp):
            os.remove(tmp)
        raise
    _fsync_dir(folder)


def atomic_write_text(text: str, path: str) -> None:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    atomic_write_bytes(text.encode('utf-8'), path)


def remove_stale_tmp_files(folder: str) -> List[str]:
    """Remove ``.<name>.<pid>.tmp`` files of processes that are gone.

    Returns:
        the removed paths.
    """
    removed = []
    if not osp.isdir(folder):
        return removed
    for name in os.listdir(folder):
        match = _TMP_NAME.match(name)
        if match and not pid_alive(int(match.group('pid'))):
            path = osp.join(folder, name)
            try:
                os.remove(path)
                removed.append(path)
            except OSError:
                pass
    return removed


class AtomicLocalBackend(LocalBackend):
    """mmengine's local file backend with :func:`atomic_write_bytes` puts.

    Registered as ``'skge_atomic_local'``; ``AtomicCheckpointHook`` passes
    ``backend_args=dict(backend='skge_atomic_local')`` for a local out dir,
    so ``Runner.save_checkpoint`` writes each checkpoint atomically.
    """

    def put(self, obj: bytes, filepath) -> None:
        atomic_write_bytes(obj, str(filepath))

    def put_text(self, obj: str, filepath, encoding: str = 'utf-8') -> None:
        atomic_write_bytes(obj.encode(encoding), str(filepath))


register_backend('skge_atomic_local', AtomicLocalBackend, force=True)


def write_last_checkpoint(work_dir: str, checkpoint: str) -> str:
    """Point ``WORK_DIR/last_checkpoint`` at ``checkpoint``, atomically.

    The marker holds the path relative to ``work_dir`` when the checkpoint
    is inside it (so a copied or moved work dir resumes from its own
    files), else the path as given (e.g. another ``out_dir`` or a URL).

    Returns:
        the text written.
    """
    text = str(checkpoint)
    if '://' not in text:
        rel = osp.relpath(osp.abspath(text), osp.abspath(work_dir))
        if not rel.startswith(os.pardir):
            text = rel
    atomic_write_text(text, osp.join(work_dir, LAST_CHECKPOINT))
    return text


def read_last_checkpoint(work_dir: str) -> Tuple[Optional[str], List[str]]:
    """The checkpoint ``WORK_DIR/last_checkpoint`` names, resolved.

    A relative entry is relative to ``work_dir``. An absolute entry (what
    mmengine and older skge-mm versions write) whose file name exists in
    ``work_dir`` resolves to that file, so a copied work dir uses its own
    copy; otherwise the absolute path is kept.

    Returns:
        ``(path or None, notes)``: ``None`` when there is no marker or it
        is empty; notes say how an absolute entry was resolved.
    """
    marker = osp.join(work_dir, LAST_CHECKPOINT)
    if not osp.isfile(marker):
        return None, []
    with open(marker, encoding='utf-8', errors='replace') as f:
        text = f.read().strip()
    if not text:
        return None, [f'{marker} is empty']
    if '://' in text:
        return text, []
    if not osp.isabs(text):
        return osp.join(work_dir, text), []
    local = osp.join(work_dir, osp.basename(text))
    if (osp.abspath(osp.dirname(text)) != osp.abspath(work_dir)
            and osp.isfile(local)):
        return local, [f'{marker} names {text} (another work dir); using '
                       f'this work dir\'s {osp.basename(text)}']
    return text, []


def checkpoint_problem(path: str) -> Optional[str]:
    """Why ``path`` cannot be resumed from, or ``None`` if it loads.

    It must exist, load with ``weights_only=True`` (see
    :func:`safe_torch_load`) and be a dict with ``state_dict`` and
    ``meta``, as mmengine's checkpoints are.
    """
    if not osp.isfile(path):
        return 'missing'
    try:
        loaded = safe_torch_load(path, map_location='cpu')
    except CorruptCheckpointError as err:
        return err.reason
    except UnsafeCheckpointError as err:
        return err.reason
    except (OSError, RuntimeError, ValueError) as err:
        return f'unreadable ({type(err).__name__}: {_first_line(err)})'
    if not isinstance(loaded, dict) or not {'state_dict', 'meta'} <= set(
            loaded):
        return "not an mmengine checkpoint (no 'state_dict' and 'meta')"
    return None


def _step_checkpoints(folder: str) -> List[str]:
    """``epoch_<n>.pth`` / ``iter_<n>.pth`` in ``folder``, newest first."""
    if not osp.isdir(folder):
        return []
    found = []
    for name in os.listdir(folder):
        match = _STEP_CHECKPOINT.match(name)
        if match:
            path = osp.join(folder, name)
            found.append((int(match.group('step')), osp.getmtime(path),
                          path))
    return [path for _, _, path in sorted(found, reverse=True)]


class ResumeError(RuntimeError):
    """``--resume`` found checkpoints but none of them loads.

    Attributes:
        where (str): the work dir's ``last_checkpoint`` marker.
        problem (str): one line listing each checkpoint and its problem.
    """

    def __init__(self, where: str, problem: str) -> None:
        self.where, self.problem = where, problem
        super().__init__(f'{where}: {problem}')


@dataclass
class ResumeChoice:
    """What ``--resume`` continues from.

    Attributes:
        path (str | None): the checkpoint, ``None`` to start afresh (the
            work dir has no ``last_checkpoint`` and no step checkpoint).
        notes (list[str]): warnings to log: a fallback from a truncated or
            corrupt latest checkpoint, an absolute marker resolved in a
            copied work dir.
    """

    path: Optional[str]
    notes: List[str] = field(default_factory=list)


def find_resume_checkpoint(work_dir: str,
                           out_dir: Optional[str] = None) -> ResumeChoice:
    """The checkpoint to resume from: the latest, or the newest loadable.

    Candidates, in order: the file ``WORK_DIR/last_checkpoint`` names (see
    :func:`read_last_checkpoint`), then ``epoch_<n>.pth`` / ``iter_<n>.pth``
    of ``out_dir`` (default ``work_dir``), highest step first. ``best_*``
    checkpoints are not candidates: they hold no optimizer state. The first
    that loads (:func:`checkpoint_problem`) wins; skipping the latest is
    said in the notes.

    Raises:
        ResumeError: there were candidates but none loads.
    """
    latest, notes = read_last_checkpoint(work_dir)
    if latest is not None and '://' in latest:
        return ResumeChoice(latest, notes)  # remote: mmengine loads it
    candidates = [latest] if latest else []
    for path in _step_checkpoints(out_dir or work_dir):
        if not latest or osp.abspath(path) != osp.abspath(latest):
            candidates.append(path)
    if not candidates:
        return ResumeChoice(None, notes)
    skipped = []
    for path in candidates:
        problem = checkpoint_problem(path)
        if problem is None:
            if skipped:
                notes.append(
                    'resuming from the newest loadable checkpoint '
                    f'{osp.basename(path)} instead of the latest: ' +
                    '; '.join(skipped))
            return ResumeChoice(path, notes)
        skipped.append(f'{osp.basename(path)}: {problem}')
    raise ResumeError(
        osp.join(work_dir, LAST_CHECKPOINT),
        'no checkpoint to resume from loads (' + '; '.join(skipped) +
        '); remove the broken files (and last_checkpoint) to start afresh')


# --------------------------------------------------------------------------
# One training per work dir
# --------------------------------------------------------------------------

#: the lock file of a training, in its work dir
LOCK_FILE = 'train.lock'


def pid_alive(pid: int) -> bool:
    """Whether a process with id ``pid`` runs on this machine."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it exists, owned by someone else
    except OSError as err:
        return err.errno != errno.ESRCH
    return True


class WorkDirLockedError(RuntimeError):
    """Another live training holds the work dir's lock.

    Attributes:
        where (str): the work dir.
        problem (str): one line naming the holder and what to do.
    """

    def __init__(self, where: str, problem: str) -> None:
        self.where, self.problem = where, problem
        super().__init__(f'{where}: {problem}')


class WorkDirLock:
    """``WORK_DIR/train.lock``: refuses a second training in a work dir.

    The lock file holds the holder's pid, host and start time (JSON). It is
    created with ``O_EXCL``; a lock whose process is gone (same host, pid
    not alive) is taken over with a warning (``stale`` says so). Use as a
    context manager, or :meth:`acquire` / :meth:`release`; release removes
    the file only while it is still this process's.

    Args:
        work_dir: the training's work dir (created if needed).
    """

    def __init__(self, work_dir: str) -> None:
        self.work_dir = work_dir
        self.path = osp.join(work_dir, LOCK_FILE)
        self.stale: Optional[str] = None  # set when a stale lock was taken
        self._held = False

    def _holder(self) -> dict:
        try:
            with open(self.path, encoding='utf-8') as f:
                holder = json.load(f)
            return holder if isinstance(holder, dict) else {}
        except (OSError, ValueError):
            return {}

    def _age(self) -> float:
        try:
            return time.time() - os.path.getmtime(self.path)
        except OSError:
            return 0.0

    def _create(self) -> bool:
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY,
                         0o644)
        except FileExistsError:
            return False
        info = dict(pid=os.getpid(), host=socket.gethostname(),
                    started=time.strftime('%Y-%m-%d %H:%M:%S'))
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            json.dump(info, f)
            f.flush()
            os.fsync(f.fileno())
        return True

    def acquire(self) -> 'WorkDirLock':
        """Take the lock.

        Raises:
            WorkDirLockedError: a live process (or one on another host)
                holds it.
        """
        os.makedirs(self.work_dir, exist_ok=True)
        for _ in range(30):
            if self._create():
                self._held = True
                return self
            holder = self._holder()
            pid, host = holder.get('pid'), holder.get('host')
            if not isinstance(pid, int) and self._age() < 2.0:
                time.sleep(0.1)  # its holder may be writing it right now
                continue
            here = host in (None, socket.gethostname())
            if isinstance(pid, int) and (pid_alive(pid) or not here):
                where = f'pid {pid}' + ('' if here else f' on {host}')
                raise WorkDirLockedError(
                    self.work_dir,
                    f'another training ({where}, started '
                    f"{holder.get('started', '?')}) is using this work dir; "
                    'wait for it to end or choose another --work-dir (if '
                    f'that process is gone, delete {self.path})')
            # stale: its process is gone, or the file is unreadable. Move
            # it away first, so that only one taker can win the race.
            aside = f'{self.path}.stale.{os.getpid()}'
            try:
                os.rename(self.path, aside)
            except FileNotFoundError:
                continue
            os.remove(aside)
            self.stale = (f'took over the stale lock {self.path} of pid '
                          f'{pid} (no such process)' if isinstance(pid, int)
                          else f'replaced the unreadable lock {self.path}')
        raise WorkDirLockedError(self.work_dir,
                                 f'could not take the lock {self.path}')

    def release(self) -> None:
        """Remove the lock file if this process still holds it."""
        if self._held and self._holder().get('pid') == os.getpid():
            try:
                os.remove(self.path)
            except FileNotFoundError:
                pass
        self._held = False

    def __enter__(self) -> 'WorkDirLock':
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
