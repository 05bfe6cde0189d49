"""Build the driving model from an mmengine config and load its weights."""
from typing import Optional

import torch
from mmengine.config import Config
from mmengine.logging import print_log
from mmengine.registry import init_default_scope
from mmseg.registry import MODELS

from skge_mm.engine.checkpoint_loading import load_checkpoint_strict

WARNING = 30


def default_device() -> str:
    """``'cuda'`` when a GPU is visible, else ``'cpu'``."""
    return 'cuda' if torch.cuda.is_available() else 'cpu'


def depth_rounding_of(config: str) -> str:
    """The ``rounding`` of ``LoadCarlaDepth`` in the config's evaluation
    pipeline (``'float32'`` when it sets none), so that the agent decodes
    the depth camera exactly as the model saw depth in training."""
    cfg = Config.fromfile(config)
    for split in ('test_dataloader', 'val_dataloader', 'train_dataloader'):
        pipeline = cfg.get(split, {}).get('dataset', {}).get('pipeline', [])
        for step in pipeline:
            if step.get('type') == 'LoadCarlaDepth':
                return step.get('rounding', 'float32')
    return 'float32'


def build_driving_model(config: str, checkpoint: Optional[str] = None,
                        device: Optional[str] = None) -> torch.nn.Module:
    """``MODELS.build(cfg.model)``, weights loaded, in eval mode on device.

    The checkpoint is loaded ``weights_only`` and strictly
    (``load_checkpoint_strict``): a checkpoint of another architecture fails
    with ``CheckpointLoadError`` naming the first mismatched keys instead of
    driving with random layers.

    Args:
        config: mmengine config file with a ``model`` dict.
        checkpoint: weights file; None keeps the random init (logged).
        device: torch device, default :func:`default_device`.
    """
    cfg = Config.fromfile(config)
    if 'model' not in cfg:
        raise KeyError(f"{config}: field 'model' is missing")
    init_default_scope(cfg.get('default_scope', 'mmseg'))
    model = MODELS.build(cfg.model)
    if checkpoint is None:
        print_log(f'SKGEAgent: no checkpoint given for {config}; driving '
                  'with randomly initialised weights', 'current',
                  level=WARNING)
    else:
        load_checkpoint_strict(model, checkpoint, owner=config)
    return model.to(device or default_device()).eval()
