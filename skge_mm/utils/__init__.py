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
