# x13 as the authors' released code trains and runs it (Natan & Miura,
# T-IV 2023; docs/models.md#architecture), on the real data like
# ./x13_transfuser.py: ImageNet mean / std on 0..255 RGB without /255
# (docs/data.md#input-normalisation), Encoder A from torchvision's ImageNet
# weights (efficientnet_b3 IMAGENET1K_V1, as their pretrained=True), depth
# decoded with their float rounding (float64, then x1000 in float32;
# docs/data.md#file-formats), batch 20 and 4 loader workers.
# Their released best_model.pth loads after
#   python tools/convert_checkpoint.py best_model.pth x13_authors.pth \
#       --from x13
# (docs/tools.md, configs/skge/README.md#the-authors-checkpoints).
_base_ = ['./x13_transfuser.py']

model = dict(
    data_preprocessor=dict(normalize='x13'),
    rgb_encoder=dict(backbone=dict(pretrained=True)),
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
train_dataloader = dict(batch_size=20, num_workers=4,
                        dataset=dict(pipeline=__pipeline))
val_dataloader = dict(batch_size=20, num_workers=4,
                      dataset=dict(pipeline=__pipeline))
test_dataloader = dict(dataset=dict(pipeline=__pipeline))
