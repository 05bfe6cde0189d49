"""Every config builds its model and trains one step; metafile in step;
data and schedule visible in the config tree; saved configs hold only real
settings."""
import inspect
import os
from pathlib import Path

import pytest
import torch
import yaml
from mmengine.config import Config
from mmengine.dataset import pseudo_collate
from mmengine.optim import OptimWrapper
from mmengine.runner import Runner
from mmseg.registry import MODELS

from skge_mm.structures import DrivingDataSample

REPO = Path(__file__).resolve().parents[2]
MODEL_CONFIGS = sorted([*(REPO / 'configs/skge').glob('*.py'),
                        *(REPO / 'configs/x13').glob('*.py')])
#: real-data leaf -> the built-in-world leaf with the same model
REAL_DATA_TWINS = {
    'swin-t_s14_bev_transfuser': 'swin-t_s14_bev',
    'x13_transfuser': 'x13',
}
#: the authors' released models (on the real data) -> the real-data config
#: they are based on, with their train batch size
AUTHORS_CONFIGS = {
    'x13_authors': ('x13_transfuser', 20),
    'swin-t_s14_bev_authors': ('swin-t_s14_bev_transfuser', 8),
}
#: closed-loop training leaf -> the built-in-world leaf with the same model
CLOSED_LOOP_TWINS = {
    'swin-t_s14_bev_closed_loop': 'swin-t_s14_bev',
    'x13_closed_loop': 'x13',
}
#: smoke leaf -> the built-in-world leaf it shrinks (sizes only)
SMOKE_TWINS = {
    'swin-t_s14_bev_smoke': 'swin-t_s14_bev',
    'x13_smoke': 'x13',
}
#: top-level names that mmengine's Runner (or Config) reads; anything else
#: in a config would be a helper variable leaking into the saved config
RUNNER_KEYS = (set(inspect.signature(Runner.__init__).parameters) -
               {'self', 'cfg'}) | {'custom_imports', 'model_wrapper_cfg'}
X13_TRAIN_ROUTES = [
    f'Town{town:02d}_{kind}' for town in (1, 2, 3, 4, 6)
    for kind in ('long', 'short', 'tiny')
] + [
    f'Town{town:02d}_{kind}' for town in (7, 10) for kind in ('short', 'tiny')
]


def _path(stem):
    return next(p for p in MODEL_CONFIGS if p.stem == stem)


def test_every_timm_config_has_its_twins():
    """Each timm paper row has its mmseg twin; the real-data, authors' and
    closed-loop twins exist."""
    names = [p.stem for p in MODEL_CONFIGS]
    timm = {n for n in names if n.startswith('swin') and
            not n.endswith('_mmseg') and n not in REAL_DATA_TWINS and
            n not in AUTHORS_CONFIGS and n not in CLOSED_LOOP_TWINS and
            n not in SMOKE_TWINS}
    assert {f'{n}_mmseg' for n in timm} <= set(names)
    assert set(REAL_DATA_TWINS.values()) <= set(names)
    assert set(REAL_DATA_TWINS) <= set(names)
    assert set(AUTHORS_CONFIGS) <= set(names)
    assert set(CLOSED_LOOP_TWINS) <= set(names)
    assert set(SMOKE_TWINS) <= set(names)


def test_no_environment_switch_in_configs():
    for path in (REPO / 'configs').rglob('*.py'):
        assert '{{$' not in path.read_text(), path


