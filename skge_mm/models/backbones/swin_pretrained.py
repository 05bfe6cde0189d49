"""Load timm / official / mmseg Swin weights into ``SKGESwin``: a local
checkpoint, a URL (torch hub cache) or a timm model name (HF hub cache).

Everything is brought to the timm layout first, adapted there once (input
channels with ``timm.models.adapt_input_conv``, relative-position tables with
timm's BEiT-style ``resize_rel_pos_bias_table``) and only then converted to
the target layout, so both impls receive identical tensors (mmseg's own
bicubic table resize differs from timm's by up to 1.4;
docs/cross_library.md#weight-conversion).
"""
import os
from typing import Dict, Optional

import torch
from mmengine.logging import print_log
from timm.layers import resize_rel_pos_bias_table
from timm.models import adapt_input_conv
from torch import nn

from skge_mm.utils.safe_checkpoint_load import safe_torch_load
from ..utils.pretrained_download import (load_timm_state_dict,
                                         load_url_state_dict)
from ..utils.swin_convert import (find_swin_roots, swin_mmseg_to_timm,
                                  swin_official_to_timm, swin_timm_to_mmseg)

_TABLE = 'relative_position_bias_table'
_PATCH = 'patch_embed.proj.weight'


def _unwrap(checkpoint: Dict, filename: str) -> Dict[str, torch.Tensor]:
    for holder in ('state_dict', 'model'):
        if isinstance(checkpoint.get(holder), dict):
            return checkpoint[holder]
    if not all(isinstance(v, torch.Tensor) for v in checkpoint.values()):
        raise ValueError(f'{filename}: neither a state dict nor a checkpoint '
                         'holding one under "state_dict" / "model"')
    return checkpoint


def _select_root(state_dict: Dict[str, torch.Tensor], filename: str,
                 prefix: Optional[str]) -> Dict[str, torch.Tensor]:
    """Keys of the one Swin model in the file, with its prefix removed."""
    roots = sorted(r for r in find_swin_roots(state_dict)
                   if r.startswith(prefix or ''))
    if len(roots) != 1:
        raise ValueError(
            f'{filename}: expected one Swin model under prefix '
            f'{prefix or ""!r}, found roots {roots or "none"} (keys ending in '
            f'{_PATCH!r} or "patch_embed.projection.weight"); set '
            'init_cfg["prefix"] to pick one')
    sub = {k[len(roots[0]):]: v for k, v in state_dict.items()
           if k.startswith(roots[0])}
    return sub


def _to_timm_layout(sub: Dict[str, torch.Tensor]) -> Dict[str, torch.Tensor]:
    fmt = find_swin_roots(sub)['']
    if fmt == 'mmseg':
        sub = swin_mmseg_to_timm(sub)
    elif fmt == 'official':
        sub = swin_official_to_timm(sub)
    drop = ('head.', )
    sub = {k: v for k, v in sub.items() if not k.startswith(drop)
           and not k.endswith(('relative_position_index', 'attn_mask'))}
    if 'norm.weight' in sub:  # final norm of a plain model → last out norm
        last = max(int(k.split('.')[1]) for k in sub
                   if k.startswith('layers.'))
        for name in ('weight', 'bias'):
            sub[f'norm{last}.{name}'] = sub.pop(f'norm.{name}')
    return sub


def _adapt(sub: Dict[str, torch.Tensor], in_channels: int, window_size: int,
           filename: str) -> None:
    """Adapt the patch embedding and rel-pos tables in place (timm keys)."""
    weight = sub[_PATCH]
    if weight.shape[1] != in_channels:
        sub[_PATCH] = adapt_input_conv(in_channels, weight,
                                       base_chans=weight.shape[1])
        print_log(f'{filename}: adapted {_PATCH} from {weight.shape[1]} to '
                  f'{in_channels} input channels', logger='current')
    side = 2 * window_size - 1
    resized = 0
    for key in [k for k in sub if k.endswith(_TABLE)]:
        table = sub[key]
        if table.shape[0] != side * side:
            sub[key] = resize_rel_pos_bias_table(
                table, new_window_size=(window_size, window_size),
                new_bias_shape=(side * side, table.shape[1]))
            resized += 1
    if resized:
        print_log(f'{filename}: resized {resized} relative-position tables '
                  f'to window {window_size}', logger='current')


