"""Configs of the tools: loading with one-line errors, the runner's
arguments, the start of a run and its summary.

* :func:`load_config` (``Config.fromfile`` plus ``--cfg-options``),
  :func:`read_config`, :func:`merge_cfg_options`, :func:`building` (an
  unknown registry type names the config, :func:`registry_message`),
  :func:`check_runner_numbers`: every failure is a :class:`CLIError`
  ``<file or field>: <what>``;
* tools/train.py and tools/test.py: :func:`load_runner_config`,
  :func:`add_runner_args` / :func:`parse_runner_args`,
  :func:`removing_new_entries` (a failed start leaves the work dir as it
  was), :func:`format_run_summary`.

mmengine is imported only when a function needs it, so a tool that imports
``cli`` (which re-exports the loaders) starts fast.
"""
import argparse
import contextlib
import os
import os.path as osp
import re
from typing import TYPE_CHECKING, Iterator, Optional, Sequence

from .errors import CLIError, first_sentence
from .path_checks import check_input_file

if TYPE_CHECKING:  # pragma: no cover
    from mmengine.config import Config


_CFG_KEY = re.compile(r'^[A-Za-z_][\w-]*(\.[\w-]+)*$')


class CfgOptionsAction(argparse.Action):
    """``--cfg-options KEY=VALUE ...``: mmengine's ``DictAction`` (imported
    only when the option is used), with each entry checked first."""

    def __call__(self, parser, namespace, values, option_string=None):
        from mmengine.config import DictAction
        for item in values if isinstance(values, list) else [values]:
            key, sep, _ = str(item).partition('=')
            if not sep or not _CFG_KEY.match(key):
                raise argparse.ArgumentError(
                    self, f'{item!r} is not KEY=VALUE with a dotted '
                    'config key, e.g. train_cfg.max_epochs=2')
        parse = DictAction(self.option_strings, self.dest, nargs=self.nargs)
        try:
            parse(parser, namespace, values, option_string)
        except (ValueError, TypeError, AssertionError) as err:
            raise argparse.ArgumentError(
                self, f'cannot parse {values!r}: '
                f'{first_sentence(err)}') from None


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
            "module that registers it (custom_imports; skge_mm's is "
            "'skge_mm.registration')")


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
                       f'{type(err).__name__}: {first_sentence(err)}'
                       ) from None


def merge_cfg_options(cfg, options: Optional[dict]) -> None:
    """``cfg.merge_from_dict(options)`` with one-line errors."""
    if not options:
        return
    try:
        cfg.merge_from_dict(options)
    except (KeyError, TypeError, ValueError, AttributeError,
            IndexError) as err:
        raise CLIError('--cfg-options', first_sentence(err)) from None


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


def load_runner_config(config: str,
                       work_dir: Optional[str] = None,
                       cfg_options: Optional[dict] = None,
                       launcher: str = 'none') -> 'Config':
    """Read ``config``, apply ``--cfg-options`` and the work-dir priority.

    The work dir is the CLI's ``work_dir`` if given, else the config's
    (after the options), else ``./work_dirs/<config name>`` (mmseg's rule).
    Batch sizes, worker counts and loop lengths are checked.

    Raises:
        CLIError: a missing or unreadable config, options that do not
            merge, an invalid number (one-line ``error: <field>: <what>``).
    """
    cfg = load_config(config, cfg_options)
    cfg.launcher = launcher
    if work_dir is not None:
        cfg.work_dir = work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs',
                                osp.splitext(osp.basename(config))[0])
    check_runner_numbers(cfg, config)
    return cfg


def add_runner_args(parser: argparse.ArgumentParser) -> None:
    """``--cfg-options``, ``--launcher`` and ``--local-rank``, as mmseg's."""
    parser.add_argument(
        '--cfg-options',
        nargs='+',
        action=CfgOptionsAction,
        help='override settings in the config, e.g. '
        'train_cfg.max_epochs=2 "model.bev_encoder.backbone.arch=base"')
    parser.add_argument(
        '--launcher',
        choices=['none', 'pytorch'],
        default='none',
        help='job launcher')
    # torch.distributed.launch passes --local-rank; torchrun sets LOCAL_RANK
    parser.add_argument('--local_rank', '--local-rank', type=int, default=0)


