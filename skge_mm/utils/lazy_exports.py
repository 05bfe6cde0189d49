"""Package ``__init__`` files that import their modules on first use.

A package lists its public names and the module that defines each;
``import package`` then costs nothing, and ``package.Name`` (or
``from package import Name``) imports only that module. This keeps
``python tools/X.py --help`` free of torch and mmseg.

Usage in a package's ``__init__.py``::

    from skge_mm.utils.lazy_exports import lazy_exports

    __getattr__, __all__ = lazy_exports(__name__, {
        '.route_planner': ['RoutePlanner', 'downsample_route'],
    })
"""
from importlib import import_module
from typing import Callable, Dict, List, Sequence, Tuple


def lazy_exports(package: str, modules: Dict[str, Sequence[str]]
                 ) -> Tuple[Callable[[str], object], List[str]]:
    """A module ``__getattr__`` for ``package`` and its ``__all__``.

    Args:
        package: the package's ``__name__``.
        modules: relative module name (``'.x'``) -> the names it defines.
    """
    where = {name: module for module, names in modules.items()
             for name in names}
    # a submodule, once imported, is an attribute of its package and hides
    # a lazy name spelled like it: such a name is imported from its module
    clash = sorted(set(where) & {m.rsplit('.', 1)[-1] for m in modules})
    if clash:
        raise ValueError(f'{package}: lazy names {clash} are also module '
                         'names; import them from their modules')

    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(
                f'module {package!r} has no attribute {name!r}')
        value = getattr(import_module(where[name], package), name)
        setattr(import_module(package), name, value)  # next look-up is free
        return value

    return __getattr__, sorted(where)
