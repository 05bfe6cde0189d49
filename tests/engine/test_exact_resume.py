"""--resume continues bit-identically on CPU (docs/training.md#resume).

N epochs uninterrupted vs a run stopped after epoch k (or killed with
SIGKILL in epoch k + 1, or stopped in the middle of an epoch with iteration
checkpoints) and resumed to N: every tensor of the final checkpoint, the MGN
task weights, the optimizer state and every validation metric are equal
(max |diff| = 0).
"""
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict

import numpy as np
import pytest
import torch
from mmengine.config import Config
from mmengine.evaluator import BaseMetric
from mmengine.hooks import Hook
from mmengine.runner import Runner
from mmseg.registry import DATASETS, HOOKS, METRICS, MODELS
from torch import nn
from torch.utils.data import BatchSampler, DataLoader, SequentialSampler

from skge_mm.engine import safe_torch_load, to_plain
from skge_mm.engine.hooks.exact_resume_hook import RESUME_STATE_KEY
from skge_mm.engine.rng_state import (SkipFirstSampler, capture_rng_state,
                                      derive_seed, epoch_generator,
                                      restore_rng_state, seed_worker)
from skge_mm.testing.toy_driving import (ToyWaypointDataset,
                                         ToyWaypointRegressor)

REPO = Path(__file__).resolve().parents[2]


def _draw() -> list:
    """A few numbers from every global stream."""
    return [torch.rand(3).tolist(), np.random.rand(3).tolist(),
            np.random.randn(1).tolist(), [random.random() for _ in range(3)]]


def _flat(obj, prefix=''):
    """(path, tensor) of every tensor / numeric array in a nested object."""
    if isinstance(obj, torch.Tensor):
        yield prefix, obj
    elif isinstance(obj, np.ndarray):
        yield prefix, torch.as_tensor(obj)
    elif isinstance(obj, dict):
        for key, value in obj.items():
            yield from _flat(value, f'{prefix}.{key}')
    elif isinstance(obj, (list, tuple)):
        for index, value in enumerate(obj):
            yield from _flat(value, f'{prefix}[{index}]')


def _max_abs_diff(a, b) -> float:
    """max |a - b| over two equally laid-out nested objects (inf: layout)."""
    fa, fb = dict(_flat(a)), dict(_flat(b))
    if fa.keys() != fb.keys():
        return float('inf')
    worst = 0.0
    for key, value in fa.items():
        other = fb[key]
        if value.shape != other.shape or value.dtype != other.dtype:
            return float('inf')
        if value.numel():
            worst = max(worst, float((value.double() -
                                      other.double()).abs().max()))
    return worst


# --------------------------------------------------------------------------
# the random streams as plain data
# --------------------------------------------------------------------------

def test_rng_state_round_trip_loads_weights_only(tmp_path):
    state = capture_rng_state()
    first = _draw()
    path = tmp_path / 'rng.pth'
    torch.save({'rng': to_plain(state)}, path)
    unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(str(path))
    assert all(g.startswith('numpy.') for g in unsafe), unsafe
    _draw()  # move every stream on
    restore_rng_state(safe_torch_load(str(path))['rng'])
    assert _draw() == first
    with pytest.raises(ValueError, match='version'):
        restore_rng_state({'version': 99})


def test_derived_seeds_depend_on_seed_epoch_and_rank_only():
    assert derive_seed(0, 3, 0) == derive_seed(0, 3, 0)
    seeds = {derive_seed(s, e, r) for s in (0, 1) for e in (0, 1, 2)
             for r in (0, 1)}
    assert len(seeds) == 12
    torch.manual_seed(1)
    a = torch.randint(0, 2**62, (1, ), generator=epoch_generator(0, 2))
    torch.manual_seed(2)  # the global generator plays no part
    b = torch.randint(0, 2**62, (1, ), generator=epoch_generator(0, 2))
    c = torch.randint(0, 2**62, (1, ), generator=epoch_generator(0, 3))
    assert a == b and a != c


class _RandomItems(torch.utils.data.Dataset):
    """Items drawn from numpy, random and torch (a random pipeline)."""

    def __len__(self):
        return 2

    def __getitem__(self, index):
        return torch.tensor([np.random.rand(), random.random(),
                             torch.rand(()).item()])


def _epoch_items(epoch: int, init_fn) -> torch.Tensor:
    loader = DataLoader(_RandomItems(), batch_size=2, num_workers=1,
                        worker_init_fn=init_fn,
                        generator=epoch_generator(0, epoch))
    return next(iter(loader))