#: ``SKGESwin(pretrained=True)``: timm's default ImageNet tag per arch
TIMM_DEFAULT_NAMES = {arch: f'swin_{arch}_patch4_window7_224'
                      for arch in ('tiny', 'small', 'base', 'large')}


def is_url(name: str) -> bool:
    """An http(s) URL (rather than a local file or a timm name)."""
    return name.startswith(('http://', 'https://'))


def fetch_swin_weights(pretrained: str) -> Dict[str, torch.Tensor]:
    """The state dict ``pretrained`` names: a URL (downloaded into the torch
    hub cache), else a local file if one exists there or the name looks like
    a path, else a timm model name (timm's download into the HF hub cache).

    Raises:
        FileNotFoundError: a path that does not exist.
        ValueError: neither a file nor a known timm model name.
        skge_mm.models.utils.pretrained_download.PretrainedUnavailableError:
            offline and not cached (the message names the file and where).
    """
    if is_url(pretrained):
        return load_url_state_dict(pretrained, 'SKGESwin')
    path_like = (os.sep in pretrained or pretrained.endswith(
        ('.pth', '.pt', '.bin', '.safetensors')))
    if os.path.isfile(pretrained) or path_like:
        if pretrained.endswith('.safetensors'):
            if not os.path.isfile(pretrained):
                raise FileNotFoundError(f'{pretrained} can not be found.')
            from safetensors.torch import load_file
            return load_file(pretrained, device='cpu')
        return _unwrap(safe_torch_load(pretrained, 'cpu'), pretrained)
    return load_timm_state_dict(pretrained, 'SKGESwin')


def load_swin_checkpoint(swin: nn.Module, filename: str, in_channels: int,
                         window_size: int,
                         prefix: Optional[str] = None) -> None:
    """Load ``filename`` into ``swin`` (a ``TimmSwinStages`` or
    ``MMSegSwinStages``), logging missing and unexpected keys.

    Args:
        swin: the library model inside ``SKGESwin``; its ``layout``
            (``'timm'`` or ``'mmseg'``) is the key layout loaded.
        filename: local checkpoint (timm, official or mmseg format; a plain
            state dict or one under ``state_dict`` / ``model``).
        in_channels: the model's input channels.
        window_size: the model's window.
        prefix: key prefix of the Swin model in the file; found automatically
            when the file holds exactly one.

    Raises:
        ValueError: no (or several) Swin models in the file, or tensors whose
            shapes do not fit (named with the file and keys).
    """
    load_swin_state_dict(
        swin, _unwrap(safe_torch_load(filename, 'cpu'), filename), filename,
        in_channels, window_size, prefix)


def load_swin_state_dict(swin: nn.Module, state_dict: Dict[str, torch.Tensor],
                         source: str, in_channels: int, window_size: int,
                         prefix: Optional[str] = None) -> None:
    """Load the one Swin model in ``state_dict`` into ``swin``.

    Same as :func:`load_swin_checkpoint` for weights already in memory;
    ``source`` (a file, URL or timm name) names them in messages.
    """
    filename = source
    sub = _select_root(state_dict, filename, prefix)
    sub = _to_timm_layout(sub)
    _adapt(sub, in_channels, window_size, filename)
    layout = swin.layout
    if layout == 'mmseg':
        sub = swin_timm_to_mmseg(sub)
    own = swin.state_dict()
    wrong = [f'{k}: file {tuple(v.shape)} vs model {tuple(own[k].shape)}'
             for k, v in sub.items() if k in own and v.shape != own[k].shape]
    if wrong:
        raise ValueError(f'{filename}: shape mismatch for '
                         + '; '.join(wrong))
    missing, unexpected = swin.load_state_dict(sub, strict=False)
    print_log(f'Loaded Swin weights from {filename} ({layout} layout); '
              f'missing: {missing or "none"}; unexpected: '
              f'{unexpected or "none"}', logger='current')
