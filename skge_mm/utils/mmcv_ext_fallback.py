"""A guarded stand-in for mmcv's compiled extension ``mmcv._ext``.

mmsegmentation 1.2.2 imports ``mmcv.ops`` at module level, and ``mmcv.ops``
loads the compiled ``mmcv._ext``. mmcv-lite (the pure-Python wheel this project
installs by default) has no compiled extension, so ``import mmseg.models``
fails. Nothing on skge_mm's code path calls a compiled op, so when, and only
when, ``mmcv._ext`` cannot be imported we register a tiny module under that
name whose every attribute is a function raising :class:`MMCVOpUnavailable`
with the op's name and how to get full mmcv. A real ``mmcv._ext`` is never
replaced.
"""
import importlib
import importlib.abc
import importlib.machinery
import sys
import types
from typing import Optional

STANDIN_NAME = 'mmcv._ext'

_HOW_TO_GET_FULL_MMCV = (
    'This environment runs mmcv-lite, which has no compiled ops. To use '
    'them, build full mmcv 2.1.0 (docs/get_started.md#full-mmcv), e.g. '
    '`MMCV_WITH_OPS=1 FORCE_CUDA=0 pip wheel --no-build-isolation --no-deps '
    'mmcv==2.1.0` with setup.py patched to -std=c++20, then `pip install` '
    'the wheel in place of mmcv-lite.')


class MMCVOpUnavailable(RuntimeError):
    """Raised when code calls a compiled mmcv op that mmcv-lite lacks."""


class _StandInExtModule(types.ModuleType):
    """Module type whose unknown attributes are op functions that raise."""

    #: marks the stand-in, so callers can tell it from a real extension
    IS_SKGE_MM_STANDIN = True

    def __getattr__(self, name: str):
        # Dunder look-ups (``__path__``, ``__file__``, ...) must fail as usual,
        # so import machinery and introspection are not fooled.
        if name.startswith('__') and name.endswith('__'):
            raise AttributeError(name)

        def _unavailable_op(*args, **kwargs):
            raise MMCVOpUnavailable(
                f'mmcv op `{name}` is not available: `mmcv._ext` (the '
                f'compiled extension) could not be imported'
                f'{self._reason_suffix()}. {_HOW_TO_GET_FULL_MMCV}')

        _unavailable_op.__name__ = name
        _unavailable_op.__qualname__ = f'mmcv._ext.{name}'
        return _unavailable_op

    def _reason_suffix(self) -> str:
        reason = self.__dict__.get('import_error')
        return f' ({reason})' if reason else ''


def is_standin_installed() -> bool:
    """Whether ``sys.modules['mmcv._ext']`` is this stand-in."""
    return isinstance(sys.modules.get(STANDIN_NAME), _StandInExtModule)


def install_mmcv_ext_standin() -> Optional[types.ModuleType]:
    """Register the stand-in if and only if ``mmcv._ext`` cannot be imported.

    Returns:
        The stand-in module when it was installed (or already was), ``None``
        when a real ``mmcv._ext`` is importable or mmcv is absent altogether
        (then mmseg's own import error tells the user to install it).
    """
    if is_standin_installed():
        return sys.modules[STANDIN_NAME]
    try:
        import mmcv  # noqa: F401
    except ImportError:
        return None
    try:
        importlib.import_module(STANDIN_NAME)
        return None  # a real compiled extension: never hide it
    except ImportError as exc:
        error = f'{type(exc).__name__}: {exc}'
    module = _StandInExtModule(
        STANDIN_NAME, 'skge_mm stand-in for the compiled mmcv extension')
    # A proper spec keeps mmengine's ``mmcv_full_available()`` (which calls
    # ``pkgutil.find_loader``) working: it then reports ``False``.
    module.__spec__ = importlib.machinery.ModuleSpec(STANDIN_NAME, loader=None)
    module.import_error = error
    sys.modules[STANDIN_NAME] = module
    mmcv_pkg = sys.modules.get('mmcv')
    if mmcv_pkg is not None:
        setattr(mmcv_pkg, '_ext', module)
    return module


class _StandInFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Last entry of ``sys.meta_path``: reached for ``mmcv._ext`` only when
    no other finder has it (mmcv-lite), and then gives the stand-in.

    Installing the finder costs nothing: mmcv (which imports torch) is not
    imported until something imports ``mmcv.ops``.
    """

    def find_spec(self, fullname, path=None, target=None):
        if fullname != STANDIN_NAME:
            return None
        return importlib.machinery.ModuleSpec(STANDIN_NAME, loader=self)

    def create_module(self, spec):
        module = _StandInExtModule(
            STANDIN_NAME, 'skge_mm stand-in for the compiled mmcv extension')
        module.import_error = ('ModuleNotFoundError: the installed mmcv has '
                               'no compiled extension (mmcv-lite)')
        return module

    def exec_module(self, module) -> None:
        module.__spec__ = importlib.machinery.ModuleSpec(STANDIN_NAME,
                                                         loader=None)


def install_mmcv_ext_finder() -> None:
    """Put :class:`_StandInFinder` last on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _StandInFinder) for f in sys.meta_path):
        sys.meta_path.append(_StandInFinder())
