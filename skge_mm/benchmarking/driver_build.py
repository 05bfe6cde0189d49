"""Build an ``SKGEDriver`` from a config file with random weights,
optionally with another Swin window (benchmarks and the cross-library
check)."""
from typing import Any, Dict, Optional

from mmengine.config import Config
from mmengine.registry import init_default_scope
from mmseg.registry import MODELS
from torch import nn


def set_swin_window(node: Any, window_size: int) -> int:
    """Set ``window_size`` on every ``SKGESwin`` dict inside a config node.

    Args:
        node: a config dict / list (modified in place).
        window_size: the new Swin attention window.

    Returns:
        How many ``SKGESwin`` configs were changed.
    """
    changed = 0
    if isinstance(node, dict):
        if node.get('type') == 'SKGESwin':
            node['window_size'] = window_size
            changed += 1
        for value in node.values():
            changed += set_swin_window(value, window_size)
    elif isinstance(node, (list, tuple)):
        for value in node:
            changed += set_swin_window(value, window_size)
    return changed


def load_model_config(config: str,
                      window_size: Optional[int] = None) -> Dict:
    """The ``model`` dict of a config file, with the Swin window overridden.

    Args:
        config: path of an mmengine config whose ``model`` is an
            ``SKGEDriver``.
        window_size: if given, the window of every ``SKGESwin`` in it.

    Raises:
        ValueError: the config has no ``model``, or ``window_size`` is
            given but the model holds no ``SKGESwin``.
    """
    cfg = Config.fromfile(config)
    if 'model' not in cfg:
        raise ValueError(f'{config}: no "model" field')
    init_default_scope(cfg.get('default_scope', 'mmseg'))
    model = cfg.model.to_dict()
    if window_size is not None and not set_swin_window(model, window_size):
        raise ValueError(f'{config}: --window-size {window_size} given but '
                         f'model holds no SKGESwin backbone')
    return model


def build_driver(config: str, window_size: Optional[int] = None) -> nn.Module:
    """Build the config's model with random weights (no checkpoint loaded).

    Args:
        config: config file path.
        window_size: optional Swin window override (see
            :func:`load_model_config`).

    Returns:
        The model in eval mode, on the CPU, float32.
    """
    return MODELS.build(load_model_config(config, window_size)).eval()