def test_seed_worker_gives_each_epoch_its_own_reproducible_draws():
    first = _epoch_items(1, seed_worker)
    torch.manual_seed(123)  # the global generator plays no part
    assert torch.equal(_epoch_items(1, seed_worker), first)
    assert not torch.equal(_epoch_items(2, seed_worker), first)


def test_skip_first_sampler_drops_the_trained_batches():
    sampler = SkipFirstSampler(SequentialSampler(range(10)), 6)
    batches = list(BatchSampler(sampler, batch_size=3, drop_last=False))
    assert batches == [[6, 7, 8], [9]]
    assert len(sampler) == 4 and sampler.data_source == range(10)


def test_hook_is_in_every_config_through_default_runtime():
    cfg = Config.fromfile(str(REPO / 'configs/x13/x13.py'))
    assert cfg.default_hooks.exact_resume.type == 'ExactResumeHook'


# --------------------------------------------------------------------------
# a small random model: dropout, a random pipeline, a plateau scheduler
# --------------------------------------------------------------------------

@DATASETS.register_module(force=True)
class RandomToyDataset(ToyWaypointDataset):
    """Toy items plus noise from numpy, ``random`` and torch (augmentation).
    """

    def __getitem__(self, idx: int) -> dict:
        item = super().__getitem__(idx)
        noise = (np.random.randn(*item['inputs'].shape) * 0.1 +
                 random.gauss(0, 0.1))
        item['inputs'] = (item['inputs'] + torch.as_tensor(noise).float() +
                          0.1 * torch.randn_like(item['inputs']))
        return item


@MODELS.register_module(force=True)
class DropoutToyRegressor(ToyWaypointRegressor):
    """The toy regressor with dropout on its input [B, feat_dim]."""

    def __init__(self, feat_dim: int = 8, **kwargs) -> None:
        super().__init__(feat_dim=feat_dim, **kwargs)
        self.drop = nn.Dropout(0.3)

    def forward(self, inputs, data_samples=None, mode='tensor'):
        if isinstance(inputs, (list, tuple)):
            inputs = torch.stack(inputs)
        return super().forward(self.drop(inputs), data_samples, mode)


@METRICS.register_module(force=True)
class ToyL1Metric(BaseMetric):
    """Mean |predicted - true| waypoint error (m) of the toy model."""

    default_prefix = 'toy'

    def process(self, data_batch, data_samples) -> None:
        for sample in data_samples:  # the evaluator passes dicts
            self.results.append(float((sample['pred_waypoints'] -
                                       sample['gt_waypoints']).abs().mean()))

    def compute_metrics(self, results) -> Dict[str, float]:
        return dict(l1=float(np.mean(results)))


#: per experiment name: [(epoch, metrics)] of every validation
VALIDATIONS: Dict[str, list] = {}


@HOOKS.register_module(force=True)
class RecordValidationHook(Hook):
    """Records each validation's metrics in ``VALIDATIONS``."""

    priority = 'LOWEST'

    def after_val_epoch(self, runner, metrics=None) -> None:
        VALIDATIONS.setdefault(runner.experiment_name, []).append(
            (runner.epoch, dict(metrics or {})))


class _Crash(RuntimeError):
    """Raised by :class:`CrashAfterIterHook` (a simulated failure)."""


@HOOKS.register_module(force=True)
class CrashAfterIterHook(Hook):
    """Stops the run with an error right after iteration ``iteration``."""

    priority = 'LOWEST'  # after the checkpoint of that iteration is saved

    def __init__(self, iteration: int) -> None:
        self.iteration = iteration

    def after_train_iter(self, runner, batch_idx, data_batch=None,
                         outputs=None) -> None:
        if runner.iter + 1 == self.iteration:
            raise _Crash(f'stopped after iteration {self.iteration}')


