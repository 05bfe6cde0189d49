"""One-line errors for the command-line tools in ``tools/``.

An expected failure -- a missing, unreadable or unsafe file, an unknown
registry type, a bad ``--cfg-options`` entry, an invalid number, an output
that cannot be written -- prints one line on stderr,
``error: <file or field>: <what>``, and the tool exits with status 2, having
written no output file. Everything is checked before the work starts;
outputs are written through a temporary file that is renamed into place only
when complete (docs/reliability.md#bad-input, docs/tools.md).

How a tool adopts it::

    from skge_mm.utils import cli

    def parse_args(argv=None):
        parser = cli.ArgumentParser(description='...')   # argparse errors
        parser.add_argument('config')                     # become one line
        parser.add_argument('--batch-size', type=cli.positive_int,
                            default=1)
        parser.add_argument('--out')
        return parser.parse_args(argv)

    @cli.tool_main                      # or @cli.tool_main(return_code=True)
    def main(argv=None):
        args = parse_args(argv)
        cfg = cli.load_config(args.config, args.cfg_options)
        out = cli.check_output_file(args.out, '--out')    # before the work
        with cli.building(args.config):                   # unknown types
            model = MODELS.build(cfg.model)
        ...
        with cli.atomic_output(out) as tmp:               # no partial file
            write(tmp)

API:

* :class:`CLIError` ``(where, what)``: raise it for an expected failure.
* :func:`tool_main`: decorator of ``main(argv=None)``. It turns
  :class:`~skge_mm.utils.errors.ExpectedError` (:class:`CLIError`, and the
  domain errors deriving from it: checkpoint, leaderboard-file, dataset and
  resume errors, a work dir locked by another training, ...), unknown
  registry types and an ``OSError`` with a file name into the line above
  (:func:`expected_message`); then it raises :class:`CLIExit` (a
  ``SystemExit`` with code 2 whose ``str`` is the message; for a
  ``KeyError`` / ``ValueError`` it is an instance of that class too, so
  in-process callers that caught it keep working) or, with
  ``return_code=True`` (mains that return their exit status), returns 2.
  Anything else is a bug and keeps its traceback. :class:`CLIKeyError` is a
  :class:`CLIError` that is a ``KeyError``.
* :class:`ArgumentParser`: argparse with one-line errors
  (``error: --batch-size: must be an integer >= 1, got '0'``); its
  ``--cfg-options`` (mmengine's ``DictAction``) entries must be
  ``KEY=VALUE`` with a dotted key.
* argparse types: :func:`positive_int`, :func:`non_negative_int`,
  :func:`positive_float`, :func:`non_negative_float`,
  :func:`finite_float`, :func:`fraction`.
* checks: :func:`check_input_file`, :func:`check_input_dir`,
  :func:`check_output_file`, :func:`check_output_dir`,
  :func:`check_folder_name` (a name that stays inside its parent, e.g.
  ``--towns ../../x`` is refused), :func:`check_runner_numbers`.
* configs: :func:`load_config`, :func:`read_config`,
  :func:`merge_cfg_options`, :func:`building` (registry errors name the
  config), :func:`removing_new_entries` (what a failed start created in a
  folder is removed).
* :func:`atomic_output`: a temporary path renamed to the output on success.
"""
import argparse
import contextlib
import functools
import json
import math
import os
import os.path as osp
import re
import sys
import tempfile
from typing import Callable, Dict, Iterator, List, Optional

from .atomic_write import atomic_output  # noqa: F401  (the tools use it)
from .errors import EXIT_CODE, ExpectedError, one_line


class CLIError(ExpectedError):
    """An expected failure of a tool: ``error: <where>: <what>``."""


class CLIExit(SystemExit):
    """``SystemExit(2)`` whose ``str`` is the error message."""

    def __init__(self, message: str) -> None:
        super().__init__(EXIT_CODE)
        self.message = message

    def __str__(self) -> str:
        return self.message


class _CLIKeyExit(CLIExit, KeyError):
    """:class:`CLIExit` of a ``KeyError`` (callers catching it still do)."""


class _CLIValueExit(CLIExit, ValueError):
    """:class:`CLIExit` of a ``ValueError`` (callers catching it still do)."""


class CLIKeyError(CLIError, KeyError):
    """A :class:`CLIError` that is also a ``KeyError`` (e.g. unknown keys).

    Its exit is a ``KeyError`` too, so in-process callers of a tool's
    ``main`` that caught the ``KeyError`` keep working.
    """

    __str__ = Exception.__str__  # not KeyError's quoted repr


def print_report(table: str, report: Dict, as_json: bool) -> None:
    """A tool's result: the table on stdout, or with ``--json`` the table on
    stderr and ``report`` as indented JSON on stdout (nothing else there)."""
    if as_json:
        print(table, file=sys.stderr)
        print(json.dumps(report, indent=2))
    else:
        print(table)


