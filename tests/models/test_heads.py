"""Driving heads against hand-computed values and x13's layer shapes."""
import pytest
import torch
import torch.nn.functional as F
from mmseg.registry import MODELS
from torch import nn


def feats(channels, sizes, batch=2):
    return [torch.rand(batch, c, s, s) for c, s in zip(channels, sizes)]


def test_unet_decoder_x13_layout():
    dec = MODELS.build(dict(type='UNetSegDecoder'))  # x13 B3 defaults
    # docs/models.md#architecture: conv3 1672→136, conv2 184→48,
    # conv1 80→32, conv0 56→40
    first_convs = [block[0][0] for block in dec.blocks]
    assert [(c.in_channels, c.out_channels) for c in first_convs] == [
        (56, 40), (80, 32), (184, 48), (1672, 136)]
    assert all(c.bias is not None for c in first_convs)
    out = dec(feats(dec.in_channels, (16, 8, 4, 2, 1)), out_size=(32, 32))
    assert out.shape == (2, 23, 32, 32)
    assert ((out > 0) & (out < 1)).all()
    # default output size: twice the shallowest map (x13: 128 → 256)
    assert dec(feats(dec.in_channels, (16, 8, 4, 2, 1))).shape[-1] == 32


def test_unet_decoder_swin_stages_and_upsampling():
    dec = MODELS.build(dict(type='UNetSegDecoder', in_channels=(8, 16, 32, 64),
                            channels=(8, 16, 32), num_classes=5))
    maps = feats(dec.in_channels, (16, 8, 4, 2))  # strides 4..32 at 64 px
    assert dec(maps, out_size=(64, 64)).shape == (2, 5, 64, 64)
    with pytest.raises(ValueError, match='one entry per skip'):
        MODELS.build(dict(type='UNetSegDecoder', in_channels=(8, 16),
                          channels=(8, 16)))
    # resizing to the skip's size equals x13's scale-2 upsampling
    x = torch.rand(1, 3, 4, 4)
    up = nn.Upsample(scale_factor=2, mode='bilinear', align_corners=True)
    assert torch.allclose(dec._up(x, (8, 8)), up(x))


def test_traffic_state_head_hand_values():
    head = MODELS.build(dict(type='TrafficStateHead', in_channels=2,
                             hidden_channels=3))
    with torch.no_grad():
        head.fc.weight.copy_(torch.tensor([[1.0, 0.0], [0.0, -1.0]]))
        head.fc.bias.copy_(torch.tensor([0.5, 0.0]))
        head.bias_fc.weight.copy_(torch.tensor([[1.0, 0], [0, 1.0],
                                                [1.0, 1.0]]))
        head.bias_fc.bias.zero_()
    feat = torch.tensor([[[[1.0, 3.0]], [[2.0, 2.0]]]])  # means (2, 2)
    flags, bias = head(feat)
    # [2 + 0.5, -2] → ReLU → [2.5, 0]
    assert torch.allclose(flags, torch.tensor([[2.5, 0.0]]))
    assert torch.allclose(bias, torch.tensor([[2.5, 0.0, 2.5]]))


def test_gru_waypoints_accumulate_deltas_and_use_bias():
    head = MODELS.build(dict(type='GRUWaypointHead', hidden_channels=4))
    with torch.no_grad():
        head.delta.weight.zero_()
        head.delta.bias.copy_(torch.tensor([1.0, -2.0]))
    h0, tp, speed = torch.rand(2, 4), torch.rand(2, 2), torch.rand(2)
    wp, _ = head(h0, tp, speed)
    assert torch.allclose(wp[0], torch.tensor([[1.0, -2], [2, -4], [3, -6]]))
    # with delta = first two hidden units, check the unrolled recursion
    with torch.no_grad():
        head.delta.weight.copy_(torch.eye(2, 4))
        head.delta.bias.zero_()
    bias = torch.tensor([[0.5, -0.25, 7.0, 7.0]]).repeat(2, 1)
    wp, h_last = head(h0, tp, speed, bias)
    xy, h, expected = torch.zeros(2, 2), h0, []
    for _ in range(3):
        h = head.gru(torch.cat([xy, tp, speed[:, None]], 1), h)
        xy = xy + (h + bias)[:, :2]
        expected.append(xy)
    assert torch.allclose(wp, torch.stack(expected, 1))
    assert torch.allclose(h_last, h)
    # x13 GRUCell(5, 232): 3 * 232 * (5 + 232 + 2) parameters
    assert sum(p.numel() for p in MODELS.build(
        dict(type='GRUWaypointHead')).gru.parameters()) == 166344


def test_control_mlp_mapping_and_ranges():
    head = MODELS.build(dict(type='ControlMLPHead', in_channels=2,
                             mid_channels=2))
    with torch.no_grad():
        head.mlp[0].weight.copy_(torch.eye(2))
        head.mlp[0].bias.zero_()
        head.mlp[1].weight.copy_(torch.tensor([[1.0, 0], [0, 1.0],
                                               [1.0, 1.0]]))
        head.mlp[1].bias.zero_()
    out = head(torch.tensor([[0.75, 0.4], [-1.0, -1.0]]))
    # o = relu([0.75, 0.4, 1.15]) → steer 0.5, throttle 0.3, brake 1.15
    assert torch.allclose(out['steer'], torch.tensor([0.5, -1.0]))
    assert torch.allclose(out['throttle'], torch.tensor([0.3, 0.0]))
    assert torch.allclose(out['brake'], torch.tensor([1.15, 0.0]))


def test_fusion_neck_matches_formula_and_names_its_conv():
    neck = MODELS.build(dict(type='FeatureFusionNeck', in_channels=5,
                             mid_channels=4, out_channels=3))
    rgb, bev = torch.rand(2, 3, 4, 4), torch.rand(2, 2, 2, 2)
    bev_up = F.interpolate(bev, size=(4, 4), mode='bilinear',
                           align_corners=False)
    expected = neck.fc(neck.conv(torch.cat([rgb, bev_up], 1)).mean((2, 3)))
    assert torch.allclose(neck(rgb, bev), expected)
    assert 'conv.weight' in dict(neck.named_parameters())


def test_multitask_head_x13_shapes_and_parameter_names():
    head = MODELS.build(dict(type='MultiTaskDrivingHead'))
    out = head(torch.rand(2, 1536, 8, 8), torch.rand(2, 1280, 8, 8),
               torch.rand(2, 2), torch.rand(2))
    assert out['waypoints'].shape == (2, 3, 2)
    for key in ('steer', 'throttle', 'brake', 'red_light', 'stop_sign'):
        assert out[key].shape == (2, )
    params = dict(head.named_parameters())
    assert params[head.fusion_conv_weight].shape == (384, 2816, 1, 1)
    # docs/models.md#parameter-counts: necks 1.17 M (1 171 048), the rest
    # about 0.04 M
    assert sum(p.numel() for p in head.fusion.parameters()) == 1171048
    rest = sum(p.numel() for n, p in head.named_parameters()
               if not n.startswith(('fusion.', 'waypoint.gru.')))
    assert rest == 466 + 31688 + 411 + 3074 + 696
