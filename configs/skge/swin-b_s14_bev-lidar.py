# SKGE-Swin-B as Encoder B, stage 1 into 4, on the SDC BEV + the 2 LiDAR
# histogram channels (25 input channels).
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/synthetic_world_lidar.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
model = dict(
    sdc=dict(with_lidar=True),
    bev_encoder=dict(
        backbone=dict(impl='timm', arch='base', in_channels=25),
        neck=dict(skips=[(1, 4)], out_stage=4)))
