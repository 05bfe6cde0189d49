"""The ground floor: pure-Python helpers every layer may use.

It imports nothing of the rest of skge_mm. The modules: ``errors`` (the
``ExpectedError`` base), ``atomic_write`` (the one atomic writer), ``cli``
(the tools' console, re-exporting ``arg_types``, ``path_checks`` and the
config loading of ``runner_config``), ``env_check`` and
``mmcv_ext_fallback``. Importing this package loads none of them; the names
below are loaded on first use.
"""
from .lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.env_check': ['check_mmcv_version'],
    '.mmcv_ext_fallback': [
        'MMCVOpUnavailable', 'install_mmcv_ext_standin',
        'is_standin_installed'],
})
