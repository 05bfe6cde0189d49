"""Writes synthetic routes in the exact TransFuser-2021 on-disk layout."""
import errno
import json
import os
import os.path as osp
import zlib
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from mmengine.logging import print_log
from tqdm import tqdm

from skge_mm.utils.atomic_write import atomic_folder, folder_taken
from ..carla_io import encode_depth, write_png
from .world import Observation, SyntheticWorld

TICKS_PER_FRAME = 10  # TF saves every 10th tick of 20 Hz: 0.5 s per frame
SENSOR_FOLDERS = ('rgb_front', 'depth_front', 'seg_front', 'lidar',
                  'measurements')

#: size limits of one generation (docs/data.md#built-in-world), lifted by
#: ``make_synthetic_data.py --no-size-limit``: a frame is about 20 KB
#: without LiDAR, 270 KB with it, and 0.05 to 0.1 s of one core, so the
#: total is at most about 27 GB and 3 h
MAX_ROUTES_PER_TOWN = 1000
MAX_FRAMES_PER_ROUTE = 10000
MAX_TOTAL_FRAMES = 100000


@dataclass
class SyntheticRoute:
    """A written route: its folder and the ego's true world pose (x, y,
    yaw) at every saved frame, float64 [F, 3]."""
    path: str
    poses: np.ndarray


def write_frame(route_dir: str, frame: int, obs: Observation,
                record: Dict) -> None:
    """One frame's files: PNGs as the real ones (RGB, RGB-coded depth,
    'L' seg), float32 [N, 4] LiDAR, measurements JSON (indent 4)."""
    name = f'{frame:04d}'
    write_png(osp.join(route_dir, 'rgb_front', name + '.png'), obs.rgb)
    write_png(osp.join(route_dir, 'depth_front', name + '.png'),
              encode_depth(obs.depth))
    write_png(osp.join(route_dir, 'seg_front', name + '.png'), obs.seg)
    if obs.lidar is not None:
        np.save(osp.join(route_dir, 'lidar', name + '.npy'), obs.lidar)
    with open(osp.join(route_dir, 'measurements', name + '.json'), 'w') as f:
        json.dump(record, f, indent=4)


def route_seed(seed: int, town: str, index: int = -1) -> int:
    """Stable seed of a town (index -1) or of one of its routes."""
    key = [seed, zlib.crc32(town.encode())] + ([index] if index >= 0 else [])
    return int(np.random.SeedSequence(key).generate_state(1)[0])


def record_route(route_dir: str, seed: int, map_seed: int,
                 frames: int, lidar: bool = True,
                 bar=None, **world_kwargs) -> SyntheticRoute:
    """Drive one route with the expert and write ``frames`` frames."""
    for folder in SENSOR_FOLDERS:
        if folder != 'lidar' or lidar:
            os.makedirs(osp.join(route_dir, folder), exist_ok=True)
    world = SyntheticWorld(seed=seed, map_seed=map_seed, lidar=lidar,
                           route_length=frames * 3.6 + 80.0, **world_kwargs)
    poses = []
    obs = world.observe(render=True)
    for tick in range(frames * TICKS_PER_FRAME):
        control, record = world.expert_control(obs)
        if tick % TICKS_PER_FRAME == 0:
            write_frame(route_dir, tick // TICKS_PER_FRAME, obs, record)
            poses.append(obs.pose)
            if bar is not None:
                bar.update(1)
        render = (tick + 1) % TICKS_PER_FRAME == 0
        obs = world.step(world.noisy(control), render=render)
    return SyntheticRoute(route_dir, np.array(poses))


def size_excess(num_towns: int, num_routes: int,
                frames_per_route: int) -> Optional[Tuple[str, str]]:
    """The option over its size limit and what is wrong, or None.

    Returns:
        ``('num_routes' | 'frames_per_route', text)`` for the first of
        :data:`MAX_ROUTES_PER_TOWN`, :data:`MAX_FRAMES_PER_ROUTE` and
        :data:`MAX_TOTAL_FRAMES` (towns × routes × frames) exceeded.
    """
    total = num_towns * num_routes * frames_per_route
    if num_routes > MAX_ROUTES_PER_TOWN:
        return 'num_routes', (f'at most {MAX_ROUTES_PER_TOWN} routes per '
                              f'town, got {num_routes}')
    if frames_per_route > MAX_FRAMES_PER_ROUTE:
        return 'frames_per_route', (f'at most {MAX_FRAMES_PER_ROUTE} frames '
                                    f'per route, got {frames_per_route}')
    if total > MAX_TOTAL_FRAMES:
        return 'frames_per_route', (
            f'{num_towns} towns x {num_routes} routes x {frames_per_route} '
            f'frames = {total} frames, at most {MAX_TOTAL_FRAMES} '
            '(about 27 GB with LiDAR)')
    return None


def make_synthetic_dataset(out_dir: str,
                           num_routes: int = 2,
                           frames_per_route: int = 40,
                           seed: int = 0,
                           towns: Sequence[str] = ('Synth01_tiny', ),
                           lidar: bool = True,
                           progress: bool = True,
                           overwrite: bool = False,
                           **world_kwargs) -> List[SyntheticRoute]:
    """Generate ``num_routes`` routes per town folder under ``out_dir``.

    Writes ``<town>/routes_<town>_01_01_00_00_<NN>/{rgb_front,depth_front,
    seg_front,lidar,measurements}/NNNN.*``. One town folder shares one map
    (seeded by ``seed`` and its name); each route has its own start,
    traffic and noise. The same arguments write byte-identical files.

    Each town folder is written whole, beside its place, and renamed into
    place when complete (:func:`~skge_mm.utils.atomic_write.atomic_folder`):
    a town never mixes two generations, and a killed run leaves the old
    town or the new one.

    Args:
        overwrite: replace town folders that exist; without it a town
            folder that exists and is not empty is refused before anything
            is written.

    Raises:
        FileExistsError: a town folder exists and ``overwrite`` is False.

    Returns:
        the written routes with the ego's true poses per frame.
    """
    town_dirs = [osp.join(out_dir, town) for town in towns]
    for town_dir in town_dirs:
        if not overwrite and folder_taken(town_dir):
            raise FileExistsError(
                errno.EEXIST, 'exists: a town folder is written whole; '
                '--overwrite (overwrite=True) replaces it', town_dir)
    total = len(towns) * num_routes * frames_per_route
    bar = tqdm(total=total, desc='synthetic world', unit='frame',
               disable=not progress)
    routes = []
    for town, town_dir in zip(towns, town_dirs):
        with atomic_folder(town_dir, overwrite) as tmp_dir:
            for index in range(num_routes):
                name = f'routes_{town.lower()}_01_01_00_00_{index:02d}'
                route = record_route(
                    osp.join(tmp_dir, name), route_seed(seed, town, index),
                    route_seed(seed, town), frames_per_route, lidar, bar,
                    **world_kwargs)
                routes.append(SyntheticRoute(osp.join(town_dir, name),
                                             route.poses))
                bar.set_postfix_str(f'route {len(routes)}/'
                                    f'{len(towns) * num_routes}')
    bar.close()
    print_log(f'wrote {len(routes)} synthetic routes × {frames_per_route} '
              f'frames to {out_dir}', 'current')
    return routes
