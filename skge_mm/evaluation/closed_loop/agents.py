"""Agents for closed-loop runs: the model agent and the baselines.

All have the leaderboard-1.0 agent interface (``sensors``,
``set_global_plan``, ``run_step(input_data, timestamp)``, ``destroy``):

* ``model``: :class:`~skge_mm.agents.SKGEAgent` with a config and weights;
* ``expert``: the world's privileged autopilot (reads GNSS, IMU and speed
  from ``input_data``, hazards from the world);
* ``brake``: never moves; ``straight``: constant throttle, zero steer.

An agent that needs the world (the expert) gets it through
``attach_world(world)`` before the first tick. A run builds its agent once
up front (:func:`check_agent_setup`): a checkpoint, device or ONNX file
that cannot work stops the run with one line before any route, instead of
failing every route with ``Agent couldn't be set up``.
"""
from typing import Callable, Dict, List, Optional

import numpy as np

from ...agents.control_fusion import DEFAULT_FUSION_MODE
from ...agents.leaderboard_base import AutonomousAgent, Track
from ...agents.vehicle_control import make_vehicle_control
from ...apis.backend_names import DEFAULT_BACKEND
from ...datasets.route_planner import gps_to_metres
from ...utils.errors import CLIError, ExpectedError, first_sentence

AGENT_NAMES = ('model', 'expert', 'brake', 'straight')

_SPEED = dict(type='sensor.speedometer', id='speed', reading_frequency=20)
_ORIGIN = dict(x=0.0, y=0.0, z=0.0, roll=0.0, pitch=0.0, yaw=0.0)


class BaselineAgent(AutonomousAgent):
    """Common base: no configuration file."""

    def __init__(self, path_to_conf_file: str = '') -> None:
        super().__init__(path_to_conf_file)

    def setup(self, path_to_conf_file: str) -> None:
        self.track = Track.SENSORS

    def sensors(self) -> List[dict]:
        return [dict(_SPEED)]


class BrakeAgent(BaselineAgent):
    """Full brake every tick."""

    def run_step(self, input_data: Dict, timestamp: float):
        return make_vehicle_control(0.0, 0.0, 1.0)


class StraightAgent(BaselineAgent):
    """Constant throttle, zero steer, no brake.

    Args:
        throttle: the throttle (0.5).
    """

    def __init__(self, path_to_conf_file: str = '',
                 throttle: float = 0.5) -> None:
        self.throttle = throttle
        super().__init__(path_to_conf_file)

    def run_step(self, input_data: Dict, timestamp: float):
        return make_vehicle_control(0.0, self.throttle, 0.0)


class ExpertAgent(BaselineAgent):
    """The world's autopilot (TF-2021's, privileged), as an agent."""

    def sensors(self) -> List[dict]:
        return [dict(type='sensor.other.imu', id='imu', sensor_tick=0.05,
                     **_ORIGIN),
                dict(type='sensor.other.gnss', id='gps', sensor_tick=0.01,
                     **_ORIGIN), dict(_SPEED)]

    def attach_world(self, world) -> None:
        self.world = world

    def run_step(self, input_data: Dict, timestamp: float):
        gps = gps_to_metres(input_data['gps'][1])
        theta = float(input_data['imu'][1][-1])
        speed = float(input_data['speed'][1]['speed'])
        control, _ = self.world.expert.run_step(gps, theta, speed)
        return make_vehicle_control(control['steer'], control['throttle'],
                                    control['brake'])


class ScriptedAgent(BaselineAgent):
    """Calls ``script(world, input_data, timestamp) -> (steer, throttle,
    brake)`` (tests: crafted infractions).

    Args:
        script: the control function. sensors: sensor dicts (default the
            speedometer).
    """

    def __init__(self, script: Callable, sensors: Optional[List] = None):
        self.script = script
        self._sensors = sensors
        super().__init__('')

    def sensors(self) -> List[dict]:
        return self._sensors if self._sensors is not None else \
            super().sensors()

    def attach_world(self, world) -> None:
        self.world = world

    def run_step(self, input_data: Dict, timestamp: float):
        out = self.script(self.world, input_data, timestamp)
        if isinstance(out, (tuple, list)):
            steer, throttle, brake = out
            return make_vehicle_control_raw(steer, throttle, brake)
        return out


class _RawControl:
    """A control with the given values, NaN kept (tests of bad agents)."""

    def __init__(self, steer, throttle, brake) -> None:
        self.steer, self.throttle, self.brake = steer, throttle, brake


def make_vehicle_control_raw(steer, throttle, brake):
    if any(isinstance(v, float) and np.isnan(v)
           for v in (steer, throttle, brake)):
        return _RawControl(steer, throttle, brake)
    return make_vehicle_control(steer, throttle, brake)


_MODELS: Dict = {}
#: the inference backend set up (and checked) for a model of _MODELS, by
#: (model key, backend, ONNX file): the routes of a process share it
_BACKENDS: Dict = {}


