"""The authors' x13 and SKGE-Swin checkpoints ↔ ``SKGEDriver`` state dicts.

Key layouts (docs/models.md#architecture, docs/tools.md):

* **x13** (``oskarnatan/end-to-end-driving``, ``x13/model.py``): a pure
  rename of its 1,161 tensors, :data:`X13_PREFIXES`
  (``RGB_encoder.`` → ``rgb_encoder.backbone.``, ``SC_encoder.`` →
  ``bev_encoder.backbone.``, ``conv{i}_ss_f.conv_block{j}.{conv,bn}`` →
  ``seg_decoder.blocks.{i}.{j}.{0,1}``, ``final_ss_f`` →
  ``seg_decoder.final``, ``tls_predictor.2`` / ``tls_biasing`` →
  ``head.traffic.fc`` / ``bias_fc``, ``necks_net.{0,3}`` →
  ``head.fusion.{conv,fc}``, ``gru`` / ``pred_dwp`` →
  ``head.waypoint.gru`` / ``delta``, ``controller.{0,1}`` →
  ``head.control.mlp.{0,1}``).
* **skgeswin** (``fachrinnk4869/skge-swin``, ``skgeswin/model.py``): the same
  for everything but Encoder B, a torchvision ``swin_t`` whose keys map to
  ``SKGESwin``'s timm layout (``features.0.{0,2}`` the patch conv / norm,
  ``features.{1,3,5,7}`` the stages' blocks with ``mlp.{0,3}`` →
  ``mlp.fc{1,2}``, ``features.{2,4,6}`` the merges, which torchvision orders
  like timm: x0, x1, x2, x3; the top-level ``norm1`` on stage 1 →
  ``norm0``, ``SC_encoder.norm`` → ``norm3``) and from there to mmseg's
  (:func:`~.swin_convert.swin_timm_to_mmseg`, which re-orders the merges).
  The fusion conv's input channels are permuted when the target neck
  concatenates ``[stage 4 | stage 1]`` instead of the authors'
  ``[stage 1 | stage 4]``. torchvision's ``relative_position_index`` buffers
  are checked against the standard index and rebuilt on the way back; the
  classifier ``SC_encoder.head`` that the authors' forward never uses is
  returned separately (see :func:`authors_to_skge`).

``task_weights`` (MGN's weights) is not in the authors' files (they log it
in ``trainval_log.csv``): it keeps the target model's initial value.

Every function checks keys and shapes against the target model and raises
:class:`CheckpointConversionError` listing unknown / leftover / missing keys
and, per mismatching key, both names and both shapes.
"""
import re
from collections import OrderedDict
from typing import Dict, List, Mapping, Optional, Tuple

import torch
from timm.models.swin_transformer import get_relative_position_index
from torch import Tensor, nn

from .swin_convert import swin_mmseg_to_timm, swin_timm_to_mmseg

#: the authors' formats
AUTHORS_FORMATS = ('x13', 'skgeswin')
#: checkpoint entries that may hold the model's state dict
STATE_DICT_HOLDERS = ('state_dict', 'model', 'model_state_dict', 'net')
#: the SKGE-Swin BEV Swin inside SKGEDriver
SWIN_ROOT = 'bev_encoder.backbone.swin.'
#: the SKGE-Swin keys kept aside: unused by the authors' forward
UNUSED_SKGESWIN_PREFIX = 'SC_encoder.head.'
FUSION_CONV = 'head.fusion.conv.weight'


class CheckpointConversionError(ValueError):
    """A checkpoint does not fit the format or the target model.

    Attributes:
        source (str): the checkpoint, as named by the caller.
        reason (str): what is wrong, in one line, without the source.
    """

    def __init__(self, source: str, reason: str) -> None:
        self.source, self.reason = str(source), reason
        super().__init__(f'{source}: {reason}')


