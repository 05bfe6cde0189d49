"""MGN in both modes against hand-computed updates on a two-task toy model."""
import numpy as np
import pytest
import torch
from dist_train_probe import C0, W0, TwoTaskInputs, U, X
from mmengine.runner import Runner
from mmseg.registry import MODELS
from torch import nn

from skge_mm.engine import MGNBalancer


def _toy(mode='x13', weight_lr=0.01):
    """The toy (tests/engine/dist_train_probe.py) with its MGN balancer."""
    return dict(type='TwoTaskToy', loss_balancer=dict(
        type='MGNBalancer', mode=mode, weight_lr=weight_lr))


def _loss(t, x):
    return (W0 @ x) @ U[t] + C0


def _run(tmp_path, mode, weight_lr=0.01):
    runner = Runner(
        model=_toy(mode, weight_lr),
        work_dir=str(tmp_path),
        experiment_name=f'mgn_{mode}_{id(tmp_path)}',
        train_dataloader=dict(
            dataset=TwoTaskInputs(), batch_size=1, num_workers=0,
            sampler=dict(type='DefaultSampler', shuffle=False),
            collate_fn=dict(type='pseudo_collate')),
        # lr 0 keeps W fixed, so every loss is known in closed form
        optim_wrapper=dict(optimizer=dict(type='SGD', lr=0.0)),
        train_cfg=dict(by_epoch=True, max_epochs=1),
        default_hooks=dict(logger=dict(type='LoggerHook', interval=1)),
        default_scope='mmseg')
    runner.train()
    return runner


def _expected(mode, lr=0.01, alpha=1.5, first=X[0], last_x=X[1],
              w=np.ones(2)):
    """Weights after one epoch (first batch ``first``, last ``last_x``,
    starting weights ``w``) and that epoch's L_grad."""
    l0 = np.array([_loss(t, first) for t in 'ab'])
    last = np.array([_loss(t, last_x) for t in 'ab'])
    norms = np.array([np.linalg.norm(np.outer(U[t], last_x)) for t in 'ab'])
    ratio = last / l0
    ratio = ratio / ratio.mean()
    if mode == 'x13':
        grads = norms
        targets = (grads.mean() * ratio)**alpha
        w = w - lr * last
    else:
        grads = w * norms
        targets = grads.mean() * ratio**alpha
        w = w - lr * np.sign(grads - targets) * norms
    lgrad = np.abs(grads - targets).sum()
    return w * 2 / w.sum(), lgrad


@pytest.mark.parametrize('mode', ['x13', 'gradnorm'])
def test_mgn_weights_match_hand_computation(tmp_path, mode):
    runner = _run(tmp_path, mode)
    weights, lgrad = _expected(mode)
    got = runner.model.task_weights.double().numpy()
    np.testing.assert_allclose(got, weights, rtol=1e-5)
    assert got.sum() == pytest.approx(2.0, rel=1e-6)
    hub = runner.message_hub
    assert hub.get_scalar('train/mgn_lgrad').current() == pytest.approx(
        lgrad, rel=1e-4)
    assert hub.get_scalar('train/mgn_w_a').current() == pytest.approx(
        weights[0], rel=1e-5)
    assert hub.get_scalar('train/mgn_w_b').current() == pytest.approx(
        weights[1], rel=1e-5)
    # MGN ran only on the last batch: one L_grad in the history
    assert len(hub.get_scalar('train/mgn_lgrad').data[0]) == 1


def test_outside_a_training_loop_losses_are_summed():
    """No loop position in the message hub: plain sum, weights untouched."""
    model = MODELS.build(_toy())
    losses = model(list(torch.tensor(X, dtype=torch.float32)))
    total, log_vars = model.parse_losses(losses)
    assert torch.equal(total, losses['loss_a'] + losses['loss_b'])
    assert 'mgn_lgrad' not in log_vars
    assert torch.equal(model.task_weights, torch.ones(2))


