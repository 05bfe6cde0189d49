# SKGE-Swin-B as Encoder B (SDC BEV), stage 2 fused into stage 4.
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(bev_encoder=dict(
    backbone=dict(impl='timm', arch='base'),
    neck=dict(skips=[(2, 4)], out_stage=4)))
