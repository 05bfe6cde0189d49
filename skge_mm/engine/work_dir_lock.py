"""One training per work dir: ``WORK_DIR/train.lock``.

:class:`WorkDirLock` is an operating-system lock (``filelock.FileLock``,
``flock`` on POSIX) on ``WORK_DIR/train.lock``, taken without waiting: a
second training in the same work dir stops with :class:`WorkDirLockedError`
before it writes anything. The OS releases the lock when its process ends,
however it ends, so a killed training never blocks the next one and there
is no stale lock to take over (docs/reliability.md#checkpoints). The lock
file itself stays in the work dir after a release (removing it while others
may have it open would let two processes lock two files of the same name);
only a failed start in a new work dir removes it, while still holding it.

The holder's pid, host and start time go to ``train.lock.info`` (written
atomically, removed on release) only so that the refusal can name the
holder. An info file left by a killed holder is noted in
:attr:`WorkDirLock.stale` (tools/train.py logs it).

Only one process of a distributed training takes the lock, see
:func:`takes_work_dir_lock`. Pure Python and ``filelock``: importing it
loads neither torch nor mmengine.
"""
import contextlib
import json
import os
import os.path as osp
import socket
import sys
import time
from typing import Optional

import filelock

from skge_mm.utils.atomic_write import atomic_write, pid_alive
from skge_mm.utils.errors import ExpectedError

#: the lock file of a training, in its work dir
LOCK_FILE = 'train.lock'
#: who holds it (pid, host, start time), beside it
INFO_FILE = LOCK_FILE + '.info'


class WorkDirLockedError(ExpectedError, RuntimeError):
    """Another live training holds the work dir's lock.

    Attributes:
        where (str): the work dir.
        problem (str): one line naming the holder and what to do.
    """

    def __init__(self, where: str, problem: str) -> None:
        self.problem = problem
        super().__init__(where, problem)


def takes_work_dir_lock(launcher: str = 'none') -> bool:
    """Whether this process takes the work dir's lock: the one process of
    a non-distributed run, or global rank 0 of a distributed one.

    The rule: once a process group is initialised its rank decides. Before
    (tools/train.py locks before the Runner initialises it), a process is a
    distributed worker only if its ``launcher`` is not ``'none'`` (with
    ``'none'`` mmengine starts no process group, whatever the environment
    says) and ``WORLD_SIZE`` says more than one process; then ``RANK`` (the
    global rank torchrun sets) must be 0. So a stray ``RANK=1`` in the
    environment of a single-process run does not skip the lock.
    """
    dist = sys.modules.get('torch.distributed')  # no torch: no group
    if dist is not None and dist.is_available() and dist.is_initialized():
        return dist.get_rank() == 0
    if launcher == 'none':
        return True
    try:
        world_size = int(os.environ.get('WORLD_SIZE', '1'))
    except ValueError:
        world_size = 1
    return world_size <= 1 or os.environ.get('RANK', '0').strip() == '0'


class WorkDirLock:
    """``WORK_DIR/train.lock``: refuses a second training in a work dir.

    Use as a context manager, or :meth:`acquire` / :meth:`release`.

    Args:
        work_dir: the training's work dir (created if needed).
    """

    def __init__(self, work_dir: str) -> None:
        self.work_dir = work_dir
        self.path = osp.join(work_dir, LOCK_FILE)
        self.info_path = osp.join(work_dir, INFO_FILE)
        #: set by :meth:`acquire` when a killed holder's info was left
        self.stale: Optional[str] = None
        self._lock = filelock.FileLock(self.path, timeout=0)

    def _holder(self) -> dict:
        try:
            with open(self.info_path, encoding='utf-8') as f:
                holder = json.load(f)
            return holder if isinstance(holder, dict) else {}
        except (OSError, ValueError):
            return {}

    def acquire(self) -> 'WorkDirLock':
        """Take the lock, without waiting.

        Raises:
            WorkDirLockedError: another process holds it.
        """
        os.makedirs(self.work_dir, exist_ok=True)
        try:
            self._lock.acquire()
        except filelock.Timeout:
            holder = self._holder()
            pid, host = holder.get('pid', '?'), holder.get('host')
            where = f'pid {pid}' + (
                '' if host in (None, socket.gethostname()) else f' on {host}')
            raise WorkDirLockedError(
                self.work_dir,
                f'another training ({where}, started '
                f"{holder.get('started', '?')}) is using this work dir; "
                'wait for it to end or choose another --work-dir') from None
        left = self._holder()
        if isinstance(left.get('pid'), int) and left.get('host') in (
                None, socket.gethostname()) and not pid_alive(left['pid']):
            self.stale = (f"the previous training (pid {left['pid']}, no "
                          f'such process) ended without releasing '
                          f'{self.path}; the OS had freed its lock')
        info = dict(pid=os.getpid(), host=socket.gethostname(),
                    started=time.strftime('%Y-%m-%d %H:%M:%S'))
        atomic_write(self.info_path, json.dumps(info))
        return self

    def release(self, remove_lock_file: bool = False) -> None:
        """Release the lock (and remove the info file) if this holds it.

        Args:
            remove_lock_file: remove ``train.lock`` too, before unlocking
                (for a failed start that leaves a new work dir empty); a
                process that opened the old file meanwhile finds it
                unlinked and does not count as its holder.
        """
        if not self._lock.is_locked:
            return
        if self._holder().get('pid') == os.getpid():
            with contextlib.suppress(FileNotFoundError):
                os.remove(self.info_path)
        if remove_lock_file:
            with contextlib.suppress(FileNotFoundError):
                os.remove(self.path)
        self._lock.release()

    def __enter__(self) -> 'WorkDirLock':
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
