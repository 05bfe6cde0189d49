"""The text of a CARLA leaderboard results file, read safely.

:func:`read_results_json` is the one reader of a results file's text: the
scorer (``tools/eval_leaderboard.py``), the closed-loop runner's
``--resume`` and the merge of a route-parallel CARLA run read through it,
then validate with :func:`~.results_file.parse_results`. Before parsing it
bounds the nesting (:data:`MAX_NESTING`); while parsing it remembers a key
given twice in one object, which :func:`check_structure` refuses with the
field path (plain ``json`` keeps the last value without a word). Every
problem is a :class:`LeaderboardFormatError` naming the file and the field.
"""
import json
import re
from pathlib import Path
from typing import Any, Mapping, Optional, Union

from skge_mm.utils.errors import ExpectedError

#: deepest JSON nesting accepted (a result file needs 6 levels)
MAX_NESTING = 64


class LeaderboardFormatError(ExpectedError, ValueError):
    """A result file (or record) that does not follow the leaderboard layout.

    Args:
        source (str): the file path, or a label such as ``'<dict>'``.
        field (str): JSON field path, e.g. ``_checkpoint.records[3].scores``.
        problem (str): what is wrong, in one line.
    """

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source, self.field, self.problem = source, field, problem
        super().__init__(source, f'field `{field}`: {problem}')


def describe_value(value: Any) -> str:
    """Short description of a JSON value for error messages."""
    try:
        text = repr(value)
    except ValueError:  # an int too long to print
        text = f'<{value.bit_length()}-bit integer>'
    if len(text) > 40:
        text = text[:40] + '...'
    kind = 'dict' if isinstance(value, dict) else type(value).__name__
    return f'{kind} {text}'


class _Object(dict):
    """A JSON object as :func:`read_results_json` reads it: ``duplicate``
    is the first key given twice (``None`` if none)."""

    duplicate: Optional[str] = None


def _object_pairs(pairs) -> _Object:
    """``json`` ``object_pairs_hook``: a dict that remembers a key given
    twice (plain ``json`` keeps the last value without a word)."""
    obj = _Object()
    for key, value in pairs:
        if key in obj and obj.duplicate is None:
            obj.duplicate = key
        obj[key] = value
    return obj


def _join(path: str, key: Any) -> str:
    if isinstance(key, int):
        return f'{path}[{key}]'
    return f'{path}.{key}' if path else str(key)


def check_structure(data: Any, source: str = '<dict>') -> None:
    """No container deeper than :data:`MAX_NESTING` and no key twice in one
    object (iterative walk; names the field path)."""
    stack = [(data, 1, '')]
    while stack:
        value, depth, path = stack.pop()
        if isinstance(value, (Mapping, list, tuple)):
            if depth > MAX_NESTING:
                raise LeaderboardFormatError(
                    source, '<file>', f'nested deeper than {MAX_NESTING} '
                    'levels')
            duplicate = getattr(value, 'duplicate', None)
            if duplicate is not None:
                raise LeaderboardFormatError(
                    source, _join(path, duplicate),
                    'given twice in one object (JSON would keep the last '
                    'without a word): keep one')
            items = value.items() if isinstance(value, Mapping) else \
                enumerate(value)
            stack.extend((item, depth + 1, _join(path, key))
                         for key, item in items)


def _text_nesting(text: str) -> int:
    """Deepest ``[`` / ``{`` nesting of JSON text (strings skipped)."""
    depth = deepest = 0
    for bracket in re.findall(r'[\[\]{}]',
                              re.sub(r'"(?:[^"\\]|\\.)*"', '', text)):
        depth += 1 if bracket in '[{' else -1
        deepest = max(deepest, depth)
    return deepest


def read_results_json(path: Union[str, Path]) -> Any:
    """The JSON of a results file, as read by every tool (scorer,
    ``eval_closed_loop.py --resume``, the merge of a route-parallel run).

    Checks the text before parsing (nesting), then the parsed value
    (:func:`check_structure`: a key given twice in one object, which json's
    plain ``loads`` would keep the last of). The layout is checked by
    :func:`~.results_file.parse_results`.

    Raises:
        LeaderboardFormatError: unreadable, not UTF-8, not JSON, nested
            deeper than :data:`MAX_NESTING` levels or a key given twice.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise LeaderboardFormatError(source, '<file>',
                                     f'cannot read: {err}') from err
    if _text_nesting(text) > MAX_NESTING:
        raise LeaderboardFormatError(
            source, '<file>', f'nested deeper than {MAX_NESTING} levels')
    try:
        data = json.loads(text, object_pairs_hook=_object_pairs)
    except json.JSONDecodeError as err:
        raise LeaderboardFormatError(
            source, '<file>', f'not valid JSON: {err.msg} at line '
            f'{err.lineno} column {err.colno}') from err
    except (ValueError, RecursionError) as err:  # e.g. a 5000-digit number
        raise LeaderboardFormatError(
            source, '<file>', f'not valid JSON: {err}') from err
    check_structure(data, source)
    return data
