"""Swin Transformer weights between timm (and official) and mmseg key layouts.

The conversion is a pure re-keying plus one channel re-order
(docs/cross_library.md#weight-conversion):

* timm keeps each patch merge at the *start* of stages 1..3
  (``layers.{i}.downsample``); official and mmseg keep it at the *end* of
  stages 0..2 (``layers.{i-1}.downsample`` / ``stages.{i-1}.downsample``).
* official / timm concatenate the four 2x2 neighbours block-major as
  x0, x1, x2, x3; mmseg's ``nn.Unfold`` lays them out channel-major in
  x0, x2, x1, x3 order, so ``downsample.reduction.weight`` (columns) and
  ``downsample.norm.*`` are re-ordered with ``[0, 2, 1, 3]``.
* block sub-modules are renamed (``attn.`` ↔ ``attn.w_msa.``, ``mlp.fc1.`` ↔
  ``ffn.layers.0.0.``, ``mlp.fc2.`` ↔ ``ffn.layers.1.``) and
  ``patch_embed.proj`` ↔ ``patch_embed.projection``.

Each function accepts a state dict in which one or more Swin models sit under
arbitrary prefixes (a plain library state dict has prefix ``''``; an
``SKGESwin`` one has ``'swin.'``; a whole driver e.g.
``'encoder_b.backbone.swin.'``), or a checkpoint dict holding one under
``state_dict``. A Swin *root* is found by its patch-embedding key; only keys
under a root are converted, everything else is copied as is.
"""
import re
from collections import OrderedDict
from typing import Callable, Dict, List, Mapping, Optional, Tuple

import torch
from mmengine.logging import print_log
from timm.models.swin_transformer import get_relative_position_index

#: timm / official block sub-module prefix ↔ mmseg one
_BLOCK_RENAMES: Tuple[Tuple[str, str], ...] = (
    ('attn.', 'attn.w_msa.'),
    ('mlp.fc1.', 'ffn.layers.0.0.'),
    ('mlp.fc2.', 'ffn.layers.1.'),
    ('norm1.', 'norm1.'),
    ('norm2.', 'norm2.'),
)
#: mmseg's unfold order of the 2x2 neighbours in official / timm numbering
_UNFOLD_ORDER = [0, 2, 1, 3]
#: checkpoint entries indexed by parameter order, which differs per library
_ORDER_DEPENDENT_ENTRIES = ('optimizer', 'param_schedulers')

_TIMM_PATCH = 'patch_embed.proj.weight'
_MMSEG_PATCH = 'patch_embed.projection.weight'
_BLOCK_KEY = re.compile(r'^(?:layers|stages)\.(\d+)\.blocks\.(\d+)\.(.+)$')
_MERGE_KEY = re.compile(r'^(?:layers|stages)\.(\d+)\.downsample\.(.+)$')
_OUT_NORM_KEY = re.compile(r'^(?:norm\d+|patch_embed\.norm)\.')


def find_swin_roots(state_dict: Mapping[str, torch.Tensor]) -> Dict[str, str]:
    """Locate Swin models inside a state dict.

    Args:
        state_dict: flat mapping of key to tensor.

    Returns:
        ``{prefix: format}`` with format ``'timm'``, ``'official'`` (merge
        at the end of a stage, as in microsoft/Swin-Transformer) or
        ``'mmseg'``.
    """
    roots = {}
    for key in state_dict:
        if key.endswith(_TIMM_PATCH):
            prefix = key[:-len(_TIMM_PATCH)]
            official = f'{prefix}layers.0.downsample.reduction.weight'
            roots[prefix] = 'official' if official in state_dict else 'timm'
        elif key.endswith(_MMSEG_PATCH):
            roots[key[:-len(_MMSEG_PATCH)]] = 'mmseg'
    return roots


