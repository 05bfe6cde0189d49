# SKGE-Swin-B as Encoder A (RGB), stage 1 resized down and fused into stage 4.
_base_ = [
    '../_base_/models/skge_swin_rgb.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(rgb_encoder=dict(
    backbone=dict(impl='timm', arch='base'),
    neck=dict(skips=[(1, 4)], out_stage=4)))
