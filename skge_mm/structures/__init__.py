"""Data structures shared by datasets, models and metrics."""
from .carla_classes import (CARLA_CLASSES, CARLA_PALETTE, EXTRA_TAG_BASE,
                            NUM_SEG_CLASSES)
from .driving_data_sample import DrivingDataSample
from .driving_targets import (TARGET_FIELDS, has_driving_gt, sample_fields,
                              sample_name, stack_driving_targets, stack_values)
from .seg_tags import map_extra_tags, tags_to_onehot

__all__ = ['DrivingDataSample', 'CARLA_CLASSES', 'CARLA_PALETTE',
           'NUM_SEG_CLASSES', 'EXTRA_TAG_BASE', 'map_extra_tags',
           'tags_to_onehot', 'TARGET_FIELDS', 'has_driving_gt',
           'sample_fields', 'sample_name', 'stack_driving_targets',
           'stack_values']
