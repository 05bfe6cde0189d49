"""SKGEDriver: loss, predict and tensor modes, train_step, encoders, size."""
import copy
from pathlib import Path

import pytest
import torch
import torchvision
from mmengine.config import Config
from mmengine.evaluator import Evaluator
from mmengine.optim import OptimWrapper
from mmseg.registry import MODELS

from skge_mm.models.segmentors import TASKS, TENSOR_OUTPUTS
from skge_mm.structures import stack_driving_targets
from skge_mm.testing import fake_driving_batch

SIZE = 64  # tiny input; the SDC grid shrinks with it
#: the 7 task losses as configs/_base_/models/x13.py declares them
X13_LOSSES = Config.fromfile(
    str(Path(__file__).resolve().parents[2] /
        'configs/_base_/models/x13.py')).model.losses.to_dict()

X13_CFG = dict(
    type='SKGEDriver',
    rgb_encoder=dict(backbone=dict(type='X13EfficientNet', arch='b3',
                                   out_indices=(1, 2, 3, 5, 8))),
    bev_encoder=dict(backbone=dict(type='X13EfficientNet', arch='b1',
                                   in_channels=23, out_indices=(8, ),
                                   kaiming=True)),
    seg_decoder=dict(type='UNetSegDecoder', channels=(40, 32, 48, 136)),
    sdc=dict(type='SDCBEV', mode='x13'),
    head=dict(type='MultiTaskDrivingHead'),
    losses=X13_LOSSES,
    data_preprocessor=dict(type='DrivingDataPreprocessor', normalize='x13'))


def tiny_cfg(**overrides):
    cfg = copy.deepcopy(X13_CFG)
    cfg['sdc'].update(grid_size=SIZE, coverage=16.0)
    cfg.update(overrides)
    return cfg


@pytest.fixture(scope='module')
def batch(driving_batch):
    return driving_batch(batch_size=2, size=SIZE, seed=0)


@pytest.fixture(scope='module')
def model():
    torch.manual_seed(0)
    return MODELS.build(tiny_cfg(task_weights=[1, 2, 3, 4, 5, 6, 0.5]))


def test_loss_mode_keys_weights_and_total(model, batch):
    data = model.data_preprocessor(batch, True)
    assert set(data) == {'inputs', 'data_samples'}  # mmengine's contract
    losses = model(**data, mode='loss')
    assert [k for k in losses if 'loss' in k] == [f'loss_{t}' for t in TASKS]
    assert [k for k in losses if 'loss' not in k] == [
        f'raw_{t}' for t in TASKS]
    for i, task in enumerate(TASKS):
        assert torch.allclose(losses[f'loss_{task}'],
                              model.task_weights[i] * losses[f'raw_{task}'])
        assert losses[f'raw_{task}'].requires_grad  # MGN needs the graph
    total, log_vars = model.parse_losses(losses)
    expected = sum(losses[f'loss_{t}'] for t in TASKS)
    assert torch.allclose(total, expected)
    assert 'task_weights' in dict(model.named_buffers())
    # the losses are the declared modules on the stacked ground truth
    # (eval: no dropout / stochastic depth between the two forwards)
    model.eval()
    with torch.no_grad():
        losses = model(**data, mode='loss')
        out = model(data['inputs'], mode='tensor')
    model.train()
    targets = stack_driving_targets(data['data_samples'])
    assert torch.equal(losses['raw_seg'],
                       model.losses['seg'](out['seg'], targets['seg']))
    assert torch.equal(losses['raw_tl'], model.losses['tl'](
        out['red_light'], targets['red_light']))


def test_losses_are_required_per_task():
    losses = dict(X13_LOSSES)
    del losses['brake']
    with pytest.raises(ValueError, match="no config for tasks \\['brake'\\]"):
        MODELS.build(tiny_cfg(losses=losses))
    with pytest.raises(ValueError, match="no config for tasks"):
        MODELS.build(tiny_cfg(losses=None))
    with pytest.raises(ValueError, match="unknown tasks \\['depth'\\]"):
        MODELS.build(tiny_cfg(losses=dict(X13_LOSSES, depth=X13_LOSSES['wp'])))


