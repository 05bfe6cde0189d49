"""tools/convert_checkpoint.py and skge_mm.models.utils.checkpoint_convert.

The authors' checkpoints are generated here: :class:`AuthorsX13` and
:class:`AuthorsSKGESwin` re-create the authors' module naming (attribute
names, torchvision encoders, the Sequential layouts) so their
``state_dict()`` has the authors' exact keys and shapes, and their forward
follows the authors' documented computation (docs/models.md#architecture,
docs/models.md#sdc-bev) as an independent reference: the SKGE-Swin one runs
torchvision's ``swin_t`` with the authors' changes (patch conv padding 1, no
bias, window 7, stochastic depth 0.2, LayerNorm on the stage-1 map, plain
bilinear 64 → 8, concat [stage 1 | stage 4], fusion conv over
[rgb | stage 1 | stage 4]).
"""
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
import torchvision
from mmengine.config import Config
from mmseg.registry import MODELS
from torch import nn

from skge_mm.agents.sensor_input import bgra_depth_to_metres
from skge_mm.apis.checkpoint_loading import load_checkpoint_strict
from skge_mm.datasets.carla_io import decode_depth, write_png
from skge_mm.datasets.transforms import LoadCarlaDepth
from skge_mm.engine import safe_torch_load
from skge_mm.models.utils import (CheckpointConversionError, authors_to_skge,
                                  skge_to_authors, unwrap_state_dict)
from skge_mm.testing import load_tool

REPO = Path(__file__).resolve().parents[2]
X13_CFG = REPO / 'configs/x13/x13_authors.py'
SKGE_CFG = REPO / 'configs/skge/swin-t_s14_bev_authors.py'
#: x13's tensor count (docs/tools.md)
X13_TENSORS = 1161


def _tool():
    module = load_tool('convert_checkpoint')
    return module


# --- the authors' modules, re-created for their key names ---------------


class ConvBNRelu(nn.Module):
    """Conv3x3 (bias) → BN → ReLU, attributes ``conv`` / ``bn``."""

    def __init__(self, c_in, c_out):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, 3, padding=1)
        self.bn = nn.BatchNorm2d(c_out)

    def forward(self, x):
        return F.relu(self.bn(self.conv(x)))


class ConvBlock(nn.Module):
    """``conv_block0`` / ``conv_block1``; the final one ends in
    Sequential(Conv1x1, Sigmoid)."""

    def __init__(self, c_in, c_out, final=False):
        super().__init__()
        if final:
            self.conv_block0 = ConvBNRelu(c_in, c_in)
            self.conv_block1 = nn.Sequential(nn.Conv2d(c_in, c_out, 1),
                                             nn.Sigmoid())
        else:
            self.conv_block0 = ConvBNRelu(c_in, c_out)
            self.conv_block1 = ConvBNRelu(c_out, c_out)

    def forward(self, x):
        return self.conv_block1(self.conv_block0(x))


def _up(x):
    return F.interpolate(x, scale_factor=2, mode='bilinear',
                         align_corners=True)


