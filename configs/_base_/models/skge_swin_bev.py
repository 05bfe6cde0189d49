# SKGE-Swin, Encoder B variant (docs/models.md#architecture): x13 with its
# BEV encoder (EfficientNet-B1) replaced by a stage-skip Swin on the
# 23-channel SDC BEV (docs/models.md#skip-patterns). Defaults: Swin-T on the
# timm ("official") implementation, stage 1 fused into stage 4; leaf configs
# override the impl (timm or mmseg), arch and the skip pattern.
_base_ = ['./x13.py']

model = dict(bev_encoder=dict(
    _delete_=True,
    backbone=dict(type='SKGESwin', impl='timm', arch='tiny', in_channels=23,
                  img_size=256, window_size=8, drop_path_rate=0.1,
                  out_indices=(0, 1, 2, 3)),
    neck=dict(type='StageSkipNeck', skips=[(1, 4)], fusion='add',
              out_stage=4)))