def _toy_cfg(work_dir, max_epochs, name, resume=False, workers=0,
             by_epoch=True, interval=1, persistent=False):
    cfg = Config.fromfile(str(REPO / 'configs/demo/toy_waypoints.py'))
    cfg.work_dir = str(work_dir)
    cfg.experiment_name = f'{name}_{id(cfg)}'
    cfg.resume = resume
    cfg.model = dict(type='DropoutToyRegressor', feat_dim=8)
    loader = dict(batch_size=4, num_workers=workers,
                  persistent_workers=persistent,
                  collate_fn=dict(type='pseudo_collate'))
    # persistent workers are seeded once, when first started, so they keep
    # a resumed run exact only with a pipeline that draws nothing
    # (docs/training.md#resume)
    dataset = 'ToyWaypointDataset' if persistent else 'RandomToyDataset'
    cfg.train_dataloader = dict(
        loader, sampler=dict(type='DefaultSampler', shuffle=True),
        dataset=dict(type=dataset, num_samples=16, feat_dim=8))
    # validation draws random numbers too (its pipeline is random)
    cfg.val_dataloader = dict(
        loader, sampler=dict(type='DefaultSampler', shuffle=False),
        dataset=dict(type=dataset, num_samples=8, feat_dim=8, seed=1))
    cfg.val_evaluator = dict(type='ToyL1Metric')
    cfg.val_cfg = dict(type='ValLoop')
    cfg.train_cfg = dict(type='EpochBasedTrainLoop', max_epochs=max_epochs,
                         val_interval=1)
    # the lr halves whenever the validation error does not grow (so that it
    # moves in a short run; the best checkpoint follows the falling error)
    cfg.param_scheduler = [dict(type='ReduceOnPlateauLR', monitor='toy/l1',
                                rule='greater', factor=0.5, patience=0,
                                by_epoch=True)]
    cfg.default_hooks.checkpoint = dict(
        type='AtomicCheckpointHook', by_epoch=by_epoch, interval=interval,
        max_keep_ckpts=-1, save_best='toy/l1', rule='less')
    cfg.default_hooks.logger = dict(type='LoggerHook', interval=1)
    cfg.custom_hooks = [
        dict(type='PlainCheckpointHook'),
        dict(type='EarlyStoppingHook', monitor='toy/l1', rule='less',
             patience=3),
        dict(type='RecordValidationHook')]
    cfg.visualizer.vis_backends = [dict(type='LocalVisBackend')]
    cfg.randomness = dict(seed=7)
    return cfg


def _train(cfg) -> Runner:
    runner = Runner.from_cfg(cfg)
    runner.train()
    return runner


def _final_state(runner) -> dict:
    """Weights, optimizer, schedulers and the non-timing message hub."""
    hub = runner.message_hub
    return dict(
        state_dict=runner.model.state_dict(),
        optimizer=runner.optim_wrapper.state_dict(),
        schedulers=[s.state_dict() for s in runner.param_schedulers],
        scalars={k: np.asarray(v.data[0]) for k, v in hub.log_scalars.items()
                 if 'time' not in k},
        iter=runner.iter, epoch=runner.epoch)


def _assert_same_state(a: dict, b: dict) -> None:
    assert (a['iter'], a['epoch']) == (b['iter'], b['epoch'])
    for key in ('state_dict', 'optimizer', 'scalars'):
        assert _max_abs_diff(a[key], b[key]) == 0, key
    assert a['optimizer']['param_groups'] == b['optimizer']['param_groups']
    assert a['schedulers'] == b['schedulers']


def _assert_same_checkpoint(a: dict, b: dict) -> None:
    """Every tensor and the random state of two checkpoints are equal."""
    for key in ('state_dict', 'optimizer'):
        assert _max_abs_diff(a[key], b[key]) == 0, key
    assert a['optimizer']['param_groups'] == b['optimizer']['param_groups']
    assert a['param_schedulers'] == b['param_schedulers']
    ra, rb = a[RESUME_STATE_KEY], b[RESUME_STATE_KEY]
    for key in ('rng', 'mgn', 'hooks', 'sampler'):
        assert _max_abs_diff(ra[key], rb[key]) == 0, key
        assert repr(ra[key]) == repr(rb[key]), key


def _validations(runner) -> dict:
    return dict(VALIDATIONS.get(runner.experiment_name, []))


def _same_metrics(ours: dict, theirs: dict) -> bool:
    """Each epoch of ``ours`` has exactly ``theirs``' metrics (NaN = NaN).
    """
    def same(a, b):
        return a == b or (a != a and b != b)
    return bool(ours) and all(
        ours[e].keys() == theirs[e].keys()
        and all(same(v, theirs[e][k]) for k, v in ours[e].items())
        for e in ours)


@pytest.mark.slow
@pytest.mark.parametrize('workers,persistent',
                         [(0, False), (1, False), (1, True)])
