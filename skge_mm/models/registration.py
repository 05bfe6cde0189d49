"""Importing this module registers every model component (backbones,
necks, heads, losses and MGN, the SDC view transform, the data
preprocessor, the ``SKGEDriver`` segmentor) into mmseg's ``MODELS``.

It is what building a driver needs (``skge_mm.apis.build_driver``);
:mod:`skge_mm.registration` imports it with the datasets, hooks, metrics
and visualizers. The mmcv-lite stand-in comes from the finder that
``import skge_mm`` installs.
"""
from . import view_transforms  # noqa: F401
from . import (backbones, data_preprocessors, heads, losses,  # noqa: F401
               necks, segmentors, utils)
