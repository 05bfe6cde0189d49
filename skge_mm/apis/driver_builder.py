"""Build a trained driver outside training: the one builder.

:func:`build_driver` is what the agent, the model server, the closed-loop
runner, the ONNX export, the benchmarks, the cross-library check, the
visualiser and the checkpoint converter call: ``MODELS.build(cfg.model)``
from an mmengine config (``--cfg-options`` and a Swin window override
applied), weights loaded strictly and ``weights_only``, eval mode, on the
device. An ``SKGEDriver`` takes ``rgb [B, 3, H, W]`` (normalised), ``depth
[B, 1, H, W]`` (metres), ``target_point [B, 2]`` (metres, ego frame: +x
right, -y forward) and ``speed [B]`` (m/s).
"""
from typing import Any, Dict, Optional

from mmengine.logging import print_log

from skge_mm.utils import cli

#: mmengine's WARNING level, for :func:`print_log`
WARNING = 30


class DriverConfigError(cli.CLIError, ValueError):
    """A config that cannot give a driver: ``<file>: <field>: <what>``."""


def default_device() -> str:
    """``'cuda'`` when a GPU is visible, else ``'cpu'``."""
    import torch
    return 'cuda' if torch.cuda.is_available() else 'cpu'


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


def load_model_config(config: str, window_size: Optional[int] = None,
                      cfg_options: Optional[dict] = None,
                      cfg: Any = None) -> Dict:
    """The ``model`` dict of a config file, the registries ready.

    Args:
        config: mmengine config file with a ``model`` dict.
        window_size: if given, the window of every ``SKGESwin`` in it.
        cfg_options: ``--cfg-options`` merged into the config first.
        cfg: the config already read from ``config`` (``cfg_options``
            merged), so that a caller that needs it too reads it once.

    Raises:
        CLIError: no such or an unreadable config, no ``model``, or
            ``window_size`` given for a model without ``SKGESwin``; one
            line naming the file and field.
    """
    from mmengine.registry import init_default_scope

    import skge_mm.models.registration  # noqa: F401  (registers MODELS)
    if cfg is None:
        cfg = cli.load_config(config, cfg_options)
    if 'model' not in cfg:
        raise DriverConfigError(f'{config}: model', 'not in the config')
    init_default_scope(cfg.get('default_scope', 'mmseg'))
    model = cfg.model.to_dict()
    if window_size is not None and not set_swin_window(model, window_size):
        raise DriverConfigError(
            f'{config}: model', f'window size {window_size} given, but the '
            'model holds no SKGESwin backbone')
    return model


def build_driver(config: str, checkpoint: Optional[str] = None,
                 device: Optional[str] = None, *,
                 window_size: Optional[int] = None,
                 cfg_options: Optional[dict] = None,
                 cfg: Any = None,
                 seed: Optional[int] = None,
                 tensor_mode: bool = False,
                 quiet: bool = False):
    """``MODELS.build(cfg.model)``, weights loaded, in eval mode on device.

    The checkpoint is loaded ``weights_only`` and strictly
    (``load_checkpoint_strict``): one of another architecture fails with
    ``CheckpointLoadError`` naming the first mismatched keys instead of
    driving with random layers.

    Args:
        config: mmengine config file with a ``model`` dict.
        checkpoint: weights file; None keeps the random initial weights
            (logged as a warning unless ``quiet``).
        device: torch device, default :func:`default_device`.
        window_size: Swin window override (:func:`set_swin_window`).
        cfg_options: ``--cfg-options`` merged into the config.
        cfg: the config already read (see :func:`load_model_config`).
        seed: ``torch.manual_seed(seed)`` before building, so that random
            initial weights are reproducible.
        tensor_mode: refuse a model without ``forward_tensors`` (an
            ``SKGEDriver`` is needed for export and the fast backends).
        quiet: do not warn about random weights.

    Raises:
        CLIError: a config problem (see :func:`load_model_config`), a model
            that cannot be built, or no tensor mode where it is needed.
        CheckpointLoadError: a missing, unsafe or mismatched checkpoint.
    """
    import torch
    from mmseg.registry import MODELS

    from skge_mm.apis.checkpoint_loading import load_checkpoint_strict
    model_cfg = load_model_config(config, window_size, cfg_options, cfg)
    if seed is not None:
        torch.manual_seed(seed)
    with cli.building(config):
        model = MODELS.build(model_cfg)
    if tensor_mode and not hasattr(model, 'forward_tensors'):
        raise DriverConfigError(
            f'{config}: model', f'{type(model).__name__} has no '
            'forward_tensors (an SKGEDriver is needed)')
    if checkpoint is None:
        if not quiet:
            print_log(f'build_driver: no checkpoint given for {config}; '
                      'random initial weights', 'current', level=WARNING)
    else:
        load_checkpoint_strict(model, checkpoint, owner=config)
    return model.to(device or default_device()).eval()


def depth_rounding_of(config: str) -> str:
    """The ``rounding`` of ``LoadCarlaDepth`` in the config's evaluation
    pipeline (``'float32'`` when it sets none), so that the agent decodes
    the depth camera exactly as the model saw depth in training."""
    cfg = cli.load_config(config)
    for split in ('test_dataloader', 'val_dataloader', 'train_dataloader'):
        pipeline = cfg.get(split, {}).get('dataset', {}).get('pipeline', [])
        for step in pipeline:
            if step.get('type') == 'LoadCarlaDepth':
                return step.get('rounding', 'float32')
    return 'float32'
