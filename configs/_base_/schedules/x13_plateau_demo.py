# ./x13_plateau.py bounded to a 10-epoch demo, for the built-in synthetic
# world (configs/_base_/datasets/synthetic_world.py): the same optimizer,
# plateau lr, early stopping, MGN and checkpoints; at most 10 epochs.
_base_ = ['./x13_plateau.py']

train_cfg = dict(max_epochs=10)
