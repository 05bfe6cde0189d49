# ./synthetic_world.py plus the LiDAR: every frame must have lidar/NNNN.npy,
# turned into TransFuser-2021's 2-bin BEV histogram [2, 256, 256]
# (docs/data.md#file-formats). The same overrides on ./x13_carla.py give the
# real data with LiDAR.
_base_ = ['./synthetic_world.py']

# "__" names are local to this file (mmengine drops them on load)
__lidar = dict(
    modalities=('rgb', 'depth', 'seg', 'lidar'),
    pipeline=[
        dict(type='LoadCarlaRGB'),
        dict(type='LoadCarlaDepth'),
        dict(type='LoadCarlaSemantic'),
        dict(type='LoadCarlaLidar'),
        dict(type='CarlaCenterCrop'),
        dict(type='LidarToHistogram'),
        dict(type='PackDrivingInputs'),
    ])
train_dataloader = dict(dataset=__lidar)
val_dataloader = dict(dataset=__lidar)
test_dataloader = dict(dataset=__lidar)
