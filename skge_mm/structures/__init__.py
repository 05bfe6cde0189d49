"""Data structures shared by datasets, models and metrics.

The names below load from their modules on first use, so that a pure-Python
module of this package (``skge_mm.structures.infractions``, the infraction
table) imports without torch.
"""
import importlib

#: exported name → its module in this package
_EXPORTS = {
    'CARLA_CLASSES': 'carla_classes', 'CARLA_PALETTE': 'carla_classes',
    'EXTRA_TAG_BASE': 'carla_classes', 'NUM_SEG_CLASSES': 'carla_classes',
    'DrivingDataSample': 'driving_data_sample',
    'TARGET_FIELDS': 'driving_targets', 'has_driving_gt': 'driving_targets',
    'sample_fields': 'driving_targets', 'sample_name': 'driving_targets',
    'stack_driving_targets': 'driving_targets',
    'stack_values': 'driving_targets', 'map_extra_tags': 'seg_tags',
    'tags_to_onehot': 'seg_tags'
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(f'.{module}', __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = list(_EXPORTS)