def build_model_agent(config: str, checkpoint: Optional[str],
                      device: str = 'cpu',
                      control_option: str = DEFAULT_FUSION_MODE,
                      backend: str = DEFAULT_BACKEND,
                      onnx_path: Optional[str] = None):
    """An :class:`SKGEAgent` for ``config`` / ``checkpoint`` (None: random
    weights) run by ``backend`` (``onnx_path`` for ``'onnx'``, optional for
    ``'auto'``); the model and its inference backend are set up once per
    process (start-up parity check, ``'auto'``'s choice and its log lines
    included) and shared by routes."""
    from ...agents.agent_settings import AgentSettings
    from ...agents.skge_agent import SKGEAgent
    from ...apis.driver_builder import build_driver
    settings = AgentSettings(config=config, checkpoint=checkpoint,
                             device=device, control_option=control_option,
                             backend=backend, onnx_path=onnx_path)
    key = (config, checkpoint, device)
    if key not in _MODELS:
        _MODELS[key] = build_driver(config, checkpoint, device)
    backend_key = (key, backend, onnx_path)

    class _Configured(SKGEAgent):

        def setup(self, path_to_conf_file: str) -> None:
            self.track = Track.SENSORS
            self.configure(settings, model=_MODELS[key],
                           inference=_BACKENDS.get(backend_key))
            _BACKENDS[backend_key] = self.inference

    return _Configured('')


def backend_of(agent) -> Optional[str]:
    """The name of the inference backend an agent drives with (None for
    the baseline agents, which have none)."""
    inference = getattr(agent, 'inference', None)
    return None if inference is None else inference.name


def build_agent(name: str, config: Optional[str] = None,
                checkpoint: Optional[str] = None, device: str = 'cpu',
                backend: str = DEFAULT_BACKEND,
                onnx_path: Optional[str] = None,
                control_option: str = DEFAULT_FUSION_MODE):
    """A fresh agent by name (one per route, as the leaderboard does)."""
    if name == 'expert':
        return ExpertAgent()
    if name == 'brake':
        return BrakeAgent()
    if name == 'straight':
        return StraightAgent()
    if name == 'model':
        if config is None:
            raise ValueError('--agent model needs CONFIG')
        return build_model_agent(config, checkpoint, device,
                                 control_option=control_option,
                                 backend=backend, onnx_path=onnx_path)
    raise ValueError(f'unknown agent {name!r}; known: {list(AGENT_NAMES)}')


def check_device(device: str) -> None:
    """``device`` is a torch device that holds a tensor here.

    Raises:
        CLIError: ``--device <d>: ...`` for a name torch does not know
            (``banana``), a device this machine lacks (``cuda`` without a
            GPU) and ``meta`` (no data: the model cannot run).
    """
    import torch
    where = f'--device {device}'
    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError, TypeError) as err:
        raise CLIError(where, f'not a torch device ({first_sentence(err)});'
                       ' e.g. cpu, cuda, cuda:0') from None
    if dev.type == 'meta':
        raise CLIError(where, 'holds no data: the model cannot run on it')
    try:
        torch.zeros(1, device=dev)
    except Exception as err:  # no GPU, no driver, an index beyond the count
        raise CLIError(where, f'cannot be used here '
                       f'({first_sentence(err)})') from None


def check_agent_setup(name: str, config: Optional[str] = None,
                      checkpoint: Optional[str] = None, device: str = 'cpu',
                      backend: str = DEFAULT_BACKEND,
                      onnx_path: Optional[str] = None,
                      control_option: str = DEFAULT_FUSION_MODE,
                      report: Optional[Dict] = None) -> List[dict]:
    """Build the run's agent once, as every route will, and return its
    sensor dicts: the model agent loads its checkpoint on ``device`` and
    sets up its inference backend (the ONNX file is loaded and checked
    against eager; ``'auto'`` makes its choice), so a set-up that cannot
    work fails here, once. ``report``, if given, gets ``backend``: the
    backend that drives (:func:`backend_of`).

    Raises:
        ExpectedError: one line naming the file or flag (a corrupt or
            mismatched checkpoint, a bad ``--device``, an ONNX file that
            is not one, or any other failure of the agent's set-up).
    """
    if name == 'model':
        check_device(device)
    try:
        agent = build_agent(name, config, checkpoint, device, backend,
                            onnx_path, control_option)
        sensors = list(agent.sensors())
        if report is not None:
            report['backend'] = backend_of(agent)
    except ExpectedError:
        raise
    except Exception as err:  # the leaderboard's "couldn't be set up"
        raise CLIError(f'--agent {name}', f"cannot be set up: "
                       f'{type(err).__name__}: {first_sentence(err)}'
                       ) from None
    try:
        agent.destroy()
    except Exception:  # a failing destroy of the probe changes nothing
        pass
    return sensors
