"""Cross-library equivalence of SKGESwin: timm weights converted to mmseg.

float32, CPU, eval, drop-path 0, 256x256. Window 8: every stage agrees
(measured ~3e-6). Window 7: the libraries order padding and the cyclic shift
differently (docs/cross_library.md#window-7), so they disagree at every
stage; the pinned magnitudes are documented behaviour, not a tolerance.
"""
import pytest
import torch
from mmengine.logging import print_log
from mmseg.registry import MODELS

from skge_mm.models.utils import swin_timm_to_mmseg

#: max |timm - mmseg| per stage, Swin-T, window 7, seed 0 (measured here)
WINDOW7_DIFFS = (0.068, 0.32, 0.61, 1.07)


def randomise_(model: torch.nn.Module) -> torch.nn.Module:
    """Draw LayerNorm affines, biases and rel-pos tables far from their
    defaults so that any mis-mapped tensor shows up."""
    torch.manual_seed(1)
    with torch.no_grad():
        for name, param in model.named_parameters():
            if 'relative_position_bias_table' in name:
                param.normal_(0., 1.)
            elif name.endswith('bias'):
                param.normal_(0., 0.2)
            elif param.dim() == 1:  # LayerNorm weight
                param.normal_(1., 0.2)
    return model


def paired_swins(window_size: int, arch: str = 'tiny', in_channels: int = 3):
    """A randomised timm SKGESwin and the mmseg one holding its weights."""
    cfg = dict(type='SKGESwin', arch=arch, window_size=window_size,
               in_channels=in_channels, drop_path_rate=0.)
    torch.manual_seed(0)
    timm_model = randomise_(MODELS.build(dict(cfg, impl='timm')))
    mmseg_model = MODELS.build(dict(cfg, impl='mmseg'))
    mmseg_model.load_state_dict(swin_timm_to_mmseg(timm_model.state_dict()),
                                strict=True)
    return timm_model.eval(), mmseg_model.eval()


@torch.no_grad()
def stage_outputs(window_size, arch='tiny', in_channels=3, neck=None):
    timm_model, mmseg_model = paired_swins(window_size, arch, in_channels)
    torch.manual_seed(2)
    x = torch.randn(1, in_channels, 256, 256)
    a, b = timm_model(x), mmseg_model(x)
    if neck is not None:
        a, b = neck(a), neck(b)
    diffs = [(p - q).abs().max().item() for p, q in zip(a, b)]
    print_log(f'Swin-{arch[0].upper()} ws{window_size} in{in_channels} '
              f'max|timm-mmseg| per stage: '
              + ' '.join(f'{d:.2e}' for d in diffs), logger='current')
    return a, b, diffs


@pytest.mark.parametrize('in_channels', [3, 23])
def test_window8_every_stage_agrees(in_channels):
    a, b, _ = stage_outputs(8, in_channels=in_channels)
    assert len(a) == len(b) == 4
    for p, q in zip(a, b):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-4)


@pytest.mark.slow
def test_window8_agrees_through_a_shared_skip_neck():
    torch.manual_seed(3)
    neck = MODELS.build(dict(type='StageSkipNeck',
                             in_channels=[96, 192, 384, 768],
                             skips=[(1, 4), (2, 4), (3, 4), (4, 1)])).eval()
    a, b, _ = stage_outputs(8, neck=neck)
    for p, q in zip(a, b):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-4)


@pytest.mark.slow
def test_window7_at_256_disagrees_as_documented():
    _, _, diffs = stage_outputs(7)
    for stage, (diff, pinned) in enumerate(zip(diffs, WINDOW7_DIFFS), 1):
        assert pinned / 2 < diff < pinned * 2, (stage, diff)


@pytest.mark.slow
def test_window8_base_every_stage_agrees():
    a, b, _ = stage_outputs(8, arch='base')
    for p, q in zip(a, b):
        torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-4)
