"""Train a model from a config (shaped like mmsegmentation's tools/train.py).

    python tools/train.py CONFIG [--work-dir DIR] [--resume] [--amp]
        [--cfg-options key=value ...] [--launcher none|pytorch]
"""
import argparse
import logging

from mmengine.config import Config
from mmengine.logging import print_log
from mmengine.registry import RUNNERS
from mmengine.runner import Runner

from skge_mm.utils.runner_config import (add_runner_args, format_run_summary,
                                         load_runner_config, parse_runner_args)


def parse_args(argv=None):
    """Parse ``argv`` (default: the command line)."""
    parser = argparse.ArgumentParser(description='Train a driving model')
    parser.add_argument('config', help='train config file path')
    parser.add_argument('--work-dir', help='the dir to save logs and models')
    parser.add_argument(
        '--resume',
        action='store_true',
        default=False,
        help='resume from the latest checkpoint in the work_dir')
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
        raise SystemExit(
            '--amp needs a CUDA device (mmengine\'s AmpOptimWrapper); this '
            'machine has none. Train in float32, or on a GPU.')
    optim_wrapper = cfg.optim_wrapper.type
    if optim_wrapper == 'AmpOptimWrapper':
        print_log('AMP training is already enabled in your config.',
                  logger='current', level=logging.WARNING)
        return
    if optim_wrapper != 'OptimWrapper':
        raise SystemExit(f'--amp is only supported with OptimWrapper, but '
                         f'{cfg.filename} sets optim_wrapper.type='
                         f'{optim_wrapper!r}.')
    cfg.optim_wrapper.type = 'AmpOptimWrapper'
    cfg.optim_wrapper.loss_scale = 'dynamic'


def main(argv=None):
    """Train as the command line (or ``argv``) says; returns the Runner."""
    args = parse_args(argv)
    cfg = load_runner_config(args.config, args.work_dir, args.cfg_options,
                             args.launcher)
    if args.amp:
        enable_amp(cfg)
    cfg.resume = args.resume

    runner = (Runner.from_cfg(cfg)
              if 'runner_type' not in cfg else RUNNERS.build(cfg))
    runner.logger.info(format_run_summary(cfg, world_size=runner.world_size))
    runner.train()
    return runner


if __name__ == '__main__':
    main()