class AuthorsX13(nn.Module):
    """x13's module tree; forward(rgb 0..255, depth 0..1, target, speed)."""

    def __init__(self):
        super().__init__()
        self.RGB_encoder = torchvision.models.efficientnet_b3(weights=None)
        self.RGB_encoder.classifier = nn.Sequential()
        self.RGB_encoder.avgpool = nn.Sequential()
        self.conv3_ss_f = ConvBlock(1536 + 136, 136)
        self.conv2_ss_f = ConvBlock(136 + 48, 48)
        self.conv1_ss_f = ConvBlock(48 + 32, 32)
        self.conv0_ss_f = ConvBlock(32 + 24, 40)
        self.final_ss_f = ConvBlock(40, 23, final=True)
        self.tls_predictor = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Linear(1536, 2),
            nn.ReLU())
        self.tls_biasing = nn.Linear(2, 232)
        self.x_matrix = torch.vstack([torch.arange(-128., 128.)] * 256) / 160
        self.build_sc_encoder()
        self.necks_net = nn.Sequential(
            nn.Conv2d(1536 + self.sc_channels, 384, 1),
            nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Linear(384, 232))
        self.gru = nn.GRUCell(input_size=5, hidden_size=232)
        self.pred_dwp = nn.Linear(232, 2)
        self.controller = nn.Sequential(nn.Linear(232, 136),
                                        nn.Linear(136, 3), nn.ReLU())

    def build_sc_encoder(self):
        self.SC_encoder = torchvision.models.efficientnet_b1(weights=None)
        self.SC_encoder.features[0][0] = nn.Conv2d(23, 32, 3, 2, 1,
                                                   bias=False)
        self.SC_encoder.classifier = nn.Sequential()
        self.SC_encoder.avgpool = nn.Sequential()
        self.sc_channels = 1280

    def sc_features(self, sdc):
        return self.SC_encoder.features(sdc)

    def gen_top_view_sc(self, depth, seg):
        depth_in = depth * 1000.0
        label = seg.argmax(dim=1).ravel()
        col = torch.round((depth_in * self.x_matrix + 32.0) * 255 / 64)
        row = torch.round(depth_in * -255 / 64 + 255)
        col, row = col.ravel(), row.ravel()
        n = torch.arange(depth.shape[0]).repeat_interleave(256 * 256)
        keep = (col >= 0) & (col <= 255) & (row >= 0) & (row <= 255)
        sdc = torch.zeros_like(seg)
        sdc[n[keep], label[keep], row[keep].long(), col[keep].long()] = 1.0
        return sdc

    def forward(self, rgb, depth, target_point, speed):
        mean = torch.tensor([0.485, 0.456, 0.406]).view(-1, 1, 1)
        std = torch.tensor([0.229, 0.224, 0.225]).view(-1, 1, 1)
        x = (rgb - mean) / std
        feats = []
        for stage in self.RGB_encoder.features:
            x = stage(x)
            feats.append(x)
        f1, f2, f3, f5, f8 = (feats[i] for i in (1, 2, 3, 5, 8))
        ss = self.conv3_ss_f(torch.cat([_up(f8), f5], 1))
        ss = self.conv2_ss_f(torch.cat([_up(ss), f3], 1))
        ss = self.conv1_ss_f(torch.cat([_up(ss), f2], 1))
        ss = self.conv0_ss_f(torch.cat([_up(ss), f1], 1))
        seg = self.final_ss_f(_up(ss))
        sdc = self.gen_top_view_sc(depth, seg)
        sc = self.sc_features(sdc)
        flags = self.tls_predictor(f8)
        bias = self.tls_biasing(flags)
        hx = self.necks_net(torch.cat([f8, sc], 1))
        xy = torch.zeros(hx.shape[0], 2)
        wps = []
        for _ in range(3):
            hx = self.gru(torch.cat([xy, target_point, speed.view(-1, 1)],
                                    1), hx)
            xy = xy + self.pred_dwp(hx + bias)
            wps.append(xy)
        ctrl = self.controller(hx + bias)
        return dict(seg=seg, waypoints=torch.stack(wps, 1),
                    steer=ctrl[:, 0] * 2 - 1., throttle=ctrl[:, 1] * 0.75,
                    brake=ctrl[:, 2], red_light=flags[:, 0],
                    stop_sign=flags[:, 1], sdc=sdc)


class AuthorsSKGESwin(AuthorsX13):
    """SKGE-Swin: SC_encoder a torchvision swin_t with the authors' changes,
    a top-level ``norm1``, fusion over [rgb | stage 1 | stage 4]."""

    def build_sc_encoder(self):
        self.SC_encoder = torchvision.models.swin_t(weights=None)
        self.SC_encoder.features[0][0] = nn.Conv2d(
            23, 96, kernel_size=4, stride=4, padding=1, bias=False)
        self.SC_encoder.classifier = nn.Sequential()
        self.SC_encoder.avgpool = nn.Sequential()
        self.norm1 = nn.LayerNorm(96)
        self.sc_channels = 96 + 768

    def sc_features(self, sdc):
        feats = self.SC_encoder.features
        s1 = feats[1](feats[0](sdc))
        x = s1
        for stage in feats[2:]:
            x = stage(x)
        s1 = self.norm1(s1).permute(0, 3, 1, 2)
        s4 = self.SC_encoder.norm(x).permute(0, 3, 1, 2)
        s1 = F.interpolate(s1, size=s4.shape[2:], mode='bilinear',
                           align_corners=False)
        return torch.cat([s1, s4], 1)


