"""Evaluate a checkpoint on a config's test split (shaped like mmseg's).

    python tools/test.py CONFIG CHECKPOINT [--work-dir DIR] [--out FILE.json]
        [--cfg-options key=value ...] [--launcher none|pytorch]

Logs a progress line with an ETA every ``default_hooks.logger.interval``
test iterations (5 in the model configs: ``Epoch(test) [5/75]  eta: ...``,
docs/training.md#progress), then the metrics, and writes the metrics as
JSON (default: <work_dir>/test_metrics.json). The checkpoint must fit the
config's model exactly (every key and shape): one of another architecture
is an error naming the first mismatched keys. Expected
failures print one line ``error: <file or field>: <what>`` and exit with
status 2, before any work and without leaving an output file.
"""
import json
import os.path as osp

from skge_mm.utils import cli
from skge_mm.utils.runner_config import (add_runner_args, format_run_summary,
                                         load_runner_config, parse_runner_args)


def parse_args(argv=None):
    """Parse ``argv`` (default: the command line)."""
    parser = cli.ArgumentParser(description='Test a driving model')
    parser.add_argument('config', help='test config file path')
    parser.add_argument('checkpoint', help='checkpoint file')
    parser.add_argument('--work-dir', help='the dir to save logs and metrics')
    parser.add_argument(
        '--out',
        help='metrics JSON path (default: WORK_DIR/test_metrics.json)')
    add_runner_args(parser)
    return parse_runner_args(parser, argv)


def _jsonable(value):
    """Metric values as plain JSON numbers / lists / dicts."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


@cli.tool_main
def main(argv=None):
    """Test as the command line (or ``argv``) says; returns the metrics."""
    args = parse_args(argv)
    cfg = load_runner_config(args.config, args.work_dir, args.cfg_options,
                             args.launcher)
    missing = [key for key in ('test_dataloader', 'test_cfg', 'test_evaluator')
               if not cfg.get(key)]
    if missing:
        raise cli.CLIError(args.config, f"no {', '.join(missing)}: nothing "
                           'to test')
    from mmengine.registry import RUNNERS
    from mmengine.runner import Runner

    from skge_mm.apis.checkpoint_loading import (load_checkpoint_strict,
                                                 read_checkpoint)
    read_checkpoint(args.checkpoint)  # missing / truncated / unsafe: now
    out = args.out or osp.join(cfg.work_dir, 'test_metrics.json')
    cli.check_output_file(out, '--out')
    cli.check_output_dir(cfg.work_dir, '--work-dir')
    # the checkpoint is loaded strictly below, not by the Runner (which
    # would load one of another architecture with strict=False)
    cfg.load_from = None
    # mmengine's EarlyStoppingHook.before_run reads runner.train_loop, which
    # would build the training split (and index or generate its data) only
    # to test: it has nothing to do here.
    cfg.custom_hooks = [
        hook for hook in cfg.get('custom_hooks', [])
        if hook.get('type') != 'EarlyStoppingHook'
    ]

    with cli.removing_new_entries(cfg.work_dir):
        with cli.building(args.config):
            runner = (Runner.from_cfg(cfg)
                      if 'runner_type' not in cfg else RUNNERS.build(cfg))
        load_checkpoint_strict(runner.model, args.checkpoint,
                               owner=args.config)
    runner.logger.info(f'Load checkpoint from {args.checkpoint} (strict)')
    cfg.load_from = args.checkpoint  # named in the summary
    runner.logger.info(
        format_run_summary(cfg, splits=('test', ), schedule=False,
                           world_size=runner.world_size))
    with cli.building(args.config):
        metrics = runner.test()
    if runner.rank == 0:
        with cli.atomic_output(out) as tmp:
            with open(tmp, 'w') as f:
                json.dump(_jsonable(metrics), f, indent=2)
        runner.logger.info(f'metrics written to {out}')
    return metrics


if __name__ == '__main__':
    main()
