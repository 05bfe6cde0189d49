"""One sanitiser for names that become part of a file or folder path.

Route ids, town names, drive names and metainfo values come from route
files, the leaderboard or data samples; :func:`safe_name` makes them a
single path component that cannot climb out of (``..``) or into (``/``)
another folder. Pure Python: importing it loads neither torch nor
mmengine.
"""
import re

_UNSAFE = re.compile(r'[^A-Za-z0-9_.-]+')


def safe_name(text: object, default: str = 'unnamed') -> str:
    """``text`` as one file-name-safe path component.

    Every run of characters other than letters, digits and ``_.-`` becomes
    ``-``; leading and trailing ``-`` and ``.`` are dropped, so the result
    holds no separator and is never ``.`` or ``..``.

    Args:
        text: any value (``str()`` of it is used).
        default: the name when nothing is left (e.g. ``'..'``, ``''``).

    Returns:
        e.g. ``'RouteScenario_3_rep0-Town05'`` for
        ``'../RouteScenario_3_rep0 Town05'``.
    """
    return _UNSAFE.sub('-', str(text)).strip('-.') or default


__all__ = ['safe_name']
