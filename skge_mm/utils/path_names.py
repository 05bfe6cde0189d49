"""One sanitiser for names that become part of a file or folder path.

Route ids, town names, drive names and metainfo values come from route
files, the leaderboard or data samples; :func:`safe_name` makes them a
single path component that cannot climb out of (``..``) or into (``/``)
another folder, and that is short enough for any file system (a name of
more than :data:`MAX_NAME_LENGTH` characters is cut and ends in a digest
of the whole text, so two long names stay two files). Pure Python:
importing it loads neither torch nor mmengine.
"""
import hashlib
import re

_UNSAFE = re.compile(r'[^A-Za-z0-9_.-]+')
#: longest name :func:`safe_name` returns (characters = bytes: all ASCII);
#: file systems take 255 bytes, the callers add suffixes such as
#: ``_topdown.png``
MAX_NAME_LENGTH = 120
#: hexadecimal digits of the digest that ends a shortened name
_DIGEST = 12


def safe_name(text: object, default: str = 'unnamed',
              max_length: int = MAX_NAME_LENGTH) -> str:
    """``text`` as one file-name-safe path component.

    Every run of characters other than letters, digits and ``_.-`` becomes
    ``-``; leading and trailing ``-`` and ``.`` are dropped, so the result
    holds no separator and is never ``.`` or ``..``. A result longer than
    ``max_length`` keeps its first characters and ends in ``-`` and 12 hex
    digits of the SHA-256 of ``str(text)``.

    Args:
        text: any value (``str()`` of it is used).
        default: the name when nothing is left (e.g. ``'..'``, ``''``).
        max_length: longest result (at least 16).

    Returns:
        e.g. ``'RouteScenario_3_rep0-Town05'`` for
        ``'../RouteScenario_3_rep0 Town05'``.
    """
    max_length = max(int(max_length), _DIGEST + 4)
    name = _UNSAFE.sub('-', str(text)).strip('-.') or default
    if len(name) <= max_length:
        return name
    digest = hashlib.sha256(str(text).encode('utf-8', 'surrogatepass')
                            ).hexdigest()[:_DIGEST]
    head = name[:max_length - _DIGEST - 1].rstrip('-.')
    return f'{head}-{digest}'


__all__ = ['MAX_NAME_LENGTH', 'safe_name']
