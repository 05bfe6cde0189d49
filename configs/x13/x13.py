# x13 (Natan & Miura, T-IV 2023): EfficientNet-B3 RGB encoder, SDC BEV,
# EfficientNet-B1 BEV encoder, MGN, x13's schedule; on the built-in
# synthetic world with the 10-epoch demo schedule (x13_transfuser.py: the
# real data).
# The control head starts with its ReLU units active: the base model sets
# head=dict(control_out_bias=(0.5, 0.5, 0.5)), steer starting at 0
# (docs/training.md#dead-outputs; the *_authors configs keep x13's init).
_base_ = [
    '../_base_/models/x13.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
