"""Render a drive recorded by the CARLA agents as a video.

The same pictures as ``tools/eval_closed_loop.py --record`` (the camera,
the predicted seg, the SDC BEV with the waypoints, time, speed, controls
and the agent's emergency stops), from the per-tick files the agent wrote
under its ``save_path`` (docs/carla.md#drive-recordings)::

    python tools/render_drive.py SAVE_PATH/drive_000 --out drive.mp4
    python tools/render_drive.py SAVE_PATH --out drive.gif --scale 0.5 \\
        --start 200 --end 600

SAVE_PATH may be one drive folder or a folder holding exactly one. The
video is written to a temporary file and renamed when complete. Exits with
status 2 and one line ``error: <where>: <what>`` on a missing or malformed
recording or an output that cannot be written.
"""
import argparse
import os.path as osp
import sys
from typing import List, Optional

from skge_mm.utils import cli

FORMATS = ('.mp4', '.gif')


def parse_args(argv: Optional[List[str]] = None) -> argparse.Namespace:
    parser = cli.ArgumentParser(
        description='video of a recorded CARLA drive')
    parser.add_argument('save_path', help='a drive folder (drive.json) or '
                        'a folder holding one')
    parser.add_argument('--out', required=True, help='video file, .mp4 or '
                        '.gif')
    parser.add_argument('--every', type=cli.positive_int, default=2,
                        help='every N-th tick (default 2: 10 frames per '
                        'simulated second)')
    parser.add_argument('--start', type=cli.non_negative_int, default=None,
                        help='first tick (step) to show')
    parser.add_argument('--end', type=cli.non_negative_int, default=None,
                        help='show ticks before this step')
    parser.add_argument('--scale', type=cli.positive_float, default=1.0,
                        help='frame size factor (e.g. 0.5 for a GIF)')
    return parser.parse_args(argv)


@cli.tool_main(return_code=True)
def main(argv: Optional[List[str]] = None) -> int:
    args = parse_args(argv)
    from skge_mm.visualization.drive_reading import list_drives
    from skge_mm.visualization.drive_video import render_drive
    cli.check_input_dir(args.save_path, 'recording folder')
    if osp.splitext(args.out)[1].lower() not in FORMATS:
        raise cli.CLIError('--out', f'{args.out!r}: expected a .mp4 or .gif '
                           'file')
    drives = list_drives(args.save_path)
    if not drives:
        raise cli.CLIError(args.save_path, 'no drive recording here (no '
                           'drive.json in it or its sub-folders)')
    if len(drives) > 1:
        names = ', '.join(osp.basename(d) for d in drives[:5])
        raise cli.CLIError(args.save_path, f'{len(drives)} drives ({names}'
                           f'{", ..." if len(drives) > 5 else ""}): pass one '
                           'of them')
    out = cli.check_output_file(args.out, '--out')
    with cli.atomic_output(out) as tmp:  # a DriveFormatError: one line
        info = render_drive(drives[0], tmp, every=args.every,
                            start=args.start, end=args.end, scale=args.scale)
    width, height = info['size']
    print(f"{out}: {info['frames']} frames, {info['fps']:g} frames/s, "
          f"{width}x{height}, steps {info['first_step']}.."
          f"{info['last_step']} of {drives[0]}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
