"""One atomic writer for every file the project writes.

Checkpoints, results files, route indexes, ONNX files, recordings and tool
outputs all go through :func:`atomic_write` (bytes or text in hand) or
:func:`atomic_output` (a writer that wants a path, such as ``cv2.imwrite``
or ``torch.onnx.export``); a folder written whole (a generated town) goes
through :func:`atomic_folder`. Either way the data goes to a temporary file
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
import shutil
from typing import Iterator, List, Optional, Union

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
                 encoding: str = 'utf-8', mode: Optional[int] = None) -> None:
    """Write ``data`` (bytes, or text in ``encoding``) to ``path`` atomically.

    Creates the folder if needed. ``mode`` (e.g. ``0o600`` for a secret):
    the file's permissions from its creation on, whatever the umask; None
    keeps ``open``'s default.
    """
    if isinstance(data, str):
        data = data.encode(encoding)
    folder = osp.dirname(osp.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = _tmp_path(path, keep_ext=False)
    try:
        if mode is None:
            f = open(tmp, 'wb')
        else:
            f = os.fdopen(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL,
                                  mode), 'wb')
            os.chmod(tmp, mode)  # the umask may have narrowed it further
        with f:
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


@contextlib.contextmanager
def atomic_folder(path: str, overwrite: bool = False) -> Iterator[str]:
    """A temporary folder ``.<name>.<pid>.tmp`` next to ``path`` that takes
    the place of ``path`` whole when the block ends without an exception.

    A reader sees the old folder or the new one, never a mix of the two
    (readers that skip dot names, as the dataset index does, never see the
    temporary ones). Replacing renames the old folder aside to
    ``.<name>.<pid>.old``, the new one to ``path``, then removes the old
    one; a process killed between the two renames leaves the old folder
    aside, and the next ``atomic_folder`` of ``path`` puts it back before
    anything else. It also removes the temporary folders of writers whose
    process is gone. On an exception the temporary folder is removed and
    ``path`` is left as it was. Files inside are not fsynced one by one:
    this guards against a killed process, not a power cut.

    Raises:
        FileExistsError: ``path`` exists and is not an empty folder while
            ``overwrite`` is False (checked before the block and again at
            the rename, e.g. when another process wrote it meanwhile).
    """
    parent, name = osp.split(osp.abspath(path))
    path = osp.join(parent, name)
    os.makedirs(parent, exist_ok=True)
    aside = re.compile(rf'^\.{re.escape(name)}\.(\d+)\.(tmp|old)$')
    for entry in sorted(os.listdir(parent)):  # a killed writer's leftovers
        match = aside.match(entry)
        if match and not pid_alive(int(match.group(1))):
            stale = osp.join(parent, entry)
            if match.group(2) == 'old' and not osp.lexists(path):
                os.rename(stale, path)
            else:
                _remove_tree(stale)

    if folder_taken(path) and not overwrite:
        raise FileExistsError(errno.EEXIST, _EXISTS, path)
    tmp = osp.join(parent, f'.{name}.{os.getpid()}.tmp')
    old = osp.join(parent, f'.{name}.{os.getpid()}.old')
    _remove_tree(tmp)
    os.mkdir(tmp)
    try:
        yield tmp
        if not folder_taken(path):
            os.rename(tmp, path)  # over an empty folder, or none
        elif not overwrite:
            raise FileExistsError(errno.EEXIST, _EXISTS, path)
        else:
            os.rename(path, old)
            try:
                os.rename(tmp, path)
            except BaseException:
                os.rename(old, path)
                raise
        fsync_dir(parent)
        _remove_tree(old)
    finally:
        _remove_tree(tmp)


_EXISTS = 'exists and is not an empty folder (overwrite=True replaces it)'


def folder_taken(path: str) -> bool:
    """Whether ``path`` exists and is not an empty folder (what
    :func:`atomic_folder` replaces only with ``overwrite``)."""
    return osp.lexists(path) and not (
        osp.isdir(path) and not osp.islink(path) and not os.listdir(path))


def _remove_tree(path: str) -> None:
    """Remove a folder tree, or a file or link, if it exists."""
    if osp.isdir(path) and not osp.islink(path):
        shutil.rmtree(path, ignore_errors=True)
    elif osp.lexists(path):
        with contextlib.suppress(OSError):
            os.remove(path)
