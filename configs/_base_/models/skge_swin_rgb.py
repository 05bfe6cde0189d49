# SKGE-Swin, Encoder A variant (docs/models.md#architecture): x13 with its
# RGB encoder (EfficientNet-B3) replaced by a stage-skip Swin; the UNet seg
# decoder runs on the Swin stage maps (strides 4..32, up-sampled x4 to the
# input at the end). Defaults: Swin-B on the timm ("official")
# implementation, stage 1 fused into stage 4; leaf configs override the
# impl, arch, skip pattern (docs/models.md#skip-patterns) and decoder
# channels.
_base_ = ['./x13.py']

model = dict(
    rgb_encoder=dict(
        _delete_=True,
        backbone=dict(type='SKGESwin', impl='timm', arch='base',
                      in_channels=3, img_size=256, window_size=8,
                      drop_path_rate=0.2, out_indices=(0, 1, 2, 3)),
        neck=dict(type='StageSkipNeck', skips=[(1, 4)], fusion='add',
                  out_stage=4)),
    # decoder widths for Swin-B stages (128, 256, 512, 1024)
    seg_decoder=dict(channels=(64, 128, 256)))