def _perturb(model, seed):
    """Norm statistics / affines away from 1 / 0 (random, small)."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.running_mean.normal_(0, 0.1, generator=gen)
                m.running_var.uniform_(0.5, 1.5, generator=gen)
            if isinstance(m, (nn.BatchNorm2d, nn.LayerNorm)):
                m.weight.uniform_(0.5, 1.5, generator=gen)
                m.bias.normal_(0, 0.1, generator=gen)
    return model.eval()


@pytest.fixture(scope='module')
def x13_pair():
    torch.manual_seed(0)
    authors = _perturb(AuthorsX13(), 1)
    ours = MODELS.build(Config.fromfile(str(X13_CFG)).model).eval()
    return authors, ours


@pytest.fixture(scope='module')
def skge_pair():
    torch.manual_seed(0)
    authors = _perturb(AuthorsSKGESwin(), 2)
    ours = MODELS.build(Config.fromfile(str(SKGE_CFG)).model).eval()
    return authors, ours


def _inputs(batch=2, seed=0):
    """0..255 RGB, CARLA depth codes 0..70 m, target point, speed."""
    gen = torch.Generator().manual_seed(seed)
    rgb = torch.randint(0, 256, (batch, 3, 256, 256), generator=gen,
                        dtype=torch.uint8)
    metres = torch.rand(batch, 256, 256, generator=gen).numpy() * 70
    code = np.rint(metres / 1000 * (256**3 - 1)).astype(np.uint32)
    png = np.stack([code & 255, (code >> 8) & 255, code >> 16],
                   -1).astype(np.uint8)  # R, G, B
    target = torch.randn(batch, 2, generator=gen) * 10
    speed = torch.rand(batch, generator=gen) * 8
    return rgb, png, target, speed


def _authors_depth(png):
    """The authors' loader: BGR · [65536, 256, 1] / (2^24 - 1) in float64,
    then their float32 tensor."""
    bgr = png[..., ::-1].astype(np.float32)
    depth = np.dot(bgr, [65536.0, 256.0, 1.0]) / 16777215.0
    return torch.from_numpy(depth).float().unsqueeze(1)


def _run_both(authors, ours, batch=2):
    rgb, png, target, speed = _inputs(batch)
    with torch.no_grad():
        ref = authors(rgb.float(), _authors_depth(png), target, speed)
        depth = torch.from_numpy(decode_depth(png, 'x13')).unsqueeze(1)
        out = ours(dict(rgb=ours.data_preprocessor.normalize_rgb(rgb),
                        depth=depth, target_point=target, speed=speed),
                   mode='tensor')
    return ref, out


def _max_diff(ref, out):
    return {k: (ref[k] - out[k]).abs().max().item() for k in ref}


def _convert(authors, ours):
    state, unused = authors_to_skge(authors.state_dict(),
                                    'x13' if type(authors) is AuthorsX13
                                    else 'skgeswin', ours)
    ours.load_state_dict(state, strict=True)
    return state, unused


# --- x13 ----------------------------------------------------------------


def test_x13_is_a_rename_of_1161_tensors(x13_pair):
    authors, ours = x13_pair
    src = authors.state_dict()
    assert len(src) == X13_TENSORS
    state, unused = authors_to_skge(src, 'x13', ours)
    assert not unused
    assert set(state) == set(ours.state_dict())
    assert len(state) == X13_TENSORS + 1  # + task_weights (MGN)
    assert torch.equal(state['task_weights'], torch.ones(7))
    renamed = {
        'RGB_encoder.features.8.0.weight':
        'rgb_encoder.backbone.features.8.0.weight',
        'SC_encoder.features.0.0.weight':
        'bev_encoder.backbone.features.0.0.weight',
        'conv3_ss_f.conv_block1.bn.running_var':
        'seg_decoder.blocks.3.1.1.running_var',
        'final_ss_f.conv_block0.conv.weight': 'seg_decoder.final.0.0.weight',
        'final_ss_f.conv_block1.0.bias': 'seg_decoder.final.1.bias',
        'tls_predictor.2.weight': 'head.traffic.fc.weight',
        'tls_biasing.bias': 'head.traffic.bias_fc.bias',
        'necks_net.0.weight': 'head.fusion.conv.weight',
        'necks_net.3.weight': 'head.fusion.fc.weight',
        'gru.weight_hh': 'head.waypoint.gru.weight_hh',
        'pred_dwp.bias': 'head.waypoint.delta.bias',
        'controller.1.weight': 'head.control.mlp.1.weight',
    }
    for key, new in renamed.items():
        assert state[new] is src[key], key
    back = skge_to_authors(state, 'x13', ours)
    assert list(back) == list(src)
    assert all(back[k] is src[k] for k in src)


@pytest.mark.slow
def test_x13_converted_equals_the_authors_forward(x13_pair):
    authors, ours = x13_pair
    _convert(authors, ours)
    ref, out = _run_both(authors, ours)
    diff = _max_diff(ref, out)
    print('x13 max |authors - ours|:', diff)
    assert ref['sdc'].sum() > 0 and set(diff) == set(out)
    assert max(diff.values()) <= 1e-6, diff


# --- SKGE-Swin -----------------------------------------------------------


@pytest.mark.slow
def test_skgeswin_keys_round_trip_losslessly(skge_pair):
    authors, ours = skge_pair
    src = authors.state_dict()
    state, unused = authors_to_skge(src, 'skgeswin', ours)
    assert set(unused) == {'SC_encoder.head.weight', 'SC_encoder.head.bias'}
    ours.load_state_dict(state, strict=True)
    # torchvision's and mmseg's merge orders differ: a re-order, not a copy
    red = 'bev_encoder.backbone.swin.stages.0.downsample.reduction.weight'
    assert not torch.equal(state[red],
                           src['SC_encoder.features.2.reduction.weight'])
    assert torch.equal(state['bev_encoder.backbone.swin.norm0.weight'],
                       src['norm1.weight'])
    assert torch.equal(state['bev_encoder.backbone.swin.norm3.bias'],
                       src['SC_encoder.norm.bias'])
    assert torch.equal(state['head.fusion.conv.weight'],
                       src['necks_net.0.weight'])  # same channel order
    back = skge_to_authors(state, 'skgeswin', ours, unused=unused)
    assert list(sorted(back)) == sorted(src)
    for key, value in src.items():
        assert torch.equal(back[key], value), key
    with pytest.raises(CheckpointConversionError,
                       match='SC_encoder.head.weight / bias'):
        skge_to_authors(state, 'skgeswin', ours)


@pytest.mark.slow
def test_skgeswin_converted_equals_the_authors_forward(skge_pair):
    authors, ours = skge_pair
    _convert(authors, ours)
    ref, out = _run_both(authors, ours)
    diff = _max_diff(ref, out)
    print('SKGE-Swin max |authors - ours|:', diff)
    assert torch.equal(ref['sdc'], out['sdc']) and ref['sdc'].sum() > 0
    for key in ('seg', 'sdc', 'waypoints', 'steer', 'throttle', 'brake'):
        assert diff[key] <= 1e-5, (key, diff)
    # Encoder B alone on a random grid: torchvision's swin_t with the
    # authors' changes vs SKGESwin (mmseg, window 7) + StageSkipNeck
    grid = (torch.rand(2, 23, 256, 256,
                       generator=torch.Generator().manual_seed(3)) < 0.05)
    with torch.no_grad():
        ref_bev = authors.sc_features(grid.float())
        our_bev = ours.bev_encoder(grid.float())[-1]
    assert torch.equal(ref_bev[:, :96], our_bev[:, :96])  # stage 1, resized
    stage4 = (ref_bev[:, 96:] - our_bev[:, 96:]).abs().max().item()
    print('SKGE-Swin stage 4 max |authors - ours|:', stage4)
    assert stage4 <= 1e-4 * ref_bev.abs().max().item()


@pytest.mark.slow
def test_skgeswin_into_a_target_first_model(skge_pair):
    """Into a neck concatenating [stage 4 | stage 1], the fusion conv's
    input channels are permuted, and the model still equals the authors'."""
    authors, _ = skge_pair
    cfg = Config.fromfile(str(SKGE_CFG))
    cfg.model.bev_encoder.neck.concat_order = 'target_first'
    ours = MODELS.build(cfg.model).eval()
    state, unused = authors_to_skge(authors.state_dict(), 'skgeswin', ours)
    src = authors.state_dict()['necks_net.0.weight']
    conv = state['head.fusion.conv.weight']
    assert torch.equal(conv[:, :1536], src[:, :1536])
    assert torch.equal(conv[:, 1536:1536 + 768], src[:, 1536 + 96:])
    assert torch.equal(conv[:, 1536 + 768:], src[:, 1536:1536 + 96])
    ours.load_state_dict(state, strict=True)
    ref, out = _run_both(authors, ours, batch=1)
    diff = _max_diff(ref, out)
    for key in ('seg', 'sdc', 'waypoints', 'steer', 'throttle', 'brake'):
        assert diff[key] <= 1e-5, (key, diff)
    back = skge_to_authors(state, 'skgeswin', ours, unused=unused)
    assert torch.equal(back['necks_net.0.weight'], src)


