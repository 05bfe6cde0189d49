# x13 (Natan & Miura; docs/models.md#architecture): EfficientNet-B3 on RGB
# (Encoder A), the UNet seg decoder, the SDC BEV of the predicted seg + depth
# (docs/models.md#sdc-bev), EfficientNet-B1 on the 23-channel BEV (Encoder
# B), and the multitask head (GRU waypoints, control MLP, traffic-light /
# stop-sign head). 20,985,934 parameters.
# x13 applies ImageNet mean/std to 0-255 values; set
# model.data_preprocessor.normalize='x13' to reproduce that quirk
# (docs/data.md#input-normalisation).
model = dict(
    type='SKGEDriver',
    data_preprocessor=dict(type='DrivingDataPreprocessor',
                           normalize='imagenet'),
    rgb_encoder=dict(
        backbone=dict(type='X13EfficientNet', arch='b3',
                      out_indices=(1, 2, 3, 5, 8))),
    seg_decoder=dict(type='UNetSegDecoder', channels=(40, 32, 48, 136)),
    sdc=dict(type='SDCBEV', mode='x13'),
    bev_encoder=dict(
        backbone=dict(type='X13EfficientNet', arch='b1', in_channels=23,
                      out_indices=(8, ), kaiming=True)),
    # the control MLP's last Linear starts with bias 0.5 on its three ReLU
    # units (steer 0, throttle 0.375, brake 0.5: the middle of each target
    # range), so they start active; x13's PyTorch default bias can start the
    # steer unit dead on every frame (docs/training.md#dead-outputs). The
    # *_authors configs keep x13's init: control_out_bias=None.
    head=dict(type='MultiTaskDrivingHead', control_out_bias=(0.5, 0.5, 0.5)),
    # the 7 task losses (docs/training.md#losses): BCE + Dice on the seg
    # probabilities, L1 on waypoints (m), controls and the two flags
    losses=dict(
        seg=dict(type='BCEDiceLoss'),
        wp=dict(type='DrivingL1Loss'),
        steer=dict(type='DrivingL1Loss'),
        throttle=dict(type='DrivingL1Loss'),
        brake=dict(type='DrivingL1Loss'),
        tl=dict(type='DrivingL1Loss'),
        ss=dict(type='DrivingL1Loss')),
    # GT tags 23..27 get x13's all-zero one-hot (True: their base classes)
    seg_map_extra=False,
    # MGN adaptive task weights, the released code's rule, once per epoch on
    # the last batch (docs/training.md#mgn). shared_params=None: the model's
    # shared_param_names (last Encoder-A conv -> rgb, fusion conv -> fusion);
    # weight_lr=None follows the optimizer's lr; initial_sum=None: the
    # weights' sum when training starts. None here: plain summed losses.
    loss_balancer=dict(
        type='MGNBalancer',
        mode='x13',
        alpha=1.5,
        task_groups=dict(rgb=('seg', 'tl', 'ss'),
                         fusion=('wp', 'steer', 'throttle', 'brake')),
        shared_params=None,
        weight_lr=None,
        initial_sum=None),
)
