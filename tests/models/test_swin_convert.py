"""timm ⇄ mmseg Swin weight conversion: exact re-keying, the patch-merge
channel order, prefixes, checkpoint dicts and the command-line tool."""
import re

import pytest
import torch
from mmseg.models.utils.embed import PatchMerging as MMSegPatchMerging
from mmseg.registry import MODELS
from timm.models.swin_transformer import PatchMerging as TimmPatchMerging
from timm.models.swin_transformer import SwinTransformer

from skge_mm.models.utils import (find_swin_roots, swin_mmseg_to_timm,
                                  swin_official_to_timm, swin_timm_to_mmseg)
from skge_mm.testing import load_tool

SMALL = dict(embed_dims=32, depths=(2, 2, 2, 2), num_heads=(1, 2, 4, 8),
             img_size=64, drop_path_rate=0.)


def small_swin(impl, **kwargs):
    torch.manual_seed(0)
    return MODELS.build(dict(type='SKGESwin', impl=impl, **SMALL, **kwargs))


def assert_same_state(a, b):
    assert list(a) == list(b)
    for key in a:
        assert torch.equal(a[key], b[key]), key


def timm_to_official(state_dict):
    """Official keys from plain timm keys (merge at the end of a stage)."""
    return {re.sub(r'layers\.(\d+)\.downsample',
                   lambda m: f'layers.{int(m.group(1)) - 1}.downsample', k)
            .replace('head.fc.', 'head.'): v
            for k, v in state_dict.items()}


def test_round_trips_are_exact_and_load_strictly():
    timm_sd = small_swin('timm').state_dict()
    mmseg_model = small_swin('mmseg')
    as_mmseg = swin_timm_to_mmseg(timm_sd)
    mmseg_model.load_state_dict(as_mmseg, strict=True)
    assert_same_state(swin_mmseg_to_timm(as_mmseg), timm_sd)
    # mmseg → timm → mmseg regenerates mmseg's own rel-pos index buffers
    own = small_swin('mmseg').state_dict()
    assert_same_state(swin_timm_to_mmseg(swin_mmseg_to_timm(own)), own)


def test_patch_merge_channel_reorder_matches_the_libraries():
    torch.manual_seed(0)
    timm_merge, mmseg_merge = TimmPatchMerging(8), MMSegPatchMerging(8, 16)
    with torch.no_grad():
        timm_merge.norm.weight.normal_()
        timm_merge.norm.bias.normal_()
    wrapped = {f'layers.1.downsample.{k}': v
               for k, v in timm_merge.state_dict().items()}
    wrapped['patch_embed.proj.weight'] = torch.zeros(1)
    converted = swin_timm_to_mmseg(wrapped)
    mmseg_merge.load_state_dict({k[len('stages.0.downsample.'):]: v
                                 for k, v in converted.items()
                                 if 'downsample' in k})
    x = torch.randn(2, 6, 4, 8)  # NHWC, H=6 W=4
    out, hw = mmseg_merge(x.flatten(1, 2), (6, 4))
    torch.testing.assert_close(out.reshape(2, *hw, 16), timm_merge(x))


def test_plain_timm_and_official_checkpoints():
    torch.manual_seed(0)
    stock = SwinTransformer(img_size=64, embed_dim=32, depths=(2, 2, 2, 2),
                            num_heads=(1, 2, 4, 8), window_size=4,
                            num_classes=10).state_dict()
    from_timm = swin_timm_to_mmseg(stock)
    assert find_swin_roots(stock) == {'': 'timm'}
    assert torch.equal(from_timm['norm3.weight'], stock['norm.weight'])
    assert not any(k.startswith('head.') for k in from_timm)
    official = timm_to_official(stock)
    assert find_swin_roots(official) == {'': 'official'}
    assert_same_state(swin_timm_to_mmseg(official), from_timm)
    timm_again = swin_official_to_timm(official)
    assert_same_state(timm_again, {k: v for k, v in stock.items()
                                   if not k.startswith('head.')})


def test_prefixed_roots_other_keys_and_checkpoint_entries():
    timm_sd = small_swin('timm').state_dict()
    mmseg_sd = small_swin('mmseg').state_dict()
    extra = {'neck.proj.weight': torch.randn(3), 'head.fc.bias': torch.ones(2)}
    # SKGESwin keys start with 'swin.'
    model = {**{f'enc_a.backbone.{k}': v for k, v in timm_sd.items()},
             **{f'enc_b.backbone.{k}': v for k, v in mmseg_sd.items()},
             **extra}
    checkpoint = dict(meta=dict(epoch=3), state_dict=model,
                      optimizer=dict(state={}))
    out = swin_timm_to_mmseg(checkpoint)
    assert out['meta'] == dict(epoch=3) and 'optimizer' not in out
    converted = out['state_dict']
    assert find_swin_roots(converted) == {'enc_a.backbone.swin.': 'mmseg',
                                          'enc_b.backbone.swin.': 'mmseg'}
    for key, value in extra.items():
        assert converted[key] is value
    for key, value in mmseg_sd.items():  # the mmseg root is left as is
        assert converted[f'enc_b.backbone.{key}'] is value
    back = swin_mmseg_to_timm(converted)
    assert_same_state({k[15:]: v for k, v in back.items()
                       if k.startswith('enc_a.backbone.')}, timm_sd)


def test_no_swin_weights_is_a_clear_error():
    with pytest.raises(ValueError, match='no mmseg Swin weights found'):
        swin_mmseg_to_timm(small_swin('timm').state_dict())
    with pytest.raises(ValueError, match='no timm/official Swin weights'):
        swin_timm_to_mmseg({'a.weight': torch.zeros(1)})


def _load_tool():
    return load_tool('convert_swin')


def test_convert_swin_cli(tmp_path, capsys):
    tool = _load_tool()
    timm_sd = {f'backbone.{k}': v
               for k, v in small_swin('timm').state_dict().items()}
    src, mid, dst = (tmp_path / n for n in ('t.pth', 'm.pth', 'b.pth'))
    torch.save(dict(state_dict=timm_sd, meta=dict(note='x')), src)
    tool.main([str(src), str(mid), '--to', 'mmseg'])
    summary = capsys.readouterr().out
    assert 'Swin root backbone.swin.: timm -> mmseg' in summary
    converted = torch.load(mid, weights_only=True)
    assert_same_state(converted['state_dict'],
                      swin_timm_to_mmseg(dict(state_dict=timm_sd))
                      ['state_dict'])
    tool.main([str(mid), str(dst), '--to', 'timm'])
    assert_same_state(torch.load(dst, weights_only=True)['state_dict'],
                      timm_sd)
    with pytest.raises(SystemExit, match='no mmseg Swin weights'):
        tool.main([str(src), str(dst), '--to', 'timm'])
