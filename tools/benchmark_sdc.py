"""Time ``SDCBEV`` against a faithful port of x13's ``gen_top_view_sc``.

Batch 1 (by default), 256x256, random seg probabilities and depth on this
machine's CPU (or ``--device cuda``). Prints a table and checks that both
give the same grid.

    python tools/benchmark_sdc.py [--batch 1] [--repeats 50] [--json out.json]
"""
import json
import sys
import time
from typing import Callable, Dict, List, Optional

import torch
from mmengine.logging import print_log
from torch import Tensor

from skge_mm.models.view_transforms import SDCBEV
from skge_mm.utils import cli


def x13_gen_top_view_sc(depth01: Tensor, semseg: Tensor, fx: float = 160.0,
                        cover_area: float = 64.0) -> Tensor:
    """x13's SDC as released (docs/models.md#sdc-bev), kept slow on purpose.

    Args:
        depth01: ``[B, 1, H, W]`` depth normalised to 0..1 (x 1000 = metres).
        semseg: ``[B, 23, H, W]`` seg probabilities.
    """
    batch, _, h, w = semseg.shape
    x_matrix = torch.vstack([torch.arange(-w / 2, w / 2)] * h) / fx
    depth_in = depth01 * 1000.0
    _, label_img = torch.max(semseg, dim=1)
    cloud_n = torch.ravel(torch.tensor(
        [[n for _ in range(h * w)] for n in range(batch)]))
    cloud_x = torch.round(((depth_in * x_matrix) + (cover_area / 2)) *
                          (w - 1) / cover_area).ravel()
    cloud_z = torch.round((depth_in * -(h - 1) / cover_area) + (h - 1)).ravel()
    keep = torch.logical_and(
        torch.logical_and(cloud_x <= w - 1, cloud_x >= 0),
        torch.logical_and(cloud_z <= h - 1, cloud_z >= 0))
    idx = keep.nonzero().squeeze()
    coords = torch.stack([cloud_n, label_img.ravel(), cloud_z, cloud_x])
    coords = torch.unique(coords[:, idx], dim=1).long()
    top_view = torch.zeros_like(semseg)
    top_view[coords[0], coords[1], coords[2], coords[3]] = 1.0
    return top_view


def time_ms(fn: Callable[[], Tensor], repeats: int, device: str) -> float:
    """Median wall time of ``fn`` in ms after 5 warm-up calls."""
    for _ in range(5):
        fn()
    times = []
    for _ in range(repeats):
        if device == 'cuda':
            torch.cuda.synchronize()
        start = time.perf_counter()
        fn()
        if device == 'cuda':
            torch.cuda.synchronize()
        times.append((time.perf_counter() - start) * 1e3)
    return sorted(times)[len(times) // 2]


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Time both, print the table; returns 0 (1 if the grids differ)."""
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--batch', type=cli.positive_int, default=1)
    parser.add_argument('--size', type=cli.positive_int, default=256)
    parser.add_argument('--repeats', type=cli.positive_int, default=50)
    parser.add_argument('--device', default='cpu')
    parser.add_argument('--json', help='also write the results here')
    args = parser.parse_args(argv)
    try:
        torch.empty(0, device=args.device)
    except (RuntimeError, ValueError) as err:
        raise cli.CLIError('--device', cli.one_line(err)) from None
    if args.json:
        cli.check_output_file(args.json, '--json')

    gen = torch.Generator().manual_seed(0)
    shape = (args.batch, 23, args.size, args.size)
    seg = torch.rand(shape, generator=gen).to(args.device)
    depth01 = (torch.rand((args.batch, 1, args.size, args.size),
                          generator=gen) * 0.08).to(args.device)
    ours = SDCBEV(mode='x13', grid_size=args.size, depth_scale=1000.0)
    same = torch.equal(ours(seg, depth01).cpu(),
                       x13_gen_top_view_sc(depth01.cpu(), seg.cpu()))
    results: Dict[str, float] = {
        'SDCBEV (ours)': time_ms(lambda: ours(seg, depth01), args.repeats,
                                 args.device),
        'x13 gen_top_view_sc (port)': time_ms(
            lambda: x13_gen_top_view_sc(depth01.cpu(), seg.cpu()),
            args.repeats, 'cpu'),
    }
    print_log(f'SDC BEV, batch {args.batch}, {args.size}x{args.size}, '
              f'{torch.get_num_threads()} threads, device {args.device}; '
              f'grids identical: {same}', logger='current')
    print_log(f"{'implementation':<30} {'median ms':>10}", logger='current')
    for name, ms in results.items():
        print_log(f'{name:<30} {ms:>10.2f}', logger='current')
    if args.json:
        with cli.atomic_output(args.json) as tmp, open(tmp, 'w') as f:
            json.dump(dict(results, identical=same, batch=args.batch), f,
                      indent=2)
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
