# swin-t_s14_bev.py (SKGE-Swin-T, stage 1->4, timm Swin) on the real data:
# the TransFuser-2021 dataset with x13's splits (train batch 8) and x13's
# schedule (early stopping, at most 200 epochs). Set the data root as
# configs/_base_/datasets/x13_carla.py says.
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/x13_carla.py',
    '../_base_/schedules/x13_plateau.py',
]
# Encoder A (EfficientNet-B3) starts from torchvision's ImageNet weights, as
# both authors train it (docs/models.md#pretrained-weights; offline, the error
# names the file to place in torch's hub cache).
model = dict(rgb_encoder=dict(backbone=dict(pretrained=True)))
