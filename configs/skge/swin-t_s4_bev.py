# Swin-T as Encoder B (SDC BEV), stage 4, no skip.
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(bev_encoder=dict(
    backbone=dict(impl='timm', arch='tiny'),
    neck=dict(skips=[], out_stage=4)))
