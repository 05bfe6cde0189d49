"""Cross-library verification: timm vs mmseg Swin drivers on the same
weights and inputs (``tools/check_xlib.py``, docs/cross_library.md).

Not imported by ``import skge_mm``; import ``skge_mm.verification``.
"""
from .xlib import (PAD_SHIFT_ORDER, XlibReport, compare_xlib, diagnose,
                   mask_near_ties_, paired_drivers, randomise_weights_,
                   swin_backbones, xlib_table)

__all__ = [
    'PAD_SHIFT_ORDER', 'XlibReport', 'compare_xlib', 'diagnose',
    'mask_near_ties_', 'paired_drivers', 'randomise_weights_',
    'swin_backbones', 'xlib_table'
]
