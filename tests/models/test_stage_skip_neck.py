"""StageSkipNeck: the paper's skip patterns on both Swin impls, tiny and base;
resizing, fusion modes, and build-time rejection of impossible patterns."""
import copy

import pytest
import torch
import torch.nn.functional as F
from mmseg.registry import MODELS

from skge_mm.models.necks import resize_to

#: (skips, out_stage) of every variant in the paper's tables
PATTERNS = {
    '4->1': ([(4, 1)], 4),
    '1->4': ([(1, 4)], 4),
    '123->4': ([(1, 4), (2, 4), (3, 4)], 4),
    '2->3': ([(2, 3)], 3),
    '2->4': ([(2, 4)], 4),
    'stage3': ([], 3),
    'stage4': ([], 4),
}
SWIN_CHANNELS = {'tiny': [96, 192, 384, 768], 'base': [128, 256, 512, 1024]}
GRIDS = [64, 32, 16, 8]


def build_neck(in_channels, skips, out_stage=None, **kwargs):
    return MODELS.build(
        dict(type='StageSkipNeck', in_channels=in_channels, skips=skips,
             out_stage=out_stage, **kwargs))


def assert_skips_wired(neck, feats, outs):
    """Every skip reaches its target: the target's output depends on the
    source (non-zero gradient; other stages' outputs do not count) and, for
    'add', zeroing the skip's projection changes that output."""
    position = {stage: k for k, stage in enumerate(neck.out_stages)}
    for src, dst in neck.skips:
        out = outs[position[dst]]
        source = feats[neck.in_stages.index(src)]
        (grad, ) = torch.autograd.grad(out.square().mean(), source,
                                       retain_graph=True, allow_unused=True)
        assert grad is not None and grad.abs().sum() > 0, (
            f'{src}->{dst} does not reach stage {dst}')
        if neck.fusion != 'add':
            continue
        cut_neck = copy.deepcopy(neck)
        with torch.no_grad():
            for param in cut_neck.fusers[f'{src}_to_{dst}'].proj.parameters():
                param.zero_()
            cut = cut_neck(feats)[position[dst]]
        assert not torch.allclose(cut, out), (
            f'zeroing the {src}->{dst} projection left stage {dst} unchanged')


def random_feats(channels, requires_grad=False):
    torch.manual_seed(0)
    return [torch.randn(1, c, g, g, requires_grad=requires_grad)
            for c, g in zip(channels, GRIDS)]


@pytest.mark.parametrize('name', sorted(PATTERNS))
@pytest.mark.parametrize('fusion', ['add', 'concat'])
def test_pattern_shapes_and_neck_gradients(name, fusion):
    skips, out_stage = PATTERNS[name]
    channels = SWIN_CHANNELS['tiny']
    neck = build_neck(channels, skips, out_stage, fusion=fusion)
    feats = random_feats(channels, requires_grad=True)
    outs = neck(feats)
    assert neck.out_stages == list(range(1, out_stage + 1))
    assert len(outs) == len(neck.out_channels) == out_stage
    for out, ch, grid in zip(outs, neck.out_channels, GRIDS):
        assert out.shape == (1, ch, grid, grid)
    assert_skips_wired(neck, feats, outs)
    sum(o.square().mean() for o in outs).backward()
    used = {s for pair in skips for s in pair} | set(range(1, out_stage + 1))
    for stage, feat in enumerate(feats, start=1):
        if stage in used:
            assert feat.grad is not None and feat.grad.abs().sum() > 0
        else:  # stages after out_stage take no part
            assert feat.grad is None


def test_concat_matches_public_code_channels():
    neck = build_neck(SWIN_CHANNELS['tiny'], [(1, 4)], fusion='concat',
                      source_norm=True)
    # 864, as the public code's Encoder B (docs/models.md#skip-patterns)
    assert neck.out_channels == [96, 192, 384, 768 + 96]


