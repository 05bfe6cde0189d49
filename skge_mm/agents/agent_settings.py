"""What ``SKGEAgent.setup`` reads: an agent JSON or an mmengine config."""
import json
import math
import numbers
import os
import os.path as osp
from dataclasses import dataclass, field, fields
from typing import Any, Optional, Tuple

from mmengine.config import Config

from skge_mm.apis.backend_names import BACKEND_CHOICES, DEFAULT_BACKEND
from .control_fusion import (DEFAULT_FUSION_MODE, FUSION_MODES,
                             MAX_THROTTLE_CEILING, X13_LWS)

#: environment variable x13's agent reads the fusion mode from
CONTROL_OPTION_ENV = 'CONTROL_OPTION'
#: largest centre crop, pixels: the height of the 400x300 cameras of
#: ``sensor_input.x13_sensor_rig`` (not imported: it would load torch)
MAX_CROP_SIZE = 300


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
            compass either way (its fail-safe,
            docs/reliability.md#agent-fail-safe).
        device: torch device, default ``cuda`` when available else ``cpu``.
        backend: how the model runs, one of ``BACKEND_CHOICES``:
            ``'auto'`` (default: ONNX Runtime, else compile, else eager,
            the first whose start-up parity check passes), ``'eager'``,
            ``'compile'`` (torch.compile + channels-last) or ``'onnx'``
            (ONNX Runtime on :attr:`onnx_path`); a non-eager backend must
            pass a start-up parity check against eager
            (docs/carla.md#inference-backends).
        onnx_path: the ``.onnx`` file of ``tools/export_onnx.py`` for
            ``backend='onnx'`` (exported from the same checkpoint); for
            ``'auto'`` optional (without it ``'auto'`` exports one).
        save_path: folder of the per-tick drive recordings (one sub-folder
            per route, docs/carla.md#drive-recordings); None (default)
            records nothing.

    Every value is checked here, once, wherever the settings come from
    (agent JSON or config, ``tools/serve_agent.py --set``, the closed-loop
    runner): numbers finite, ``max_throttle`` in (0, 0.75] (x13's
    ceiling), ``min_act_thrt`` in [0, max_throttle], ``clip_delta`` and
    ``route_min_distance`` > 0, ``route_max_distance`` >
    ``route_min_distance``, ``crop_size`` an int in [1, 300] (the camera's
    height), ``lws`` 4 numbers >= 0 with ``lws[0] + lws[i] > 0`` (the
    fusion weights' denominators), bools and strings of their type (a
    path may be an ``os.PathLike``: it is kept as ``str``)
    (docs/reliability.md#agent-fail-safe).

    Raises:
        ValueError: ``agent settings: <field>: <what>``, one line.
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
    backend: str = DEFAULT_BACKEND
    onnx_path: Optional[str] = None
    save_path: Optional[str] = None

    def __post_init__(self) -> None:
        for name in ('config', 'checkpoint', 'onnx_path', 'save_path'):
            value = getattr(self, name)
            if isinstance(value, os.PathLike):
                setattr(self, name, os.fspath(value))
            _text(self, name, optional=name != 'config')
        _text(self, 'device', optional=True)
        _text(self, 'control_option')
        _text(self, 'backend')
        if self.control_option not in FUSION_MODES:
            raise ValueError(f'agent settings: control_option '
                             f'{self.control_option!r} is not one of '
                             f'{FUSION_MODES}')
        if self.backend not in BACKEND_CHOICES:
            raise ValueError(f'agent settings: backend {self.backend!r} is '
                             f'not one of {BACKEND_CHOICES} '
                             '(docs/carla.md#inference-backends)')
        if self.backend == 'onnx' and not self.onnx_path:
            raise ValueError("agent settings: onnx_path: not set; backend "
                             "'onnx' needs the file tools/export_onnx.py "
                             'writes (docs/carla.md#inference-backends)')
        if not isinstance(self.nan_compass_to_zero, bool):
            _refuse('nan_compass_to_zero', self.nan_compass_to_zero,
                    'is not true or false')
        self.max_throttle = _number(
            'max_throttle', self.max_throttle,
            lambda v: 0 < v <= MAX_THROTTLE_CEILING,
            f'is outside (0, {MAX_THROTTLE_CEILING:g}] '
            f"({MAX_THROTTLE_CEILING:g} is x13's throttle ceiling)")
        self.min_act_thrt = _number(
            'min_act_thrt', self.min_act_thrt,
            lambda v: 0 <= v <= self.max_throttle,
            f'is outside [0, max_throttle {self.max_throttle:g}] (a '
            'controller drives from this throttle on)')
        self.clip_delta = _number('clip_delta', self.clip_delta,
                                  lambda v: v > 0, 'must be > 0 m/s')
        self.route_min_distance = _number(
            'route_min_distance', self.route_min_distance, lambda v: v > 0,
            'must be > 0 m')
        self.route_max_distance = _number(
            'route_max_distance', self.route_max_distance,
            lambda v: v > self.route_min_distance,
            f'must be > route_min_distance ({self.route_min_distance:g} m)')
        if not _integer(self.crop_size) or \
                not 1 <= self.crop_size <= MAX_CROP_SIZE:
            _refuse('crop_size', self.crop_size, 'is not an integer in '
                    f'[1, {MAX_CROP_SIZE}] (the camera is 400x300 pixels)')
        self.crop_size = int(self.crop_size)
        self.lws = _loss_weights(self.lws)


def _refuse(name: str, value: Any, what: str) -> None:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + '...'
    raise ValueError(f'agent settings: {name}: {text} {what}')


def _integer(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and \
        not isinstance(value, bool)


def _number(name: str, value: Any, check, what: str) -> float:
    """``value`` as a float, or ValueError unless a finite real number
    passing ``check``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        _refuse(name, value, 'is not a number')
    try:
        number = float(value)
    except OverflowError:  # an int beyond float's range
        number = math.inf
    if not math.isfinite(number):
        _refuse(name, value, 'is not finite')
    if not check(number):
        _refuse(name, value, what)
    return number


def _text(settings: AgentSettings, name: str,
          optional: bool = False) -> None:
    value = getattr(settings, name)
    if value is None and optional:
        return
    if not isinstance(value, str) or not value:
        _refuse(name, value, 'is not a non-empty string' +
                (' (or null)' if optional else ''))


def _loss_weights(lws: Any) -> Tuple[float, ...]:
    """The MGN weights [wp, steer, throttle, brake] as 4 floats >= 0 whose
    fusion weights ``lws[0] / (lws[0] + lws[i])`` are defined."""
    if isinstance(lws, (str, bytes)) or not hasattr(lws, '__len__') or \
            len(lws) != 4:
        _refuse('lws', lws, 'is not 4 numbers [wp, steer, throttle, '
                'brake]')
    weights = tuple(_number(f'lws[{i}]', w, lambda v: v >= 0,
                            'must be >= 0') for i, w in enumerate(lws))
    for i, control in enumerate(('steer', 'throttle', 'brake'), 1):
        if weights[0] + weights[i] <= 0:
            _refuse('lws', list(weights), f'has the wp and {control} weights '
                    'both 0, so cw_pid = w_wp / (w_wp + w_'
                    f'{control}) is undefined')
    return weights


def _checked(values: Any, source: str) -> dict:
    if not isinstance(values, dict):
        raise ValueError(f'{source}: expected a mapping of agent settings, '
                         f'got {type(values).__name__}')
    known = {f.name for f in fields(AgentSettings)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f'{source}: unknown agent setting(s) {unknown}; '
                         f'known: {sorted(known)}')
    return values


def _resolve(path: Optional[str], base_dir: str) -> Optional[str]:
    if not isinstance(path, str) or osp.isabs(path):
        return path  # None, or not a path: AgentSettings refuses it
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
            try:
                values = _checked(json.load(f), path)
            except json.JSONDecodeError as err:
                raise ValueError(f'{path}: not JSON: {err}') from None
        if 'config' not in values:
            raise ValueError(f"{path}: field 'config' (the model's mmengine "
                             'config) is missing')
        values['config'] = _resolve(values['config'], base_dir)
        values['checkpoint'] = _resolve(values.get('checkpoint'), base_dir)
        values['onnx_path'] = _resolve(values.get('onnx_path'), base_dir)
        values['save_path'] = _resolve(values.get('save_path'), base_dir)
    elif path.endswith('.py'):
        cfg = Config.fromfile(path)
        values = _checked(cfg.get('agent', None) or {}, f'{path} agent')
        values = dict(values)
        values['config'] = path
        values.setdefault('checkpoint', cfg.get('load_from', None))
    else:
        raise ValueError(f'agent config {path!r}: expected a .json agent '
                         'file or a .py mmengine config')
    if os.environ.get(CONTROL_OPTION_ENV):
        values['control_option'] = os.environ[CONTROL_OPTION_ENV]
    settings = AgentSettings(**values)  # the values' checks come first
    for key in ('config', 'checkpoint', 'onnx_path'):
        value = getattr(settings, key)
        if value is not None and not osp.isfile(value):
            raise FileNotFoundError(f'{path}: field {key!r}: file '
                                    f'{value!r} does not exist')
    return settings
