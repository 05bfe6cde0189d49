"""One atomic writer for every file the project writes.

Checkpoints, results files, route indexes, ONNX files, recordings and tool
outputs all go through :func:`atomic_write` (bytes or text in hand) or
:func:`atomic_output` (a writer that wants a path, such as ``cv2.imwrite``
or ``torch.onnx.export``). Either way the data goes to a temporary file
``.<name>.<pid>.tmp[<ext>]`` in the target's folder, is fsynced and renamed
over the target (atomic on POSIX), and the folder is fsynced: a reader, or a
process killed mid-write, never leaves a partial file behind. On failure the
temporary file is removed and the target keeps its old content.

Pure Python: importing it loads neither torch nor mmengine.
"""
import contextlib
import errno
import os
import os.path as osp
import re
from typing import Iterator, List, Union

#: ``.<name>.<pid>.tmp`` or ``.<stem>.<pid>.tmp<ext>``: a file being written
TMP_NAME = re.compile(r'^\.(?P<name>.+)\.(?P<pid>\d+)\.tmp(?P<ext>\.[^.]*)?$')


def fsync_dir(folder: str) -> None:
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


def _tmp_path(path: str, keep_ext: bool) -> str:
    folder, name = osp.split(osp.abspath(path))
    if keep_ext:  # writers such as cv2.imwrite choose the format by it
        stem, ext = osp.splitext(name)
        return osp.join(folder, f'.{stem}.{os.getpid()}.tmp{ext}')
    return osp.join(folder, f'.{name}.{os.getpid()}.tmp')


def atomic_write(path: str, data: Union[bytes, str],
                 encoding: str = 'utf-8') -> None:
    """Write ``data`` (bytes, or text in ``encoding``) to ``path`` atomically.

    Creates the folder if needed.
    """
    if isinstance(data, str):
        data = data.encode(encoding)
    folder = osp.dirname(osp.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = _tmp_path(path, keep_ext=False)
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
    fsync_dir(folder)


@contextlib.contextmanager
def atomic_output(path: str) -> Iterator[str]:
    """A temporary path next to ``path`` (same extension), renamed to it
    when the block ends without an exception.

    On an exception the temporary file, and any folder this created, is
    removed and ``path`` keeps its old content. A block that writes nothing
    leaves ``path`` as it was.
    """
    folder = osp.dirname(osp.abspath(path))
    created = []
    probe = folder
    while not osp.exists(probe):
        created.append(probe)
        probe = osp.dirname(probe)
    os.makedirs(folder, exist_ok=True)
    tmp = _tmp_path(path, keep_ext=True)
    try:
        yield tmp
        if osp.exists(tmp):
            with open(tmp, 'rb+') as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
            fsync_dir(folder)
    finally:
        if osp.lexists(tmp):
            os.remove(tmp)
        if not osp.exists(path):
            for made in created:  # innermost first
                with contextlib.suppress(OSError):
                    os.rmdir(made)


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists on this host."""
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


def remove_stale_tmp_files(folder: str) -> List[str]:
    """Remove the temporary files of writers whose process is gone.

    Returns:
        The removed paths.
    """
    removed = []
    if not osp.isdir(folder):
        return removed
    for name in os.listdir(folder):
        match = TMP_NAME.match(name)
        if match and not pid_alive(int(match.group('pid'))):
            path = osp.join(folder, name)
            with contextlib.suppress(OSError):
                os.remove(path)
                removed.append(path)
    return removed
