"""skge_mm: SKGE-Swin and x13 end-to-end driving models for OpenMMLab.

Importing this package first installs, only where the compiled ``mmcv._ext``
cannot be imported (mmcv-lite), a stand-in for it so that mmsegmentation's
models import; then it registers every component into mmseg's registries.
"""
from .utils.mmcv_ext_fallback import install_mmcv_ext_standin
from .version import __version__, version_info

install_mmcv_ext_standin()  # must run before anything imports mmseg

from .utils.env_check import check_mmcv_version  # noqa: E402

check_mmcv_version()

from . import (agents, datasets, engine, evaluation,  # noqa: E402,F401,E501
               models, structures, testing, visualization)
from .engine.safe_checkpoint_load import \
    register_numpy_safe_globals  # noqa: E402

register_numpy_safe_globals()

__all__ = ['__version__', 'version_info']
