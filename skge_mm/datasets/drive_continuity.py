"""Consecutive frames of a route are one drive (docs/data.md#bad-data).

A route folder that mixes two drives (e.g. a regeneration that left the
older drive's later frames behind) shows a break between two consecutive
frames: the ego moves farther than any speed allows in one frame interval,
or its heading flips. The dataset leaves out the samples whose waypoint
window crosses such a break (lenient) or refuses the route (strict).

Measured on the real sample route (Town10_tiny, 95 frames): the largest step
is 3.27 m (at 7.0 m/s) and the largest heading change 7.9° per frame; in 32
routes of the built-in world (the default configs' towns and the
closed-loop training towns, with and without physics) they are 3.46 m and
31.5°.
"""
import math
from typing import List, Optional, Sequence, Tuple

from .carla_io import MEASUREMENT_RANGES

#: seconds between two saved frames (10 ticks of the 20 Hz simulator)
FRAME_INTERVAL_S = 0.5
#: the fastest speed the loader accepts (``MEASUREMENT_RANGES['speed']``)
MAX_SPEED_M_S = MEASUREMENT_RANGES['speed'][1]
#: the longest step between consecutive frames of one drive: 60 m/s × 0.5 s
#: = 30 m, 9 times the largest step of the real sample route
MAX_STEP_M = MAX_SPEED_M_S * FRAME_INTERVAL_S
#: the largest heading change between consecutive frames of one drive: a
#: third of a turn in 0.5 s, 15 times the largest of the real sample route
#: (7.9 deg) and 3.8 times the largest of the built-in world (31.5 deg)
MAX_HEADING_CHANGE_RAD = 2 * math.pi / 3


def _heading_change(a: dict, b: dict) -> Optional[float]:
    """|theta(b) - theta(a)| wrapped to [0, pi] rad; None when a compass
    is unknown (NaN in the file, or not read)."""
    if any('theta' not in m or m.get('theta_was_nan') for m in (a, b)):
        return None
    return abs((b['theta'] - a['theta'] + math.pi) % (2 * math.pi) -
               math.pi)


def drive_breaks(frames: Sequence[int],
                 measurements: Sequence[Optional[dict]]
                 ) -> List[Tuple[int, str, str]]:
    """Frames that do not continue the drive of the frame before them.

    Args:
        frames: sorted frame ids of a route.
        measurements: per frame, a dict with ``x``, ``y`` (metres) and
            ``theta`` (rad, with ``theta_was_nan``), or None when unusable.
            Pairs with a None, or with frame ids that are not consecutive (a
            gap already ends the samples), are not compared.

    Returns:
        ``(frame, field, detail)`` per break, ``frame`` the first frame of
        the new drive, ``field`` ``'position'`` (a step over
        :data:`MAX_STEP_M`) or ``'theta'`` (a change over
        :data:`MAX_HEADING_CHANGE_RAD`).
    """
    breaks = []
    for i in range(1, len(frames)):
        a, b = measurements[i - 1], measurements[i]
        if a is None or b is None or frames[i] != frames[i - 1] + 1:
            continue
        step = math.hypot(b['x'] - a['x'], b['y'] - a['y'])
        turn = _heading_change(a, b)
        if step > MAX_STEP_M:
            breaks.append((frames[i], 'position', (
                f'{step:.1f} m from frame {frames[i - 1]:04d}, at most '
                f'{MAX_STEP_M:g} m in {FRAME_INTERVAL_S:g} s: another drive')))
        elif turn is not None and turn > MAX_HEADING_CHANGE_RAD:
            breaks.append((frames[i], 'theta', (
                f'heading {math.degrees(turn):.0f} deg from frame '
                f'{frames[i - 1]:04d}, at most '
                f'{math.degrees(MAX_HEADING_CHANGE_RAD):.0f} deg in '
                f'{FRAME_INTERVAL_S:g} s: another drive')))
    return breaks
