# The one real CARLA route shared with the project (95 frames -> 90 samples),
# read-only: the index cache goes to ~/.cache/skge_mm (or $SKGE_MM_CACHE_DIR).
# data_root is relative to the project root (where tools/train.py runs).
_base_ = ['./x13_carla.py']

train_dataloader = dict(dataset=dict(
    data_root='../shared/data/carla_sample', routes=['Town10_tiny']))
val_dataloader = dict(dataset=dict(
    data_root='../shared/data/carla_sample', routes=['Town10_tiny']))
test_dataloader = dict(dataset=dict(
    data_root='../shared/data/carla_sample', routes=['Town10_tiny']))