def test_model_without_balancer_trains_with_summed_losses(tmp_path):
    """loss_balancer=None: mmengine's plain sum, the weights stay."""
    runner = Runner(
        model=dict(type='TwoTaskToy'),
        work_dir=str(tmp_path),
        experiment_name=f'mgn_none_{id(tmp_path)}',
        train_dataloader=dict(
            dataset=TwoTaskInputs(), batch_size=1, num_workers=0,
            sampler=dict(type='DefaultSampler', shuffle=False),
            collate_fn=dict(type='pseudo_collate')),
        optim_wrapper=dict(optimizer=dict(type='SGD', lr=0.0)),
        train_cfg=dict(by_epoch=True, max_epochs=1),
        default_scope='mmseg')
    runner.train()
    assert torch.equal(runner.model.task_weights, torch.ones(2))
    loss = runner.message_hub.get_scalar('train/loss').current()
    assert loss == pytest.approx(_loss('a', X[1]) + _loss('b', X[1]),
                                 rel=1e-6)
    assert 'train/mgn_lgrad' not in runner.message_hub.log_scalars


def test_modes_differ_where_the_power_is_applied():
    """x13 raises the product to alpha, GradNorm only the ratio."""
    w_shared = nn.Parameter(torch.tensor([[1.0, 0.0], [0.0, 1.0]]))
    raw = {'a': (w_shared * 2).sum(), 'b': (w_shared * 3).sum()}
    shared = {'a': w_shared, 'b': w_shared}
    for mode in ('x13', 'gradnorm'):
        bal = MGNBalancer(('a', 'b'), dict(s='w'), dict(s=('a', 'b')),
                          mode=mode, alpha=2.0)
        bal.initial_losses = torch.tensor([2.0, 12.0])  # ratios 2 and 0.5
        terms = bal.targets_and_lgrad(raw, torch.ones(2), shared)
        g = np.array([4.0, 6.0])  # ||2 * ones(2, 2)||, ||3 * ones(2, 2)||
        r = np.array([2.0, 0.5]) / 1.25
        expected = ((g.mean() * r)**2 if mode == 'x13' else
                    g.mean() * r**2)
        np.testing.assert_allclose(terms['C'].numpy(), expected, rtol=1e-6)


def test_bad_mode_and_missing_layer():
    with pytest.raises(ValueError, match='mode'):
        MGNBalancer(('a',), dict(s='w'), dict(s=('a',)), mode='nope')
    with pytest.raises(ValueError, match="tasks \\['b'\\]"):
        MGNBalancer(('a', 'b'), dict(s='w'), dict(s=('a',)))
    with pytest.raises(ValueError, match="unknown tasks \\['c'\\]"):
        MGNBalancer(('a',), dict(s='w'), dict(s=('a', 'c')))
    with pytest.raises(ValueError, match="groups \\['s'\\]"):
        MGNBalancer(('a',), dict(t='w'), dict(s=('a',)))
    toy = MODELS.build(dict(type='TwoTaskToy', loss_balancer=dict(
        type='MGNBalancer', shared_params=dict(shared='nope.weight'))))
    with pytest.raises(KeyError, match="'nope.weight' is not a parameter"):
        toy.loss_balancer.shared_tensors(toy)


def _free_port():
    import socket
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def test_mgn_under_mmengine_ddp_wrapper(tmp_path, monkeypatch):
    """One-process gloo group: mmengine's own DDP wrapper runs MGN."""
    import torch.distributed as dist
    monkeypatch.setenv('LOCAL_RANK', '0')
    monkeypatch.setenv('RANK', '0')
    monkeypatch.setenv('WORLD_SIZE', '1')
    dist.init_process_group('gloo', init_method=f'tcp://127.0.0.1:'
                            f'{_free_port()}', rank=0, world_size=1)
    try:
        runner = Runner(
            model=_toy('x13'),
            work_dir=str(tmp_path),
            experiment_name=f'mgn_ddp_{id(tmp_path)}',
            launcher='pytorch',
            cfg=dict(model_wrapper_cfg=dict(
                type='MMDistributedDataParallel', device_ids=None)),
            train_dataloader=dict(
                dataset=TwoTaskInputs(), batch_size=1, num_workers=0,
                sampler=dict(type='DefaultSampler', shuffle=False),
                collate_fn=dict(type='pseudo_collate')),
            optim_wrapper=dict(optimizer=dict(type='SGD', lr=0.0)),
            train_cfg=dict(by_epoch=True, max_epochs=1),
            default_scope='mmseg')
        runner.train()
        assert type(runner.model).__name__ == 'MMDistributedDataParallel'
        weights, lgrad = _expected('x13')
        np.testing.assert_allclose(
            runner.model.module.task_weights.double().numpy(), weights,
            rtol=1e-5)
        assert runner.message_hub.get_scalar(
            'train/mgn_lgrad').current() == pytest.approx(lgrad, rel=1e-4)
    finally:
        dist.destroy_process_group()