def test_loss_balancer_is_built_by_the_model():
    torch.manual_seed(0)
    model = MODELS.build(tiny_cfg(loss_balancer=dict(
        type='MGNBalancer', mode='gradnorm', alpha=2.0, shared_params=None)))
    balancer = model.loss_balancer
    assert type(balancer).__name__ == 'MGNBalancer'
    assert balancer.tasks == TASKS and balancer.mode == 'gradnorm'
    assert balancer.shared_params == model.shared_param_names
    shared = balancer.shared_tensors(model)
    assert shared['seg'] is model.get_parameter(
        'rgb_encoder.backbone.features.8.0.weight')
    assert shared['wp'] is model.head.fusion.conv.weight
    with pytest.raises(KeyError, match="'head.nope' is not a parameter"):
        MODELS.build(tiny_cfg(loss_balancer=dict(
            type='MGNBalancer', shared_params=dict(rgb='head.nope',
                                                   fusion='head.nope'))))
    assert MODELS.build(tiny_cfg()).loss_balancer is None


def test_tensor_mode_uses_own_seg_for_the_sdc(model, batch):
    data = model.data_preprocessor(batch, False)
    out = model(data['inputs'], mode='tensor')
    assert tuple(out) == TENSOR_OUTPUTS
    assert out['seg'].shape == (2, 23, SIZE, SIZE)
    assert out['sdc'].shape == (2, 23, SIZE, SIZE)
    assert out['waypoints'].shape == (2, 3, 2)
    assert torch.equal(out['sdc'],
                       model.sdc(out['seg'], data['inputs']['depth']))
    assert not out['sdc'].requires_grad


def test_predict_and_val_test_steps_keep_gt(model, batch):
    for step in (model.val_step, model.test_step):
        results = step(batch)
        assert len(results) == 2
        sample = results[0]
        assert sample.pred_seg.shape == (23, SIZE, SIZE)
        assert sample.pred_waypoints.shape == (3, 2)
        for key in ('steer', 'throttle', 'brake', 'red_light', 'stop_sign'):
            assert sample.get(f'pred_{key}').dim() == 0
        assert sample.gt_seg.shape == (SIZE, SIZE) and sample.frame == 0
        assert set(sample.task_losses) == set(TASKS)


def test_predict_attaches_the_loss_modes_unweighted_losses(model, batch):
    """val_total_loss is the sum of the loss mode's raw_<task>."""
    model.eval()
    with torch.no_grad():
        data = model.data_preprocessor(batch, False)
        raw = model(**data, mode='loss')
        results = model.val_step(batch)
        no_gt = model.val_step(fake_driving_batch(2, SIZE, with_gt=False))
    model.train()
    for task in TASKS:
        for sample in results:
            assert torch.equal(sample.task_losses[task], raw[f'raw_{task}'])
    assert all('task_losses' not in s for s in no_gt)
    evaluator = Evaluator(dict(type='DrivingMetric'))
    evaluator.process(results)
    metrics = evaluator.evaluate(2)
    assert metrics['driving/val_total_loss'] == pytest.approx(
        float(sum(raw[f'raw_{t}'] for t in TASKS)), rel=1e-6)


def test_train_step_changes_parameters(batch):
    torch.manual_seed(0)
    model = MODELS.build(tiny_cfg())
    wrapper = OptimWrapper(torch.optim.SGD(model.parameters(), lr=0.1))
    names = model.shared_param_names
    assert names == dict(rgb='rgb_encoder.backbone.features.8.0.weight',
                         fusion='head.fusion.conv.weight')
    params = dict(model.named_parameters())
    before = {k: params[k].detach().clone() for k in names.values()}
    log_vars = model.train_step(batch, wrapper)
    assert set(f'loss_{t}' for t in TASKS) <= set(log_vars)
    for key, old in before.items():
        assert not torch.equal(params[key].detach(), old), key


