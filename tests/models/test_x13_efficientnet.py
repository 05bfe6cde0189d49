"""X13EfficientNet: x13's taps, stem swap, init and local pretrained load."""
import pytest
import torch
import torchvision
from mmseg.registry import MODELS


@pytest.mark.parametrize('arch,taps,channels', [
    ('b3', (1, 2, 3, 5, 8), [24, 32, 48, 136, 1536]),   # x13 n_fmap_b3
    ('b1', (0, 1, 2, 3, 5, 8), [32, 16, 24, 40, 112, 1280]),  # n_fmap_b1
])
def test_taps_follow_declared_channels_and_strides(arch, taps, channels):
    backbone = MODELS.build(dict(type='X13EfficientNet', arch=arch,
                                 out_indices=taps))
    assert backbone.out_channels == channels
    assert backbone.feature_info == [
        dict(num_chs=c, reduction=s, module=f'features.{i}')
        for c, s, i in zip(channels, backbone.strides, taps)]
    modules = dict(backbone.named_modules())
    seen = []
    handles = [modules[info['module']].register_forward_hook(
        lambda mod, args, out: seen.append(out))
        for info in backbone.feature_info]
    size = 64
    outs = backbone(torch.rand(1, 3, size, size))
    for handle in handles:
        handle.remove()
    assert len(outs) == len(taps)
    for out, c, s in zip(outs, backbone.out_channels, backbone.strides):
        assert out.shape == (1, c, size // s, size // s)
        assert torch.isfinite(out).all()
    # each feature_info module produces its output (hooks fire in order)
    assert all(a is b for a, b in zip(seen, outs)) and len(seen) == len(outs)


def test_x13_sc_encoder_stem_and_kaiming_init():
    torch.manual_seed(0)
    sc = MODELS.build(dict(type='X13EfficientNet', arch='b1', in_channels=23,
                           out_indices=(8, ), kaiming=True))
    stem = sc.features[0][0]
    assert (stem.in_channels, stem.out_channels, stem.stride, stem.padding,
            stem.bias) == (23, 32, (2, 2), (1, 1), None)
    assert sc.out_channels == [1280] and sc.strides == [32]
    assert sc(torch.rand(2, 23, 64, 64))[0].shape == (2, 1280, 2, 2)
    # kaiming-normal, fan-in, ReLU gain: std = sqrt(2 / fan_in)
    head = sc.features[8][0].weight  # 1280 x 320 x 1 x 1
    assert head.std().item() == pytest.approx((2 / 320)**0.5, rel=0.05)
    assert sc.last_layer_weight == 'features.8.0.weight'
    # parameters equal torchvision's B1 features with the 23-channel stem
    tv = torchvision.models.efficientnet_b1(weights=None).features
    n_tv = sum(p.numel() for p in tv.parameters())
    n_ours = sum(p.numel() for p in sc.parameters())
    assert n_ours == n_tv + 32 * (23 - 3) * 3 * 3


def test_pretrained_init_cfg_loads_a_local_torchvision_checkpoint(tmp_path):
    torch.manual_seed(1)
    reference = torchvision.models.efficientnet_b1(weights=None)
    path = tmp_path / 'efficientnet_b1_local.pth'
    torch.save(reference.state_dict(), path)  # holds classifier.* too
    backbone = MODELS.build(dict(
        type='X13EfficientNet', arch='b1', out_indices=(8, ),
        init_cfg=dict(type='Pretrained', checkpoint=str(path))))
    backbone.init_weights()
    ours = backbone.state_dict()
    for key, value in reference.features.state_dict().items():
        assert torch.equal(ours['features.' + key], value), key


def test_bad_arguments_fail_with_a_clear_message():
    with pytest.raises(ValueError, match='arch must be one of'):
        MODELS.build(dict(type='X13EfficientNet', arch='b7'))
    with pytest.raises(ValueError, match='out_indices must be ascending'):
        MODELS.build(dict(type='X13EfficientNet', out_indices=(5, 2)))
