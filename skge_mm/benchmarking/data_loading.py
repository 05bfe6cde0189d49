"""Throughput of the data side: synthetic generator and dataset loader.

Measures ``tools/benchmark.py data``: generator frames/s on one core
(render only, and render + write of all modalities;
docs/data.md#built-in-world) and loader samples/s of
``CarlaTransFuserDataset`` through a ``DataLoader`` (synthetic data, and
optionally one route of a folder of real routes;
docs/data.md#dataset-layout). :func:`data_table` formats the rows.
"""
import os
import os.path as osp
import tempfile
import time
from typing import Iterator, List, Optional, Tuple

import torch
from mmengine.dataset import DefaultSampler, pseudo_collate
from mmengine.registry import init_default_scope
from mmseg.registry import DATASETS

import skge_mm.registration  # noqa: F401  (registers the components)
from skge_mm.datasets.synthetic import SyntheticWorld, make_synthetic_dataset

#: frames of the generated route: N - 5 loader samples (x13's 3 waypoints)
MIN_FRAMES = 6

PIPELINE = [dict(type='LoadCarlaRGB'), dict(type='LoadCarlaDepth'),
            dict(type='LoadCarlaSemantic'), dict(type='LoadCarlaLidar'),
            dict(type='LidarToHistogram'), dict(type='CarlaCenterCrop'),
            dict(type='PackDrivingInputs')]

#: one measurement: (what, unit, value)
Row = Tuple[str, str, float]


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
    """Frames/s of generating and writing one route of every modality."""
    start = time.perf_counter()
    make_synthetic_dataset(out_dir, num_routes=1, frames_per_route=frames,
                           seed=0, progress=False)
    return frames / (time.perf_counter() - start)


def loader_sps(data_root: str, town: str, workers: int, batches: int,
               batch_size: int) -> float:
    """Samples/s of ``batches`` batches after the first (worker start-up
    is not throughput), shuffled, all modalities."""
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


def _cycle(loader, n: int) -> Iterator:
    """``n`` batches of ``loader``, starting over when it runs out."""
    count = 0
    while count < n:
        for batch in loader:
            yield batch
            count += 1
            if count >= n:
                return


def benchmark_data(frames: int = 60, workers: int = 2, batches: int = 10,
                   batch_size: int = 8, real: Optional[str] = None,
                   real_route: str = 'Town10_tiny') -> List[Row]:
    """Measure the generator and the loader (one torch thread).

    Args:
        frames: frames of the generated route (>= :data:`MIN_FRAMES`).
        workers: ``DataLoader`` worker processes.
        batches: timed batches per loader row.
        batch_size: samples per batch.
        real: also time the loader on this folder of real routes.
        real_route: the route of ``real`` to load.

    Returns:
        The rows ``(what, unit, value)``.
    """
    init_default_scope('mmseg')
    torch.set_num_threads(1)
    rows = [('generator: render camera + LiDAR (1 core)', 'frames/s',
             render_fps(frames))]
    with tempfile.TemporaryDirectory() as tmp:
        rows.append(('generator: render + write all modalities (1 core)',
                     'frames/s', write_fps(tmp, frames)))
        rows.append((f'loader: synthetic, {workers} workers', 'samples/s',
                     loader_sps(tmp, 'Synth01_tiny', workers, batches,
                                batch_size)))
        if real:
            os.environ.setdefault('SKGE_MM_CACHE_DIR',
                                  osp.join(tmp, 'cache'))
            rows.append((f'loader: real route {real_route}, {workers} '
                         'workers', 'samples/s',
                         loader_sps(real, real_route, workers, batches,
                                    batch_size)))
    return rows


def data_table(rows: List[Row]) -> str:
    """The rows of :func:`benchmark_data` as a text table."""
    width = max(len(r[0]) for r in rows)
    lines = [f'{"what":<{width}} | {"value":>8} | unit',
             f'{"-" * width}-|-{"-" * 8}-|-{"-" * 9}']
    lines += [f'{name:<{width}} | {value:8.1f} | {unit}'
              for name, unit, value in rows]
    return '\n'.join(lines)