def _first_sentence(err: BaseException, limit: int = 200) -> str:
    text = err.args[0] if isinstance(err, KeyError) and err.args else err
    text = one_line(text)
    return text[:limit] if text else type(err).__name__


# --------------------------------------------------------------------------
# exceptions → one line
# --------------------------------------------------------------------------

_REGISTRY = re.compile(r'(\S+) is not in the (\S+) registry')


def registry_message(err: BaseException) -> Optional[str]:
    """``unknown type 'X' ...`` for mmengine's unknown-type ``KeyError``."""
    if not isinstance(err, KeyError):
        return None
    text = str(err.args[0]) if err.args else ''
    match = _REGISTRY.search(text)
    if match is None:
        return None
    inside = re.findall(r'class `(\w+)` in ', text)
    where = f" (in {' > '.join(inside)})" if inside else ''
    return (f'unknown type {match.group(1)!r}{where}: not in the '
            f'{match.group(2)} registry; check the spelling, or import the '
            'module that registers it (custom_imports)')


def expected_message(err: BaseException) -> Optional[str]:
    """``<where>: <what>`` of an expected failure, ``None`` for a bug.

    Expected: an :class:`~skge_mm.utils.errors.ExpectedError`, mmengine's
    unknown-type ``KeyError`` (``config: unknown type ...``) and an
    ``OSError`` naming its file.
    """
    if isinstance(err, ExpectedError):
        return one_line(err)
    message = registry_message(err)
    if message is not None:
        return f'config: {message}'
    if isinstance(err, OSError) and err.filename:
        return one_line(f'{err.filename}: {err.strerror or err}')
    return None


def tool_main(func: Optional[Callable] = None, *, return_code: bool = False):
    """Decorate a tool's ``main(argv=None)`` (see the module docstring).

    Args:
        func: the main function (when used as ``@tool_main``).
        return_code: return 2 on an expected failure instead of raising
            :class:`CLIExit` (for mains that return their exit status).
    """

    def decorate(main: Callable) -> Callable:

        @functools.wraps(main)
        def wrapper(argv: Optional[List[str]] = None):
            try:
                return main(argv)
            except Exception as err:  # only expected ones are turned
                message = expected_message(err)
                if message is None:
                    raise
                print(f'error: {message}', file=sys.stderr, flush=True)
                if return_code:
                    return EXIT_CODE
                exit_type = (_CLIKeyExit if isinstance(err, KeyError) else
                             _CLIValueExit if isinstance(err, ValueError)
                             else CLIExit)
                raise exit_type(f'error: {message}') from None

        return wrapper

    return decorate(func) if func is not None else decorate


# --------------------------------------------------------------------------
# argparse
# --------------------------------------------------------------------------

_CFG_KEY = re.compile(r'^[A-Za-z_][\w-]*(\.[\w-]+)*$')


