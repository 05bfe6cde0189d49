"""SKGESwin: registry build, declared shapes, channels, truncation, freezing,
argument errors, parameter counts and pretrained loading (both impls)."""
import pytest
import torch
from mmseg.registry import MODELS
from timm.models import adapt_input_conv
from timm.models.swin_transformer import SwinTransformer

from skge_mm.models.utils import swin_timm_to_mmseg

IMPLS = ['timm', 'mmseg']
#: measured here; both impls count the same (docs/models.md#parameter-counts)
PARAMS = {('tiny', 3): 27_528_426, ('tiny', 23): 27_528_426 + 30_720,
          ('base', 3): 86_766_072, ('base', 23): 86_766_072 + 40_960}


def build(impl, **kwargs):
    torch.manual_seed(0)
    return MODELS.build(dict(type='SKGESwin', impl=impl, **kwargs))


def n_params(model):
    return sum(p.numel() for p in model.parameters())


@pytest.mark.parametrize('impl', IMPLS)
@pytest.mark.parametrize('in_channels', [3, 23, 25])
def test_outputs_follow_declared_channels_and_strides(impl, in_channels):
    model = build(impl, in_channels=in_channels).eval()
    assert model.out_channels == [96, 192, 384, 768]
    assert model.strides == [4, 8, 16, 32]
    with torch.no_grad():
        outs = model(torch.randn(1, in_channels, 256, 256))
    assert isinstance(outs, tuple)
    for out, ch, stride in zip(outs, model.out_channels, model.strides):
        assert out.shape == (1, ch, 256 // stride, 256 // stride)
        assert out.is_contiguous()


@pytest.mark.parametrize('impl', IMPLS)
def test_feature_info_names_the_modules_producing_the_outputs(impl):
    model = build(impl, embed_dims=16, depths=(1, 1, 1, 1),
                  num_heads=(1, 1, 1, 1), img_size=128, window_size=4,
                  out_indices=(1, 3)).eval()
    assert model.feature_info == [
        dict(num_chs=32, reduction=8, module='swin.norm1'),
        dict(num_chs=128, reduction=32, module='swin.norm3')]
    modules = dict(model.named_modules())
    seen = {}
    handles = [modules[info['module']].register_forward_hook(
        lambda mod, args, out, name=info['module']: seen.update({name: out}))
        for info in model.feature_info]
    with torch.no_grad():
        outs = model(torch.randn(1, 3, 128, 128))
    for handle in handles:
        handle.remove()
    for info, out in zip(model.feature_info, outs):
        assert out.shape[1] == info['num_chs']
        assert out.shape[-1] == 128 // info['reduction']
        # the norm's tokens (timm NHWC, mmseg [B, HW, C]) are the output
        tokens = seen[info['module']].reshape(1, -1, info['num_chs'])
        assert torch.equal(tokens, out.flatten(2).transpose(1, 2))


@pytest.mark.parametrize('impl', IMPLS)
def test_each_impl_owns_its_patch_embedding_and_input_sizes(impl):
    model = build(impl, in_channels=23, embed_dims=16, depths=(1, 1),
                  num_heads=(1, 1), out_indices=(0, 1), img_size=64)
    conv = model.patch_embed_conv
    assert conv is model.swin.patch_embed_conv
    assert isinstance(conv, torch.nn.Conv2d)
    assert (conv.in_channels, conv.out_channels) == (23, 16)
    assert conv.kernel_size == conv.stride == (4, 4)
    assert model.swin.layout == impl
    model.swin.check_input_size(64, 64)
    if impl == 'timm':
        with pytest.raises(ValueError, match=r'SKGESwin \(timm\): input '
                           'must be 64x64'):
            model.swin.check_input_size(96, 64)
    else:  # mmseg pads any size
        model.swin.check_input_size(96, 64)
        with torch.no_grad():
            outs = model.eval()(torch.randn(1, 23, 96, 64))
        assert [tuple(o.shape[-2:]) for o in outs] == [(24, 16), (12, 8)]


@pytest.mark.parametrize('impl', IMPLS)
def test_patch_padding_and_bias_options(impl):
    """The public SKGE-Swin patch conv: padding 1, no bias; the grid stays
    img_size / 4 and the last input row / column are never read."""
    small = dict(embed_dims=16, depths=(1, 1), num_heads=(1, 1),
                 out_indices=(0, 1), img_size=64, in_channels=23)
    model = build(impl, patch_padding=1, patch_bias=False, **small).eval()
    conv = model.patch_embed_conv
    assert conv.padding == (1, 1) and conv.bias is None
    assert conv.kernel_size == conv.stride == (4, 4)
    assert not any('patch' in k and k.endswith('proj.bias')
                   or k.endswith('projection.bias')
                   for k in model.state_dict())
    x = torch.randn(1, 23, 64, 64)
    edge = x.clone()
    edge[..., -1, :] = edge[..., :, -1] = 1e3
    with torch.no_grad():
        outs, outs_edge = model(x), model(edge)
    assert [tuple(o.shape[-2:]) for o in outs] == [(16, 16), (8, 8)]
    assert all(torch.equal(a, b) for a, b in zip(outs, outs_edge))
    # the same weights give the same function in both impls (window 8)
    timm_model = build('timm', patch_padding=1, patch_bias=False,
                       window_size=8, **small).eval()
    mmseg_model = build('mmseg', patch_padding=1, patch_bias=False,
                        window_size=8, **small).eval()
    mmseg_model.swin.load_state_dict(
        swin_timm_to_mmseg(timm_model.swin.state_dict()), strict=True)
    with torch.no_grad():
        for a, b in zip(timm_model(x), mmseg_model(x)):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match='patch_padding 2 must be in 0..1'):
        build(impl, patch_padding=2, **small)