def test_toy_stop_after_epoch_then_resume_is_identical(tmp_path, workers,
                                                       persistent):
    # with persistent workers the uninterrupted run makes the validation
    # loader's iterator at epoch 1, the resumed one at its repeated epoch-2
    # validation: neither may draw from the global stream (dropout's)
    opts = dict(workers=workers, persistent=persistent)
    full = _train(_toy_cfg(tmp_path / 'full', 5, 'full', **opts))
    _train(_toy_cfg(tmp_path / 'part', 2, 'part1', **opts))
    resumed = _train(_toy_cfg(tmp_path / 'part', 5, 'part2', resume=True,
                              **opts))
    _assert_same_state(_final_state(full), _final_state(resumed))
    ours, theirs = _validations(resumed), _validations(full)
    # epoch 2's validation is repeated, then the run goes on as the other
    assert sorted(ours) == [e for e in sorted(theirs) if e >= 2]
    assert _same_metrics(ours, theirs)
    # the lr moved (plateau), so the check is not trivially satisfied
    lrs = full.message_hub.get_scalar('train/lr').data[0]
    assert len(set(lrs.tolist())) > 1
    last = f'epoch_{full.epoch}.pth'  # early stopping may end it before 5
    a = safe_torch_load(str(tmp_path / 'full' / last))
    b = safe_torch_load(str(tmp_path / 'part' / last))
    _assert_same_checkpoint(a, b)


@pytest.mark.slow
def test_toy_iteration_checkpoint_resumes_at_the_same_sample(tmp_path):
    """by_epoch=False checkpoints every 3 of 4 iterations per epoch."""
    full = _train(_toy_cfg(tmp_path / 'full', 3, 'ifull', by_epoch=False,
                           interval=3))
    cfg = _toy_cfg(tmp_path / 'part', 3, 'ipart1', by_epoch=False,
                   interval=3)
    cfg.custom_hooks.append(dict(type='CrashAfterIterHook', iteration=6))
    with pytest.raises(_Crash):
        _train(cfg)
    saved = safe_torch_load(str(tmp_path / 'part' / 'iter_6.pth'))
    assert saved['meta']['epoch'] == 1 and saved['meta']['iter'] == 6
    resumed = _train(_toy_cfg(tmp_path / 'part', 3, 'ipart2', resume=True,
                              by_epoch=False, interval=3))
    _assert_same_state(_final_state(full), _final_state(resumed))
    ours, theirs = _validations(resumed), _validations(full)
    # epoch 2 goes on at its third batch; no validation is repeated
    assert sorted(ours) == [e for e in sorted(theirs) if e >= 2]
    assert _same_metrics(ours, theirs)


@pytest.mark.slow
def test_load_from_without_resume_starts_the_streams_afresh(tmp_path):
    _train(_toy_cfg(tmp_path / 'a', 1, 'lf1'))
    cfg = _toy_cfg(tmp_path / 'b', 1, 'lf2')
    cfg.load_from = str(tmp_path / 'a' / 'epoch_1.pth')
    runner = Runner.from_cfg(cfg)
    runner._train_loop = runner.build_train_loop(runner._train_loop)
    runner.call_hook('before_run')
    before = capture_rng_state()
    runner.load_or_resume()
    assert torch.equal(capture_rng_state()['torch'], before['torch'])
    assert runner.iter == 0


# --------------------------------------------------------------------------
# the real model (x13, MGN) on tiny data
# --------------------------------------------------------------------------

_TINY = dict(num_routes=1, frames_per_route=7, seed=3, lidar=False)


def _x13_options(data) -> list:
    """--cfg-options of a tiny x13 run (2 samples a batch, no workers)."""
    options = ['model.loss_balancer.weight_lr=0.01',
               'default_hooks.checkpoint.max_keep_ckpts=-1']
    for split in ('train_dataloader', 'val_dataloader'):
        options += [
            f'{split}.batch_size=2', f'{split}.num_workers=0',
            f'{split}.persistent_workers=False',
            f'{split}.dataset.data_root={data}',
            f'{split}.dataset.synthetic.num_routes={_TINY["num_routes"]}',
            f'{split}.dataset.synthetic.frames_per_route='
            f'{_TINY["frames_per_route"]}',
            f'{split}.dataset.synthetic.seed={_TINY["seed"]}',
            f'{split}.dataset.synthetic.lidar=False']
    return options


def _x13_cfg(work_dir, data, max_epochs, name, resume=False):
    # the same settings as _x13_options
    cfg = Config.fromfile(str(REPO / 'configs/x13/x13.py'))
    for split in ('train_dataloader', 'val_dataloader'):
        loader = cfg[split]
        loader.batch_size, loader.num_workers = 2, 0
        loader.persistent_workers = False
        loader.dataset.data_root = str(data)
        loader.dataset.synthetic = dict(_TINY)
    cfg.model.loss_balancer.weight_lr = 0.01
    cfg.default_hooks.checkpoint.max_keep_ckpts = -1
    cfg.work_dir = str(work_dir)
    cfg.experiment_name = f'{name}_{id(cfg)}'
    cfg.train_cfg.max_epochs = max_epochs
    cfg.resume = resume
    cfg.custom_hooks.append(dict(type='RecordValidationHook'))
    cfg.visualizer.vis_backends = [dict(type='LocalVisBackend')]
    return cfg


