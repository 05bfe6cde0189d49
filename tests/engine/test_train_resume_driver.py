"""Train the real model, stop, resume: same MGN weights, lr and iteration."""
from pathlib import Path

import pytest
import torch
from mmengine.config import Config
from mmengine.runner import Runner

from skge_mm.engine import safe_torch_load

REPO = Path(__file__).resolve().parents[2]


def _cfg(tmp_path, max_epochs, name, resume=False):
    cfg = Config.fromfile(str(REPO / 'configs/x13/x13.py'))
    cfg.work_dir = str(tmp_path / 'work')
    cfg.experiment_name = f'{name}_{id(cfg)}'
    cfg.train_cfg.max_epochs = max_epochs
    cfg.resume = resume
    cfg.visualizer.vis_backends = [dict(type='LocalVisBackend')]
    tiny = dict(num_routes=1, frames_per_route=7, seed=3, lidar=False)
    for split in ('train_dataloader', 'val_dataloader'):
        loader = cfg[split]
        loader.batch_size = 2
        loader.num_workers = 0
        loader.persistent_workers = False
        loader.dataset.data_root = str(tmp_path / 'data')
        loader.dataset.synthetic = tiny
    # weights that move visibly within two epochs (x13's lr barely moves them)
    cfg.model.loss_balancer.weight_lr = 0.01
    cfg.param_scheduler[0].patience = 0  # lr halves on any non-improvement
    return cfg


@pytest.mark.slow
def test_stop_and_resume_keeps_mgn_weights_lr_and_iteration(tmp_path):
    first = Runner.from_cfg(_cfg(tmp_path, max_epochs=2, name='first'))
    first.train()
    weights = first.model.task_weights.clone()
    assert not torch.allclose(weights, torch.ones(7))  # MGN acted
    assert float(weights.sum()) == pytest.approx(7.0, rel=1e-5)
    lr = first.optim_wrapper.get_lr()['lr'][0]
    iters = first.iter
    ckpt = safe_torch_load(str(tmp_path / 'work' / 'epoch_2.pth'))
    torch.testing.assert_close(ckpt['state_dict']['task_weights'], weights)

    second = Runner.from_cfg(
        _cfg(tmp_path, max_epochs=2, name='second', resume=True))
    second._train_loop = second.build_train_loop(second._train_loop)
    second.call_hook('before_run')
    second.load_or_resume()
    torch.testing.assert_close(second.model.task_weights, weights)
    assert second.optim_wrapper.get_lr()['lr'][0] == pytest.approx(lr)
    assert second.iter == iters and second.epoch == 2
    plateau = second.param_schedulers[0]
    assert plateau.best == first.param_schedulers[0].best

    third = Runner.from_cfg(
        _cfg(tmp_path, max_epochs=3, name='third', resume=True))
    third.train()
    assert third.epoch == 3 and third.iter == iters * 3 // 2
    # the third epoch moved the weights on from where the first run ended
    assert not torch.equal(third.model.task_weights, weights)


@pytest.mark.slow
def test_tools_test_writes_metrics_json(tmp_path):
    """tools/test.py CONFIG CHECKPOINT evaluates the test split to JSON."""
    import json
    import subprocess
    import sys
    model = Runner.from_cfg(_cfg(tmp_path, 1, 'ckpt')).model
    ckpt = tmp_path / 'x13_random.pth'
    torch.save({'state_dict': model.state_dict()}, ckpt)
    out = tmp_path / 'metrics.json'
    data = tmp_path / 'data'
    cmd = [
        sys.executable, str(REPO / 'tools/test.py'),
        str(REPO / 'configs/x13/x13.py'), str(ckpt), '--work-dir',
        str(tmp_path / 'test_work'), '--out', str(out), '--cfg-options',
        f'test_dataloader.dataset.data_root={data}',
        'test_dataloader.dataset.synthetic.frames_per_route=7',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False'
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads(out.read_text())
    for key in ('iou', 'wp_mae', 'total_metric', 'val_total_loss'):
        assert f'driving/{key}' in metrics
    assert 0.0 <= metrics['driving/iou'] <= 1.0


@pytest.mark.slow
def test_kill_during_training_then_resume(tmp_path):
    """SIGKILL a real tools/train.py run in epoch 3; --resume continues."""
    import signal
    import subprocess
    import sys
    import time
    work, data = tmp_path / 'work', tmp_path / 'data'
    options = [
        'train_cfg.max_epochs=4', 'param_scheduler.0.patience=0',
        'model.loss_balancer.weight_lr=0.01'
    ]
    for split in ('train_dataloader', 'val_dataloader'):
        options += [
            f'{split}.batch_size=2', f'{split}.num_workers=0',
            f'{split}.persistent_workers=False',
            f'{split}.dataset.data_root={data}',
            f'{split}.dataset.synthetic.num_routes=1',
            f'{split}.dataset.synthetic.frames_per_route=7',
            f'{split}.dataset.synthetic.lidar=False'
        ]
    cmd = [sys.executable, str(REPO / 'tools/train.py'),
           str(REPO / 'configs/x13/x13.py'), '--work-dir', str(work),
           '--cfg-options', *options]
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    marker = work / 'last_checkpoint'
    deadline = time.time() + 600
    while time.time() < deadline and proc.poll() is None:
        if marker.exists() and marker.read_text().endswith('epoch_2.pth'):
            break
        time.sleep(0.1)
    assert proc.poll() is None, 'training ended before it could be killed'
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (work / 'epoch_3.pth').exists()
    saved = safe_torch_load(str(work / 'epoch_2.pth'))

    cfg = _cfg(tmp_path, max_epochs=4, name='after_kill', resume=True)
    runner = Runner.from_cfg(cfg)
    runner._train_loop = runner.build_train_loop(runner._train_loop)
    runner.call_hook('before_run')
    runner.load_or_resume()
    assert runner.epoch == 2 and runner.iter == saved['meta']['iter']
    torch.testing.assert_close(runner.model.task_weights,
                               saved['state_dict']['task_weights'])
    assert not torch.allclose(runner.model.task_weights, torch.ones(7))
    assert runner.optim_wrapper.get_lr()['lr'][0] == pytest.approx(
        saved['optimizer']['param_groups'][0]['lr'])
