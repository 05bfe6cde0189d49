"""NonFiniteGuardHook: a NaN / inf loss or gradient never reaches the weights.

A tiny two-task model with the real MGN balancer (its task weights move on
the last batch of every epoch, inside ``parse_losses``) trains through
mmengine's Runner on 4 samples, 2 per batch; samples are poisoned on
purpose (NaN input, inf label, a NaN-gradient term).
"""
import math

import pytest
import torch
from mmengine.model import BaseModel
from mmengine.runner import Runner
from mmseg.registry import DATASETS, MODELS
from torch import nn
from torch.utils.data import Dataset

import skge_mm.engine.hooks.nonfinite_guard_hook as guard_module
from skge_mm.engine import MGNBalancer
from skge_mm.engine.hooks import NonFiniteError, NonFiniteGuardHook
from skge_mm.structures import DrivingDataSample
from skge_mm.utils.errors import CLIError

ROUTE = 'routes_toy_00'


@DATASETS.register_module()
class GuardToyDataset(Dataset):
    """4 samples (frames 0..3 of ROUTE); ``poison`` maps frame → kind.

    Kinds: ``'nan_input'`` (a NaN feature), ``'inf_label'`` (an inf
    target), ``'nan_grad'`` (finite loss, NaN gradient).
    """

    def __init__(self, poison=None) -> None:
        gen = torch.Generator().manual_seed(0)
        self.x = torch.randn(4, 4, generator=gen)
        self.y = torch.randn(4, 2, generator=gen)
        self.poison = dict(poison or {})

    def __len__(self) -> int:
        return 4

    def __getitem__(self, idx: int) -> dict:
        kind = self.poison.get(idx)
        x, y = self.x[idx].clone(), self.y[idx].clone()
        if kind == 'nan_input':
            x[1] = math.nan
        if kind == 'inf_label':
            y[0] = math.inf
        sample = DrivingDataSample(metainfo=dict(route=ROUTE, frame=idx,
                                                 poison=kind))
        sample.gt = y
        return dict(inputs=x, data_samples=sample)


@MODELS.register_module()
class GuardToyModel(BaseModel):
    """Linear [B, 4] → [B, 2]; tasks a, b (L1 each) balanced by MGN."""

    tasks = ('a', 'b')

    def __init__(self) -> None:
        super().__init__(data_preprocessor=dict(type='BaseDataPreprocessor'))
        self.fc = nn.Linear(4, 2)
        self.register_buffer('task_weights', torch.ones(2))
        self.loss_balancer = MGNBalancer(
            tasks=self.tasks, shared_params=dict(g='fc.weight'),
            task_groups=dict(g=self.tasks), weight_lr=0.1)

    def forward(self, inputs, data_samples=None, mode='loss'):
        pred = self.fc(torch.stack(inputs))
        gt = torch.stack([s.gt for s in data_samples])
        raw = (pred - gt).abs().mean(0)
        w = self.task_weights.clone()
        losses = dict(raw_a=raw[0], raw_b=raw[1], loss_a=w[0] * raw[0],
                      loss_b=w[1] * raw[1])
        if any(s.poison == 'nan_grad' for s in data_samples):
            # value 0, gradient 0.5 / sqrt(0) * 0 = NaN
            losses['loss_a'] = losses['loss_a'] + torch.sqrt(
                (self.fc.weight * 0).sum())
        return losses

    def parse_losses(self, losses):
        total, log_vars = super().parse_losses(losses)
        return self.loss_balancer.balance(self, losses, total,
                                          log_vars), log_vars


def make_runner(tmp_path, poison, epochs=2, **guard):
    return Runner(
        model=dict(type='GuardToyModel'), work_dir=str(tmp_path),
        train_dataloader=dict(
            dataset=dict(type='GuardToyDataset', poison=poison),
            sampler=dict(type='DefaultSampler', shuffle=False),
            collate_fn=dict(type='pseudo_collate'), batch_size=2,
            num_workers=0),
        optim_wrapper=dict(optimizer=dict(type='AdamW', lr=0.01)),
        train_cfg=dict(by_epoch=True, max_epochs=epochs),
        default_hooks=dict(checkpoint=dict(type='CheckpointHook',
                                           interval=1)),
        custom_hooks=[dict(type='NonFiniteGuardHook', **guard)],
        default_scope='mmseg', env_cfg=dict(dist_cfg=dict(backend='gloo')),
        log_level='WARNING')


def guard_of(runner) -> NonFiniteGuardHook:
    return next(h for h in runner.hooks
                if isinstance(h, NonFiniteGuardHook))


def params(runner):
    return {k: v.detach().clone()
            for k, v in runner.model.state_dict().items()}


@pytest.fixture
def logs(log_capture):
    return log_capture(guard_module)


# frame poisoned → (reason in the message, batch 1 or 2 of each epoch)
CASES = {
    'nan_input': ('non-finite loss', 'frame 3'),
    'inf_label': ('non-finite loss', 'frame 3'),
    'nan_grad': ('non-finite gradient', 'frame 3'),
}


