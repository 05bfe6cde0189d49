# Training data for the closed-loop rows (docs/evaluation.md#closed-loop):
# the built-in world's expert driving with the closed-loop physics on towns
# whose map seeds are none of the evaluation sets' (configs/routes: maps
# 101-104 and 201-205; these are seeded by their names), TransFuser-style
# steering noise, no LiDAR. Written once, before training, by
#   python tools/make_synthetic_data.py data/synthetic_closed_loop \
#       --towns Synth31_short Synth32_short Synth33_short Synth34_short \
#       Synth35_short Synth36_short Synth37_short Synth38_short \
#       Synth39_short --routes 2 --frames 50 --seed 0 --no-lidar --physics
# (a second run into the same folder needs --overwrite, which replaces each
# town whole)
# then read by the same loader as the real data (./x13_carla.py, whose
# pipeline, loaders and evaluators this keeps): train on Synth31-38,
# validate and test on Synth39; train batch 4.
_base_ = ['./x13_carla.py']

train_dataloader = dict(
    batch_size=4,
    dataset=dict(
        data_root='data/synthetic_closed_loop',
        routes=[f'Synth{town}_short' for town in range(31, 39)]))
val_dataloader = dict(
    dataset=dict(
        data_root='data/synthetic_closed_loop', routes=['Synth39_short']))
test_dataloader = dict(
    dataset=dict(
        data_root='data/synthetic_closed_loop', routes=['Synth39_short']))
