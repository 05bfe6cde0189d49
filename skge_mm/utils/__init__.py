"""The ground floor: errors, the atomic writer, CLI helpers, path-name
sanitising, environment checks and the mmcv-lite fallback. Importing it
loads neither torch nor mmengine; each name below is imported from its
module on first use."""
from importlib import import_module

#: public name -> module of this package that defines it
_LAZY = dict(
    MMCVOpUnavailable='mmcv_ext_fallback',
    install_mmcv_ext_standin='mmcv_ext_fallback',
    is_standin_installed='mmcv_ext_fallback',
    check_mmcv_version='env_check',
    DiscreteDiff='tensor_compare', TensorDiff='tensor_compare',
    diff_table='tensor_compare', discrete_diff='tensor_compare',
    judged_failures='tensor_compare', seg_argmax_flips='tensor_compare',
    tensor_diff='tensor_compare',
    CheckpointLoadError='checkpoint_loading',
    load_checkpoint_strict='checkpoint_loading',
    safe_name='path_names')

__all__ = sorted(_LAZY)


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(f'.{_LAZY[name]}', __name__), name)
    if name in ('cli', 'atomic_write', 'errors', 'runner_config',
                'path_names'):
        return import_module(f'.{name}', __name__)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
