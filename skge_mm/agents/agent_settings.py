"""What ``SKGEAgent.setup`` reads: an agent JSON or an mmengine config."""
import json
import os
import os.path as osp
from dataclasses import dataclass, field, fields
from typing import Optional, Tuple

from mmengine.config import Config

from skge_mm.apis.backend_names import INFERENCE_BACKENDS
from .control_fusion import DEFAULT_FUSION_MODE, FUSION_MODES, X13_LWS

#: environment variable x13's agent reads the fusion mode from
CONTROL_OPTION_ENV = 'CONTROL_OPTION'


@dataclass
class AgentSettings:
    """Settings of :class:`SKGEAgent` (x13's values by default).

    Attributes:
        config: mmengine config file holding ``model``.
        checkpoint: weights file, None for random weights (smoke tests).
        control_option: fusion mode, one of ``FUSION_MODES``.
        lws: MGN weights [wp, steer, throttle, brake] for cw_pid / cw_mlp.
        min_act_thrt: throttle at which an agent counts as driving (0.2).
        max_throttle: throttle ceiling (0.75).
        clip_delta: largest speed error fed to the speed PID, m/s (0.25).
        route_min_distance: route node reached within this, metres (4.0).
        route_max_distance: route look-ahead, metres (50.0).
        crop_size: centre-crop side, pixels (256).
        nan_compass_to_zero: the sensor decoder's NaN compass → 0 (x13's
            agent: no guard); the agent itself brakes on a tick with a NaN
            compass either way (its fail-safe, docs/reliability.md#bad-input).
        device: torch device, default ``cuda`` when available else ``cpu``.
        backend: how the model runs, one of ``INFERENCE_BACKENDS``:
            ``'eager'`` (default), ``'compile'`` (torch.compile +
            channels-last) or ``'onnx'`` (ONNX Runtime on
            :attr:`onnx_path`); a non-eager backend must pass a start-up
            parity check against eager (docs/carla.md#inference-backends).
        onnx_path: the ``.onnx`` file of ``tools/export_onnx.py`` for
            ``backend='onnx'`` (exported from the same checkpoint).
        save_path: folder of the per-tick drive recordings (one sub-folder
            per route, docs/carla.md#drive-recordings); None (default)
            records nothing.
    """

    config: str
    checkpoint: Optional[str] = None
    control_option: str = DEFAULT_FUSION_MODE
    lws: Tuple[float, ...] = field(default=X13_LWS)
    min_act_thrt: float = 0.2
    max_throttle: float = 0.75
    clip_delta: float = 0.25
    route_min_distance: float = 4.0
    route_max_distance: float = 50.0
    crop_size: int = 256
    nan_compass_to_zero: bool = True
    device: Optional[str] = None
    backend: str = 'eager'
    onnx_path: Optional[str] = None
    save_path: Optional[str] = None

    def __post_init__(self) -> None:
        if self.control_option not in FUSION_MODES:
            raise ValueError(f'agent settings: control_option '
                             f'{self.control_option!r} is not one of '
                             f'{FUSION_MODES}')
        if self.backend not in INFERENCE_BACKENDS:
            raise ValueError(f'agent settings: backend {self.backend!r} is '
                             f'not one of {INFERENCE_BACKENDS} '
                             '(docs/carla.md#inference-backends)')
        if self.backend == 'onnx' and not self.onnx_path:
            raise ValueError("agent settings: onnx_path: not set; backend "
                             "'onnx' needs the file tools/export_onnx.py "
                             'writes (docs/carla.md#inference-backends)')
        self.lws = tuple(float(w) for w in self.lws)


def _checked(values: dict, source: str) -> dict:
    known = {f.name for f in fields(AgentSettings)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f'{source}: unknown agent setting(s) {unknown}; '
                         f'known: {sorted(known)}')
    return values


def _resolve(path: Optional[str], base_dir: str) -> Optional[str]:
    if path is None or osp.isabs(path):
        return path
    return osp.join(base_dir, path)


def load_agent_settings(path: str) -> AgentSettings:
    """Read the file the leaderboard passes as ``--agent-config``.

    - ``*.json``: ``{"config": ..., "checkpoint": ..., <other settings>}``;
      relative paths (``config``, ``checkpoint``, ``onnx_path``,
      ``save_path``) are taken
      from the JSON file's folder.
    - ``*.py``: an mmengine config with ``model``; settings from its
      optional ``agent = dict(...)``, checkpoint from ``agent.checkpoint``
      or else ``load_from``.

    The environment variable ``CONTROL_OPTION`` (as in x13) overrides
    ``control_option``.

    Raises:
        FileNotFoundError: the file (or a file it names) does not exist.
        ValueError: unknown setting, bad value or wrong file type.
    """
    if not osp.isfile(path):
        raise FileNotFoundError(f'agent config {path!r} does not exist')
    base_dir = osp.dirname(osp.abspath(path))
    if path.endswith('.json'):
        with open(path, 'r') as f:
            values = _checked(json.load(f), path)
        if 'config' not in values:
            raise ValueError(f"{path}: field 'config' (the model's mmengine "
                             'config) is missing')
        values['config'] = _resolve(values['config'], base_dir)
        values['checkpoint'] = _resolve(values.get('checkpoint'), base_dir)
        values['onnx_path'] = _resolve(values.get('onnx_path'), base_dir)
        values['save_path'] = _resolve(values.get('save_path'), base_dir)
    elif path.endswith('.py'):
        cfg = Config.fromfile(path)
        values = _checked(dict(cfg.get('agent', None) or {}), f'{path} agent')
        values['config'] = path
        values.setdefault('checkpoint', cfg.get('load_from', None))
    else:
        raise ValueError(f'agent config {path!r}: expected a .json agent '
                         'file or a .py mmengine config')
    if os.environ.get(CONTROL_OPTION_ENV):
        values['control_option'] = os.environ[CONTROL_OPTION_ENV]
    for key in ('config', 'checkpoint', 'onnx_path'):
        if values.get(key) is not None and not osp.isfile(values[key]):
            raise FileNotFoundError(f'{path}: field {key!r}: file '
                                    f'{values[key]!r} does not exist')
    return AgentSettings(**values)