@pytest.mark.parametrize('path', MODEL_CONFIGS, ids=lambda p: p.stem)
def test_data_and_schedule_follow_the_config_tree(path):
    """Built-in world: batch 4, 10 epochs; real data: x13's splits, batch
    8, 200 epochs, data_root in every loader; same model as the twin."""
    cfg = Config.fromfile(str(path))
    bases = path.read_text()
    train, val, test = (cfg[f'{s}_dataloader'].dataset
                        for s in ('train', 'val', 'test'))
    assert cfg.optim_wrapper.optimizer.lr == 1e-4
    assert cfg.val_evaluator.type == cfg.test_evaluator.type == 'DrivingMetric'
    if path.stem in REAL_DATA_TWINS or path.stem in AUTHORS_CONFIGS:
        base, batch = AUTHORS_CONFIGS.get(path.stem, (None, 8))
        assert (f'./{base}.py' in bases if base else
                'x13_carla.py' in bases and 'x13_plateau.py' in bases)
        assert {train.type, val.type, test.type} == {'CarlaTransFuserDataset'}
        assert train.routes == X13_TRAIN_ROUTES
        assert val.routes == ['Town05_short', 'Town05_tiny'] and val.test_mode
        assert test.routes == ['Town05_long'] and test.test_mode
        assert (train.data_root == val.data_root == test.data_root ==
                'data/transfuser/14_weathers_full_data')
        assert cfg.train_dataloader.batch_size == batch
        assert cfg.train_cfg.max_epochs == 200
    if path.stem in AUTHORS_CONFIGS:
        # the real-data config's pipeline with x13's depth rounding only
        real = Config.fromfile(str(_path(base)))
        for split in ('train', 'val', 'test'):
            ours = cfg[f'{split}_dataloader'].dataset.pipeline
            theirs = [
                dict(t, rounding='x13') if t['type'] == 'LoadCarlaDepth'
                else t for t in real[f'{split}_dataloader'].dataset.pipeline]
            assert ours == theirs, split
        assert cfg.model.data_preprocessor.normalize == 'x13'
        assert cfg.model.rgb_encoder.backbone.pretrained is True
        assert cfg.val_dataloader.batch_size == batch
        for key in set(cfg.keys()) | set(real.keys()):
            if key not in ('model', 'train_dataloader', 'val_dataloader',
                           'test_dataloader'):
                assert cfg.get(key) == real.get(key), key
    elif path.stem in REAL_DATA_TWINS:
        twin = Config.fromfile(str(_path(REAL_DATA_TWINS[path.stem])))
        # the same model, but Encoder A starts from ImageNet as the authors'
        assert cfg.model.rgb_encoder.backbone.pretrained is True
        assert 'pretrained' not in twin.model.rgb_encoder.backbone
        twin.model.rgb_encoder.backbone.pretrained = True
        assert cfg.model == twin.model
        for key in set(cfg.keys()) | set(twin.keys()):
            if key not in ('model', 'train_dataloader', 'val_dataloader',
                           'test_dataloader', 'train_cfg'):
                assert cfg.get(key) == twin.get(key), key
        assert {k: v for k, v in cfg.train_cfg.items() if k != 'max_epochs'
                } == {k: v for k, v in twin.train_cfg.items()
                      if k != 'max_epochs'}
    elif path.stem in CLOSED_LOOP_TWINS:
        # the expert's closed-loop routes on towns of no evaluation set
        assert 'closed_loop_train.py' in bases and 'x13_plateau.py' in bases
        assert {train.type, val.type, test.type} == {'CarlaTransFuserDataset'}
        assert (train.data_root == val.data_root == test.data_root ==
                'data/synthetic_closed_loop')
        assert train.routes == [f'Synth{t}_short' for t in range(31, 39)]
        assert val.routes == test.routes == ['Synth39_short']
        assert val.test_mode and test.test_mode
        assert cfg.train_dataloader.batch_size == 4
        assert cfg.train_cfg.max_epochs == 1
        twin = Config.fromfile(str(_path(CLOSED_LOOP_TWINS[path.stem])))
        assert cfg.model == twin.model
        assert cfg.optim_wrapper == twin.optim_wrapper
        assert cfg.param_scheduler == twin.param_scheduler
    elif path.stem in SMOKE_TWINS:
        # the twin on less data of its own for 1 epoch: nothing else differs
        assert f'./{SMOKE_TWINS[path.stem]}.py' in bases
        twin = Config.fromfile(str(_path(SMOKE_TWINS[path.stem])))
        assert (train.data_root == val.data_root == test.data_root ==
                'data/synthetic_carla_smoke')
        assert cfg.train_cfg == dict(twin.train_cfg, max_epochs=1)
        for split in ('train', 'val', 'test'):
            ours = cfg[f'{split}_dataloader'].to_dict()
            theirs = twin[f'{split}_dataloader'].to_dict()
            data, twin_data = ours.pop('dataset'), theirs.pop('dataset')
            assert ours == theirs, split  # loader: batch size, workers, ...
            assert data.pop('synthetic')['seed'] == twin_data.pop(
                'synthetic')['seed'], split
            data.pop('data_root'), twin_data.pop('data_root')
            assert data == twin_data, split
        for key in set(cfg.keys()) | set(twin.keys()):
            if not key.endswith(('_dataloader', 'train_cfg')):
                assert cfg.get(key) == twin.get(key), key
    else:
        assert 'x13_carla.py' not in bases and 'x13_plateau.py' not in bases
        assert {train.type, val.type, test.type} == {'SyntheticCarlaDataset'}
        assert (train.data_root == val.data_root == test.data_root ==
                'data/synthetic_carla')
        assert train.routes == ['Synth01_tiny', 'Synth02_tiny']
        assert train.synthetic == dict(num_routes=2, frames_per_route=40,
                                       seed=0)
        assert val.routes == ['Synth05_tiny'] and val.test_mode
        assert test.routes == ['Synth05_long'] and test.test_mode
        assert cfg.train_dataloader.batch_size == 4
        assert cfg.train_cfg.max_epochs == 10


@pytest.mark.parametrize('path', MODEL_CONFIGS, ids=lambda p: p.stem)
def test_saved_config_holds_only_real_settings(path):
    cfg = Config.fromfile(str(path))
    assert set(cfg.keys()) <= RUNNER_KEYS, set(cfg.keys()) - RUNNER_KEYS


