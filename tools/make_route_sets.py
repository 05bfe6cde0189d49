"""Write the tracked closed-loop route sets (docs/closed_loop_routes.md).

    python tools/make_route_sets.py configs/routes [--sets synth_short ...]

Writes ``OUT_DIR/<set>.xml`` for each set of
:data:`~skge_mm.evaluation.closed_loop.route_sets.ROUTE_SETS` (the same
files for the same code: every route is drawn from fixed seeds) and prints
each set's route count, dense length range and scenarios. Each file is
written atomically.
"""
import argparse
import os.path as osp
import sys
from typing import List, Optional

from skge_mm.evaluation.closed_loop.route_sets import (ROUTE_SETS,
                                                       SCENARIO_ORDER,
                                                       make_route_set)
from skge_mm.evaluation.closed_loop.routes import check_route, write_routes
from skge_mm.utils import cli


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('out_dir', help='folder for <set>.xml')
    parser.add_argument('--sets', nargs='+', default=sorted(ROUTE_SETS),
                        choices=sorted(ROUTE_SETS))
    return parser.parse_args(argv)


@cli.tool_main(return_code=True)
def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    cli.check_output_dir(args.out_dir, 'out_dir')
    for name in args.sets:
        specs = make_route_set(name)
        path = osp.join(args.out_dir, f'{name}.xml')
        write_routes(path, specs, comment=(
            f'{name}: written by python tools/make_route_sets.py; format in '
            'docs/closed_loop_routes.md'))
        lengths = [check_route(s).length for s in specs]
        kinds = [sc.type for s in specs for sc in s.scenarios]
        counts = {k: kinds.count(k) for k in SCENARIO_ORDER}
        print(f'{path}: {len(specs)} routes, dense length '
              f'{min(lengths):.0f}-{max(lengths):.0f} m, scenarios {counts}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
