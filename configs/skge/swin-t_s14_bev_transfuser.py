# swin-t_s14_bev.py (SKGE-Swin-T, stage 1->4, timm Swin) on the real data:
# the TransFuser-2021 dataset with x13's splits (train batch 8) and x13's
# schedule (early stopping, at most 200 epochs). Set the data root as
# configs/_base_/datasets/x13_carla.py says.
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/x13_carla.py',
    '../_base_/schedules/x13_plateau.py',
]
