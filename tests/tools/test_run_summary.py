"""The run summary (data + schedule) of tools/train.py and tools/test.py,
and the tools called in-process through ``main(argv)``."""
from pathlib import Path

import pytest
import torch
from mmengine.config import Config
from mmengine.runner import Runner

from skge_mm.testing import load_tool
from skge_mm.utils.runner_config import format_run_summary, load_runner_config

REPO = Path(__file__).resolve().parents[2]
MAIN = REPO / 'configs/skge/swin-t_s14_bev.py'
REAL = REPO / 'configs/skge/swin-t_s14_bev_transfuser.py'
TOY = REPO / 'configs/demo/toy_waypoints.py'


def _tool(name):
    module = load_tool(name)
    return module


def test_summary_of_the_main_job():
    lines = format_run_summary(Config.fromfile(str(MAIN))).splitlines()
    assert lines[0] == f'Run summary of {MAIN}:'
    assert lines[1:] == [
        '  train data: SyntheticCarlaDataset at data/synthetic_carla, '
        '2 routes (Synth01_tiny, Synth02_tiny), batch 4',
        '  val data:   SyntheticCarlaDataset at data/synthetic_carla, '
        '1 route (Synth05_tiny), batch 8',
        '  test data:  SyntheticCarlaDataset at data/synthetic_carla, '
        '1 route (Synth05_long), batch 1',
        '  schedule:   EpochBasedTrainLoop, max_epochs 10, '
        'validate every 1 epoch',
        '  optimizer:  AdamW lr 0.0001, weight_decay 0.001 (OptimWrapper)',
        '  lr:         ReduceOnPlateauLR; early stop after 15 epochs '
        'without a better driving/val_total_loss',
    ]


def test_summary_of_real_data_follows_cfg_options():
    root = '/data/14_weathers_full_data'
    options = {f'{s}_dataloader.dataset.data_root': root
               for s in ('train', 'val', 'test')}
    cfg = load_runner_config(str(REAL), cfg_options=options)
    text = format_run_summary(cfg, world_size=2)
    assert (f'train data: CarlaTransFuserDataset at {root}, 19 routes, '
            'batch 8 per process x 2 processes (16 in all)') in text
    assert (f'val data:   CarlaTransFuserDataset at {root}, 2 routes '
            '(Town05_short, Town05_tiny), batch 8 per process') in text
    assert (f'test data:  CarlaTransFuserDataset at {root}, 1 route '
            '(Town05_long), batch 1 per process') in text
    assert 'max_epochs 200' in text and 'AdamW lr 0.0001' in text
    assert 'synthetic' not in text


def test_summary_for_testing_names_the_test_split_and_checkpoint():
    cfg = Config.fromfile(str(MAIN))
    cfg.load_from = 'work_dirs/x/best.pth'
    lines = format_run_summary(cfg, splits=('test', ),
                               schedule=False).splitlines()
    assert lines[1:] == [
        '  test data:  SyntheticCarlaDataset at data/synthetic_carla, '
        '1 route (Synth05_long), batch 1',
        '  load_from:  work_dirs/x/best.pth',
    ]


def test_summary_of_wrapped_and_iteration_based_configs():
    cfg = Config(dict(
        train_dataloader=dict(batch_size=2, dataset=dict(
            type='RepeatDataset', times=3, dataset=dict(
                type='CarlaTransFuserDataset', data_root='d',
                routes='Town01_tiny'))),
        train_cfg=dict(type='IterBasedTrainLoop', max_iters=500),
        optim_wrapper=dict(type='OptimWrapper',
                           optimizer=dict(type='SGD', lr=0.1))))
    text = format_run_summary(cfg)
    assert ('train data: RepeatDataset of CarlaTransFuserDataset at d, '
            '1 route (Town01_tiny), batch 2') in text
    assert 'IterBasedTrainLoop, max_iters 500' in text
    assert 'SGD lr 0.1 (OptimWrapper)' in text
    assert 'lr:         constant' in text


def test_train_main_in_process_logs_the_summary(tmp_path, monkeypatch):
    monkeypatch.setenv('LOCAL_RANK', '0')
    monkeypatch.chdir(tmp_path)
    work = tmp_path / 'work'
    runner = _tool('train').main([
        str(TOY), '--work-dir', str(work), '--cfg-options',
        'train_cfg.max_epochs=1', 'experiment_name=summary_train'
    ])
    assert runner.epoch == 1 and (work / 'epoch_1.pth').is_file()
    log = (Path(runner.log_dir) / f'{runner.timestamp}.log').read_text()
    summary = log.index('Run summary of ')
    assert log.index('Config:') < summary < log.index('Epoch(train)')
    assert 'train data: ToyWaypointDataset, batch 8' in log
    assert 'schedule:   EpochBasedTrainLoop, max_epochs 1' in log
    assert 'optimizer:  AdamW lr 0.01, weight_decay 0.001' in log
    # the config saved in the work dir holds only real settings
    saved = Config.fromfile(str(work / 'toy_waypoints.py'))
    assert 'vis_backends' not in saved and saved.train_cfg.max_epochs == 1


@pytest.mark.slow
def test_test_main_in_process_logs_the_summary(tmp_path, monkeypatch):
    monkeypatch.setenv('LOCAL_RANK', '0')
    monkeypatch.chdir(tmp_path)  # the config's relative data roots
    cfg = Config.fromfile(str(REPO / 'configs/x13/x13.py'))
    cfg.work_dir = str(tmp_path / 'ckpt_work')
    cfg.experiment_name = 'summary_ckpt'
    torch.manual_seed(0)
    model = Runner.from_cfg(cfg).model
    ckpt = tmp_path / 'x13_random.pth'
    torch.save({'state_dict': model.state_dict()}, ckpt)
    data, work = tmp_path / 'test_data', tmp_path / 'test_work'
    metrics = _tool('test').main([
        str(REPO / 'configs/x13/x13.py'), str(ckpt), '--work-dir',
        str(work), '--cfg-options',
        f'test_dataloader.dataset.data_root={data}',
        'test_dataloader.dataset.synthetic.frames_per_route=7',
        'test_dataloader.dataset.synthetic.lidar=False',
        'test_dataloader.num_workers=0',
        'test_dataloader.persistent_workers=False',
        'experiment_name=summary_test'
    ])
    assert 'driving/total_metric' in metrics
    assert (work / 'test_metrics.json').is_file()
    logs = list(work.glob('*/*.log'))
    assert len(logs) == 1, logs
    log = logs[0].read_text()
    assert (f'test data:  SyntheticCarlaDataset at {data}, 1 route '
            '(Synth05_long), batch 1') in log
    assert f'load_from:  {ckpt}' in log
    assert 'train data:' not in log and 'schedule:' not in log
    # testing touched neither the training nor the validation split
    assert sorted(p.name for p in data.iterdir()) == ['Synth05_long']
    assert not (tmp_path / 'data').exists()  # the default data_root
