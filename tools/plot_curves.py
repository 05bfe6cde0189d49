"""Plot training and validation curves of an mmengine run to a PNG.

    python tools/plot_curves.py WORK_DIR [--out curves.png]
        [--keys loss,driving/val_total_loss driving/wp_mae ...]

WORK_DIR is a work dir (its newest ``<timestamp>/vis_data/scalars.json`` is
read), one run folder, or a ``scalars.json`` file. Each ``--keys`` entry is
one subplot; comma-separated keys share it. Without ``--keys``: the training
loss with the validation total loss, the per-task training losses, and each
headline validation metric. Training curves are solid, validation curves
dashed with markers, all against the training iteration (validation at the
end of its epoch). ``--list`` prints the keys found.
"""
import argparse
import os.path as osp
from typing import List, Optional

from mmengine.logging import print_log

from skge_mm.utils import cli
from skge_mm.visualization.training_curves import (collect_curves,
                                                   default_groups,
                                                   find_scalars_file,
                                                   plot_curves, read_scalars)


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('work_dir',
                        help='work dir, run folder or scalars.json')
    parser.add_argument('--out', default=None,
                        help='output PNG (default: WORK_DIR/curves.png)')
    parser.add_argument('--keys', nargs='+', default=None,
                        help='subplots: keys, comma-separated to overlay')
    parser.add_argument('--list', action='store_true',
                        help='print the scalar keys and exit')
    return parser.parse_args(argv)


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> str:
    args = parse_args(argv)
    if not osp.exists(args.work_dir):
        raise cli.CLIError(args.work_dir, 'not found')
    try:
        path = find_scalars_file(args.work_dir)
    except FileNotFoundError as err:
        raise cli.CLIError(args.work_dir, cli.one_line(err).replace(
            f' under {args.work_dir}', '')) from None
    cli.check_input_file(path, 'scalars file')
    try:
        curves = collect_curves(*read_scalars(path))
    except ValueError as err:  # names the file and line
        text = cli.one_line(err).replace(f'{path}: ', '', 1)
        raise cli.CLIError(path, text) from None
    if args.list:
        for key, curve in curves.items():  # a listing for the terminal
            kind = 'val' if curve.validation else 'train'
            print(f'{kind:5s} {key} ({len(curve.steps)} points)')
        return path
    groups = ([k.split(',') for k in args.keys]
              if args.keys else default_groups(curves))
    missing = sorted({k for group in groups for k in group} - set(curves))
    if missing:
        raise cli.CLIKeyError('--keys', f'no scalar {missing} in {path}; '
                              f'known: {sorted(curves)}')
    if not groups:
        raise cli.CLIError(path, 'no curves to plot')
    out = args.out or osp.join(
        args.work_dir if osp.isdir(args.work_dir) else osp.dirname(path),
        'curves.png')
    cli.check_output_file(out, '--out')
    run = osp.basename(osp.dirname(osp.dirname(osp.abspath(path))))
    image = plot_curves(curves, groups, title=f'{args.work_dir} ({run})')
    with cli.atomic_output(out) as tmp:
        from skge_mm.visualization.driving_panel import save_png
        save_png(image, tmp)
    print_log(f'curves of {path} written to {out}', logger='current')
    return out


if __name__ == '__main__':
    main()
