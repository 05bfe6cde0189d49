"""ImageNet weights through the libraries' own download and cache.

* torchvision weights and plain URLs go through ``torch.hub``: the file is
  cached as ``$TORCH_HOME/hub/checkpoints/<file name of the URL>`` (default
  ``~/.cache/torch/hub/checkpoints``) and read with ``weights_only=True``.
* timm names (``'swin_tiny_patch4_window7_224'``, with or without a
  ``.tag``) go through ``timm.create_model(pretrained=True)``, which reads the
  Hugging Face hub cache (``$HF_HUB_CACHE``, default
  ``~/.cache/huggingface/hub``) and downloads into it when online.

Offline, a missing file raises :class:`PretrainedUnavailableError` naming the
file to place and where (docs/get_started.md).
"""
import os
import pickle
from functools import partial
from typing import Callable, Dict, Optional
from urllib.parse import urlparse

import torch

from skge_mm.utils.safe_checkpoint_load import UnsafeCheckpointError


class PretrainedUnavailableError(OSError):
    """Pretrained weights are neither cached nor downloadable."""


def torch_hub_cache_file(url: str) -> str:
    """Where ``torch.hub`` keeps the download of ``url``."""
    name = os.path.basename(urlparse(url).path)
    return os.path.join(torch.hub.get_dir(), 'checkpoints', name)


def load_url_state_dict(
    url: str,
    owner: str,
    fetch: Optional[Callable[..., Dict[str, torch.Tensor]]] = None
) -> Dict[str, torch.Tensor]:
    """State dict at ``url``, from the torch hub cache or downloaded into it.

    Args:
        url: http(s) URL of a ``torch.save`` file.
        owner: who asks (for messages), e.g. ``'X13EfficientNet'``.
        fetch: the loader, called with ``map_location``, ``progress`` and
            ``weights_only`` (a torchvision ``Weights.get_state_dict``);
            default ``torch.hub.load_state_dict_from_url`` on ``url``.

    Raises:
        PretrainedUnavailableError: not cached and the download failed.
        UnsafeCheckpointError: the file is a pickle that would run code.
    """
    cached = torch_hub_cache_file(url)
    if fetch is None:
        fetch = partial(torch.hub.load_state_dict_from_url, url)
    try:
        return fetch(map_location='cpu', progress=True, weights_only=True)
    except pickle.UnpicklingError as exc:
        raise UnsafeCheckpointError(
            cached, f'refused ({owner}): its pickle needs objects outside '
            f'the weights-only allow-list ({exc})') from None
    except OSError as exc:
        if os.path.isfile(cached):
            raise
        raise PretrainedUnavailableError(
            f'{owner}: cannot download {url} ({type(exc).__name__}: {exc}); '
            f'offline, place that file at {cached} (torch hub cache, '
            '$TORCH_HOME/hub/checkpoints)') from None


def _timm_hub_file(name: str) -> str:
    """Where the HF hub cache keeps timm's weights of ``name``."""
    from huggingface_hub import constants
    from timm.models import get_pretrained_cfg
    cfg = get_pretrained_cfg(name)
    hub_id = getattr(cfg, 'hf_hub_id', None) if cfg is not None else None
    if not hub_id:
        url = getattr(cfg, 'url', None) if cfg is not None else None
        return (torch_hub_cache_file(url) if url else
                f'(timm has no weights for {name!r})')
    folder = 'models--' + hub_id.replace('/', '--')
    return os.path.join(constants.HF_HUB_CACHE, folder, 'snapshots',
                        '<revision>', 'model.safetensors') + (
        f' (Hugging Face repo {hub_id}; "hf download {hub_id} '
        'model.safetensors" fills the cache, or pass the downloaded file '
        'as pretrained=<local path>)')


def load_timm_state_dict(name: str, owner: str) -> Dict[str, torch.Tensor]:
    """timm's pretrained weights of model ``name`` (timm layout, no head).

    Args:
        name: a timm model name, optionally with a pretrained tag
            (``'swin_tiny_patch4_window7_224.ms_in1k'``).
        owner: who asks (for messages).

    Raises:
        ValueError: timm knows no such model.
        PretrainedUnavailableError: not cached and the download failed.
    """
    import timm
    base = name.split('.', 1)[0]
    if not timm.is_model(base):
        raise ValueError(f'{owner}: pretrained={name!r} is neither a local '
                         'file, a URL nor a timm model name')
    try:
        model = timm.create_model(name, pretrained=True, num_classes=0)
    except OSError as exc:
        raise PretrainedUnavailableError(
            f'{owner}: cannot load timm weights {name!r} '
            f'({type(exc).__name__}: {str(exc).splitlines()[0]}); offline, '
            f'place the file at {_timm_hub_file(name)}') from None
    return model.state_dict()
