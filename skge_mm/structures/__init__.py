"""Data structures shared by datasets, models and metrics.

Names are imported from their modules on first use
(:mod:`skge_mm.utils.lazy_exports`).
"""
from skge_mm.utils.lazy_exports import lazy_exports

__getattr__, __all__ = lazy_exports(__name__, {
    '.carla_classes': [
        'CARLA_CLASSES', 'CARLA_PALETTE', 'EXTRA_TAG_BASE', 'MAX_SEG_TAG',
        'NUM_SEG_CLASSES'],
    '.driving_data_sample': [
        'DrivingDataSample'],
    '.driving_targets': [
        'TARGET_FIELDS', 'has_driving_gt', 'sample_fields', 'sample_name',
        'stack_driving_targets', 'stack_values'],
    '.output_liveness': [
        'BOUNDED_OUTPUTS', 'CONSTANT_ATOL', 'BoundedOutput', 'DeadOutput',
        'OutputRanges', 'bounded_values'],
    '.seg_tags': [
        'map_extra_tags', 'tags_to_onehot'],
})
