"""Test-only components for tests/engine/test_dist_train.py and
tests/engine/test_mgn.py.

:class:`RankProbeHook` records what each rank trained on; :class:`TwoTaskToy`
(with :class:`TwoTaskInputs`) is a model whose MGN updates are known in
closed form. Imported in the training processes through the test config's
``custom_imports`` (``tests/engine/`` is put on their PYTHONPATH).
"""
import json
import os.path as osp
from typing import Optional, Sequence

import numpy as np
import torch
import torch.distributed as dist
from mmengine.dist import get_dist_info
from mmengine.hooks import Hook
from mmengine.model import BaseModel, is_model_wrapper
from mmseg.registry import DATASETS, HOOKS, MODELS
from torch import nn
from torch.utils.data import Dataset

from skge_mm.structures import DrivingDataSample

#: inputs x of the toy: batch 1 (first), batch 2 (last) of one process
X = np.array([[1.0, 2.0], [3.0, -1.0]])
#: the toy's fixed shared layer W
W0 = np.array([[0.5, -0.2], [0.1, 0.3]])
#: task t's loss is (W x) . u_t + C0
U = {'a': np.array([1.0, 2.0]), 'b': np.array([-0.5, 1.5])}
C0 = 10.0  # keeps both losses positive


@DATASETS.register_module()
class TwoTaskInputs(Dataset):
    """Rows of ``rows`` (default :data:`X`) as float32 [2] inputs; each
    item's data sample holds ``frame`` = its index."""

    def __init__(self, rows: Optional[Sequence[Sequence[float]]] = None):
        self.rows = np.asarray(X if rows is None else rows, np.float64)

    def __len__(self):
        return len(self.rows)

    def __getitem__(self, i):
        return dict(inputs=torch.tensor(self.rows[i], dtype=torch.float32),
                    data_samples=DrivingDataSample(metainfo=dict(frame=i)))


@MODELS.register_module()
class TwoTaskToy(BaseModel):
    """L_t = (W x) . u_t + C0: linear in W, so dL_t/dW = u_t x^T.

    Owns its MGN balancer like SKGEDriver: built from ``loss_balancer``
    (``tasks`` a, b measured on ``shared.weight``), called from
    ``parse_losses``.
    """

    tasks = ('a', 'b')

    def __init__(self, loss_balancer: Optional[dict] = None):
        super().__init__()
        self.shared = nn.Linear(2, 2, bias=False)
        with torch.no_grad():
            self.shared.weight.copy_(torch.tensor(W0))
        self.register_buffer('task_weights', torch.ones(2))
        self.loss_balancer = None if loss_balancer is None else MODELS.build(
            loss_balancer, default_args=dict(
                tasks=self.tasks, shared_params=dict(shared='shared.weight'),
                task_groups=dict(shared=('a', 'b'))))

    def forward(self, inputs, data_samples=None, mode='loss'):
        y = self.shared(torch.stack(inputs))
        raw = {t: (y @ torch.tensor(U[t], dtype=torch.float32)).mean() + C0
               for t in self.tasks}
        weights = self.task_weights.clone()  # the balancer updates the buffer
        out = {f'loss_{t}': weights[i] * raw[t]
               for i, t in enumerate(self.tasks)}
        out.update({f'raw_{t}': raw[t] for t in self.tasks})
        return out

    def parse_losses(self, losses):
        total, log_vars = super().parse_losses(losses)
        if self.loss_balancer is not None:
            total = self.loss_balancer.balance(self, losses, total, log_vars)
        return total, log_vars


def _weights(runner) -> dict:
    model = runner.model.module if is_model_wrapper(runner.model) \
        else runner.model
    # copies: numpy() of a CPU tensor shares its memory
    return {k: v.detach().cpu().numpy().copy()
            for k, v in model.state_dict().items()}


@HOOKS.register_module()
class RankProbeHook(Hook):
    """Record each rank's sample indices and its first and last weights.

    Writes ``probe_rank{R}.json`` (``rank``, ``world_size``, ``backend``,
    ``wrapper``: the model wrapper's class name, ``frames``: epoch →
    dataset indices trained on) and
    ``weights_rank{R}_{start,end}.npz`` into the work dir after the run.
    """

    def __init__(self) -> None:
        self.frames = {}
        self.start: Optional[dict] = None

    def before_train(self, runner) -> None:
        self.start = _weights(runner)

    def after_train_iter(self, runner, batch_idx: int,
                         data_batch: Optional[dict] = None,
                         outputs: Optional[dict] = None) -> None:
        frames = [s.metainfo['frame'] for s in data_batch['data_samples']]
        self.frames.setdefault(str(runner.epoch), []).extend(frames)

    def after_run(self, runner) -> None:
        rank, world_size = get_dist_info()
        record = dict(rank=rank, world_size=world_size,
                      backend=dist.get_backend(),
                      wrapper=type(runner.model).__name__,
                      frames=self.frames)
        with open(osp.join(runner.work_dir, f'probe_rank{rank}.json'),
                  'w') as f:
            json.dump(record, f)
        np.savez(osp.join(runner.work_dir, f'weights_rank{rank}_start.npz'),
                 **self.start)
        np.savez(osp.join(runner.work_dir, f'weights_rank{rank}_end.npz'),
                 **_weights(runner))