def _x13_prefixes() -> List[Tuple[str, str]]:
    pairs = [('RGB_encoder.features.', 'rgb_encoder.backbone.features.'),
             ('SC_encoder.features.', 'bev_encoder.backbone.features.')]
    for i in range(4):
        for j in range(2):
            pairs += [(f'conv{i}_ss_f.conv_block{j}.conv.',
                       f'seg_decoder.blocks.{i}.{j}.0.'),
                      (f'conv{i}_ss_f.conv_block{j}.bn.',
                       f'seg_decoder.blocks.{i}.{j}.1.')]
    pairs += [
        ('final_ss_f.conv_block0.conv.', 'seg_decoder.final.0.0.'),
        ('final_ss_f.conv_block0.bn.', 'seg_decoder.final.0.1.'),
        ('final_ss_f.conv_block1.0.', 'seg_decoder.final.1.'),
        ('tls_predictor.2.', 'head.traffic.fc.'),
        ('tls_biasing.', 'head.traffic.bias_fc.'),
        ('necks_net.0.', 'head.fusion.conv.'),
        ('necks_net.3.', 'head.fusion.fc.'),
        ('gru.', 'head.waypoint.gru.'),
        ('pred_dwp.', 'head.waypoint.delta.'),
        ('controller.0.', 'head.control.mlp.0.'),
        ('controller.1.', 'head.control.mlp.1.'),
    ]
    return pairs


#: (authors' prefix, SKGEDriver prefix) of x13, a pure rename
X13_PREFIXES: Tuple[Tuple[str, str], ...] = tuple(_x13_prefixes())
#: the same for SKGE-Swin, whose SC_encoder is a Swin (:func:`_swin_key`)
SKGESWIN_PREFIXES: Tuple[Tuple[str, str], ...] = tuple(
    p for p in X13_PREFIXES if not p[0].startswith('SC_encoder.'))

_TV_BLOCK = re.compile(r'^SC_encoder\.features\.(\d+)\.(\d+)\.(.+)$')
_TV_MERGE = re.compile(r'^SC_encoder\.features\.(\d+)\.(reduction|norm)\.'
                       r'(.+)$')
_TIMM_BLOCK = re.compile(r'^layers\.(\d+)\.blocks\.(\d+)\.(.+)$')
_TIMM_MERGE = re.compile(r'^layers\.(\d+)\.downsample\.(.+)$')
#: torchvision block tail ↔ timm block tail
_BLOCK_TAILS = (('mlp.0.', 'mlp.fc1.'), ('mlp.3.', 'mlp.fc2.'),
                ('norm1.', 'norm1.'), ('norm2.', 'norm2.'),
                ('attn.qkv.', 'attn.qkv.'), ('attn.proj.', 'attn.proj.'),
                ('attn.relative_position_bias_table',
                 'attn.relative_position_bias_table'))
_TV_SWIN_FIXED = (('SC_encoder.features.0.0.', 'patch_embed.proj.'),
                  ('SC_encoder.features.0.2.', 'patch_embed.norm.'),
                  ('SC_encoder.norm.', 'norm3.'), ('norm1.', 'norm0.'))
_INDEX = 'attn.relative_position_index'
#: the authors' module order (their state dicts list keys in it)
_AUTHORS_ORDER = ('RGB_encoder.', 'conv3_ss_f.', 'conv2_ss_f.', 'conv1_ss_f.',
                  'conv0_ss_f.', 'final_ss_f.', 'tls_predictor.',
                  'tls_biasing.', 'SC_encoder.', 'norm1.', 'necks_net.',
                  'gru.', 'pred_dwp.', 'controller.')


def unwrap_state_dict(
        obj, source: str) -> Tuple[Dict[str, Tensor], List[str]]:
    """The model state dict in ``obj`` and the names of the other entries.

    ``obj``: a bare state dict (the authors' ``best_model.pth`` /
    ``recent_model.pth``), or a dict holding one under one of
    :data:`STATE_DICT_HOLDERS` (an mmengine checkpoint, a training
    checkpoint). A ``module.`` prefix on every key (``nn.DataParallel``) is
    removed.

    Raises:
        CheckpointConversionError: no state dict found.
    """
    if not isinstance(obj, Mapping):
        raise CheckpointConversionError(
            source, f'expected a dict, got {type(obj).__name__}')
    others: List[str] = []
    state = obj
    for holder in STATE_DICT_HOLDERS:
        if isinstance(obj.get(holder), Mapping):
            state = obj[holder]
            others = sorted(str(k) for k in obj if k != holder)
            break
    bad = sorted(str(k) for k, v in state.items()
                 if not isinstance(v, Tensor))
    if bad or not state:
        raise CheckpointConversionError(
            source, f'not a state dict (or a checkpoint holding one under '
            f'{"/".join(STATE_DICT_HOLDERS)}); entries that are not tensors: '
            f'{bad[:10] or "none (it is empty)"}')
    keys = list(state)
    if all(k.startswith('module.') for k in keys):
        state = OrderedDict((k[len('module.'):], v) for k, v in state.items())
    return OrderedDict(state), others


