"""Throughput of the data side: synthetic generator and dataset loader.

    python tools/benchmark_data.py [--frames 60] [--workers 2]
        [--batches 10] [--batch-size 8] [--real ROUTES_DIR]
        [--real-route Town10_tiny]

Prints a table: generator frames/s on one core (render only, and render +
write of all modalities) and loader samples/s through a DataLoader with
``--workers`` workers (synthetic data, and with ``--real`` one route of a
folder of real routes).
"""
import argparse
import os
import os.path as osp
import sys
import tempfile
import time
from typing import List, Optional

import torch
from mmengine.dataset import DefaultSampler, pseudo_collate
from mmengine.logging import print_log
from mmengine.registry import init_default_scope
from mmseg.registry import DATASETS

import skge_mm.registration  # noqa: F401  (registers the components)
from skge_mm.datasets.synthetic import SyntheticWorld, make_synthetic_dataset
from skge_mm.utils import cli

#: frames of the generated route: N - 5 loader samples (x13's 3 waypoints)
MIN_FRAMES = 6

PIPELINE = [dict(type='LoadCarlaRGB'), dict(type='LoadCarlaDepth'),
            dict(type='LoadCarlaSemantic'), dict(type='LoadCarlaLidar'),
            dict(type='LidarToHistogram'), dict(type='CarlaCenterCrop'),
            dict(type='PackDrivingInputs')]


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--frames', type=cli.positive_int, default=60)
    parser.add_argument('--workers', type=cli.non_negative_int, default=2)
    parser.add_argument('--batches', type=cli.positive_int, default=10)
    parser.add_argument('--batch-size', type=cli.positive_int, default=8)
    parser.add_argument('--real', metavar='ROUTES_DIR', default=None,
                        help='also time the loader on a folder of real '
                        'routes (docs/data.md#dataset-layout)')
    parser.add_argument('--real-route', default='Town10_tiny',
                        help='the route of --real to load')
    return parser.parse_args(argv)


def render_fps(frames: int) -> float:
    """Frames/s of rendering camera + LiDAR (10 physics ticks a frame)."""
    world = SyntheticWorld(seed=0)
    obs = world.observe(render=False)
    start = time.perf_counter()
    for tick in range(frames * 10):
        control, _ = world.expert_control(obs)
        obs = world.step(control, render=(tick + 1) % 10 == 0)
    return frames / (time.perf_counter() - start)


def write_fps(out_dir: str, frames: int) -> float:
    start = time.perf_counter()
    make_synthetic_dataset(out_dir, num_routes=1, frames_per_route=frames,
                           seed=0, progress=False)
    return frames / (time.perf_counter() - start)


def loader_sps(data_root: str, town: str, workers: int, batches: int,
               batch_size: int) -> float:
    dataset = DATASETS.build(dict(
        type='CarlaTransFuserDataset', data_root=data_root, routes=[town],
        pipeline=PIPELINE, modalities=('rgb', 'depth', 'seg', 'lidar')))
    loader = torch.utils.data.DataLoader(
        dataset, batch_size=batch_size, num_workers=workers,
        sampler=DefaultSampler(dataset, shuffle=True, seed=0),
        collate_fn=pseudo_collate, persistent_workers=workers > 0)
    samples, start = 0, None
    for step, batch in enumerate(_cycle(loader, batches + 1)):
        if step == 0:  # worker start-up is not throughput
            start = time.perf_counter()
            continue
        samples += len(batch['data_samples'])
    return samples / (time.perf_counter() - start)


def _cycle(loader, n: int):
    count = 0
    while count < n:
        for batch in loader:
            yield batch
            count += 1
            if count >= n:
                return


@cli.tool_main
def main(argv: Optional[List[str]] = None) -> int:
    """Measure and print the table; returns the exit code (0)."""
    args = parse_args(argv)
    if args.frames < MIN_FRAMES:
        raise cli.CLIError('--frames', f'must be >= {MIN_FRAMES} (the loader '
                           f'needs samples), got {args.frames}')
    if args.real:
        cli.check_input_dir(args.real, '--real folder')
        if not osp.isdir(osp.join(args.real, args.real_route)):
            raise cli.CLIError('--real-route', f'{args.real} holds no route '
                               f'folder {args.real_route!r}')
    init_default_scope('mmseg')
    torch.set_num_threads(1)
    rows = [('generator: render camera + LiDAR (1 core)', 'frames/s',
             render_fps(args.frames)),]
    with tempfile.TemporaryDirectory() as tmp:
        rows.append(('generator: render + write all modalities (1 core)',
                     'frames/s', write_fps(tmp, args.frames)))
        rows.append((f'loader: synthetic, {args.workers} workers',
                     'samples/s', loader_sps(tmp, 'Synth01_tiny',
                                             args.workers, args.batches,
                                             args.batch_size)))
        if args.real:
            os.environ.setdefault('SKGE_MM_CACHE_DIR',
                                  osp.join(tmp, 'cache'))
            rows.append((f'loader: real route {args.real_route}, '
                         f'{args.workers} workers', 'samples/s',
                         loader_sps(args.real, args.real_route, args.workers,
                                    args.batches, args.batch_size)))
    width = max(len(r[0]) for r in rows)
    lines = [f'{"what":<{width}} | {"value":>8} | unit',
             f'{"-" * width}-|-{"-" * 8}-|-{"-" * 9}']
    lines += [f'{name:<{width}} | {value:8.1f} | {unit}'
              for name, unit, value in rows]
    print_log('\n' + '\n'.join(lines), 'current')
    return 0


if __name__ == '__main__':
    sys.exit(main())
