"""Train a model from a config (shaped like mmsegmentation's tools/train.py).

    python tools/train.py CONFIG [--work-dir DIR] [--resume] [--amp]
        [--cfg-options key=value ...] [--launcher none|pytorch]

One training per work dir: an OS lock on ``WORK_DIR/train.lock`` refuses a
second one (a killed run's lock is freed by the OS). ``--resume``
continues from the checkpoint ``WORK_DIR/last_checkpoint`` names, or from the
newest loadable one when that is truncated or corrupt, and says so
(docs/reliability.md#checkpoints). Expected failures print one line
``error: <file or field>: <what>`` and exit with status 2.
"""
import logging
import os
import os.path as osp

from mmengine.config import Config
from mmengine.logging import print_log

from skge_mm.utils import cli
from skge_mm.utils.runner_config import (add_runner_args, format_run_summary,
                                         load_runner_config, parse_runner_args)


def parse_args(argv=None):
    """Parse ``argv`` (default: the command line)."""
    parser = cli.ArgumentParser(description='Train a driving model')
    parser.add_argument('config', help='train config file path')
    parser.add_argument('--work-dir', help='the dir to save logs and models')
    parser.add_argument(
        '--resume',
        action='store_true',
        default=False,
        help='resume from the latest loadable checkpoint in the work_dir')
    parser.add_argument(
        '--amp',
        action='store_true',
        default=False,
        help='enable automatic mixed precision training (needs a GPU)')
    add_runner_args(parser)
    return parse_runner_args(parser, argv)


def enable_amp(cfg: Config) -> None:
    """Switch the optimizer wrapper to mmengine's AmpOptimWrapper."""
    import torch
    if not torch.cuda.is_available():
        raise cli.CLIError(
            '--amp', 'needs a CUDA device (mmengine\'s AmpOptimWrapper); '
            'this machine has none. Train in float32, or on a GPU.')
    optim_wrapper = cfg.optim_wrapper.type
    if optim_wrapper == 'AmpOptimWrapper':
        print_log('AMP training is already enabled in your config.',
                  logger='current', level=logging.WARNING)
        return
    if optim_wrapper != 'OptimWrapper':
        raise cli.CLIError('--amp', f'only supported with OptimWrapper, but '
                           f'{cfg.filename} sets optim_wrapper.type='
                           f'{optim_wrapper!r}')
    cfg.optim_wrapper.type = 'AmpOptimWrapper'
    cfg.optim_wrapper.loss_scale = 'dynamic'


def choose_resume_checkpoint(cfg: Config) -> list:
    """Set ``cfg.load_from`` to the checkpoint ``--resume`` continues from.

    Only when the config names none; see ``find_resume_checkpoint``.
    Returns the notes to log (a fallback from a broken latest checkpoint).

    Raises:
        ResumeError: checkpoints exist but none loads.
    """
    if cfg.get('load_from'):
        return []
    hook = (cfg.get('default_hooks') or {}).get('checkpoint') or {}
    out_dir = hook.get('out_dir')
    if out_dir:
        out_dir = osp.join(out_dir, osp.basename(
            osp.normpath(cfg.work_dir)))
    from skge_mm.engine.resume_discovery import find_resume_checkpoint
    choice = find_resume_checkpoint(cfg.work_dir, out_dir)
    if choice.path is not None:
        cfg.load_from = choice.path
    return choice.notes


@cli.tool_main
def main(argv=None):
    """Train as the command line (or ``argv``) says; returns the Runner."""
    args = parse_args(argv)
    from mmengine.registry import RUNNERS
    from mmengine.runner import Runner

    from skge_mm.engine.work_dir_lock import WorkDirLock, takes_work_dir_lock
    cfg = load_runner_config(args.config, args.work_dir, args.cfg_options,
                             args.launcher)
    if args.amp:
        enable_amp(cfg)
    cli.check_output_dir(cfg.work_dir, '--work-dir')
    cfg.resume = args.resume

    existed = osp.isdir(cfg.work_dir)
    lock = (WorkDirLock(cfg.work_dir) if takes_work_dir_lock(args.launcher)
            else None)
    if lock is not None:
        lock.acquire()  # before anything is written into the work dir
    try:
        with cli.removing_new_entries(cfg.work_dir):
            notes = choose_resume_checkpoint(cfg) if args.resume else []
            with cli.building(args.config):
                runner = (Runner.from_cfg(cfg) if 'runner_type' not in cfg
                          else RUNNERS.build(cfg))
    except BaseException:
        if lock is not None:
            lock.release(remove_lock_file=not existed)
        if not existed and osp.isdir(cfg.work_dir):
            try:
                os.rmdir(cfg.work_dir)  # only if the failed start left none
            except OSError:
                pass
        raise
    try:
        if lock is not None and lock.stale:
            runner.logger.warning(lock.stale)
        for note in notes:
            runner.logger.warning(note)
        runner.logger.info(
            format_run_summary(cfg, world_size=runner.world_size))
        with cli.building(args.config):
            runner.train()
    finally:
        if lock is not None:
            lock.release()
    return runner


if __name__ == '__main__':
    main()
