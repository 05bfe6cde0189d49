"""A real mmengine Runner trains, checkpoints and resumes exactly."""
import os.path as osp
from pathlib import Path

import torch
from mmengine.config import Config
from mmengine.runner import Runner

from skge_mm.engine import safe_torch_load

REPO = Path(__file__).resolve().parents[2]


def _cfg(work_dir, max_epochs, name, resume=False):
    cfg = Config.fromfile(str(REPO / 'configs/demo/toy_waypoints.py'))
    cfg.work_dir = str(work_dir)
    # distinct names: each Runner gets its own MessageHub / logger instance
    cfg.experiment_name = f'{name}_{id(cfg)}'
    cfg.train_cfg.max_epochs = max_epochs
    cfg.resume = resume
    cfg.default_hooks.checkpoint.max_keep_ckpts = -1
    cfg.visualizer.vis_backends = [dict(type='LocalVisBackend')]
    return cfg


def test_train_checkpoint_resume(tmp_path):
    first = Runner.from_cfg(_cfg(tmp_path, max_epochs=2, name='first'))
    first.train()
    ckpt_path = osp.join(tmp_path, 'epoch_2.pth')
    assert osp.isfile(ckpt_path)
    # relative to the work dir (docs/reliability.md#checkpoints)
    with open(osp.join(tmp_path, 'last_checkpoint')) as f:
        assert f.read() == 'epoch_2.pth'
    # the file is plain data: nothing outside torch's and numpy's allow-list
    unsafe = torch.serialization.get_unsafe_globals_in_checkpoint(ckpt_path)
    assert all(g.startswith('numpy.') for g in unsafe), unsafe
    saved = safe_torch_load(ckpt_path)
    assert saved['meta']['iter'] == 16 and saved['meta']['epoch'] == 2
    saved_losses = first.message_hub.get_scalar('train/loss').data[0].copy()

    second = Runner.from_cfg(
        _cfg(tmp_path, max_epochs=3, name='second', resume=True))
    assert second.message_hub is not first.message_hub
    second._train_loop = second.build_train_loop(second._train_loop)
    second.call_hook('before_run')
    second.load_or_resume()
    assert second.iter == 16 and second.epoch == 2
    # optimizer state (AdamW moments, step) restored
    state = second.optim_wrapper.optimizer.state_dict()
    saved_state = saved['optimizer']['state']
    assert state['state'].keys() == saved_state.keys()
    for key, value in saved_state.items():
        torch.testing.assert_close(state['state'][key]['exp_avg'],
                                   value['exp_avg'])
        assert int(state['state'][key]['step']) == 16
    # message hub restored, HistoryBuffer statistics work
    buf = second.message_hub.get_scalar('train/loss')
    assert list(buf.data[0]) == list(saved_losses)
    assert buf.mean() == saved_losses[-buf.data[0].size:].mean()
    # model weights identical to the end of the first run
    for (name, p1), (_, p2) in zip(first.model.state_dict().items(),
                                   second.model.state_dict().items()):
        torch.testing.assert_close(p1, p2, msg=name)

    # and training continues from iteration 16 to 24
    third = Runner.from_cfg(
        _cfg(tmp_path, max_epochs=3, name='third', resume=True))
    third.train()
    assert third.iter == 24 and third.epoch == 3
    assert osp.isfile(osp.join(tmp_path, 'epoch_3.pth'))