def test_add_fusion_equals_projected_resized_source():
    neck = build_neck(SWIN_CHANNELS['tiny'], [(2, 4), (4, 1)])
    feats = random_feats(SWIN_CHANNELS['tiny'])
    outs = neck(feats)
    down = neck.fusers['2_to_4'].proj(F.avg_pool2d(feats[1], 4))
    torch.testing.assert_close(outs[3], feats[3] + down)
    up = F.interpolate(neck.fusers['4_to_1'].proj(feats[3]), size=(64, 64),
                       mode='bilinear', align_corners=False)
    torch.testing.assert_close(outs[0], feats[0] + up, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(outs[1], feats[1])


def test_zero_init_leaves_targets_unchanged():
    neck = build_neck(SWIN_CHANNELS['tiny'], [(1, 4), (2, 4), (3, 4)],
                      zero_init=True)
    feats = random_feats(SWIN_CHANNELS['tiny'])
    assert all(torch.equal(o, f) for o, f in zip(neck(feats), feats))


def test_resize_is_antialiased_and_projection_commutes():
    x = torch.randn(2, 5, 64, 64)
    # integer factors: the box filter, i.e. the mean of each 8x8 block
    torch.testing.assert_close(
        resize_to(x, (8, 8)), x.reshape(2, 5, 8, 8, 8, 8).mean((3, 5)))
    # a non-integer factor goes through antialiased bilinear: a constant
    # map stays constant and the output has the asked size
    assert resize_to(torch.ones(1, 1, 64, 64), (24, 24)).allclose(
        torch.ones(1, 1, 24, 24))
    conv = torch.nn.Conv2d(5, 3, 1)
    for size in [(8, 8), (24, 24), (128, 128)]:
        torch.testing.assert_close(
            conv(resize_to(x, size)), resize_to(conv(x), size),
            rtol=1e-5, atol=1e-5)


def test_plain_bilinear_resize_and_concat_order():
    """The public SKGE-Swin skip: plain bilinear 64 -> 8 (no antialias, no
    pooling), channels [stage 1 | stage 4]."""
    s1, s4 = torch.randn(2, 96, 64, 64), torch.randn(2, 768, 8, 8)
    plain = F.interpolate(s1, size=(8, 8), mode='bilinear',
                          align_corners=False)
    assert torch.equal(resize_to(s1, (8, 8), 'bilinear'), plain)
    assert not torch.allclose(resize_to(s1, (8, 8)), plain)
    neck = build_neck([96, 768], [(1, 4)], in_stages=[1, 4], fusion='concat',
                      resize_mode='bilinear', concat_order='source_first')
    out = neck([s1, s4])[1]
    assert torch.equal(out, torch.cat([plain, s4], 1))
    default = build_neck([96, 768], [(1, 4)], in_stages=[1, 4],
                         fusion='concat')([s1, s4])[1]
    assert torch.equal(default[:, :768], s4)
    assert torch.equal(default[:, 768:], resize_to(s1, (8, 8)))
    up = resize_to(s4, (64, 64), 'bilinear')
    assert torch.equal(up, resize_to(s4, (64, 64)))  # up: the same
    with pytest.raises(ValueError, match='resize_mode must be one of'):
        build_neck([96, 768], [(1, 4)], in_stages=[1, 4], resize_mode='area')
    with pytest.raises(ValueError, match='concat_order must be one of'):
        build_neck([96, 768], [(1, 4)], in_stages=[1, 4], fusion='concat',
                   concat_order='random')


def test_in_stages_for_a_sparse_backbone():
    neck = build_neck([96, 768], [(1, 4)], in_stages=[1, 4], fusion='concat')
    outs = neck([torch.randn(1, 96, 64, 64), torch.randn(1, 768, 8, 8)])
    assert neck.out_stages == [1, 4] and neck.out_channels == [96, 864]
    assert outs[1].shape == (1, 864, 8, 8)


@pytest.mark.parametrize('skips,kwargs,match', [
    ([(1, 5)], {}, 'target stage 5 of 1->5 is out of range'),
    ([(0, 4)], {}, 'source stage 0 of 0->4 is out of range'),
    ([(2, 2)], {}, 'source == target'),
    ([(1, 4)], dict(out_stage=3), 'target stage 4 of 1->4 is beyond'),
    ([(4, 1)], dict(out_stage=3), 'source stage 4 of 4->1 is beyond'),
    ([(2, 4)], dict(in_stages=[1, 3, 4], in_channels=[96, 384, 768]),
     'source stage 2 of 2->4 is not output by the backbone'),
    ([(1, 4), (1, 4)], {}, '1->4 is listed twice'),
    ([(1, 2, 3)], {}, 'is not a \\(source, target\\) pair'),
    ([], dict(out_stage=5), 'out_stage 5 is not a backbone output'),
])
def test_impossible_pattern_fails_at_build(skips, kwargs, match):
    kwargs = dict(kwargs)
    channels = kwargs.pop('in_channels', SWIN_CHANNELS['tiny'])
    with pytest.raises(ValueError, match='impossible skip pattern') as err:
        build_neck(channels, skips, **kwargs)
    assert str(list(map(tuple, skips))) in str(err.value)
    assert err.match(match)


@pytest.fixture(scope='module', params=['timm', 'mmseg'])
def tiny_features(request):
    """A tiny Swin (drop-path 0) and its stage maps, graph kept."""
    torch.manual_seed(0)
    backbone = MODELS.build(dict(type='SKGESwin', impl=request.param,
                                 arch='tiny', drop_path_rate=0.))
    return backbone, backbone(torch.randn(1, 3, 256, 256))


def _patch_embed_grad(backbone, outs):
    weight = backbone.patch_embed_conv.weight
    loss = sum(o.square().mean() for o in outs)
    return torch.autograd.grad(loss, weight, retain_graph=True)[0]


@pytest.mark.parametrize('name', sorted(PATTERNS))
def test_tiny_backbone_and_neck_gradients_reach_patch_embed(
        tiny_features, name):
    backbone, feats = tiny_features
    skips, out_stage = PATTERNS[name]
    neck = build_neck(backbone.out_channels, skips, out_stage)
    outs = neck(feats)
    for out, ch, stride in zip(outs, neck.out_channels, backbone.strides):
        assert out.shape == (1, ch, 256 // stride, 256 // stride)
    assert_skips_wired(neck, feats, outs)
    grad = _patch_embed_grad(backbone, outs)
    assert torch.isfinite(grad).all() and grad.abs().sum() > 0


@pytest.mark.slow
@pytest.mark.parametrize('impl', ['timm', 'mmseg'])
def test_base_backbone_all_patterns(impl):
    torch.manual_seed(0)
    backbone = MODELS.build(dict(type='SKGESwin', impl=impl, arch='base',
                                 drop_path_rate=0.))
    assert backbone.out_channels == SWIN_CHANNELS['base']
    feats = backbone(torch.randn(1, 3, 256, 256))
    for name, (skips, out_stage) in PATTERNS.items():
        neck = build_neck(backbone.out_channels, skips, out_stage)
        outs = neck(feats)
        assert [tuple(o.shape[1:]) for o in outs] == [
            (c, 256 // s, 256 // s) for c, s in zip(
                neck.out_channels, backbone.strides)], name
        grad = _patch_embed_grad(backbone, outs)
        assert torch.isfinite(grad).all() and grad.abs().sum() > 0, name
