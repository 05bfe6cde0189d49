# SKGE-Swin-B as Encoder A (RGB), stage 4 resized up and fused into stage 1.
_base_ = [
    '../_base_/models/skge_swin_rgb.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(rgb_encoder=dict(
    backbone=dict(impl='timm', arch='base'),
    neck=dict(skips=[(4, 1)], out_stage=4)))
