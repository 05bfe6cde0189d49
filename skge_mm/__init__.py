"""skge_mm: SKGE-Swin and x13 end-to-end driving models for OpenMMLab.

Importing this package is cheap (no torch, no mmseg), so every tool prints
``--help`` at once. It only puts a finder for mmcv's compiled extension at
the end of the import path: where ``mmcv._ext`` cannot be found
(mmcv-lite), importing it yields a stand-in whose ops raise, so that
mmsegmentation's models import.

Components are registered into mmseg's registries by importing
:mod:`skge_mm.registration` (configs do it through
``custom_imports = dict(imports=['skge_mm.registration'])``, which
``configs/_base_/default_runtime.py`` sets).
"""
from .utils.mmcv_ext_fallback import install_mmcv_ext_finder
from .version import __version__, version_info

install_mmcv_ext_finder()  # before anything imports mmseg

__all__ = ['__version__', 'version_info']
