# Runtime shared by every config: registry scope, plugin import, hooks,
# logging, visualisation, environment and seed.
default_scope = 'mmseg'
custom_imports = dict(
    imports=['skge_mm.registration'], allow_failed_imports=False)

env_cfg = dict(
    cudnn_benchmark=False,
    mp_cfg=dict(mp_start_method='fork', opencv_num_threads=0),
    dist_cfg=dict(backend='nccl'),
)

default_hooks = dict(
    timer=dict(type='IterTimerHook'),
    logger=dict(type='LoggerHook', interval=5, log_metric_by_epoch=True),
    param_scheduler=dict(type='ParamSchedulerHook'),
    # mmengine's CheckpointHook, but a kill during a save cannot lose the
    # last checkpoint (docs/reliability.md#checkpoints)
    checkpoint=dict(type='AtomicCheckpointHook', by_epoch=True, interval=1,
                    max_keep_ckpts=3),
    sampler_seed=dict(type='DistSamplerSeedHook'),
    # random states in checkpoints: exact --resume (docs/training.md#resume)
    exact_resume=dict(type='ExactResumeHook'),
    # a NaN / inf loss or gradient skips the step (naming the batch's
    # samples), 10 in a row stop the run; non-finite weights are never
    # saved (docs/reliability.md#training-guard). A default hook, so a
    # config that replaces custom_hooks keeps it; tune it with
    # default_hooks = dict(nonfinite_guard=dict(action='stop')).
    nonfinite_guard=dict(type='NonFiniteGuardHook', action='skip',
                         max_consecutive_skips=10),
)
# PlainCheckpointHook keeps checkpoints loadable with weights_only=True
# (see skge_mm/engine/plain_checkpoint.py); keep it when overriding.
custom_hooks = [dict(type='PlainCheckpointHook')]

# TensorBoard is added by skge_mm when the `tensorboard` package is installed
# (OptionalTensorboardVisBackend is a no-op otherwise).
visualizer = dict(
    type='Visualizer',
    vis_backends=[
        dict(type='LocalVisBackend'),
        dict(type='OptionalTensorboardVisBackend'),
    ],
    name='visualizer')

# Smooth training losses and timings over 10 iterations, but never the
# validation metrics (mmengine's default pattern would average
# `driving/val_total_loss` over the last 10 epochs in the logs).
log_processor = dict(
    by_epoch=True,
    window_size=10,
    mean_pattern=r'^(?!driving/).*(loss|time|data_time|grad_norm).*')
log_level = 'INFO'
load_from = None
resume = False
randomness = dict(seed=0, deterministic=False)