@pytest.fixture(scope='module')
def x13_reference(tmp_path_factory):
    """Three uninterrupted epochs of tiny x13: (runner, work dir, data)."""
    root = tmp_path_factory.mktemp('x13_exact')
    data = root / 'data'
    runner = _train(_x13_cfg(root / 'full', data, 3, 'x13full'))
    return runner, root / 'full', data


def _assert_x13_same(reference, resumed, work_dir) -> None:
    full, full_dir, _ = reference
    a = safe_torch_load(str(full_dir / 'epoch_3.pth'))
    b = safe_torch_load(str(work_dir / 'epoch_3.pth'))
    _assert_same_checkpoint(a, b)
    assert torch.equal(full.model.task_weights, resumed.model.task_weights)
    assert not torch.allclose(resumed.model.task_weights, torch.ones(7))
    _assert_same_state(_final_state(full), _final_state(resumed))
    ours, theirs = _validations(resumed), _validations(full)
    assert _same_metrics(ours, theirs)


@pytest.mark.slow
def test_x13_stop_after_epoch_1_then_resume_to_3(x13_reference, tmp_path):
    data = x13_reference[2]
    _train(_x13_cfg(tmp_path / 'work', data, 1, 'x13part1'))
    resumed = _train(_x13_cfg(tmp_path / 'work', data, 3, 'x13part2',
                              resume=True))
    _assert_x13_same(x13_reference, resumed, tmp_path / 'work')
    assert sorted(_validations(resumed)) == [1, 2, 3]


@pytest.mark.slow
def test_x13_sigkill_in_epoch_2_then_resume_to_3(x13_reference, tmp_path):
    data = x13_reference[2]
    work, log = tmp_path / 'work', tmp_path / 'train.log'
    env = dict(os.environ, OMP_NUM_THREADS=str(torch.get_num_threads()),
               MKL_NUM_THREADS=str(torch.get_num_threads()))
    cmd = [sys.executable, str(REPO / 'tools/train.py'),
           str(REPO / 'configs/x13/x13.py'), '--work-dir', str(work),
           '--cfg-options', 'train_cfg.max_epochs=3', *_x13_options(data)]
    with open(log, 'wb') as out:
        proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=out,
                                stderr=subprocess.STDOUT, env=env)
    deadline = time.time() + 900
    while time.time() < deadline and proc.poll() is None:
        text = log.read_text(errors='replace')
        if 'Epoch(val) [1]' in text and (work / 'epoch_1.pth').exists():
            break  # epoch 1 validated: the run is in epoch 2
        time.sleep(0.2)
    time.sleep(2.0)
    assert proc.poll() is None, 'training ended before it could be killed'
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (work / 'epoch_2.pth').exists()
    resumed = _train(_x13_cfg(work, data, 3, 'x13killed', resume=True))
    _assert_x13_same(x13_reference, resumed, work)
    assert sorted(_validations(resumed)) == [1, 2, 3]


@pytest.mark.slow
def test_x13_iteration_checkpoint_mid_epoch_resume(x13_reference, tmp_path):
    """An iteration checkpoint after batch 1 of epoch 2 (MGN mid-epoch)."""
    data = x13_reference[2]
    cfg = _x13_cfg(tmp_path / 'work', data, 3, 'x13iter1')
    cfg.default_hooks.checkpoint.update(by_epoch=False, interval=3)
    cfg.custom_hooks.append(dict(type='CrashAfterIterHook', iteration=3))
    with pytest.raises(_Crash):
        _train(cfg)
    cfg = _x13_cfg(tmp_path / 'work', data, 3, 'x13iter2', resume=True)
    cfg.default_hooks.checkpoint.update(by_epoch=False, interval=3)
    resumed = _train(cfg)
    full = x13_reference[0]
    assert torch.equal(full.model.task_weights, resumed.model.task_weights)
    _assert_same_state(_final_state(full), _final_state(resumed))
    ours, theirs = _validations(resumed), _validations(full)
    assert sorted(ours) == [2, 3]
    assert _same_metrics(ours, theirs)
