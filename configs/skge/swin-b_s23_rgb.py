# SKGE-Swin-B as Encoder A (RGB) up to stage 3, stage 2 fused into stage 3.
_base_ = [
    '../_base_/models/skge_swin_rgb.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(
    rgb_encoder=dict(
        backbone=dict(impl='timm', arch='base', out_indices=(0, 1, 2)),
        neck=dict(skips=[(2, 3)], out_stage=3)),
    seg_decoder=dict(channels=(64, 128)))
