# Smoke run of the main job (./swin-t_s14_bev.py): the same model, data
# pipeline, schedule and hooks on a tiny slice of the built-in world.
# `python tools/train.py configs/skge/swin-t_s14_bev_smoke.py` generates its
# data, trains, validates, and saves a checkpoint and a validation panel in
# under a minute on a 2-core CPU (docs/get_started.md#smoke-run). Only sizes
# change below; its metrics mean nothing (one epoch on 20 samples).
_base_ = ['./swin-t_s14_bev.py']

# data of its own, so the main job's data/synthetic_carla stays untouched
__data_root = 'data/synthetic_carla_smoke'

train_dataloader = dict(
    dataset=dict(
        data_root=__data_root,
        # 1 route of 15 frames per town (10 samples), 20 samples: at batch 4,
        # 5 iterations (the main job: 2 routes of 40 frames, 35 iterations)
        synthetic=dict(num_routes=1, frames_per_route=15)))
val_dataloader = dict(
    dataset=dict(
        data_root=__data_root,
        # 1 route of 10 frames: 5 samples, one batch (the main job: 35)
        synthetic=dict(num_routes=1, frames_per_route=10)))
test_dataloader = dict(
    dataset=dict(
        data_root=__data_root,
        # 1 route of 10 frames: 5 samples for tools/test.py (the main job: 75)
        synthetic=dict(num_routes=1, frames_per_route=10)))

# 1 epoch instead of 10; validation, the checkpoint and the panel follow it
# as in the main job (val_interval and the checkpoint interval stay 1)
train_cfg = dict(max_epochs=1)