def parse_runner_args(parser: argparse.ArgumentParser,
                      argv: Optional[Sequence[str]] = None
                      ) -> argparse.Namespace:
    """Parse ``argv`` (default: ``sys.argv[1:]``), and export ``LOCAL_RANK``
    for the launcher when it is unset."""
    args = parser.parse_args(argv)
    if 'LOCAL_RANK' not in os.environ:
        os.environ['LOCAL_RANK'] = str(args.local_rank)
    return args


def _dataset_summary(dataset: dict) -> str:
    """``type at data_root, N routes`` of a dataset config (wrappers too)."""
    inner = dataset.get('dataset') or (dataset.get('datasets') or [None])[0]
    if 'routes' not in dataset and isinstance(inner, dict):
        return f"{dataset.get('type')} of {_dataset_summary(inner)}"
    text = str(dataset.get('type'))
    if dataset.get('data_root') is not None:
        text += f" at {dataset['data_root']}"
    routes = dataset.get('routes')
    if routes is not None:
        routes = [routes] if isinstance(routes, str) else list(routes)
        text += f", {len(routes)} route{'s' if len(routes) != 1 else ''}"
        if len(routes) <= 3:
            text += f" ({', '.join(map(str, routes))})"
    return text


def format_run_summary(cfg: 'Config',
                       splits: Sequence[str] = ('train', 'val', 'test'),
                       schedule: bool = True,
                       world_size: int = 1) -> str:
    """A few lines saying which data and which schedule a run uses.

    One line per split in ``splits`` whose ``<split>_dataloader`` the config
    has (dataset type, data_root, number of route folders, batch size), then,
    with ``schedule``, the train loop (max epochs / iters, validation
    interval), the optimizer (type, lr, weight decay, optimizer wrapper), the
    lr schedulers and early stopping. A ``load_from`` checkpoint is named.
    tools/train.py and tools/test.py log it right after the Runner is built.

    Args:
        cfg: the run's config (after ``--cfg-options``).
        splits: which of ``'train'``, ``'val'``, ``'test'`` to describe.
        schedule: add the schedule lines (training only).
        world_size: number of processes; the batch size is per process.

    Returns:
        The summary, lines joined by newlines, starting with ``Run summary``.
    """
    lines = [f'Run summary of {cfg.filename}:']
    for split in splits:
        loader = cfg.get(f'{split}_dataloader')
        if not loader:
            continue
        batch = loader.get('batch_size')
        text = f'batch {batch}'
        if world_size > 1:
            text += (f' per process x {world_size} processes '
                     f'({batch * world_size} in all)')
        dataset = _dataset_summary(loader.get('dataset') or {})
        lines.append(f"  {split + ' data:':11s} {dataset}, {text}")
    if cfg.get('load_from'):
        lines.append(f'  load_from:  {cfg.load_from}')
    if not schedule:
        return '\n'.join(lines)
    loop = cfg.get('train_cfg') or {}
    if 'max_iters' in loop:
        text = f"max_iters {loop['max_iters']}"
    else:
        text = f"max_epochs {loop.get('max_epochs')}"
    text = f"{loop.get('type', 'EpochBasedTrainLoop')}, {text}"
    if cfg.get('val_dataloader') and 'val_interval' in loop:
        every = loop['val_interval']
        unit = 'iteration' if 'max_iters' in loop else 'epoch'
        text += f", validate every {every} {unit}{'s' * (every != 1)}"
    lines.append(f'  schedule:   {text}')
    wrapper = cfg.get('optim_wrapper') or {}
    optimizer = wrapper.get('optimizer') or {}
    text = f"{optimizer.get('type')} lr {optimizer.get('lr')}"
    if 'weight_decay' in optimizer:
        text += f", weight_decay {optimizer['weight_decay']}"
    lines.append(f"  optimizer:  {text} ({wrapper.get('type')})")
    schedulers = cfg.get('param_scheduler') or []
    if isinstance(schedulers, dict):
        schedulers = [schedulers]
    text = ', '.join(str(s.get('type')) for s in schedulers) or 'constant'
    for hook in cfg.get('custom_hooks') or []:
        if hook.get('type') == 'EarlyStoppingHook':
            text += (f"; early stop after {hook.get('patience')} epochs "
                     f"without a better {hook.get('monitor')}")
    lines.append(f'  lr:         {text}')
    return '\n'.join(lines)
