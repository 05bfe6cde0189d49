"""Convert the authors' released x13 / SKGE-Swin checkpoints for skge_mm.

Usage::

    python tools/convert_checkpoint.py SRC DST --from {x13,skgeswin}
    python tools/convert_checkpoint.py SRC DST --to {x13,skgeswin}

``--from``: SRC is the authors' checkpoint (their ``best_model.pth``: a bare
state dict, also one under ``state_dict`` / ``model`` or with a
``module.`` prefix); DST is an skge_mm checkpoint of the config (default
``configs/x13/x13_authors.py`` / ``configs/skge/swin-t_s14_bev_authors.py``)
for ``tools/test.py CONFIG DST`` and the closed-loop / CARLA evaluation.
``--to``: the reverse, lossless (SKGE-Swin's unused classifier comes back
from the entry ``authors_unused`` that ``--from`` stores); DST is a bare
state dict as the authors save it.

Keys and shapes are checked against the model the config builds: unknown,
leftover or missing keys and shape mismatches are errors listing them.
Files load with ``weights_only=True``: a pickle that would run code is
refused. DST is written through a temporary file; expected failures print one
line ``error: <file>: <what>`` and exit with status 2, leaving no output.
See docs/tools.md.
"""
import argparse
import sys
from collections import OrderedDict
from pathlib import Path
from typing import List, Optional

from skge_mm.utils import cli

REPO = Path(__file__).resolve().parents[1]
#: the config each of the authors' models converts into by default
DEFAULT_CONFIGS = {
    'x13': REPO / 'configs/x13/x13_authors.py',
    'skgeswin': REPO / 'configs/skge/swin-t_s14_bev_authors.py',
}
#: checkpoint entry holding the authors' tensors their forward never reads
UNUSED_ENTRY = 'authors_unused'


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1])
    parser.add_argument('src', help='input checkpoint')
    parser.add_argument('dst', help='output file')
    way = parser.add_mutually_exclusive_group(required=True)
    formats = tuple(DEFAULT_CONFIGS)  # the library's AUTHORS_FORMATS
    way.add_argument('--from', dest='src_format', choices=formats,
                     help="the authors' format of SRC")
    way.add_argument('--to', dest='dst_format', choices=formats,
                     help="the authors' format to write")
    parser.add_argument('--config', default=None,
                        help='skge_mm config of the model (default: the '
                        "*_authors.py config of the authors' model)")
    parser.add_argument('--zero-unused', action='store_true',
                        help='--to skgeswin: write zeros for the unused '
                        'classifier SC_encoder.head when SRC lacks it')
    return parser.parse_args(argv)


def convert(args: argparse.Namespace) -> List[str]:
    """Run the conversion; returns the summary lines."""
    import torch

    from skge_mm.apis.checkpoint_loading import read_checkpoint
    from skge_mm.apis.driver_builder import build_driver
    from skge_mm.models.utils import (authors_to_skge, skge_to_authors,
                                      unwrap_state_dict, zero_unused_skgeswin)
    fmt = args.src_format or args.dst_format
    config = args.config or str(DEFAULT_CONFIGS[fmt])
    cli.check_output_file(args.dst, 'DST')
    obj = read_checkpoint(args.src)  # missing / corrupt / unsafe / no dict
    state, others = unwrap_state_dict(obj, args.src)
    model = build_driver(config, device='cpu', quiet=True)
    lines = [f'{args.src} -> {args.dst} (model of {config})']
    if args.src_format:
        out, unused = authors_to_skge(state, fmt, model, source=args.src)
        model.load_state_dict(out, strict=True)  # the promise
        checkpoint = dict(state_dict=out, meta=dict(
            converted_from=fmt, source=str(args.src), config=config))
        if unused:
            checkpoint[UNUSED_ENTRY] = unused
        with cli.atomic_output(args.dst) as tmp:
            torch.save(checkpoint, tmp)
        lines.append(f'  {len(state)} {fmt} tensors -> {len(out)} skge_mm '
                     'tensors; loads into the config with strict=True')
        if unused:
            lines.append(f'  kept aside under "{UNUSED_ENTRY}" (unused by '
                         f'the forward): {sorted(unused)}')
        if 'task_weights' in out:
            lines.append('  task_weights (MGN): not in the authors\' file, '
                         "set to the config's initial values")
    else:
        unused = obj.get(UNUSED_ENTRY) if isinstance(obj, dict) else None
        if fmt == 'skgeswin' and not unused and args.zero_unused:
            unused = zero_unused_skgeswin(model)
            lines.append('  SC_encoder.head: zeros (--zero-unused)')
        out = skge_to_authors(state, fmt, model, unused=unused,
                              source=args.src)
        with cli.atomic_output(args.dst) as tmp:
            torch.save(OrderedDict(out), tmp)
        lines.append(f'  {len(state)} skge_mm tensors -> {len(out)} {fmt} '
                     'tensors (a bare state dict)')
    if others:
        lines.append(f'  checkpoint entries not converted: {others}')
    return lines


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Convert and print a summary; errors exit with a one-line message."""
    args = parse_args(argv)
    from skge_mm.models.utils import CheckpointConversionError
    try:
        lines = convert(args)
    except CheckpointConversionError as exc:
        raise cli.CLIError(exc.source, exc.reason) from None
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
