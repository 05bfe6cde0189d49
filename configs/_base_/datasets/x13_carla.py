# The real data: the TransFuser-2021 expert dataset with x13's splits
# (docs/data.md#samples-and-splits): train on Town01-04/06 long+short+tiny
# and Town07/10 short+tiny, validate on Town05 short+tiny, test (offline,
# "predict_expert") on Town05 long; train batch 8.
# data_root is set in each loader below: point it at your copy with a leaf
# config, or on the command line (D=/data/14_weathers_full_data):
#   --cfg-options train_dataloader.dataset.data_root=$D
#       val_dataloader.dataset.data_root=$D
#       test_dataloader.dataset.data_root=$D
# or link your copy to the default path (layout: docs/data.md#dataset-layout).
#
# Names starting with "__" are local to this file: mmengine drops them when
# it loads the config, so the saved config shows only the real settings.
__train_routes = [
    f'Town{town:02d}_{kind}' for town in (1, 2, 3, 4, 6)
    for kind in ('long', 'short', 'tiny')
] + [
    f'Town{town:02d}_{kind}' for town in (7, 10) for kind in ('short', 'tiny')
]

# No augmentation and no normalisation here (x13 has none; the model's data
# preprocessor normalises, docs/data.md#input-normalisation). Seg one-hot is
# left to the model's loss.
__dataset = dict(
    type='CarlaTransFuserDataset',
    data_root='data/transfuser/14_weathers_full_data',
    pipeline=[
        dict(type='LoadCarlaRGB'),
        dict(type='LoadCarlaDepth'),
        dict(type='LoadCarlaSemantic'),
        dict(type='CarlaCenterCrop'),
        dict(type='PackDrivingInputs'),
    ])

# Sized for a 2-core machine: raise num_workers / batch_size on a real box
# (x13 used batch 20, 4 workers).
__loader = dict(
    num_workers=2,
    persistent_workers=True,
    collate_fn=dict(type='pseudo_collate'))

train_dataloader = dict(
    batch_size=8,
    sampler=dict(type='DefaultSampler', shuffle=True),
    dataset=dict(__dataset, routes=__train_routes),
    **__loader)
val_dataloader = dict(
    batch_size=8,
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(__dataset, routes=['Town05_short', 'Town05_tiny'],
                 test_mode=True),
    **__loader)
test_dataloader = dict(
    batch_size=1,
    sampler=dict(type='DefaultSampler', shuffle=False),
    dataset=dict(__dataset, routes=['Town05_long'], test_mode=True),
    **__loader)

# x13's offline metrics and the validation total loss
# (docs/evaluation.md#offline-metrics)
val_evaluator = dict(type='DrivingMetric')
test_evaluator = dict(type='DrivingMetric')
