"""tools/check_xlib.py: the swin-t_s14_bev timm / mmseg pair agrees at
window 8 and fails, naming the pad / shift order, at window 7; and the
shared tensor comparison (skge_mm.apis.parity) it reports with."""
import json
import runpy
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from skge_mm.apis.driver_builder import load_model_config, set_swin_window
from skge_mm.apis.parity import (DiscreteDiff, diff_table, discrete_diff,
                                 seg_argmax_flips, tensor_diff)
from skge_mm.apis.xlib_check import (XlibReport, compare_xlib, diagnose,
                                     mask_near_ties_, randomise_weights_,
                                     xlib_table)
from skge_mm.testing.driving_inputs import SKY_DEPTH_M

REPO = Path(__file__).resolve().parents[2]
TIMM_CFG = str(REPO / 'configs' / 'skge' / 'swin-t_s14_bev.py')
MMSEG_CFG = str(REPO / 'configs' / 'skge' / 'swin-t_s14_bev_mmseg.py')
#: tools/check_xlib.py's main(argv) -> exit code, run in this process
TOOL_MAIN = runpy.run_path(str(REPO / 'tools' / 'check_xlib.py'))['main']


@pytest.mark.slow
def test_window8_pair_agrees_everywhere():
    report = compare_xlib(TIMM_CFG, MMSEG_CFG)
    assert report.passed, report.diagnosis
    assert (report.impl_a, report.impl_b) == ('timm', 'mmseg')
    assert report.windows == {'bev_encoder.backbone': 8}
    names = [d.name for d in report.continuous]
    assert names[:4] == [f'bev_encoder.backbone stage {i}'
                         for i in range(1, 5)]
    assert {'seg', 'waypoints', 'steer', 'throttle', 'brake', 'red_light',
            'stop_sign'} <= set(names)
    assert max(d.max_abs for d in report.continuous) < 1e-4
    # a non-trivial comparison: the converted stages are not all zero-diff
    assert max(d.max_abs for d in report.continuous) > 0
    assert [d.differing for d in report.discrete] == [0, 0]
    text = xlib_table(report)
    assert text.count('| tensor') == 1 and 'PASS' in text


@pytest.mark.slow
def test_window7_cli_exits_nonzero_and_names_the_cause(capsys):
    code = TOOL_MAIN([TIMM_CFG, MMSEG_CFG, '--window-size', '7'])
    captured = capsys.readouterr()
    assert code == 1, captured.err[-3000:]
    out = captured.out
    assert 'FAIL' in out and 'pad-then-shift' in out
    assert 'shift-then-pad' in out and '#2438' in out
    assert 'first divergence: bev_encoder.backbone stage 1' in out
    assert 'docs/cross_library.md#window-7' in out


