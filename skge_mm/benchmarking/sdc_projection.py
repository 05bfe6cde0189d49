"""Time ``SDCBEV`` against a faithful port of x13's ``gen_top_view_sc``.

Measures ``tools/benchmark.py sdc``: both projections
(docs/models.md#sdc-bev) on random seg probabilities ``[B, 23, S, S]`` and
depth ``[B, 1, S, S]`` (0..0.08 of 1000 m), median of the repeats in ms, and
whether both give the same grid. :func:`sdc_lines` formats the result.
"""
import time
from typing import Callable, Dict, List

import torch
from torch import Tensor

from skge_mm.models.view_transforms import SDCBEV

#: the two implementations' names in the results, ours first
OURS, X13_PORT = 'SDCBEV (ours)', 'x13 gen_top_view_sc (port)'


def x13_gen_top_view_sc(depth01: Tensor, semseg: Tensor, fx: float = 160.0,
                        cover_area: float = 64.0) -> Tensor:
    """x13's SDC as released (docs/models.md#sdc-bev), kept slow on purpose.

    Args:
        depth01: ``[B, 1, H, W]`` depth normalised to 0..1 (x 1000 = metres).
        semseg: ``[B, 23, H, W]`` seg probabilities.

    Returns:
        ``[B, 23, H, W]`` one-hot top view (1 where a pixel of that class
        lands).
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


def benchmark_sdc(batch: int = 1, size: int = 256, repeats: int = 50,
                  device: str = 'cpu') -> Dict:
    """Time both projections; ours on ``device``, x13's port on the CPU.

    Returns:
        ``{OURS: ms, X13_PORT: ms, identical, batch, size, threads,
        device}``: the medians and whether both grids are equal.
    """
    gen = torch.Generator().manual_seed(0)
    seg = torch.rand((batch, 23, size, size), generator=gen).to(device)
    depth01 = (torch.rand((batch, 1, size, size), generator=gen)
               * 0.08).to(device)
    ours = SDCBEV(mode='x13', grid_size=size, depth_scale=1000.0)
    same = torch.equal(ours(seg, depth01).cpu(),
                       x13_gen_top_view_sc(depth01.cpu(), seg.cpu()))
    return {
        OURS: time_ms(lambda: ours(seg, depth01), repeats, device),
        X13_PORT: time_ms(
            lambda: x13_gen_top_view_sc(depth01.cpu(), seg.cpu()), repeats,
            'cpu'),
        'identical': same, 'batch': batch, 'size': size,
        'threads': torch.get_num_threads(), 'device': device,
    }


def sdc_lines(result: Dict) -> List[str]:
    """:func:`benchmark_sdc`'s result as the lines of a small table."""
    size = result['size']
    lines = [f"SDC BEV, batch {result['batch']}, {size}x{size}, "
             f"{result['threads']} threads, device {result['device']}; "
             f"grids identical: {result['identical']}",
             f"{'implementation':<30} {'median ms':>10}"]
    lines += [f'{name:<30} {result[name]:>10.2f}'
              for name in (OURS, X13_PORT)]
    return lines