def _cfg_options_action(base):
    """mmengine's ``DictAction`` with each ``KEY=VALUE`` checked first."""

    class CfgOptionsAction(base):

        def __call__(self, parser, namespace, values, option_string=None):
            for item in values if isinstance(values, list) else [values]:
                key, sep, _ = str(item).partition('=')
                if not sep or not _CFG_KEY.match(key):
                    raise argparse.ArgumentError(
                        self, f'{item!r} is not KEY=VALUE with a dotted '
                        'config key, e.g. train_cfg.max_epochs=2')
            try:
                super().__call__(parser, namespace, values, option_string)
            except (ValueError, TypeError, AssertionError) as err:
                raise argparse.ArgumentError(
                    self, f'cannot parse {values!r}: '
                    f'{_first_sentence(err)}') from None

    return CfgOptionsAction


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line.

    ``error: <option>: <what>`` on stderr, then :class:`CLIExit` (status 2,
    as argparse). An argument using mmengine's ``DictAction`` (the
    ``--cfg-options`` of every tool) gets its entries checked.
    """

    def add_argument(self, *args, **kwargs):
        from mmengine.config import DictAction
        action = kwargs.get('action')
        if isinstance(action, type) and issubclass(action, DictAction):
            kwargs['action'] = _cfg_options_action(action)
        return super().add_argument(*args, **kwargs)

    def error(self, message: str):
        message = one_line(message)
        match = re.match(r'argument (\S+?): (.*)', message)
        required = re.match(r'the following arguments are required: (.*)',
                            message)
        unknown = re.match(r'unrecognized arguments: (.*)', message)
        if match:
            where = match.group(1).split('/')[-1]
            text = f'{where}: {match.group(2)}'
        elif required:
            text = f'{required.group(1)}: required (see --help)'
        elif unknown:
            text = f'{unknown.group(1)}: unrecognized argument (see --help)'
        else:
            text = f'{self.prog}: {message}'
        print(f'error: {text}', file=sys.stderr, flush=True)
        raise CLIExit(f'error: {text}')


def _number(text: str, kind: Callable, check: Callable[[float], bool],
            wanted: str):
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(
            f'must be {wanted}, got {text!r}') from None
    if kind is float and not math.isfinite(value) or not check(value):
        raise argparse.ArgumentTypeError(f'must be {wanted}, got {text!r}')
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _number(text, int, lambda v: v >= 1, 'an integer >= 1')


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _number(text, int, lambda v: v >= 0, 'an integer >= 0')


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _number(text, float, lambda v: v > 0, 'a finite number > 0')


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _number(text, float, lambda v: v >= 0, 'a finite number >= 0')


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    return _number(text, float, lambda v: True, 'a finite number')


def fraction(text: str) -> float:
    """argparse type: a number in [0, 1]."""
    return _number(text, float, lambda v: 0.0 <= v <= 1.0,
                   'a number in [0, 1]')


# --------------------------------------------------------------------------
# files and folders
# --------------------------------------------------------------------------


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


@contextlib.contextmanager
def removing_new_entries(folder: str) -> Iterator[None]:
    """On an exception, remove what was created in ``folder`` meanwhile.

    For the start of a run (e.g. mmengine's ``Runner`` creates
    ``WORK_DIR/<timestamp>/`` before it builds the model): a failed start
    leaves the folder as it was (and removes it if it did not exist).
    """
    existed = osp.isdir(folder)
    before = set(os.listdir(folder)) if existed else set()
    try:
        yield
    except BaseException:
        import shutil
        if osp.isdir(folder):
            for name in set(os.listdir(folder)) - before:
                path = osp.join(folder, name)
                if osp.isdir(path) and not osp.islink(path):
                    shutil.rmtree(path, ignore_errors=True)
                else:
                    with contextlib.suppress(OSError):
                        os.remove(path)
            if not existed:
                with contextlib.suppress(OSError):
                    os.rmdir(folder)
        raise


# --------------------------------------------------------------------------
# configs
# --------------------------------------------------------------------------


@contextlib.contextmanager
def read_config(path: str) -> Iterator[None]:
    """Errors while reading the config ``path`` → ``CLIError(path, ...)``."""
    check_input_file(path, 'config file')
    try:
        yield
    except CLIError:
        raise
    except Exception as err:  # a config is Python: anything can fail
        raise CLIError(path, f'cannot read the config: '
                       f'{type(err).__name__}: {_first_sentence(err)}'
                       ) from None


def merge_cfg_options(cfg, options: Optional[dict]) -> None:
    """``cfg.merge_from_dict(options)`` with one-line errors."""
    if not options:
        return
    try:
        cfg.merge_from_dict(options)
    except (KeyError, TypeError, ValueError, AttributeError,
            IndexError) as err:
        raise CLIError('--cfg-options', _first_sentence(err)) from None


def load_config(path: str, cfg_options: Optional[dict] = None):
    """``mmengine.Config.fromfile(path)`` plus ``--cfg-options``.

    Raises:
        CLIError: missing or unreadable file, a config that fails to
            execute, options that do not merge.
    """
    from mmengine.config import Config
    with read_config(path):
        cfg = Config.fromfile(path)
    merge_cfg_options(cfg, cfg_options)
    return cfg


@contextlib.contextmanager
def building(config: str) -> Iterator[None]:
    """An unknown registry type while building → ``CLIError(config, ...)``.

    Other exceptions pass unchanged.
    """
    try:
        yield
    except KeyError as err:
        message = registry_message(err)
        if message is None:
            raise
        raise CLIError(config, message) from None


def check_runner_numbers(cfg, source: str = 'config') -> None:
    """Batch sizes, worker counts and loop lengths of a runner config.

    ``<split>_dataloader.batch_size`` must be an integer >= 1,
    ``num_workers`` >= 0; ``train_cfg.max_epochs`` / ``max_iters`` /
    ``val_interval`` >= 1.

    Raises:
        CLIError: ``<field>: must be an integer >= N, got V (<source>)``.
    """
    def check(field: str, value, low: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or (
                value < low):
            raise CLIError(field, f'must be an integer >= {low}, got '
                           f'{value!r} ({source})')

    for split in ('train', 'val', 'test'):
        loader = cfg.get(f'{split}_dataloader')
        if not isinstance(loader, dict):
            continue
        if 'batch_size' in loader:
            check(f'{split}_dataloader.batch_size', loader['batch_size'], 1)
        if 'num_workers' in loader:
            check(f'{split}_dataloader.num_workers', loader['num_workers'],
                  0)
    loop = cfg.get('train_cfg')
    if isinstance(loop, dict):
        for key in ('max_epochs', 'max_iters', 'val_interval'):
            if key in loop:
                check(f'train_cfg.{key}', loop[key], 1)
