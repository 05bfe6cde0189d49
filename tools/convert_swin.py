"""Convert Swin weights between the timm and mmseg layouts.

Usage::

    python tools/convert_swin.py SRC DST --to {mmseg,timm}

SRC is a state dict or a checkpoint holding one under ``state_dict`` (or
``model``): an ``SKGESwin`` backbone, a whole model with Swin encoders
(every Swin found is converted, other weights are copied as is), or a plain
timm / official / mmseg Swin. Loaded with ``weights_only=True``; written with
``torch.save``. Optimizer and scheduler state are dropped (they are indexed
by parameter order, which differs between the libraries). DST is written
through a temporary file, so a failed run leaves no partial output; expected
failures print one line ``error: <file>: <what>`` and exit with status 2.
"""
import argparse
import sys
from typing import Dict, List, Optional

from skge_mm.utils import cli

#: --to → the converter of skge_mm.models.utils that writes that layout
_CONVERTERS = {'mmseg': 'swin_timm_to_mmseg', 'timm': 'swin_mmseg_to_timm'}


def _state_dict(obj: Dict) -> Dict:
    for holder in ('state_dict', 'model'):
        if isinstance(obj.get(holder), dict):
            return obj[holder]
    return obj


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('src', help='input checkpoint / state dict')
    parser.add_argument('dst', help='output file')
    parser.add_argument('--to', required=True, choices=sorted(_CONVERTERS),
                        help='target layout')
    return parser.parse_args(argv)


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Convert, print a summary; returns 0 (errors exit with a message)."""
    args = parse_args(argv)
    cli.check_output_file(args.dst, 'DST')
    import torch

    import skge_mm.models.utils as model_utils
    from skge_mm.apis.checkpoint_loading import read_checkpoint
    src = read_checkpoint(args.src)  # missing / truncated / unsafe / no dict
    try:
        out = getattr(model_utils, _CONVERTERS[args.to])(src)
    except (KeyError, ValueError) as exc:
        raise cli.CLIError(args.src, cli.one_line(
            exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)
        ) from None
    with cli.atomic_output(args.dst) as tmp:
        torch.save(out, tmp)
    before, after = _state_dict(src), _state_dict(out)
    roots = model_utils.find_swin_roots(before)
    print(f'{args.src} -> {args.dst} ({args.to})')
    for prefix, fmt in sorted(roots.items()):
        print(f'  Swin root {prefix or "<top level>"!s}: {fmt} -> '
              f'{args.to if fmt != args.to else "kept"}')
    added = sorted(set(after) - set(before))
    removed = sorted(set(before) - set(after))
    print(f'  keys: {len(before)} in, {len(after)} out, '
          f'{len(set(before) & set(after))} with unchanged names, '
          f'{len(removed)} renamed or dropped, {len(added)} new names')
    dropped = sorted(set(src) - set(out))
    if dropped:
        print(f'  checkpoint entries dropped: {dropped}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