# --- file formats, errors and the tool -----------------------------------


def test_checkpoint_wrappers_are_unwrapped(x13_pair):
    src = x13_pair[0].state_dict()
    bare, others = unwrap_state_dict(src, 'f')
    assert list(bare) == list(src) and others == []
    for holder in ('state_dict', 'model'):
        wrapped = {holder: src, 'epoch': 3, 'optimizer': {'lr': 1e-4}}
        state, others = unwrap_state_dict(wrapped, 'f')
        assert list(state) == list(src) and others == ['epoch', 'optimizer']
    parallel = OrderedDict((f'module.{k}', v) for k, v in src.items())
    assert list(unwrap_state_dict(parallel, 'f')[0]) == list(src)
    with pytest.raises(CheckpointConversionError, match='f: not a state'):
        unwrap_state_dict({'epoch': 3, 'lr': 0.1}, 'f')


def test_unknown_leftover_and_missing_keys_are_listed(x13_pair):
    authors, ours = x13_pair
    src = OrderedDict(authors.state_dict())
    src['extra_head.weight'] = torch.zeros(3)
    with pytest.raises(CheckpointConversionError,
                       match=r"not x13 keys: unknown \(1\): "
                       r"\['extra_head.weight'\]"):
        authors_to_skge(src, 'x13', ours, source='ckpt.pth')
    del src['extra_head.weight']
    src.pop('pred_dwp.bias')
    with pytest.raises(CheckpointConversionError,
                       match=r"missing \(1\): \['head.waypoint.delta.bias'\]"):
        authors_to_skge(src, 'x13', ours)