def _unfold_reorder(value: torch.Tensor) -> torch.Tensor:
    """Block-major x0,x1,x2,x3 → mmseg channel-major x0,x2,x1,x3 (last dim)."""
    lead, four_c = value.shape[:-1], value.shape[-1]
    value = value.reshape(*lead, 4, four_c // 4)[..., _UNFOLD_ORDER, :]
    return value.transpose(-1, -2).reshape(*lead, four_c).contiguous()


def _unfold_restore(value: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`_unfold_reorder` (the order is its own inverse)."""
    lead, four_c = value.shape[:-1], value.shape[-1]
    value = value.reshape(*lead, four_c // 4, 4).transpose(-1, -2)
    return value[..., _UNFOLD_ORDER, :].reshape(*lead, four_c).contiguous()


def _rename_block_tail(tail: str, to_mmseg: bool, key: str) -> str:
    for timm_name, mmseg_name in _BLOCK_RENAMES:
        src, dst = ((timm_name, mmseg_name) if to_mmseg else
                    (mmseg_name, timm_name))
        if tail.startswith(src):
            return dst + tail[len(src):]
    raise KeyError(f'Swin conversion: unknown block parameter {key!r}')


def _num_stages(keys: List[str]) -> int:
    stages = [int(m.group(1)) for m in map(_BLOCK_KEY.match, keys) if m]
    return max(stages) + 1 if stages else 0


def _timm_root_to_mmseg(sub: Dict[str, torch.Tensor],
                        merge_shift: int) -> 'OrderedDict[str, torch.Tensor]':
    """Convert one timm (``merge_shift=1``) or official (0) Swin root."""
    last_stage = _num_stages(list(sub)) - 1
    out = OrderedDict()
    for key, value in sub.items():
        if (key.startswith('head.') or
                key.endswith(('relative_position_index', 'attn_mask'))):
            continue  # classifier and rebuilt buffers
        if key.startswith('norm.'):  # final norm of a plain timm model
            out[f'norm{last_stage}.{key[5:]}'] = value
        elif key.startswith('patch_embed.proj.'):
            out['patch_embed.projection.' + key[17:]] = value
        elif _OUT_NORM_KEY.match(key):
            out[key] = value
        elif (m := _MERGE_KEY.match(key)):
            stage = int(m.group(1)) - merge_shift
            out[f'stages.{stage}.downsample.{m.group(2)}'] = (
                _unfold_reorder(value))
        elif (m := _BLOCK_KEY.match(key)):
            stage, block, tail = m.groups()
            new = f'stages.{stage}.blocks.{block}.' + _rename_block_tail(
                tail, to_mmseg=True, key=key)
            out[new] = value
            if tail == 'attn.relative_position_bias_table':
                window = (int(round(value.shape[0]**0.5)) + 1) // 2
                out[new.replace('bias_table', 'index')] = (
                    get_relative_position_index(window, window))
        else:
            raise KeyError(f'Swin conversion: unknown timm key {key!r}')
    return out


def _mmseg_root_to_timm(
        sub: Dict[str, torch.Tensor]) -> 'OrderedDict[str, torch.Tensor]':
    """Convert one mmseg Swin root to the timm layout."""
    out = OrderedDict()
    for key, value in sub.items():
        if key.endswith('relative_position_index'):
            continue  # timm rebuilds it as a non-persistent buffer
        if key.startswith('patch_embed.projection.'):
            out['patch_embed.proj.' + key[23:]] = value
        elif _OUT_NORM_KEY.match(key):
            out[key] = value
        elif (m := _MERGE_KEY.match(key)):
            out[f'layers.{int(m.group(1)) + 1}.downsample.{m.group(2)}'] = (
                _unfold_restore(value))
        elif (m := _BLOCK_KEY.match(key)):
            stage, block, tail = m.groups()
            out[f'layers.{stage}.blocks.{block}.' + _rename_block_tail(
                tail, to_mmseg=False, key=key)] = value
        else:
            raise KeyError(
                f'Swin conversion: unknown mmseg key {key!r} (absolute '
                'position embeddings are not supported)')
    return out


def _convert_roots(
    state_dict: Mapping[str, torch.Tensor],
    converters: Dict[str, Callable[[Dict[str, torch.Tensor]], Dict]],
    target: str,
) -> 'OrderedDict[str, torch.Tensor]':
    roots = {p: f for p, f in find_swin_roots(state_dict).items()
             if f in converters}
    if not roots:
        raise ValueError(
            f'Swin conversion to {target}: no {"/".join(converters)} Swin '
            f'weights found (looked for keys ending in {_TIMM_PATCH!r} or '
            f'{_MMSEG_PATCH!r}); roots present: '
            f'{find_swin_roots(state_dict) or "none"}')
    # longest prefix first, so a root nested in another is claimed by itself
    ordered = sorted(roots, key=len, reverse=True)
    owner: Dict[str, Optional[str]] = {
        k: next((p for p in ordered if k.startswith(p)), None)
        for k in state_dict
    }
    converted = {}
    for prefix in ordered:
        sub = {k[len(prefix):]: v for k, v in state_dict.items()
               if owner[k] == prefix}
        converted[prefix] = converters[roots[prefix]](sub)
    out = OrderedDict()
    for key, value in state_dict.items():  # keep the original key order
        prefix = owner[key]
        if prefix is None:
            out[key] = value
        elif prefix in converted:
            out.update((prefix + k, v)
                       for k, v in converted.pop(prefix).items())
    return out


def _apply(obj: Mapping, converters: Dict[str, Callable], target: str) -> Dict:
    """Convert a state dict, or a checkpoint dict holding one."""
    for holder in ('state_dict', 'model'):
        if isinstance(obj.get(holder), Mapping):
            checkpoint = {k: v for k, v in obj.items()
                          if k not in _ORDER_DEPENDENT_ENTRIES}
            dropped = sorted(set(obj) - set(checkpoint))
            if dropped:
                print_log(
                    f'Swin conversion: dropped {dropped} (indexed by '
                    'parameter order, which differs between libraries)',
                    logger='current')
            checkpoint[holder] = _convert_roots(obj[holder], converters,
                                                target)
            return checkpoint
    return _convert_roots(obj, converters, target)


def swin_timm_to_mmseg(state_dict: Mapping) -> Dict:
    """timm (or official) Swin weights → mmseg ``SwinTransformer`` keys.

    Also fills mmseg's persistent ``relative_position_index`` buffers (equal
    to timm's index for a square window) so the result loads with
    ``strict=True``; drops ``head.*``, ``attn_mask`` and timm's index; maps a
    plain timm model's final ``norm.*`` to ``norm{last}.*``.

    Args:
        state_dict: a state dict (Swin roots under any prefix) or a checkpoint
            dict holding one under ``state_dict`` / ``model``.

    Returns:
        The converted dict; non-Swin keys and checkpoint entries are kept,
        except optimizer / scheduler state (parameter-order dependent).
    """
    return _apply(state_dict, {
        'timm': lambda sub: _timm_root_to_mmseg(sub, merge_shift=1),
        'official': lambda sub: _timm_root_to_mmseg(sub, merge_shift=0),
    }, 'mmseg')


def swin_mmseg_to_timm(state_dict: Mapping) -> Dict:
    """mmseg Swin weights → timm layout (the inverse of the above).

    Per-output norms ``norm{i}`` keep their names, which is ``SKGESwin``'s
    timm layout; a stock timm ``SwinTransformer`` loads the result with
    ``strict=False`` (they show up as unexpected, the final ``norm`` as
    missing).

    Args:
        state_dict: a state dict or a checkpoint dict (see
            :func:`swin_timm_to_mmseg`).

    Returns:
        The converted dict.
    """
    return _apply(state_dict, {'mmseg': _mmseg_root_to_timm}, 'timm')


def swin_official_to_timm(state_dict: Mapping) -> Dict:
    """Official microsoft/Swin-Transformer keys → timm 1.x keys.

    Shifts ``layers.{i}.downsample`` to ``layers.{i+1}.downsample`` (no
    channel re-order: official and timm share it) and drops ``head.*``,
    ``attn_mask`` and ``relative_position_index``.
    """
    def convert(sub: Dict[str, torch.Tensor]) -> Dict[str, torch.Tensor]:
        out = OrderedDict()
        for key, value in sub.items():
            if (key.startswith('head.') or
                    key.endswith(('relative_position_index', 'attn_mask'))):
                continue
            m = _MERGE_KEY.match(key)
            out[f'layers.{int(m.group(1)) + 1}.downsample.{m.group(2)}'
                if m else key] = value
        return out

    return _apply(state_dict, {'official': convert}, 'timm')
