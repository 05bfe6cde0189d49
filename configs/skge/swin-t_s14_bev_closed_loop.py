# SKGE-Swin-T 1->4 (./swin-t_s14_bev.py's model) trained for closed-loop
# driving in the built-in world (docs/evaluation.md#closed-loop): the
# expert's closed-loop-physics routes of
# ../_base_/datasets/closed_loop_train.py and x13's schedule, bounded to 1
# epoch (45 min at one thread on a 2-core CPU, next to the x13 run).
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/closed_loop_train.py',
    '../_base_/schedules/x13_plateau.py',
]

train_cfg = dict(max_epochs=1)
