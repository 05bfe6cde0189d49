"""tools/dist_train.sh: 2 CPU processes (gloo) train the toy demo config,
and MGN runs under mmengine's own DDP wrapper."""
import json
import os
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_mgn import _expected

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / 'tools' / 'dist_train.sh'
TOY_CONFIG = REPO / 'configs' / 'demo' / 'toy_waypoints.py'
NUM_SAMPLES = 64  # ToyWaypointDataset default in the demo config


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def probe_config(tmp_path: Path) -> Path:
    """The demo config plus the test-only RankProbeHook, 2 epochs."""
    cfg = tmp_path / 'toy_probe.py'
    cfg.write_text(
        f"_base_ = [{str(TOY_CONFIG)!r}]\n"
        "custom_imports = dict(\n"
        "    imports=['skge_mm.registration', 'dist_train_probe'],\n"
        "    allow_failed_imports=False)\n"
        "custom_hooks = [dict(type='PlainCheckpointHook'),\n"
        "                dict(type='RankProbeHook')]\n"
        "train_cfg = dict(max_epochs=2)\n")
    return cfg


#: the MGN run's inputs: rank 0 trains on rows 0, 2 and rank 1 on 1, 3
MGN_ROWS = [[1.0, 2.0], [3.0, -1.0], [-2.0, 0.5], [0.5, 1.5]]
MGN_LR = 0.01


def mgn_config(tmp_path: Path) -> Path:
    """The two-task toy with MGN (x13 mode), 2 epochs, its layer fixed."""
    cfg = tmp_path / 'mgn_probe.py'
    cfg.write_text(
        f"_base_ = [{str(TOY_CONFIG)!r}]\n"
        "custom_imports = dict(\n"
        "    imports=['skge_mm.registration', 'dist_train_probe'],\n"
        "    allow_failed_imports=False)\n"
        "model = dict(_delete_=True, type='TwoTaskToy', loss_balancer=dict(\n"
        f"    type='MGNBalancer', mode='x13', weight_lr={MGN_LR}))\n"
        "train_dataloader = dict(\n"
        "    batch_size=1, sampler=dict(type='DefaultSampler', shuffle=False),"
        "\n"
        f"    dataset=dict(_delete_=True, type='TwoTaskInputs', "
        f"rows={MGN_ROWS}))\n"
        "optim_wrapper = dict(optimizer=dict(_delete_=True, type='SGD',\n"
        "                                    lr=0.0))\n"
        "param_scheduler = []\n"
        "custom_hooks = [dict(type='RankProbeHook')]\n"
        "train_cfg = dict(max_epochs=2)\n")
    return cfg


def run_two_processes(tmp_path: Path, config: Path) -> Path:
    """Run ``config`` in 2 processes on CPU; return the work dir."""
    work_dir = tmp_path / 'work'
    env = dict(os.environ, PORT=str(free_port()), OMP_NUM_THREADS='1',
               CUDA_VISIBLE_DEVICES='',
               PYTHONPATH=os.pathsep.join(
                   [str(REPO / 'tests' / 'engine'),
                    os.environ.get('PYTHONPATH', '')]))
    env.pop('DIST_BACKEND', None)
    proc = subprocess.run(
        ['bash', str(SCRIPT), str(config), '2', '--work-dir', str(work_dir)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return work_dir


@pytest.fixture(scope='module')
def dist_run(tmp_path_factory):
    """The demo config in 2 processes on CPU; the work dir."""
    tmp_path = tmp_path_factory.mktemp('dist_train')
    return run_two_processes(tmp_path, probe_config(tmp_path))


@pytest.fixture(scope='module')
def mgn_dist_run(tmp_path_factory):
    """The MGN toy in 2 processes on CPU; the work dir."""
    tmp_path = tmp_path_factory.mktemp('dist_mgn')
    return run_two_processes(tmp_path, mgn_config(tmp_path))


def load_probe(work_dir: Path, rank: int) -> dict:
    return json.loads((work_dir / f'probe_rank{rank}.json').read_text())


def load_weights(work_dir: Path, rank: int, when: str) -> dict:
    with np.load(work_dir / f'weights_rank{rank}_{when}.npz') as data:
        return {k: data[k] for k in data.files}


@pytest.mark.slow
def test_two_ranks_on_gloo(dist_run):
    for rank in (0, 1):
        probe = load_probe(dist_run, rank)
        assert probe['rank'] == rank
        assert probe['world_size'] == 2
        assert probe['backend'] == 'gloo'  # chosen: no GPU visible
        assert probe['wrapper'] == 'MMDistributedDataParallel'


@pytest.mark.slow
def test_ranks_see_disjoint_halves_of_every_epoch(dist_run):
    frames = [load_probe(dist_run, rank)['frames'] for rank in (0, 1)]
    assert set(frames[0]) == set(frames[1]) == {'0', '1'}
    for epoch in ('0', '1'):
        first, second = set(frames[0][epoch]), set(frames[1][epoch])
        assert len(frames[0][epoch]) == len(frames[1][epoch]) == 32
        assert not first & second
        assert first | second == set(range(NUM_SAMPLES))
    # the sampler reshuffles per epoch (DistSamplerSeedHook)
    assert frames[0]['0'] != frames[0]['1']


@pytest.mark.slow
def test_ranks_end_with_identical_trained_weights(dist_run):
    end = [load_weights(dist_run, rank, 'end') for rank in (0, 1)]
    start = load_weights(dist_run, 0, 'start')
    assert end[0].keys() == end[1].keys() == start.keys()
    for name in end[0]:
        np.testing.assert_array_equal(end[0][name], end[1][name], err_msg=name)
    assert any(not np.array_equal(start[k], end[0][k]) for k in start)
    assert (dist_run / 'epoch_2.pth').is_file()  # rank 0 saved


@pytest.mark.slow
def test_mgn_runs_on_every_rank_under_mmengine_ddp(mgn_dist_run):
    """Each rank runs MGN on its own last batch; DDP's buffer broadcast
    hands rank 0's weights to rank 1 at the next epoch's first forward."""
    rows = np.array(MGN_ROWS)
    for rank in (0, 1):
        probe = load_probe(mgn_dist_run, rank)
        assert probe['wrapper'] == 'MMDistributedDataParallel'
        assert probe['frames'] == {'0': [rank, rank + 2],
                                   '1': [rank, rank + 2]}
    epoch1 = [_expected('x13', MGN_LR, first=rows[r], last_x=rows[r + 2])[0]
              for r in (0, 1)]
    for rank in (0, 1):
        start = epoch1[0]  # rank 0's weights, broadcast
        expected, _ = _expected('x13', MGN_LR, first=rows[rank],
                                last_x=rows[rank + 2], w=start)
        end = load_weights(mgn_dist_run, rank, 'end')
        np.testing.assert_allclose(end['task_weights'], expected, rtol=1e-5)
        assert end['task_weights'].sum() == pytest.approx(2.0, rel=1e-6)
    assert not np.allclose(epoch1[0], epoch1[1])  # the ranks did differ


def test_usage_without_arguments():
    proc = subprocess.run(['bash', str(SCRIPT)], capture_output=True,
                          text=True, timeout=30)
    assert proc.returncode == 2
    assert 'usage:' in proc.stderr
