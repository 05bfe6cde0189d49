"""Panels of model predictions: the SDC grid rebuilt, the picture, its name."""
from typing import Optional

import numpy as np
import torch
from mmengine.model import is_model_wrapper
from torch import Tensor, nn

from skge_mm.structures import DrivingDataSample
from skge_mm.utils.path_names import safe_name
from .driving_panel import draw_driving_panel


def sdc_of(model: nn.Module) -> Optional[nn.Module]:
    """The ``sdc`` module of a (possibly wrapped) model, or None."""
    if is_model_wrapper(model):
        model = model.module
    return getattr(model, 'sdc', None)


def prediction_bev(model: nn.Module,
                   sample: DrivingDataSample,
                   depth: Tensor,
                   lidar: Optional[Tensor] = None) -> Optional[Tensor]:
    """Recompute the BEV grid the model fed to its BEV encoder.

    Predict-mode data samples do not carry the grid, but it is a pure,
    parameter-free function of the model's own seg prediction and the depth
    (``model.sdc(pred_seg, depth[, lidar])``), so running the SDC alone on
    one sample gives exactly the same grid for a few milliseconds instead of
    a second full forward pass.

    Args:
        model: the driving model (or a wrapper around it) with an ``sdc``
            module (:class:`~skge_mm.models.view_transforms.SDCBEV`).
        sample: predict-mode data sample holding ``pred_seg [23, H, W]``.
        depth: ``[1, H, W]`` (or ``[H, W]``) depth of that sample, metres.
        lidar: ``[2, G, G]`` LiDAR histogram, needed when the SDC was built
            ``with_lidar``.

    Returns:
        float ``[C, G, G]`` grid on the CPU, or None when the model has no
        ``sdc`` module or the sample no ``pred_seg``.
    """
    sdc = sdc_of(model)
    if sdc is None or 'pred_seg' not in sample:
        return None
    seg = sample.pred_seg.detach().cpu()[None].float()
    depth = torch.as_tensor(depth).detach().cpu().float().reshape(
        1, 1, *seg.shape[-2:])
    if lidar is not None and getattr(sdc, 'with_lidar', False):
        lidar = torch.as_tensor(lidar).detach().cpu().float()[None]
    else:
        lidar = None
    with torch.no_grad():
        return sdc(seg, depth, lidar)[0]


def prediction_panel(model: nn.Module, sample: DrivingDataSample,
                     inputs: dict) -> np.ndarray:
    """The driving panel of one prediction and the inputs it came from.

    Args:
        model: the model that predicted ``sample`` (its ``sdc`` gives the
            BEV grid and its coverage).
        sample: predict-mode data sample.
        inputs: that sample's raw inputs: ``rgb`` uint8 ``[3, H, W]``,
            ``depth [1, H, W]`` metres, optional ``lidar [2, G, G]``.

    Returns:
        uint8 RGB picture (:func:`~.driving_panel.draw_driving_panel`).
    """
    for key in ('rgb', 'depth'):
        if key not in inputs:
            raise KeyError(f'prediction_panel: the inputs of '
                           f'{panel_file_name(0, sample)} have no {key!r}')
    grid = prediction_bev(model, sample, inputs['depth'], inputs.get('lidar'))
    coverage = getattr(sdc_of(model), 'coverage', 64.0)
    return draw_driving_panel(sample, inputs['rgb'], grid,
                              bev_coverage=coverage)


def panel_file_name(index: int, sample: DrivingDataSample) -> str:
    """``<index>_<route>_<frame>.png``, e.g. ``00003_routes_town05-a_41.png``
    (characters other than letters, digits, ``_.-`` become ``-``;
    :func:`~skge_mm.utils.path_names.safe_name`)."""
    meta = sample.metainfo
    return (f'{index:05d}_{safe_name(meta.get("route", ""), "x")}_'
            f'{safe_name(meta.get("frame", ""), "x")}.png')