def _rename(key: str, pairs, to_ours: bool) -> Optional[str]:
    for authors, ours in pairs:
        src, dst = (authors, ours) if to_ours else (ours, authors)
        if key.startswith(src):
            return dst + key[len(src):]
    return None


def _tail(tail: str, to_timm: bool) -> Optional[str]:
    for tv, timm in _BLOCK_TAILS:
        src, dst = (tv, timm) if to_timm else (timm, tv)
        if tail.startswith(src):
            return dst + tail[len(src):]
    return None


def _swin_key(key: str) -> Optional[str]:
    """torchvision Swin key of the authors (``SC_encoder.*``, ``norm1.*``)
    → ``SKGESwin`` timm-layout key (without :data:`SWIN_ROOT`)."""
    new = _rename(key, _TV_SWIN_FIXED, to_ours=True)
    if new is not None:
        return new
    m = _TV_MERGE.match(key)
    if m and int(m.group(1)) in (2, 4, 6):
        return f'layers.{int(m.group(1)) // 2}.downsample.' + (
            f'{m.group(2)}.{m.group(3)}')
    m = _TV_BLOCK.match(key)
    if m and int(m.group(1)) % 2 == 1:
        tail = _tail(m.group(3), to_timm=True)
        if tail is not None:
            return (f'layers.{(int(m.group(1)) - 1) // 2}.blocks.'
                    f'{m.group(2)}.{tail}')
    return None


def _swin_key_back(key: str) -> Optional[str]:
    """Inverse of :func:`_swin_key`."""
    new = _rename(key, _TV_SWIN_FIXED, to_ours=False)
    if new is not None:
        return new
    m = _TIMM_MERGE.match(key)
    if m and 1 <= int(m.group(1)) <= 3:
        return f'SC_encoder.features.{2 * int(m.group(1))}.{m.group(2)}'
    m = _TIMM_BLOCK.match(key)
    if m:
        tail = _tail(m.group(3), to_timm=False)
        if tail is not None:
            return (f'SC_encoder.features.{2 * int(m.group(1)) + 1}.'
                    f'{m.group(2)}.{tail}')
    return None


def _listing(keys: List[str], first: int = 8) -> str:
    shown = str(keys[:first])
    return shown if len(keys) <= first else (
        f'{shown[:-1]}, ... {len(keys) - first} more]')


def _fail(source: str, what: str, problems: Dict[str, List[str]]) -> None:
    listed = '; '.join(f'{name} ({len(keys)}): {_listing(keys)}'
                       for name, keys in problems.items() if keys)
    if listed:
        raise CheckpointConversionError(source, f'{what}: {listed}')


def _shape_errors(state: Mapping[str, Tensor], template: Mapping[str, Tensor],
                  names: Mapping[str, str]) -> List[str]:
    return [f'{names.get(k, k)} -> {k}: checkpoint {tuple(v.shape)} vs '
            f'model {tuple(template[k].shape)}'
            for k, v in state.items()
            if k in template and v.shape != template[k].shape]


def _neck_order(model: nn.Module) -> str:
    neck = getattr(model.bev_encoder, 'neck', None)
    if (neck is None or getattr(neck, 'fusion', None) != 'concat'
            or list(getattr(neck, 'skips', [])) != [(1, 4)]):
        raise CheckpointConversionError(
            'model', 'skgeswin needs Encoder B to fuse stage 1 into stage 4 '
            "by concat (StageSkipNeck(skips=[(1, 4)], fusion='concat')), as "
            'configs/skge/swin-t_s14_bev_authors.py')
    return neck.concat_order


def _fusion_perm(model: nn.Module, fusion_in: int) -> Optional[Tensor]:
    """Our fusion-conv input channel i reads the authors' channel perm[i];
    None when the orders agree (``concat_order='source_first'``)."""
    if _neck_order(model) == 'source_first':
        return None
    rgb = model.rgb_encoder.out_channels[-1]
    s1 = model.bev_encoder.backbone.out_channels[0]
    idx = torch.arange(fusion_in)
    return torch.cat([idx[:rgb], idx[rgb + s1:], idx[rgb:rgb + s1]])


