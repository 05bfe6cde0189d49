"""ImageNet init through the libraries' own download and cache, offline.

Files are placed where the libraries cache them: torchvision / URLs in
``$TORCH_HOME/hub/checkpoints/<file>``, timm in the Hugging Face hub cache
layout (``models--timm--<name>/snapshots/<revision>/model.safetensors``);
the network is never used (a download attempt fails the test).
"""
import urllib.error
from pathlib import Path

import pytest
import timm
import torch
import torchvision
from mmengine.config import Config
from mmseg.registry import MODELS
from safetensors.torch import save_file
from timm.models import adapt_input_conv

from skge_mm.models.utils import PretrainedUnavailableError

REPO = Path(__file__).resolve().parents[2]
B3_FILE = 'efficientnet_b3_rwightman-b3899882.pth'
TIMM_TINY = 'swin_tiny_patch4_window7_224'
TIMM_REPO = 'models--timm--swin_tiny_patch4_window7_224.ms_in1k'
REVISION = '0123456789abcdef0123456789abcdef01234567'


@pytest.fixture
def torch_home(tmp_path, monkeypatch):
    """An empty torch hub cache; a download attempt raises URLError."""
    home = tmp_path / 'torch'
    monkeypatch.setenv('TORCH_HOME', str(home))
    monkeypatch.setattr(torch.hub, '_hub_dir', None)
    attempts = []

    def no_network(url, *args, **kwargs):
        attempts.append(url)
        raise urllib.error.URLError('no network in tests')

    monkeypatch.setattr(torch.hub, 'download_url_to_file', no_network)
    checkpoints = home / 'hub' / 'checkpoints'
    checkpoints.mkdir(parents=True)
    return checkpoints, attempts


@pytest.fixture
def hf_cache(tmp_path, monkeypatch):
    """An empty Hugging Face hub cache, offline."""
    from huggingface_hub import constants
    cache = tmp_path / 'hf'
    cache.mkdir()
    monkeypatch.setattr(constants, 'HF_HUB_CACHE', str(cache))
    monkeypatch.setattr(constants, 'HF_HUB_OFFLINE', True)
    return cache


def _random_b3(seed=0):
    torch.manual_seed(seed)
    return torchvision.models.efficientnet_b3(weights=None).state_dict()


def build(**cfg):
    torch.manual_seed(1)
    return MODELS.build(cfg)


def test_x13_efficientnet_loads_torchvision_weights_from_the_cache(
        torch_home):
    checkpoints, attempts = torch_home
    weights = torchvision.models.EfficientNet_B3_Weights.IMAGENET1K_V1
    assert weights.url.endswith('/' + B3_FILE)
    state = _random_b3()
    torch.save(state, checkpoints / B3_FILE)
    model = build(type='X13EfficientNet', arch='b3', pretrained=True)
    model.init_weights()
    assert not attempts
    for key, value in model.state_dict().items():
        assert torch.equal(value, state[f'features.{key[9:]}']), key
    # a 23-channel stem is adapted; kaiming init is overridden
    bev = build(type='X13EfficientNet', arch='b3', in_channels=23,
                out_indices=(8, ), kaiming=True,
                pretrained='EfficientNet_B3_Weights.IMAGENET1K_V1')
    bev.init_weights()
    torch.testing.assert_close(
        bev.features[0][0].weight,
        adapt_input_conv(23, state['features.0.0.weight']))


def test_x13_efficientnet_offline_names_the_file_and_where(torch_home):
    checkpoints, attempts = torch_home
    model = build(type='X13EfficientNet', arch='b3', pretrained=True)
    with pytest.raises(PretrainedUnavailableError) as err:
        model.init_weights()
    assert attempts and attempts[0].endswith(B3_FILE)
    assert f'place that file at {checkpoints / B3_FILE}' in str(err.value)
    with pytest.raises(ValueError, match=r"not a torchvision weight of "
                       r"efficientnet_b3; choose from \['IMAGENET1K_V1'\]"):
        build(type='X13EfficientNet', arch='b3', pretrained='IMAGENET1K_V2')
    with pytest.raises(ValueError, match='pretrained or init_cfg'):
        build(type='X13EfficientNet', pretrained=True,
              init_cfg=dict(type='Pretrained', checkpoint='x.pth'))
    # building never downloads: only init_weights does
    build(type='X13EfficientNet', arch='b1', pretrained='IMAGENET1K_V2')
    assert len(attempts) == 1


