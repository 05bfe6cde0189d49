"""The control head's ``out_bias`` (docs/training.md#dead-outputs)."""
from pathlib import Path

import pytest
import torch
from mmengine.config import Config
from mmseg.registry import MODELS
from torch import nn

REPO = Path(__file__).resolve().parents[2]
#: the active-unit bias of configs/_base_/models/x13.py
ACTIVE = (0.5, 0.5, 0.5)


def _control(**kwargs):
    torch.manual_seed(0)
    return MODELS.build(dict(type='ControlMLPHead', **kwargs))


def test_none_is_x13s_pytorch_default_init():
    head = _control()
    torch.manual_seed(0)
    fc1, fc2 = nn.Linear(232, 136), nn.Linear(136, 3)
    for ours, plain in ((head.mlp[0], fc1), (head.mlp[1], fc2)):
        assert torch.equal(ours.weight, plain.weight)
        assert torch.equal(ours.bias, plain.bias)


def test_out_bias_sets_only_the_last_bias_and_draws_no_random_numbers():
    x13, active = _control(), _control(out_bias=ACTIVE)
    assert active.mlp[1].bias.tolist() == list(ACTIVE)
    for name, value in x13.state_dict().items():
        if name != 'mlp.1.bias':
            assert torch.equal(value, active.state_dict()[name]), name
    # the same random stream continues after either head
    torch.manual_seed(0)
    MODELS.build(dict(type='ControlMLPHead', out_bias=ACTIVE))
    after_active = torch.rand(3)
    torch.manual_seed(0)
    MODELS.build(dict(type='ControlMLPHead'))
    assert torch.equal(after_active, torch.rand(3))


def test_out_bias_starts_the_units_at_the_middle_of_their_range():
    head = _control(in_channels=4, mid_channels=4, out_bias=ACTIVE)
    with torch.no_grad():
        head.mlp[1].weight.zero_()
        out = head(torch.rand(5, 4))
    assert torch.allclose(out['steer'], torch.zeros(5))
    assert torch.allclose(out['throttle'], torch.full((5, ), 0.375))
    assert torch.allclose(out['brake'], torch.full((5, ), 0.5))


def test_init_weights_keeps_out_bias():
    head = _control(out_bias=ACTIVE, init_cfg=dict(
        type='Constant', layer='Linear', val=0.0, bias=0.0))
    head.init_weights()
    assert head.mlp[1].bias.tolist() == list(ACTIVE)
    assert torch.all(head.mlp[1].weight == 0)


@pytest.mark.parametrize('bad', [(0.5, 0.5), (0.5, float('nan'), 0.5), 0.5,
                                 ('a', 'b', 'c')],
                         ids=['two_values', 'nan', 'scalar', 'strings'])
def test_bad_out_bias_is_refused(bad):
    with pytest.raises(ValueError, match='out_bias must be None or three'):
        MODELS.build(dict(type='ControlMLPHead', out_bias=bad))


def test_multitask_head_passes_control_out_bias():
    head = MODELS.build(dict(type='MultiTaskDrivingHead',
                             control_out_bias=ACTIVE))
    assert head.control.mlp[1].bias.tolist() == list(ACTIVE)
    assert MODELS.build(dict(type='MultiTaskDrivingHead')
                        ).control.out_bias is None


@pytest.mark.parametrize('config,bias', [
    ('configs/skge/swin-t_s14_bev.py', ACTIVE),
    ('configs/x13/x13.py', ACTIVE),
    ('configs/skge/swin-t_s14_bev_authors.py', None),
    ('configs/x13/x13_authors.py', None),
], ids=['main_job', 'x13', 'swin-t_authors', 'x13_authors'])
def test_main_jobs_start_active_and_authors_keep_x13s_init(config, bias):
    head = Config.fromfile(str(REPO / config)).model.head
    assert head.type == 'MultiTaskDrivingHead'
    assert head.control_out_bias == bias