def _check_index(key: str, value: Tensor, source: str) -> None:
    window = int(round(value.numel()**0.25))
    window = (window, window)
    expected = get_relative_position_index(*window).flatten()
    if not torch.equal(value.flatten().long(), expected.long()):
        raise CheckpointConversionError(
            source, f'{key} is not the standard relative-position index of '
            f'window {window}; the tables would be misread')


def authors_to_skge(
    state_dict: Mapping[str, Tensor],
    fmt: str,
    model: nn.Module,
    source: str = 'checkpoint',
) -> Tuple['OrderedDict[str, Tensor]', 'OrderedDict[str, Tensor]']:
    """The authors' state dict → ``model``'s (an ``SKGEDriver``).

    Args:
        state_dict: the authors' keys (see :func:`unwrap_state_dict`).
        fmt: ``'x13'`` or ``'skgeswin'``.
        model: the target, built from its config (``configs/x13/
            x13_authors.py``, ``configs/skge/swin-t_s14_bev_authors.py``):
            its keys, shapes, Swin layout and concat order are the target.
        source: names the checkpoint in messages.

    Returns:
        ``(state dict loading into model with strict=True, unused)``:
        ``unused`` holds the authors' tensors their forward never reads
        (skgeswin: ``SC_encoder.head.*``); :func:`skge_to_authors` takes it
        back for a lossless round trip.

    Raises:
        CheckpointConversionError: unknown keys, leftover / missing keys, or
            shape mismatches, all listed.
    """
    if fmt not in AUTHORS_FORMATS:
        raise CheckpointConversionError(
            source, f'format must be one of {AUTHORS_FORMATS}, got {fmt!r}')
    template = model.state_dict()
    mmseg = f'{SWIN_ROOT}patch_embed.projection.weight' in template
    # checked in the timm layout, where the keys name the authors' 1:1
    timm_template = swin_mmseg_to_timm(template) if mmseg else template
    out: 'OrderedDict[str, Tensor]' = OrderedDict()
    unused: 'OrderedDict[str, Tensor]' = OrderedDict()
    names: Dict[str, str] = {}
    unknown: List[str] = []
    pairs = X13_PREFIXES if fmt == 'x13' else SKGESWIN_PREFIXES
    swin: 'OrderedDict[str, Tensor]' = OrderedDict()
    for key, value in state_dict.items():
        new = _rename(key, pairs, to_ours=True)
        if new is not None:
            out[new] = value
            names[new] = key
            continue
        if fmt == 'skgeswin':
            if key.startswith(UNUSED_SKGESWIN_PREFIX):
                unused[key] = value
                continue
            if key.endswith(_INDEX) and key.startswith('SC_encoder.'):
                _check_index(key, value, source)
                continue
            new = _swin_key(key)
            if new is not None:
                swin[new] = value
                names[SWIN_ROOT + new] = key
                continue
        unknown.append(key)
    _fail(source, f'keys that are not {fmt} keys', dict(unknown=unknown))
    if swin and not any(k.startswith(SWIN_ROOT) for k in template):
        raise CheckpointConversionError(
            source, f'the target model has no {SWIN_ROOT}* (an SKGESwin '
            'Encoder B); build it from '
            'configs/skge/swin-t_s14_bev_authors.py')
    out.update((SWIN_ROOT + k, v) for k, v in swin.items())
    # MGN weights: not in the authors' files
    for key in ('task_weights', ):
        if key in template and key not in out:
            out[key] = template[key].clone()
    leftover = sorted(k for k in out if k not in timm_template)
    missing = sorted(k for k in timm_template if k not in out)
    _fail(source, f'does not fit the target model ({fmt})',
          dict(leftover=[f'{names.get(k, k)} -> {k}' for k in leftover],
               missing=missing))
    wrong = _shape_errors(out, timm_template, names)
    if wrong:
        raise CheckpointConversionError(
            source, 'shape mismatch: ' + '; '.join(wrong))
    if fmt == 'skgeswin':
        perm = _fusion_perm(model, out[FUSION_CONV].shape[1])
        if perm is not None:
            out[FUSION_CONV] = out[FUSION_CONV][:, perm].contiguous()
    if mmseg:
        out = swin_timm_to_mmseg(out)
    ordered = OrderedDict((k, out[k]) for k in template)
    return ordered, unused