def test_the_authors_config_starts_encoder_a_from_imagenet(torch_home):
    checkpoints, attempts = torch_home
    state = _random_b3()
    torch.save(state, checkpoints / B3_FILE)
    cfg = Config.fromfile(str(REPO / 'configs/x13/x13_authors.py'))
    assert cfg.model.rgb_encoder.backbone.pretrained is True
    model = MODELS.build(cfg.model)
    bev_before = model.bev_encoder.state_dict()
    model.init_weights()  # what the Runner calls when training starts
    assert not attempts
    rgb = model.rgb_encoder.backbone
    assert torch.equal(rgb.features[8][0].weight,
                       state['features.8.0.weight'])
    for key, value in model.bev_encoder.state_dict().items():
        assert torch.equal(value, bev_before[key]), key  # B1: not pretrained


def _place_timm_tiny(cache):
    torch.manual_seed(2)
    state = timm.create_model(TIMM_TINY, pretrained=False).state_dict()
    repo = cache / TIMM_REPO
    (repo / 'refs').mkdir(parents=True)
    (repo / 'refs' / 'main').write_text(REVISION)
    snapshot = repo / 'snapshots' / REVISION
    snapshot.mkdir(parents=True)
    save_file({k: v.contiguous() for k, v in state.items()},
              str(snapshot / 'model.safetensors'))
    return state


@pytest.mark.slow
@pytest.mark.parametrize('impl', ['timm', 'mmseg'])
def test_skge_swin_loads_timm_weights_from_the_hf_cache(hf_cache, impl):
    state = _place_timm_tiny(hf_cache)
    model = build(type='SKGESwin', impl=impl, arch='tiny', in_channels=23,
                  window_size=7, patch_padding=1, patch_bias=False,
                  pretrained=True)
    assert model.pretrained == TIMM_TINY
    model.init_weights()
    torch.testing.assert_close(
        model.patch_embed_conv.weight,
        adapt_input_conv(23, state['patch_embed.proj.weight']))
    own = model.swin.state_dict()
    if impl == 'timm':
        for key in ('layers.2.blocks.3.mlp.fc1.weight',
                    'layers.1.downsample.reduction.weight',
                    'layers.0.blocks.1.attn.relative_position_bias_table'):
            assert torch.equal(own[key], state[key]), key
        assert torch.equal(own['norm3.weight'], state['norm.weight'])
    else:
        assert torch.equal(own['stages.2.blocks.3.ffn.layers.0.0.weight'],
                           state['layers.2.blocks.3.mlp.fc1.weight'])


@pytest.mark.slow
def test_skge_swin_offline_names_the_hf_cache_file(hf_cache):
    model = build(type='SKGESwin', arch='tiny', in_channels=23,
                  pretrained=f'{TIMM_TINY}.ms_in1k')
    with pytest.raises(PretrainedUnavailableError) as err:
        model.init_weights()
    text = str(err.value)
    assert str(hf_cache / TIMM_REPO / 'snapshots') in text
    assert 'model.safetensors' in text
    assert 'timm/swin_tiny_patch4_window7_224.ms_in1k' in text
    with pytest.raises(ValueError, match='neither a local file, a URL nor a '
                       'timm model name'):
        build(type='SKGESwin', arch='tiny',
              pretrained='no_such_model').init_weights()


@pytest.mark.slow
def test_skge_swin_from_a_url_and_a_local_file(torch_home, tmp_path):
    checkpoints, attempts = torch_home
    torch.manual_seed(3)
    stock = timm.create_model(TIMM_TINY, pretrained=False).state_dict()
    torch.save(stock, checkpoints / 'swin_custom.pth')
    url = 'https://example.org/weights/swin_custom.pth'
    model = build(type='SKGESwin', arch='tiny', in_channels=3,
                  window_size=7, pretrained=url)
    model.init_weights()
    assert not attempts
    key = 'layers.3.blocks.1.attn.qkv.weight'
    assert torch.equal(model.swin.state_dict()[key], stock[key])
    local = build(type='SKGESwin', arch='tiny', in_channels=3,
                  window_size=7,
                  pretrained=str(checkpoints / 'swin_custom.pth'))
    local.init_weights()
    assert torch.equal(local.swin.state_dict()[key], stock[key])
    missing = build(type='SKGESwin', arch='tiny',
                    pretrained='https://example.org/weights/other.pth')
    with pytest.raises(PretrainedUnavailableError,
                       match=f'place that file at '
                       f'{checkpoints / "other.pth"}'):
        missing.init_weights()