@pytest.mark.slow
def test_x13_and_skgeswin_checkpoints_are_not_confused(x13_pair, skge_pair):
    authors, ours = x13_pair
    # an SKGE-Swin checkpoint is not an x13 one: its extra keys are named
    skge = skge_pair[0].state_dict()
    with pytest.raises(CheckpointConversionError, match='norm1.weight'):
        authors_to_skge(skge, 'x13', ours)
    # x13's B1 keys are not torchvision Swin keys: unknown, the count given
    with pytest.raises(CheckpointConversionError,
                       match=r"not skgeswin keys: unknown \(505\): "
                       r"\['SC_encoder.features.0.1.weight', .*, \.\.\. "
                       r'497 more\]$'):
        authors_to_skge(authors.state_dict(), 'skgeswin', skge_pair[1])


def test_shape_mismatch_names_the_key_and_both_shapes(x13_pair):
    authors, ours = x13_pair
    src = OrderedDict(authors.state_dict())
    src['necks_net.0.weight'] = torch.zeros(384, 2400, 1, 1)
    with pytest.raises(CheckpointConversionError) as err:
        authors_to_skge(src, 'x13', ours, source='ckpt.pth')
    assert str(err.value) == (
        'ckpt.pth: shape mismatch: necks_net.0.weight -> '
        'head.fusion.conv.weight: checkpoint (384, 2400, 1, 1) vs model '
        '(384, 2816, 1, 1)')


