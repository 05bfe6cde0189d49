"""Config loading, CLI arguments and the run summary of tools/train.py and
tools/test.py."""
import argparse
import os
import os.path as osp
from typing import TYPE_CHECKING, Optional, Sequence

from skge_mm.utils import cli

if TYPE_CHECKING:
    from mmengine.config import Config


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
    cfg = cli.load_config(config, cfg_options)
    cfg.launcher = launcher
    if work_dir is not None:
        cfg.work_dir = work_dir
    elif cfg.get('work_dir', None) is None:
        cfg.work_dir = osp.join('./work_dirs',
                                osp.splitext(osp.basename(config))[0])
    cli.check_runner_numbers(cfg, config)
    return cfg


def add_runner_args(parser: argparse.ArgumentParser) -> None:
    """``--cfg-options``, ``--launcher`` and ``--local-rank``, as mmseg's."""
    parser.add_argument(
        '--cfg-options',
        nargs='+',
        action=cli.CfgOptionsAction,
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
