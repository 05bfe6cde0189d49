"""Utilities: environment checks and the mmcv-lite fallback."""
from .env_check import check_mmcv_version
from .mmcv_ext_fallback import (MMCVOpUnavailable, install_mmcv_ext_standin,
                                is_standin_installed)
from .tensor_compare import (DiscreteDiff, TensorDiff, diff_table,
                             discrete_diff, judged_failures, seg_argmax_flips,
                             tensor_diff)

__all__ = ['MMCVOpUnavailable', 'check_mmcv_version',
           'install_mmcv_ext_standin', 'is_standin_installed']
__all__ += ['DiscreteDiff', 'TensorDiff', 'diff_table', 'discrete_diff',
            'judged_failures', 'seg_argmax_flips', 'tensor_diff']

#: loaded on first use (they import mmengine / mmseg, which must wait for
#: the mmcv fallback): the tools' one-line errors and strict loading
_LAZY = dict(CheckpointLoadError='checkpoint_loading',
             load_checkpoint_strict='checkpoint_loading')
__all__ += ['CheckpointLoadError', 'load_checkpoint_strict']


def __getattr__(name):
    if name in _LAZY:
        from importlib import import_module
        return getattr(import_module(f'.{_LAZY[name]}', __name__), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