class _CreatesFile:
    """Unpickling this object would create a file (it runs code)."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, 'w'))


@pytest.mark.slow
def test_tool_converts_both_ways_and_refuses_unsafe_pickles(
        tmp_path, x13_pair, capsys):
    tool = _tool()
    authors, ours = x13_pair
    src = tmp_path / 'best_model.pth'
    torch.save({'model': OrderedDict((f'module.{k}', v) for k, v in
                                     authors.state_dict().items()),
                'epoch': 21}, src)
    dst = tmp_path / 'x13_authors.pth'
    assert tool.main([str(src), str(dst), '--from', 'x13']) == 0
    text = capsys.readouterr().out
    assert '1161 x13 tensors -> 1162 skge_mm tensors' in text
    assert "checkpoint entries not converted: ['epoch']" in text
    converted = safe_torch_load(str(dst))
    assert converted['meta']['converted_from'] == 'x13'
    ours.load_state_dict(converted['state_dict'], strict=True)
    load_checkpoint_strict(ours, str(dst))  # what tools/test.py does
    back = tmp_path / 'back.pth'
    assert tool.main([str(dst), str(back), '--to', 'x13']) == 0
    restored = safe_torch_load(str(back))
    assert list(restored) == list(authors.state_dict())
    assert all(torch.equal(restored[k], v)
               for k, v in authors.state_dict().items())
    unsafe = tmp_path / 'pickled_model.pth'
    pwned = tmp_path / 'pwned.txt'
    torch.save({'state_dict': authors.state_dict(),
                'payload': _CreatesFile(str(pwned))}, unsafe)
    with pytest.raises(SystemExit,
                       match='^error: .*pickled_model.pth: ') as err:
        tool.main([str(unsafe), str(tmp_path / 'x.pth'), '--from', 'x13'])
    assert err.value.code == 2
    assert not pwned.exists() and not (tmp_path / 'x.pth').exists()
    with pytest.raises(SystemExit, match='shape mismatch'):
        bad = dict(authors.state_dict())
        bad['gru.weight_ih'] = torch.zeros(696, 6)
        torch.save(bad, tmp_path / 'bad.pth')
        tool.main([str(tmp_path / 'bad.pth'), str(tmp_path / 'y.pth'),
                   '--from', 'x13'])


@pytest.mark.slow
def test_tool_skgeswin_round_trip_through_files(tmp_path, skge_pair):
    tool = _tool()
    authors, ours = skge_pair
    src = tmp_path / 'best_model.pth'
    torch.save(authors.state_dict(), src)
    dst, back = tmp_path / 'converted.pth', tmp_path / 'back.pth'
    assert tool.main([str(src), str(dst), '--from', 'skgeswin']) == 0
    converted = safe_torch_load(str(dst))
    assert set(converted['authors_unused']) == {
        'SC_encoder.head.weight', 'SC_encoder.head.bias'}
    ours.load_state_dict(converted['state_dict'], strict=True)
    assert tool.main([str(dst), str(back), '--to', 'skgeswin']) == 0
    restored = safe_torch_load(str(back))
    assert sorted(restored) == sorted(authors.state_dict())
    assert all(torch.equal(restored[k], v)
               for k, v in authors.state_dict().items())
    # an skge_mm checkpoint without the unused head: only with --zero-unused
    plain = tmp_path / 'plain.pth'
    torch.save({'state_dict': converted['state_dict']}, plain)
    with pytest.raises(SystemExit, match='--zero-unused'):
        tool.main([str(plain), str(back), '--to', 'skgeswin'])
    assert tool.main([str(plain), str(back), '--to', 'skgeswin',
                      '--zero-unused']) == 0
    zeroed = safe_torch_load(str(back))
    assert not zeroed['SC_encoder.head.weight'].any()
    assert {k: v.shape for k, v in zeroed.items()} == {
        k: v.shape for k, v in authors.state_dict().items()}


# --- x13's depth rounding, model index -----------------------------------


def test_x13_depth_rounding_is_the_authors_bit_for_bit(tmp_path):
    gen = np.random.default_rng(0)
    code = np.concatenate([gen.integers(0, 256**3, 1 << 18),
                           [0, 1, 256**3 - 2, 256**3 - 1]]).astype(np.uint32)
    png = np.stack([code & 255, (code >> 8) & 255, code >> 16],
                   -1).astype(np.uint8).reshape(1, -1, 3)
    authors = (_authors_depth(png) * 1000.0).numpy()[:, 0]
    x13 = decode_depth(png, 'x13')
    assert x13.dtype == np.float32 and np.array_equal(x13, authors)
    plain = decode_depth(png)
    share = (plain != x13).mean()
    assert 0.2 < share < 0.26  # 1 ulp apart for ~23 % of the codes
    assert np.abs(plain - x13).max() <= 6.2e-5
    bgra = np.concatenate([png[..., ::-1], np.full_like(png[..., :1], 255)],
                          -1)
    assert np.array_equal(bgra_depth_to_metres(bgra, 'x13'), x13)
    path = str(tmp_path / 'depth.png')
    write_png(path, png)
    out = LoadCarlaDepth(rounding='x13')(dict(paths=dict(depth=path)))
    assert np.array_equal(out['depth'], x13)
    with pytest.raises(ValueError, match='rounding must be one of'):
        LoadCarlaDepth(rounding='float64')


def test_the_tools_formats_are_the_librarys():
    """The tool lists its formats without importing torch (for --help)."""

    from skge_mm.models.utils import AUTHORS_FORMATS
    tool = load_tool('convert_checkpoint')
    assert tuple(tool.DEFAULT_CONFIGS) == AUTHORS_FORMATS
