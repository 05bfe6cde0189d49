# Swin-B as Encoder B (SDC BEV) up to stage 3, no skip.
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(bev_encoder=dict(
    backbone=dict(impl='timm', arch='base', out_indices=(0, 1, 2)),
    neck=dict(skips=[], out_stage=3)))