@pytest.mark.parametrize('impl', IMPLS)
def test_unused_stages_are_not_built(impl):
    model = build(impl, out_indices=(0, 1, 2))
    full = build(impl)
    assert model.out_channels == [96, 192, 384]
    with torch.no_grad():
        outs = model.eval()(torch.randn(1, 3, 256, 256))
    assert [o.shape[1] for o in outs] == [96, 192, 384]
    assert n_params(model) < n_params(full) - 7_000_000  # stage 4 is 14M


@pytest.mark.parametrize('impl', IMPLS)
def test_explicit_dims_and_base_arch(impl):
    model = build(impl, arch='base', embed_dims=32, depths=(1, 1, 1, 1),
                  num_heads=(1, 2, 4, 8), img_size=64)
    assert model.out_channels == [32, 64, 128, 256]
    outs = model.eval()(torch.randn(1, 3, 64, 64))
    assert [tuple(o.shape) for o in outs] == [
        (1, 32, 16, 16), (1, 64, 8, 8), (1, 128, 4, 4), (1, 256, 2, 2)]


@pytest.mark.parametrize('impl', IMPLS)
def test_frozen_stages_and_chainable_train(impl):
    model = build(impl, frozen_stages=2)
    assert model.train() is model and model.eval() is model
    model.train()
    frozen = [model.swin.patch_embed, *model.swin.stage_modules(0),
              *model.swin.stage_modules(1)]
    assert not any(m.training for m in frozen)
    assert model.swin.stage_modules(2)[0].training
    # patch embed + stage_modules(0..3) partition the parameters
    trainable = {id(p) for s in (2, 3) for m in model.swin.stage_modules(s)
                 for p in m.parameters()}
    for param in model.parameters():
        assert param.requires_grad == (id(param) in trainable)


@pytest.mark.parametrize('kwargs,match', [
    (dict(impl='torchvision'), 'impl must be one of'),
    (dict(arch='huge'), 'arch must be one of'),
    (dict(out_indices=(2, 1)), 'out_indices'),
    (dict(out_indices=(0, 4)), 'out_indices'),
    (dict(frozen_stages=5), 'frozen_stages'),
    (dict(pretrained=True, init_cfg=dict(type='Pretrained', checkpoint='x')),
     'pretrained or init_cfg'),
    (dict(pretrained=3), 'pretrained must be'),
])
def test_bad_arguments(kwargs, match):
    kwargs = dict(dict(impl='timm'), **kwargs)
    with pytest.raises(ValueError, match=match):
        MODELS.build(dict(type='SKGESwin', **kwargs))


@pytest.mark.parametrize('impl', IMPLS)
def test_bad_input_is_named(impl):
    model = build(impl, embed_dims=16, depths=(1, 1), num_heads=(1, 1),
                  out_indices=(0, 1), img_size=64)
    with pytest.raises(ValueError, match=r'expected input \[B, 3, H, W\]'):
        model(torch.randn(1, 23, 64, 64))
    if impl == 'timm':
        with pytest.raises(ValueError, match='must be 64x64'):
            model(torch.randn(1, 3, 96, 96))


@pytest.mark.parametrize('impl', IMPLS)
def test_autocast_works_and_mmseg_cast_fails_as_documented(impl):
    model = build(impl, embed_dims=32, depths=(2, 2), num_heads=(1, 2),
                  out_indices=(0, 1), img_size=64, window_size=4).eval()
    x = torch.randn(1, 3, 64, 64)
    with torch.no_grad():
        reference = model(x)
        with torch.autocast('cpu', dtype=torch.bfloat16):
            mixed = model(x)
        for ref, out in zip(reference, mixed):
            assert (ref - out.float()).abs().max() < 3e-2 * ref.abs().max()
        model.bfloat16()
        if impl == 'mmseg':  # float32 shift mask meets bf16 values
            with pytest.raises(RuntimeError, match='same dtype'):
                model(x.bfloat16())
        else:
            assert model(x.bfloat16())[0].dtype == torch.bfloat16


