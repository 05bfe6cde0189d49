# x13's schedule on the real data (docs/training.md#schedule): AdamW lr 1e-4
# / wd 1e-3; lr x0.5 after 3 epochs without a better validation total loss
# (min 1e-6); early stop after 15, at most 200 epochs; the best checkpoint is
# the one with the lowest validation total loss (the unweighted sum of the 7
# task losses, reported by DrivingMetric). The built-in world uses
# ./x13_plateau_demo.py (the same, 10 epochs).
_base_ = ['../default_runtime.py']

optim_wrapper = dict(
    type='OptimWrapper',
    optimizer=dict(type='AdamW', lr=1e-4, weight_decay=1e-3))

param_scheduler = [
    dict(
        type='ReduceOnPlateauLR',
        monitor='driving/val_total_loss',
        rule='less',
        factor=0.5,
        patience=3,
        min_value=1e-6,
        by_epoch=True),
]

# x13 trains until early stopping (the 200-epoch bound only caps a run)
train_cfg = dict(type='EpochBasedTrainLoop', max_epochs=200, val_interval=1)
val_cfg = dict(type='ValLoop')
test_cfg = dict(type='TestLoop')

default_hooks = dict(
    checkpoint=dict(
        type='AtomicCheckpointHook',
        by_epoch=True,
        interval=1,
        max_keep_ckpts=1,
        save_last=True,
        save_best='driving/val_total_loss',
        rule='less'))

# a list replaces the runtime's: PlainCheckpointHook is listed again
custom_hooks = [
    dict(type='PlainCheckpointHook'),
    # (NonFiniteGuardHook is in the runtime's default_hooks)
    # one picture per 50 validation batches: WORK_DIR/vis/epoch_<e>/
    dict(type='DrivingVisualizationHook', interval=50),
    dict(
        type='EarlyStoppingHook',
        monitor='driving/val_total_loss',
        rule='less',
        min_delta=0.0,
        patience=15),
]
