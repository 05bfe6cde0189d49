"""Importing this module registers every skge_mm component.

Models, datasets, transforms, hooks, metrics and visualizers go into
mmsegmentation's registries (scope ``mmseg``). Configs import it through
``custom_imports = dict(imports=['skge_mm.registration'])`` (set in
``configs/_base_/default_runtime.py``); code that builds from the
registries without a config imports it first. The package ``__init__``
files import lazily, so the modules that register are named here.
"""
from .utils.env_check import check_mmcv_version
from .utils.mmcv_ext_fallback import install_mmcv_ext_standin

install_mmcv_ext_standin()  # must run before anything imports mmseg
check_mmcv_version()

from .datasets import carla_transfuser_dataset  # noqa: E402,F401
from .datasets import synthetic_carla_dataset  # noqa: E402,F401
from .datasets import transforms  # noqa: E402,F401
from .engine import hooks, rng_state  # noqa: E402,F401
from .evaluation.metrics import driving_metric  # noqa: E402,F401
from .evaluation.metrics import driving_score  # noqa: E402,F401
from .models import registration as model_registration  # noqa: E402,F401
from .testing import toy_driving  # noqa: E402,F401
from .utils.safe_checkpoint_load import \
    register_numpy_safe_globals  # noqa: E402
from .visualization import optional_tensorboard  # noqa: E402,F401

register_numpy_safe_globals()
