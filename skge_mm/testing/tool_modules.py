"""The command-line tools as modules, for tests that call their ``main``.

The tools are scripts (``tools/NAME.py``), not a package: in a checkout they
sit beside ``skge_mm/``, in an installed wheel in ``skge_mm/.mim/tools``
(docs/models.md#model-zoo).
"""
import importlib.util
from pathlib import Path
from types import ModuleType
from typing import Dict

_PACKAGE = Path(__file__).resolve().parents[1]
_LOADED: Dict[str, ModuleType] = {}


def tools_dir() -> Path:
    """The folder holding ``train.py`` and the other tools."""
    checkout = _PACKAGE.parent / 'tools'
    return checkout if checkout.is_dir() else _PACKAGE / '.mim' / 'tools'


def load_tool(name: str, cached: bool = False) -> ModuleType:
    """``tools/<name>.py`` imported as the module ``tool_<name>``.

    Args:
        name: the tool's file name without ``.py``, e.g. ``'train'``.
        cached: return the module loaded by an earlier ``cached=True``
            call (one import per test session) instead of a fresh one.

    Raises:
        FileNotFoundError: no such tool.
    """
    if cached and name in _LOADED:
        return _LOADED[name]
    path = tools_dir() / f'{name}.py'
    if not path.is_file():
        raise FileNotFoundError(f'{path}: no such tool')
    spec = importlib.util.spec_from_file_location(f'tool_{name}', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if cached:
        _LOADED[name] = module
    return module