@pytest.mark.slow
def test_cli_json_and_usage_errors(capsys):
    assert TOOL_MAIN([TIMM_CFG, MMSEG_CFG, '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['passed'] is True
    assert [d['name'] for d in report['discrete']] == [
        'seg argmax (SDC input)', 'sdc grid']
    assert all(d['judged'] and d['close'] for d in report['continuous'])
    x13 = str(REPO / 'configs' / 'x13' / 'x13.py')
    assert TOOL_MAIN([TIMM_CFG, TIMM_CFG, '--json']) == 2
    assert 'not a timm / mmseg pair' in capsys.readouterr().err
    assert TOOL_MAIN([x13, MMSEG_CFG, '--window-size', '7']) == 2
    assert 'no SKGESwin' in capsys.readouterr().err


@pytest.mark.slow
def test_same_impl_twice_is_not_a_pair():
    with pytest.raises(ValueError, match='not a timm / mmseg pair'):
        compare_xlib(TIMM_CFG, TIMM_CFG)


def test_window_override_needs_a_swin():
    with pytest.raises(ValueError, match='no SKGESwin'):
        load_model_config(str(REPO / 'configs' / 'x13' / 'x13.py'), 7)
    cfg = dict(a=dict(type='SKGESwin', window_size=8),
               b=[dict(type='SKGESwin'), dict(type='Other')])
    assert set_swin_window(cfg, 7) == 2
    assert cfg['a']['window_size'] == cfg['b'][0]['window_size'] == 7
    assert 'window_size' not in cfg['b'][1]


def test_randomise_moves_constant_initialised_parameters():
    model = nn.Sequential(nn.Linear(4, 4), nn.LayerNorm(4))
    weight = model[0].weight.clone()
    randomise_weights_(model, seed=3)
    assert torch.equal(model[0].weight, weight)  # matrices kept
    assert model[0].bias.abs().sum() > 0
    assert not torch.equal(model[1].weight, torch.ones(4))


def test_near_ties_go_to_the_sky():
    seg = torch.zeros(1, 3, 1, 2)
    seg[0, :, 0, 0] = torch.tensor([1.0, 1.0 + 1e-6, 0.0])  # a tie
    seg[0, :, 0, 1] = torch.tensor([1.0, 0.0, 0.0])
    depth = torch.full((1, 1, 1, 2), 10.0)
    assert mask_near_ties_(seg, depth, 1e-3) == 1
    assert depth.flatten().tolist() == [SKY_DEPTH_M, 10.0]
    assert mask_near_ties_(seg, depth, 0.0) == 0


def test_tensor_diff_is_allclose_relative_to_the_reference():
    a = torch.tensor([100.0, 0.0])
    diff = tensor_diff('t', a, a + torch.tensor([5e-3, 5e-5]), 1e-4, 1e-4)
    assert diff.close  # 5e-3 <= 1e-4 + 1e-4 * 100
    assert diff.max_abs == pytest.approx(5e-3, rel=1e-2)
    assert diff.max_rel == pytest.approx(5e-5, rel=1e-2)
    assert not tensor_diff('t', a, a + 1e-3, 1e-4, 1e-4).close
    # numpy and torch alike; rtol 0 is a plain max-abs rule
    assert tensor_diff('t', a.numpy(), a.numpy() + 5e-5, 1e-4).close
    assert not tensor_diff('t', a.numpy(), a.numpy() + 2e-4, 1e-4).close
    nan = tensor_diff('t', a, torch.tensor([float('nan'), 0.0]), 1.0)
    assert not nan.close
    with pytest.raises(ValueError, match='t: shapes differ'):
        tensor_diff('t', a, a[:1], 1e-4)


def test_discrete_counts_and_argmax_flips_of_both_array_kinds():
    grid = np.zeros((1, 2, 2, 2), np.float32)
    other = grid.copy()
    other[0, 1, 0, 0] = 1.0
    sdc = discrete_diff('sdc', grid, torch.from_numpy(other))
    assert (sdc.differing, sdc.total, sdc.margin) == (1, 8, None)
    seg = torch.tensor([[[[0.5]], [[0.4]]]])  # [1, 2, 1, 1]
    flips = seg_argmax_flips(seg, seg.flip(1), 'seg')
    assert (flips.differing, flips.total) == (1, 1)
    assert flips.margin == pytest.approx(0.1)
    text = diff_table([tensor_diff('w', seg, seg, 0.0, judged=False)],
                      [sdc, flips])
    assert '(yes, not judged)' in text and '1 differ' in text
    assert 'top-1 gap <= 0.1' in text


def test_argmax_flips_are_reported_not_judged():
    report = XlibReport(
        config_a='a.py', config_b='b.py', impl_a='timm', impl_b='mmseg',
        windows={}, atol=1e-4, rtol=1e-4, seed=0, tie_margin=1e-3,
        tie_pixels=40,
        continuous=[tensor_diff('seg', torch.ones(2), torch.ones(2), 1e-4,
                                1e-4)],
        discrete=[DiscreteDiff('seg argmax (SDC input)', 3, 100),
                  DiscreteDiff('sdc grid', 0, 1000)])
    text = diagnose(report, {})
    assert text.startswith('PASS') and '3 seg pixels' in text
    assert '(40)' in text
