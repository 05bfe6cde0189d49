# SKGE-Swin-T stage 1->4 exactly as the public SKGE-Swin code builds, trains
# and runs it (fachrinnk4869/skge-swin, skgeswin/model.py), on the real data
# like ./swin-t_s14_bev_transfuser.py. Differences from that config:
# * the BEV Swin-T pads before the cyclic shift like torchvision's swin_t
#   (impl='mmseg'), window 7 (docs/cross_library.md#window-7), stochastic
#   depth 0.2, its 4x4 patch conv with padding=1 and no bias, random init;
# * skip 1->4 by concat: the stage-1 map's LayerNorm (the backbone's output
#   norm), plain bilinear 64 -> 8 (no antialias, no pooling), channels
#   [stage 1 | stage 4], then the fusion conv over [rgb | stage 1 | stage 4];
# * ImageNet mean / std on 0..255 RGB without /255, Encoder A from
#   torchvision's ImageNet weights, x13's depth rounding, batch 8.
# Their released best_model.pth loads after
#   python tools/convert_checkpoint.py best_model.pth skgeswin_authors.pth \
#       --from skgeswin
# (docs/tools.md, configs/skge/README.md#the-authors-checkpoints).
_base_ = ['./swin-t_s14_bev_transfuser.py']

model = dict(
    data_preprocessor=dict(normalize='x13'),
    rgb_encoder=dict(backbone=dict(pretrained=True)),
    bev_encoder=dict(
        backbone=dict(impl='mmseg', window_size=7, drop_path_rate=0.2,
                      patch_padding=1, patch_bias=False, out_indices=(0, 3)),
        neck=dict(fusion='concat', in_stages=(1, 4), resize_mode='bilinear',
                  concat_order='source_first')),
    # x13's init of the control MLP (PyTorch's default bias), not the
    # active-unit bias of configs/_base_/models/x13.py
    head=dict(control_out_bias=None))

# "__" names are local to this file (mmengine drops them on load); the
# pipeline of configs/_base_/datasets/x13_carla.py with x13's depth rounding
__pipeline = [
    dict(type='LoadCarlaRGB'),
    dict(type='LoadCarlaDepth', rounding='x13'),
    dict(type='LoadCarlaSemantic'),
    dict(type='CarlaCenterCrop'),
    dict(type='PackDrivingInputs'),
]
train_dataloader = dict(batch_size=8, num_workers=4,
                        dataset=dict(pipeline=__pipeline))
val_dataloader = dict(batch_size=8, num_workers=4,
                      dataset=dict(pipeline=__pipeline))
test_dataloader = dict(dataset=dict(pipeline=__pipeline))
