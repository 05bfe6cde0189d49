"""skge_mm.models."""
from . import view_transforms  # noqa: F401
from . import (backbones, data_preprocessors, heads, losses,  # noqa: F401
               necks, segmentors, utils)
