"""The ground floor: pure-Python helpers every layer may use.

It imports nothing of the rest of skge_mm. The modules: ``errors`` (the
``ExpectedError`` base), ``atomic_write`` (the one atomic writer), ``cli``
(the tools' console, re-exporting ``arg_types``, ``path_checks`` and the
config loading of ``runner_config``), ``env_check`` and
``mmcv_ext_fallback``. Importing this package loads none of them; the names
below are loaded on first use.
"""
from importlib import import_module

#: name -> module that defines it
_LAZY = dict(check_mmcv_version='env_check',
             MMCVOpUnavailable='mmcv_ext_fallback',
             install_mmcv_ext_standin='mmcv_ext_fallback',
             is_standin_installed='mmcv_ext_fallback')
__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(f'.{_LAZY[name]}', __name__), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