def test_swin_and_resnet_encoders_plug_in(batch):
    cfg = tiny_cfg(
        rgb_encoder=dict(
            backbone=dict(type='SwinTransformer', pretrain_img_size=SIZE,
                          embed_dims=16, depths=(1, 1, 1, 1),
                          num_heads=(1, 1, 2, 2), window_size=4),
            out_channels=(16, 32, 64, 128)),
        bev_encoder=dict(backbone=dict(type='ResNetV1c', depth=18,
                                       in_channels=23, out_indices=(3, )),
                         out_channels=(512, )),
        seg_decoder=dict(type='UNetSegDecoder', channels=(16, 32, 64)))
    model = MODELS.build(cfg)
    assert model.head.fusion.conv.in_channels == 128 + 512
    data = model.data_preprocessor(batch, True)
    losses = model(**data, mode='loss')
    assert all(torch.isfinite(v) for v in losses.values())
    # SDC output has 23 channels, so a BEV backbone taking 3 is rejected
    bad = copy.deepcopy(X13_CFG)
    bad['bev_encoder']['backbone']['in_channels'] = 3
    with pytest.raises(ValueError, match='bev_encoder takes 3'):
        MODELS.build(bad)
    with pytest.raises(ValueError, match='declares no out_channels'):
        MODELS.build(tiny_cfg(bev_encoder=dict(backbone=dict(
            type='ResNetV1c', depth=18, in_channels=23))))


class TensorForward(torch.nn.Module):
    """Positional tensor mode of a driver, as an exporter sees it."""

    def __init__(self, driver):
        super().__init__()
        self.driver = driver

    def forward(self, rgb, depth, target_point, speed):
        return self.driver.forward_tensors(rgb, depth, target_point, speed)


@pytest.mark.slow
def test_tensor_forward_exports(model, batch):
    data = model.data_preprocessor(batch, False)
    args = tuple(data['inputs'][k]
                 for k in ('rgb', 'depth', 'target_point', 'speed'))
    wrapper = TensorForward(model).eval()
    with torch.no_grad():
        exported = torch.export.export(wrapper, args)
        eager = wrapper(*args)
        for name, a, b in zip(TENSOR_OUTPUTS, exported.module()(*args),
                              eager):
            assert torch.allclose(a, b, atol=1e-5), name
    model.train()


def expected_x13_parameters() -> dict:
    """x13 sizes from layer shapes (docs/models.md#parameter-counts)."""
    def conv_bn(cin, cout):  # 3x3 conv with bias + BatchNorm
        return cin * cout * 9 + cout + 2 * cout

    def n_params(model):
        return sum(p.numel() for p in model.parameters())

    b3 = torchvision.models.efficientnet_b3(weights=None)
    b1 = torchvision.models.efficientnet_b1(weights=None)
    blocks = [(1536 + 136, 136), (136 + 48, 48), (48 + 32, 32), (32 + 24, 40)]
    return dict(
        b3_features=n_params(b3) - n_params(b3.classifier),
        seg_decoder=sum(conv_bn(i, o) + conv_bn(o, o) for i, o in blocks) +
        conv_bn(40, 40) + 40 * 23 + 23,
        b1_features=n_params(b1) - n_params(b1.classifier) + 32 * 20 * 9,
        necks=2816 * 384 + 384 + 384 * 232 + 232,
        gru=3 * 232 * (5 + 232) + 2 * 3 * 232,
        rest=(232 * 2 + 2) + (232 * 136 + 136) + (136 * 3 + 3) +
        (1536 * 2 + 2) + (2 * 232 + 232))


def test_x13_parameter_count():
    model = MODELS.build(X13_CFG)
    total = sum(p.numel() for p in model.parameters() if p.requires_grad)
    parts = expected_x13_parameters()
    print(f'x13 trainable parameters: {total:,} ({total / 1e6:.3f} M); '
          + ', '.join(f'{k} {v:,}' for k, v in parts.items()))
    assert total == sum(parts.values())
    assert total == pytest.approx(20.99e6, abs=0.01e6)


