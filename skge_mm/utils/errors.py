"""The one base class of every expected failure.

A domain error (a malformed results file, a corrupt checkpoint, a route
file that cannot be read, a setting out of range) derives from
:class:`ExpectedError`; the tools print it as one line
``error: <where>: <what>`` and exit with status 2, while any other
exception is a bug and keeps its traceback. :class:`CLIError` is the one a
tool or a check raises itself. Pure Python, imports nothing.
"""

#: exit status of every expected failure (argparse's too)
EXIT_CODE = 2


class ExpectedError(Exception):
    """An expected failure: ``<where>: <what>``.

    Args:
        where: the file, or the option / config field, at fault.
        what: what is wrong, in one line.
    """

    def __init__(self, where: str, what: str) -> None:
        self.where, self.what = str(where), str(what)
        super().__init__(f'{self.where}: {self.what}')

    def __reduce__(self):
        # subclasses take other arguments: unpickle without __init__ (e.g.
        # an error raised in a DataLoader worker or another process)
        return _rebuild, (type(self), self.args, self.__dict__)


def _rebuild(cls, args, state):
    err = cls.__new__(cls, *args)
    err.args = args
    err.__dict__.update(state)
    return err


class CLIError(ExpectedError):
    """An expected failure of a tool: ``error: <where>: <what>``."""


class CLIKeyError(CLIError, KeyError):
    """A :class:`CLIError` that is also a ``KeyError`` (e.g. unknown keys).

    Its exit is a ``KeyError`` too, so in-process callers of a tool's
    ``main`` that caught the ``KeyError`` keep working.
    """

    __str__ = Exception.__str__  # not KeyError's quoted repr


def one_line(text, limit=None) -> str:
    """``text`` with every run of whitespace (newlines too) as one space;
    with ``limit`` (an int), at most that many characters: a longer text is
    cut and ends in ``...`` (for messages that may quote a peer's data)."""
    text = ' '.join(str(text).split())
    if limit is not None and len(text) > limit:
        return text[:max(limit - 3, 0)] + '...'
    return text


def first_sentence(err: BaseException, limit: int = 200) -> str:
    """An exception's message as one line of at most ``limit`` characters
    (a ``KeyError``'s key unquoted; the type name if it has no message)."""
    text = err.args[0] if isinstance(err, KeyError) and err.args else err
    text = one_line(text)
    return text[:limit] if text else type(err).__name__