def _swin_backbones(node):
    """Every ``type='SKGESwin'`` dict anywhere in a config tree."""
    if isinstance(node, dict):
        if node.get('type') == 'SKGESwin':
            yield node
        for value in node.values():
            yield from _swin_backbones(value)
    elif isinstance(node, (list, tuple)):
        for value in node:
            yield from _swin_backbones(value)


def test_dumped_mmseg_config_names_only_mmseg(tmp_path):
    """The saved swin-t_s14_bev_mmseg config says impl='mmseg' everywhere
    and re-loads to the same settings."""
    cfg = Config.fromfile(str(REPO / 'configs/skge/swin-t_s14_bev_mmseg.py'))
    text = cfg.dump()
    assert 'timm' not in text
    assert cfg.model.bev_encoder.backbone.impl == 'mmseg'
    swins = list(_swin_backbones(cfg.to_dict()))
    assert len(swins) == 1 and swins[0]['impl'] == 'mmseg'
    saved = tmp_path / 'swin-t_s14_bev_mmseg.py'
    cfg.dump(saved)  # what the Runner writes into the work dir
    reloaded = Config.fromfile(str(saved))
    assert reloaded.to_dict() == cfg.to_dict()
    assert [s['impl'] for s in _swin_backbones(reloaded.to_dict())] == [
        'mmseg']


def _item(with_lidar: bool, seed: int = 0) -> dict:
    gen = torch.Generator().manual_seed(seed)
    sample = DrivingDataSample(metainfo=dict(route='r', town='T', frame=0))
    sample.set_data(dict(
        gt_seg=torch.randint(0, 28, (256, 256), generator=gen),
        gt_waypoints=torch.randn(3, 2, generator=gen),
        target_point=torch.randn(2, generator=gen) * 10, speed=3.0,
        gt_steer=0.1, gt_throttle=0.5, gt_brake=0.0, gt_red_light=0.0,
        gt_stop_sign=1.0, command=4))
    inputs = dict(
        rgb=torch.randint(0, 256, (3, 256, 256), dtype=torch.uint8,
                          generator=gen),
        depth=torch.rand(1, 256, 256, generator=gen) * 60)
    if with_lidar:
        inputs['lidar'] = torch.rand(2, 256, 256, generator=gen)
    return dict(inputs=inputs, data_samples=sample)


@pytest.mark.slow
@pytest.mark.parametrize('path', MODEL_CONFIGS, ids=lambda p: p.stem)
def test_config_builds_and_trains_one_step(path):
    cfg = Config.fromfile(str(path))
    assert cfg.default_scope == 'mmseg'
    # MGN (x13 mode) on every model: the model's loss balancer
    balancer = cfg.model.get('loss_balancer') or {}
    assert balancer.get('type') == 'MGNBalancer' and balancer['mode'] == 'x13'
    if path.stem.split('_mmseg')[0].endswith('fp16'):
        # AmpOptimWrapper needs CUDA: check the setting, step in fp32 here
        assert cfg.optim_wrapper.type == 'AmpOptimWrapper'
        assert cfg.optim_wrapper.dtype == 'float16'
    torch.manual_seed(0)
    model = MODELS.build(cfg.model)
    impl = {b.get('impl') for b in (cfg.model.rgb_encoder.backbone,
                                    cfg.model.bev_encoder.backbone)}
    # the public SKGE-Swin pads like mmseg (configs/skge/README.md)
    assert ('mmseg' in impl) == (path.stem.endswith('_mmseg') or
                                 path.stem == 'swin-t_s14_bev_authors')
    with_lidar = cfg.model.sdc.get('with_lidar', False)
    batch = pseudo_collate([_item(with_lidar)])
    optim = OptimWrapper(torch.optim.AdamW(model.parameters(), lr=1e-4))
    fusion = model.get_parameter(model.shared_param_names['fusion'])
    before = fusion.detach().clone()
    log_vars = model.train_step(batch, optim)
    assert torch.isfinite(log_vars['loss'])
    assert not torch.equal(before, fusion.detach())


def test_metafile_lists_every_config():
    """The model index (one metafile per config folder) lists every config
    (tests/configs/test_metafile.py checks the entries)."""
    index = yaml.safe_load((REPO / 'model-index.yml').read_text())
    models = [m for path in index['Import']
              for m in yaml.safe_load((REPO / path).read_text())['Models']]
    listed = {m['Config'] for m in models}
    on_disk = {str(p.relative_to(REPO)) for p in MODEL_CONFIGS}
    assert listed == on_disk
    for model in models:  # the data each entry trains on
        real = Path(model['Config']).stem in {*REAL_DATA_TWINS,
                                              *AUTHORS_CONFIGS}
        data = model['Metadata']['Training Data']
        assert data.startswith('TransFuser-2021' if real else 'built-in'), (
            model['Name'], data)
    readme = (REPO / 'configs/skge/README.md').read_text()
    for path in MODEL_CONFIGS:  # one table row links each config
        link = os.path.relpath(path, REPO / 'configs/skge')
        assert f']({link})' in readme, link