def test_preprocessor_normalisation_and_targets(model, batch):
    pre = dict(type='DrivingDataPreprocessor')
    rgb = batch['inputs']['rgb'][0].float()
    mean = torch.tensor([0.485, 0.456, 0.406]).view(3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(3, 1, 1)
    for mode, expected in (('imagenet', (rgb / 255 - mean) / std),
                           ('x13', (rgb - mean) / std), ('none', rgb)):
        out = MODELS.build(dict(pre, normalize=mode))(batch)
        assert torch.allclose(out['inputs']['rgb'][0], expected, atol=1e-5)
    out = MODELS.build(pre)(batch)
    assert set(out) == {'inputs', 'data_samples'}
    samples = batch['data_samples']
    assert out['inputs']['speed'].tolist() == pytest.approx(
        [s.speed for s in samples])
    assert torch.equal(out['inputs']['target_point'],
                       torch.stack([s.target_point for s in samples]))
    # the model stacks the ground truth from the data samples
    targets = model.targets(samples, torch.device('cpu'))
    tags = samples[0].gt_seg
    assert targets['seg'].shape == (2, 23, SIZE, SIZE)
    assert targets['seg'].dtype == torch.float32
    assert (targets['seg'][0].sum(0) == (tags < 23).float()).all()
    assert (tags >= 23).any()  # the all-zero rule was exercised
    assert targets['red_light'].tolist() == [s.gt_red_light for s in samples]
    assert targets['waypoints'].shape == (2, 3, 2)
    mapped = MODELS.build(tiny_cfg(seg_map_extra=True)).targets(
        samples, torch.device('cpu'))
    assert (mapped['seg'][0].sum(0) == 1).all()  # every tag has a class
    assert (mapped['seg'][0][18] >= targets['seg'][0][18]).all()
    broken = fake_driving_batch(1, SIZE, seed=2)
    del broken['data_samples'][0].gt_steer
    with pytest.raises(KeyError, match="SKGEDriver: data sample of route "
                       "fake_route_2 frame 0 has no field 'gt_steer'"):
        model(**model.data_preprocessor(broken, True), mode='loss')
    no_speed = fake_driving_batch(1, SIZE, seed=2)
    del no_speed['data_samples'][0].speed
    with pytest.raises(KeyError, match="DrivingDataPreprocessor: data sample "
                       "of route fake_route_2 frame 0 has no field 'speed'"):
        MODELS.build(pre)(no_speed)
    with pytest.raises(ValueError, match='hold no ground truth'):
        model(**model.data_preprocessor(
            fake_driving_batch(1, SIZE, with_gt=False), True), mode='loss')


def test_skge_swin_with_stage_skip_neck_plugs_in(batch):
    def swin(in_channels):
        return dict(type='SKGESwin', impl='timm', embed_dims=8,
                    depths=(1, 1, 1, 1), num_heads=(1, 1, 1, 1),
                    in_channels=in_channels, img_size=SIZE, window_size=2,
                    drop_path_rate=0.0)

    neck = dict(type='StageSkipNeck', in_channels=(8, 16, 32, 64),
                skips=[(1, 4)], fusion='concat', source_norm=True)
    model = MODELS.build(tiny_cfg(
        rgb_encoder=dict(backbone=swin(3), neck=neck),
        bev_encoder=dict(backbone=swin(23), neck=neck),
        seg_decoder=dict(type='UNetSegDecoder', channels=(8, 16, 32))))
    assert model.rgb_encoder.out_channels == [8, 16, 32, 64 + 8]
    assert model.head.fusion.conv.in_channels == 2 * (64 + 8)
    data = model.data_preprocessor(batch, True)
    losses = model(**data, mode='loss')
    total, _ = model.parse_losses(losses)
    total.backward()
    stem = [p for n, p in model.rgb_encoder.named_parameters()
            if p.dim() == 4][0]
    assert stem.grad is not None and stem.grad.abs().sum() > 0
