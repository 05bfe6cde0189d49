# SKGE-Swin-T, Encoder B: a Swin-T on the SDC BEV whose stage-1 output is
# resized to stage 4 and fused into it (1->4); timm ("official") Swin.
# The project's main job, on the built-in synthetic world with the 10-epoch
# demo schedule; swin-t_s14_bev_transfuser.py trains it on the real data.
# The model is the base's unchanged (its defaults are this row:
# impl='timm', arch='tiny', skips=[(1, 4)], out_stage=4).
# The control head starts with its ReLU units active: the base model sets
# head=dict(control_out_bias=(0.5, 0.5, 0.5)), steer starting at 0
# (docs/training.md#dead-outputs; the *_authors configs keep x13's init).
_base_ = [
    '../_base_/models/skge_swin_bev.py',
    '../_base_/datasets/synthetic_world.py',
    '../_base_/schedules/x13_plateau_demo.py',
]
