"""In-distribution parity inputs: frames of a config's own val / test split.

A trained network is only accurate, and only numerically tame, on the kind
of frame it was trained for: on uniform-noise RGB its features can grow by
orders of magnitude, and float32 rounding differences with them. The ONNX
parity check therefore judges the export on real frames of the config's
validation (or test) split, run through the config's pipeline and the
model's data preprocessor exactly as in validation (docs/deployment.md#parity).
"""
import copy
from dataclasses import dataclass, field
from typing import Dict, List

import numpy as np
import torch
from mmengine.config import Config
from mmengine.dataset import pseudo_collate
from mmseg.registry import DATASETS
from torch import Tensor, nn

from skge_mm.datasets.carla_io import CarlaDataError
from .errors import ExportInputError
from .export_settings import DEFAULT_FRAMES, PARITY_SPLITS  # noqa: F401


@dataclass
class DrivingFrames:
    """Preprocessed frames of a split, batched at the graph's batch size.

    Attributes:
        batches: the model's tensor-mode inputs per batch: ``rgb [B, 3, H,
            W]`` (normalised by the data preprocessor), ``depth [B, 1, H,
            W]`` (m), ``target_point [B, 2]`` (m, ego frame), ``speed [B]``
            (m/s) and, for a LiDAR SDC, ``lidar [B, 2, G, G]``; float32 CPU.
        names: ``'<town>/<route>/<frame>'`` of every frame, in batch order.
        source: where they come from, e.g. ``'val split
            (SyntheticCarlaDataset, data/synthetic_carla: Synth05_tiny)'``.
    """

    batches: List[Dict[str, Tensor]] = field(default_factory=list)
    names: List[str] = field(default_factory=list)
    source: str = ''

    @property
    def image_size(self) -> tuple:
        """``(H, W)`` of the camera crop, pixels."""
        return tuple(self.batches[0]['rgb'].shape[-2:])


def frame_indices(length: int, count: int) -> List[int]:
    """``count`` indices spread evenly over ``0 .. length - 1`` (repeating
    when the split has fewer frames than asked)."""
    if count <= length:
        return [int(i) for i in np.linspace(0, length - 1, count).round()]
    return [i % length for i in range(count)]


def _one_line(err: Exception) -> str:
    return ' '.join(str(err).split())[:400]


def _frame_name(meta: dict) -> str:
    parts = [meta.get(k) for k in ('town', 'route', 'frame')]
    return '/'.join(str(p) for p in parts if p is not None) or '?'


def driving_frames(cfg: Config,
                   driver: nn.Module,
                   input_names: List[str],
                   split: str = 'val',
                   num_frames: int = DEFAULT_FRAMES,
                   batch_size: int = 1,
                   config_name: str = 'config') -> DrivingFrames:
    """Load ``num_frames`` frames of a split as the model's tensor inputs.

    The split's dataset is built from ``cfg.<split>_dataloader.dataset``
    as configured (the built-in synthetic world generates itself on first
    use; a real dataset must be where ``data_root`` says,
    docs/data.md#dataset-layout). Frames are spread evenly over the split,
    rounded up to whole batches, collated with ``pseudo_collate`` and run
    through ``driver.data_preprocessor`` in eval mode.

    Args:
        cfg: the loaded config (the default scope already set).
        driver: the ``SKGEDriver`` whose data preprocessor normalises.
        input_names: the graph's inputs, e.g. ``('rgb', 'depth',
            'target_point', 'speed')``.
        split: ``'val'`` or ``'test'``.
        num_frames: frames to load (>= 1).
        batch_size: the graph's static batch.
        config_name: the config file, for messages.

    Raises:
        ExportInputError: the split is not configured, its dataset cannot
            be built or is empty, or it lacks an input the model takes; the
            message names the config field.
    """
    if split not in PARITY_SPLITS:
        raise ValueError(f'driving_frames: split must be one of '
                         f'{PARITY_SPLITS}, got {split!r}')
    if num_frames < 1 or batch_size < 1:
        raise ValueError('driving_frames: num_frames and batch_size must be '
                         '>= 1')
    key = f'{split}_dataloader'
    loader = cfg.get(key)
    if not loader or 'dataset' not in loader:
        raise ExportInputError(f'{config_name}: {key}.dataset',
                               'not in the config (use --split val or test)')
    where = f'{config_name}: {key}.dataset'
    dataset_cfg = copy.deepcopy(loader['dataset'])
    try:
        dataset = DATASETS.build(dataset_cfg)
        length = len(dataset)
    except CarlaDataError as err:  # names the file and field itself
        raise ExportInputError(where, _one_line(err)) from None
    except Exception as err:  # a bad path, a bad field
        raise ExportInputError(where, f'cannot be built ({type(err).__name__}'
                               f': {_one_line(err)})') from None
    root = dataset_cfg.get('data_root', '')
    routes = dataset_cfg.get('routes', [])
    routes = ', '.join([routes] if isinstance(routes, str) else routes)
    if length == 0:
        raise ExportInputError(
            where, f'no frames under data_root {root!r} (routes {routes}); '
            'see docs/data.md#dataset-layout')
    num_batches = -(-num_frames // batch_size)
    indices = frame_indices(length, num_batches * batch_size)
    frames = DrivingFrames(source=f'{split} split ({dataset_cfg["type"]}, '
                           f'{root}: {routes})')
    preprocessor = driver.data_preprocessor
    for start in range(0, len(indices), batch_size):
        items = []
        for idx in indices[start:start + batch_size]:
            try:
                items.append(dataset[idx])
            except Exception as err:
                raise ExportInputError(f'{where}: frame {idx}',
                                       _one_line(err)) from None
        with torch.no_grad():
            data = preprocessor(pseudo_collate(items), False)
        inputs = data['inputs']
        missing = [name for name in input_names if name not in inputs]
        if missing:
            raise ExportInputError(
                f'{where}.pipeline', f'gives no {", ".join(missing)}, which '
                f'{type(driver).__name__} takes')
        batch = {name: inputs[name].detach().float().cpu()
                 for name in input_names}
        frames.batches.append(batch)
        frames.names.extend(_frame_name(s.metainfo)
                            for s in data['data_samples'])
    return frames
