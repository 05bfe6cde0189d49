"""Write a synthetic dataset in the TransFuser-2021 / x13 on-disk layout.

    python tools/make_synthetic_data.py OUT_DIR [--towns Synth01_tiny ...]
        [--routes 2] [--frames 40] [--seed 0] [--no-lidar] [--physics]
        [--overwrite] [--no-size-limit]

Load it with ``CarlaTransFuserDataset(data_root=OUT_DIR, routes=TOWNS)``.
Each town is a folder name inside OUT_DIR, written whole beside its place
and renamed into place when complete; a town folder that exists is refused
unless ``--overwrite`` (then it is replaced whole). A route needs at least
:data:`MIN_FRAMES` frames to give one sample
(docs/data.md#samples-and-splits); ``--routes``, ``--frames`` and the total
have limits (docs/data.md#built-in-world) that ``--no-size-limit`` lifts.
Bad arguments print one line ``error: <field>: <what>`` and exit with
status 2 before anything is written.
"""
from typing import List, Optional

from mmengine.logging import print_log

from skge_mm.datasets.synthetic import make_synthetic_dataset
from skge_mm.datasets.synthetic.writer import (MAX_FRAMES_PER_ROUTE,
                                               MAX_ROUTES_PER_TOWN,
                                               MAX_TOTAL_FRAMES, size_excess)
from skge_mm.utils import cli

#: frames of the shortest useful route: a sample needs the frame before it
#: and, with x13's 3 waypoints, 4 frames after it (N - 3 - 2 samples)
MIN_FRAMES = 6


def parse_args(argv: Optional[List[str]] = None):
    parser = cli.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('out_dir', help='folder to write the towns into')
    parser.add_argument('--towns', nargs='+', default=['Synth01_tiny'],
                        help='<Town>_<type> folder names to generate')
    parser.add_argument('--routes', type=cli.positive_int, default=2,
                        help='routes per town')
    parser.add_argument('--frames', type=cli.positive_int, default=40,
                        help='frames per route (0.5 s apart)')
    parser.add_argument('--seed', type=cli.non_negative_int, default=0)
    parser.add_argument('--no-lidar', action='store_true',
                        help='skip the LiDAR files')
    parser.add_argument('--physics', action='store_true',
                        help='drive with the closed-loop physics '
                        '(docs/evaluation.md#closed-loop)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace town folders that exist (each whole)')
    parser.add_argument('--no-size-limit', action='store_true',
                        help=f'lift the limits: {MAX_ROUTES_PER_TOWN} '
                        f'routes per town, {MAX_FRAMES_PER_ROUTE} frames per '
                        f'route, {MAX_TOTAL_FRAMES} frames in all')
    args = parser.parse_args(argv)
    if args.frames < MIN_FRAMES:
        parser.error(f'argument --frames: must be >= {MIN_FRAMES} (a route '
                     f'of N frames gives N - 5 samples), got {args.frames}')
    excess = size_excess(len(args.towns), args.routes, args.frames)
    if excess is not None and not args.no_size_limit:
        flag = '--routes' if excess[0] == 'num_routes' else '--frames'
        parser.error(f'argument {flag}: {excess[1]}; --no-size-limit lifts '
                     'the limit')
    for town in args.towns:
        cli.check_folder_name(args.out_dir, town, '--towns')
    if len(set(args.towns)) != len(args.towns):
        parser.error(f'argument --towns: a town is named twice: '
                     f'{args.towns}')
    return args


@cli.tool_main
def main(argv: Optional[List[str]] = None):
    args = parse_args(argv)
    cli.check_output_dir(args.out_dir, 'OUT_DIR')
    routes = make_synthetic_dataset(args.out_dir, num_routes=args.routes,
                                    frames_per_route=args.frames,
                                    seed=args.seed, towns=args.towns,
                                    lidar=not args.no_lidar,
                                    physics=args.physics,
                                    overwrite=args.overwrite)
    for route in routes:
        print_log(f'{route.path}: {len(route.poses)} frames', 'current')
    return routes


if __name__ == '__main__':
    main()