@pytest.mark.slow
def test_parameter_counts():
    rows = []
    for (arch, in_channels), expected in PARAMS.items():
        counts = [n_params(build(impl, arch=arch, in_channels=in_channels))
                  for impl in IMPLS]
        rows.append(f'{arch:5s} in={in_channels:2d} timm={counts[0]:,} '
                    f'mmseg={counts[1]:,}')
        assert counts == [expected, expected], rows[-1]
    print('\nSKGESwin parameters (window 8, out_indices 0-3):\n'
          + '\n'.join(rows))


# --- pretrained loading -------------------------------------------------

TINY = dict(embed_dim=32, depths=(2, 2, 2, 2), num_heads=(1, 2, 4, 8))
OURS = dict(embed_dims=32, depths=(2, 2, 2, 2), num_heads=(1, 2, 4, 8),
            img_size=64, window_size=4, drop_path_rate=0.)


@pytest.fixture(scope='module')
def stock_timm_file(tmp_path_factory):
    """A stock timm Swin (3 channels, window 3 at 48, with head) on disk."""
    torch.manual_seed(0)
    stock = SwinTransformer(img_size=48, window_size=3, num_classes=5,
                            **TINY)
    path = tmp_path_factory.mktemp('ckpt') / 'timm_stock.pth'
    torch.save(dict(state_dict=stock.state_dict()), path)
    return path, stock.state_dict()


def pretrained(impl, path, **kwargs):
    model = build(impl, in_channels=23, **OURS, init_cfg=dict(
        type='Pretrained', checkpoint=str(path), **kwargs))
    model.init_weights()
    return model.eval()


def test_pretrained_adapts_channels_and_window_identically(stock_timm_file):
    path, stock = stock_timm_file
    timm_model, mmseg_model = (pretrained(impl, path) for impl in IMPLS)
    timm_sd = timm_model.swin.state_dict()
    torch.testing.assert_close(
        timm_sd['patch_embed.proj.weight'],
        adapt_input_conv(23, stock['patch_embed.proj.weight']))
    assert torch.equal(timm_sd['norm3.weight'], stock['norm.weight'])
    table = timm_sd['layers.0.blocks.0.attn.relative_position_bias_table']
    assert table.shape == (49, 1)  # window 3 → 4 resized by timm
    assert torch.equal(timm_sd['layers.2.blocks.1.mlp.fc1.weight'],
                       stock['layers.2.blocks.1.mlp.fc1.weight'])
    converted = swin_timm_to_mmseg(timm_sd)
    for key, value in mmseg_model.swin.state_dict().items():
        assert torch.equal(value, converted[key]), key
    x = torch.randn(1, 23, 64, 64)
    with torch.no_grad():
        for p, q in zip(timm_model(x), mmseg_model(x)):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize('impl', IMPLS)
def test_pretrained_from_an_mmseg_layout_file(tmp_path, stock_timm_file,
                                              impl):
    reference = pretrained('timm', stock_timm_file[0])
    mmseg_sd = swin_timm_to_mmseg(reference.state_dict())
    path = tmp_path / 'mmseg_driver.pth'
    torch.save(dict(state_dict={f'encoder_b.backbone.{k}': v
                                for k, v in mmseg_sd.items()}), path)
    model = pretrained(impl, path)
    expected = (reference.state_dict() if impl == 'timm' else mmseg_sd)
    for key, value in model.state_dict().items():
        assert torch.equal(value, expected[key]), key


def test_pretrained_errors_name_the_file(tmp_path, stock_timm_file):
    stock = stock_timm_file[1]
    two = tmp_path / 'two.pth'
    torch.save({**{f'a.{k}': v + 1 for k, v in stock.items()},
                **{f'b.{k}': v for k, v in stock.items()}}, two)
    with pytest.raises(ValueError, match=f'{two}: expected one Swin model'):
        pretrained('timm', two)
    # the prefix picks model b (a's weights are all shifted by one)
    chosen = pretrained('timm', two, prefix='b.').swin.state_dict()
    assert torch.equal(chosen['norm3.weight'], stock['norm.weight'])
    qkv = 'layers.1.blocks.0.attn.qkv.weight'
    assert torch.equal(chosen[qkv], stock[qkv])
    wide = tmp_path / 'wide.pth'
    torch.save(SwinTransformer(img_size=48, window_size=3, embed_dim=48,
                               depths=(2, 2, 2, 2),
                               num_heads=(1, 2, 4, 8)).state_dict(), wide)
    with pytest.raises(ValueError, match=f'{wide}: shape mismatch'):
        pretrained('mmseg', wide)
