"""Score a CARLA leaderboard result file: per-route table and global DS/RC/IP.

Example::

    python tools/eval_leaderboard.py results.json
    python tools/eval_leaderboard.py results.json --recompute --stop-penalty 1
    python tools/eval_leaderboard.py results.json --per-km pooled --json

Global values are LB-2020's: sums over the records divided by the planned
route count (``_checkpoint.progress[1]``), a missing route counting as 0.
Exits with status 2 and one line ``error: <file>: field `<path>`: <what>``
on unreadable or malformed input (out-of-range shares, duplicated routes,
numbers that do not fit a float, nesting deeper than 64 levels) and where
the leaderboard's invariants break: a stored DS that is not RC x IP (not
checked with ``--recompute``, which ignores it), a record index beyond the
planned routes, ``progress`` with more done than planned, a key given twice
in one object, a field of the wrong type
(docs/reliability.md#closed-loop-and-scorer).
"""
import argparse
import json
import sys
from typing import List, Optional

from skge_mm.evaluation.leaderboard import (PER_KM_MODES,
                                            LeaderboardFormatError,
                                            compute_driving_score, full_report)
from skge_mm.structures.infractions import INFRACTIONS
from skge_mm.utils import cli


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(
        description='CARLA leaderboard Driving Score of a result file')
    parser.add_argument('results', help='leaderboard result JSON file')
    parser.add_argument(
        '--recompute', action='store_true',
        help='recompute each route\'s infraction penalty from its infraction '
        'lists instead of using the stored per-route scores')
    parser.add_argument(
        '--stop-penalty', type=cli.fraction, default=None,
        help='factor per stop infraction with --recompute (default '
        f'{INFRACTIONS["stop_infraction"].penalty:g}, the leaderboard\'s; '
        'TF-2022 local runs used 1.0)')
    parser.add_argument(
        '--per-km', choices=PER_KM_MODES, default='lb2020',
        help='infractions-per-km convention (default lb2020, which '
        'reproduces the 2020 leaderboard\'s stored values)')
    parser.add_argument(
        '--json', action='store_true',
        help='print one JSON object: driving_score, route_completion, '
        'infraction_penalty, num_routes, infractions_per_km')
    return parser.parse_args(argv)


@cli.tool_main(return_code=True)
def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    try:
        result = compute_driving_score(args.results, recompute=args.recompute,
                                       stop_penalty=args.stop_penalty,
                                       per_km=args.per_km)
    except LeaderboardFormatError:
        raise  # one line naming the file and field
    except ValueError as err:  # bad settings
        raise cli.CLIError('settings', cli.one_line(err)) from None
    if args.json:
        print(json.dumps(result.summary()))
        for note in result.notes:
            print(f'note: {note}', file=sys.stderr)
    else:
        print(full_report(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