@pytest.mark.parametrize('kind', sorted(CASES))
def test_skip_drops_the_step_and_keeps_mgn_weights(tmp_path, kind, logs):
    """Batch 2 (frames 2, 3) is the epoch's last: MGN moves its weights."""
    reason, names = CASES[kind]
    runner = make_runner(tmp_path, {3: kind}, max_consecutive_skips=None)
    runner.train()
    guard = guard_of(runner)
    assert guard.skipped_steps == 2 and reason in guard.last_reason
    warnings = [m for m in logs if 'skipped the step' in m]
    assert len(warnings) == 2
    assert f'{ROUTE} frame 2, {ROUTE} frame 3' in warnings[0]
    assert reason in warnings[0] and names in warnings[0]
    state = params(runner)
    assert all(torch.isfinite(v).all() for v in state.values())
    # the skipped last batches left MGN's weights where they were: 1, 1
    assert state['task_weights'].tolist() == [1.0, 1.0]
    saved = torch.load(tmp_path / 'epoch_2.pth', weights_only=False)
    assert all(torch.isfinite(v).all()
               for v in saved['state_dict'].values())


def test_a_skipped_step_changes_no_parameter_and_no_moment(tmp_path, logs):
    runner = make_runner(tmp_path, {0: 'nan_input', 2: 'nan_input'},
                         epochs=1, max_consecutive_skips=None)
    runner.model.init_weights()
    before = params(runner)
    runner.train()
    after = params(runner)
    assert guard_of(runner).skipped_steps == 2
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert runner.optim_wrapper.optimizer.state_dict()['state'] == {}


def test_a_good_step_after_a_bad_one_trains(tmp_path, logs):
    runner = make_runner(tmp_path, {0: 'nan_input'}, epochs=1)
    runner.model.init_weights()
    before = params(runner)
    runner.train()
    after = params(runner)
    assert guard_of(runner).skipped_steps == 1
    assert guard_of(runner).consecutive_skips == 0
    assert not torch.equal(before['fc.weight'], after['fc.weight'])


@pytest.mark.parametrize('kind', sorted(CASES))
def test_stop_raises_naming_the_samples(tmp_path, kind):
    reason, names = CASES[kind]
    runner = make_runner(tmp_path, {3: kind}, action='stop')
    with pytest.raises(NonFiniteError) as info:
        runner.train()
    message = str(info.value)
    assert reason in message and f'{ROUTE} {names}' in message
    assert "action 'stop'" in message and '\n' not in message
    assert not list(tmp_path.glob('*.pth'))  # stopped before any save


def test_too_many_skips_in_a_row_stop(tmp_path, logs):
    runner = make_runner(tmp_path, {0: 'nan_input', 2: 'nan_input'},
                         max_consecutive_skips=2)
    with pytest.raises(NonFiniteError, match='2 steps in a row'):
        runner.train()


@pytest.mark.parametrize('where', ['state_dict', 'optimizer'])
def test_checkpoint_with_non_finite_tensors_is_refused(tmp_path, where):
    runner = make_runner(tmp_path, {}, epochs=1)
    runner.train()  # writes epoch_1.pth
    good = (tmp_path / 'epoch_1.pth').read_bytes()
    if where == 'state_dict':
        with torch.no_grad():
            runner.model.fc.weight[0, 0] = math.nan
    else:
        state = runner.optim_wrapper.optimizer.state
        next(iter(state.values()))['exp_avg'].fill_(math.inf)
    with pytest.raises(NonFiniteError, match=r'refusing to save.*1 of') as e:
        runner.save_checkpoint(str(tmp_path), 'epoch_1.pth')
    assert ('fc.weight' in str(e.value)) == (where == 'state_dict')
    assert (tmp_path / 'epoch_1.pth').read_bytes() == good


@pytest.mark.parametrize('kwargs, match', [
    (dict(action='retry'), 'action'),
    (dict(max_consecutive_skips=0), 'max_consecutive_skips'),
    (dict(max_consecutive_skips=True), 'max_consecutive_skips'),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        NonFiniteGuardHook(**kwargs)


def test_the_schedule_gets_the_runtime_guard():
    """In default_hooks (every config; tests/engine/test_faults_training.py
    checks them all), with the schedule's settings."""
    from mmengine.config import Config
    cfg = Config.fromfile('configs/_base_/schedules/x13_plateau.py')
    assert cfg.default_hooks.nonfinite_guard == dict(
        type='NonFiniteGuardHook', action='skip', max_consecutive_skips=10)
    assert not [h for h in cfg.custom_hooks
                if h['type'] == 'NonFiniteGuardHook']


def test_a_second_guard_is_refused(tmp_path):
    runner = make_runner(tmp_path, {}, epochs=1)
    runner.register_hook(dict(type='NonFiniteGuardHook'))
    with pytest.raises(CLIError, match='registered 2 times'):
        runner.train()
