"""The one error of run planning: :class:`CarlaRunError`."""
from skge_mm.utils.errors import ExpectedError


class CarlaRunError(ExpectedError, ValueError):
    """A run that cannot be planned; ``str()`` is ``<where>: <what>``.

    An :class:`~skge_mm.utils.errors.ExpectedError` (the tools print it as
    ``error: <where>: <what>``, exit 2) and a ``ValueError``.
    """


__all__ = ['CarlaRunError']
