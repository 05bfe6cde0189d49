# The built-in synthetic world (skge_mm/datasets/synthetic,
# docs/data.md#built-in-world): generated into data_root on first use (a few
# seconds per town on one core), then read by the same loader as the real
# TransFuser data (./x13_carla.py, whose pipeline, loaders and evaluators
# this keeps). Splits mirror x13's: two training towns, a validation town
# and a longer test town; train batch 4 (more updates within the demo
# budget of configs/_base_/schedules/x13_plateau_demo.py).
_base_ = ['./x13_carla.py']

train_dataloader = dict(
    batch_size=4,
    dataset=dict(
        type='SyntheticCarlaDataset',
        data_root='data/synthetic_carla',
        routes=['Synth01_tiny', 'Synth02_tiny'],
        synthetic=dict(num_routes=2, frames_per_route=40, seed=0)))
val_dataloader = dict(
    dataset=dict(
        type='SyntheticCarlaDataset',
        data_root='data/synthetic_carla',
        routes=['Synth05_tiny'],
        synthetic=dict(num_routes=1, frames_per_route=40, seed=0)))
test_dataloader = dict(
    dataset=dict(
        type='SyntheticCarlaDataset',
        data_root='data/synthetic_carla',
        routes=['Synth05_long'],
        synthetic=dict(num_routes=1, frames_per_route=80, seed=0)))