def skge_to_authors(
    state_dict: Mapping[str, Tensor],
    fmt: str,
    model: nn.Module,
    unused: Optional[Mapping[str, Tensor]] = None,
    source: str = 'checkpoint',
) -> 'OrderedDict[str, Tensor]':
    """``model``'s state dict → the authors' (the inverse of
    :func:`authors_to_skge`).

    Args:
        state_dict: an ``SKGEDriver`` state dict of ``model``'s config.
        fmt: ``'x13'`` or ``'skgeswin'``.
        model: the model built from that config.
        unused: skgeswin only: the authors' ``SC_encoder.head.*`` (returned
            by :func:`authors_to_skge`); required, as the authors' own
            ``load_state_dict`` wants them.
        source: names the checkpoint in messages.

    Returns:
        A bare state dict with the authors' names, what their code loads
        with ``model.load_state_dict(torch.load(path))``.
    """
    if fmt not in AUTHORS_FORMATS:
        raise CheckpointConversionError(
            source, f'format must be one of {AUTHORS_FORMATS}, got {fmt!r}')
    template = model.state_dict()
    leftover = sorted(k for k in state_dict if k not in template)
    missing = sorted(k for k in template if k not in state_dict)
    _fail(source, 'does not fit the model of the config',
          dict(leftover=leftover, missing=missing))
    wrong = _shape_errors(state_dict, template, {})
    if wrong:
        raise CheckpointConversionError(
            source, 'shape mismatch: ' + '; '.join(wrong))
    state = OrderedDict(state_dict)
    state.pop('task_weights', None)
    pairs = X13_PREFIXES if fmt == 'x13' else SKGESWIN_PREFIXES
    if fmt == 'skgeswin':
        perm = _fusion_perm(model, state[FUSION_CONV].shape[1])
        if perm is not None:
            state[FUSION_CONV] = state[FUSION_CONV][
                :, torch.argsort(perm)].contiguous()
        if f'{SWIN_ROOT}patch_embed.projection.weight' in state:
            state = swin_mmseg_to_timm(state)
    out: 'OrderedDict[str, Tensor]' = OrderedDict()
    unknown: List[str] = []
    for key, value in state.items():
        new = _rename(key, pairs, to_ours=False)
        if new is None and fmt == 'skgeswin' and key.startswith(SWIN_ROOT):
            new = _swin_key_back(key[len(SWIN_ROOT):])
            if new is not None and new.endswith(
                    'attn.relative_position_bias_table'):
                side = int(round(value.shape[0]**0.5))
                window = (side + 1) // 2
                out[new] = value
                out[new.replace('bias_table', 'index')] = (
                    get_relative_position_index(window, window).flatten())
                continue
        if new is None:
            unknown.append(key)
        else:
            out[new] = value
    _fail(source, f'keys with no {fmt} counterpart (not expressible in the '
          "authors' model)", dict(unknown=unknown))
    if fmt == 'skgeswin':
        unused = dict(unused or {})
        if not any(k.startswith(UNUSED_SKGESWIN_PREFIX) for k in unused):
            raise CheckpointConversionError(
                source, "the authors' model also holds "
                f'{UNUSED_SKGESWIN_PREFIX}weight / bias (a classifier their '
                'forward never uses), which only a checkpoint converted from '
                'theirs carries (entry "authors_unused"); give '
                '--zero-unused to write zeros instead')
        out.update(unused)
    rank = {key: next((i for i, p in enumerate(_AUTHORS_ORDER)
                       if key.startswith(p)), len(_AUTHORS_ORDER))
            for key in out}
    return OrderedDict(sorted(out.items(), key=lambda kv: rank[kv[0]]))


def zero_unused_skgeswin(model: nn.Module) -> 'OrderedDict[str, Tensor]':
    """Zeros for the authors' unused ``SC_encoder.head`` (Linear(C4, 1000)),
    C4 the stage-4 width of ``model``'s Encoder B."""
    width = model.bev_encoder.backbone.out_channels[-1]
    return OrderedDict([
        (UNUSED_SKGESWIN_PREFIX + 'weight', torch.zeros(1000, width)),
        (UNUSED_SKGESWIN_PREFIX + 'bias', torch.zeros(1000))])
