"""Checks of the files and folders a tool reads and writes, made before
the work starts.

Each returns the path it checked, or raises :class:`CLIError` naming the
path (or the option) and what is wrong in one line, e.g.
``error: --out a_file/m.json: cannot create it: a_file is not a folder``
(docs/reliability.md#bad-input). Pure Python.
"""
import os
import os.path as osp
import tempfile
from typing import Optional

from .errors import CLIError


def check_input_file(path: str, what: str = 'file') -> str:
    """``path`` exists, is a file and can be read; returns it.

    Raises:
        CLIError: ``<path>: <what> not found`` / ``is a directory`` /
            ``not readable``.
    """
    if not path:
        raise CLIError(what, 'empty path')
    if not osp.exists(path):
        raise CLIError(path, f'{what} not found')
    if osp.isdir(path):
        raise CLIError(path, f'is a directory, not a {what}')
    try:
        with open(path, 'rb') as f:
            f.read(1)
    except OSError as err:
        raise CLIError(path, f'{what} not readable ({err.strerror})') from None
    return path


#: the CHECKPOINT argument of the tools that means "random initial weights"
NO_CHECKPOINT = 'none'


def checkpoint_or_none(text: Optional[str],
                       what: str = 'checkpoint') -> Optional[str]:
    """A tool's CHECKPOINT argument: None for ``none`` (any case) or None
    (random weights), else the file, checked by :func:`check_input_file`.
    """
    if text is None or text.lower() == NO_CHECKPOINT:
        return None
    return check_input_file(text, what)


def check_input_dir(path: str, what: str = 'folder') -> str:
    """``path`` is an existing, listable folder; returns it."""
    if not path:
        raise CLIError(what, 'empty path')
    if not osp.exists(path):
        raise CLIError(path, f'{what} not found')
    if not osp.isdir(path):
        raise CLIError(path, f'not a folder ({what})')
    try:
        os.listdir(path)
    except OSError as err:
        raise CLIError(path, f'{what} not readable ({err.strerror})') from None
    return path


def _writable_ancestor(folder: str, where: str) -> None:
    """The nearest existing ancestor of ``folder`` must take new files."""
    probe = osp.abspath(folder)
    while not osp.exists(probe):
        parent = osp.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not osp.isdir(probe):
        raise CLIError(where, f'cannot create it: {probe} is not a folder')
    try:
        fd, tmp = tempfile.mkstemp(prefix='.write-probe-', dir=probe)
        os.close(fd)
        os.remove(tmp)
    except OSError as err:
        raise CLIError(where, f'cannot write into {probe} '
                       f'({err.strerror})') from None


def check_output_file(path: str, field: str = '--out') -> str:
    """The file ``path`` can be created or replaced; returns it.

    Checks the nearest existing folder by creating and removing a probe
    file, so a read-only or missing location fails before the work.

    Raises:
        CLIError: ``<field> <path>: ...``.
    """
    if not path:
        raise CLIError(field, 'empty path')
    where = f'{field} {path}'
    if osp.isdir(path):
        raise CLIError(where, 'is a folder, expected a file path')
    if osp.exists(path) and not os.access(path, os.W_OK):
        raise CLIError(where, 'exists and is not writable')
    _writable_ancestor(osp.dirname(osp.abspath(path)), where)
    return path


def check_output_dir(path: str, field: str = '--out') -> str:
    """The folder ``path`` exists or can be created and takes new files."""
    if not path:
        raise CLIError(field, 'empty path')
    where = f'{field} {path}'
    if osp.exists(path) and not osp.isdir(path):
        raise CLIError(where, 'exists and is not a folder')
    _writable_ancestor(path, where)
    return path


def check_folder_name(base: str, name: str, field: str) -> str:
    """``name`` is one folder name, so ``base/name`` stays inside ``base``.

    Raises:
        CLIError: absolute paths, ``..``, separators, or a symlink leading
            out of ``base``.
    """
    bad = (not name or name in (os.curdir, os.pardir) or osp.isabs(name)
           or '/' in name or os.sep in name or '\0' in name
           or (os.altsep and os.altsep in name))
    if not bad and osp.lexists(osp.join(base, name)):
        inside = osp.realpath(osp.join(base, name))
        bad = osp.dirname(inside) != osp.realpath(base)
    if bad:
        raise CLIError(field, f'{name!r} is not a folder name inside {base} '
                       "(no '/', '..' or absolute paths)")
    return name
