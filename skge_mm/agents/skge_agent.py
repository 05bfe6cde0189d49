"""SKGE-Swin / x13 CARLA leaderboard-1.0 agent.

See docs/evaluation.md#driving-agent.

Run it with the leaderboard as ``--agent=<path of this file>
--agent-config=<agent .json or mmengine .py config>``. The leaderboard
imports this file as a top-level module, so it uses absolute imports only.
"""
import math
from collections import Counter
from typing import Any, Dict, List, Optional

import torch
from mmengine.logging import print_log

from skge_mm.agents.agent_settings import AgentSettings, load_agent_settings
from skge_mm.agents.control_fusion import (ControlFusion, FusionResult,
                                           prepare_mlp_controls)
from skge_mm.agents.drive_recorder import DriveRecorder
from skge_mm.agents.fail_safe import (GpsJumpCheck, UnsafeInputError,
                                      camera_sizes, check_frame,
                                      check_prediction, check_readings)
from skge_mm.agents.leaderboard_base import AutonomousAgent, Track
from skge_mm.agents.pid import WaypointPID
from skge_mm.agents.sensor_input import (CarlaSensorDecoder, ModelInputBuilder,
                                         SensorInputError, startup_sample,
                                         x13_sensor_rig)
from skge_mm.agents.vehicle_control import make_vehicle_control
from skge_mm.apis.auto_backend import choose_backend
from skge_mm.apis.backend_names import AUTO
from skge_mm.apis.driver_builder import build_driver, depth_rounding_of
from skge_mm.apis.inference_backends import (InferenceBackend, batch_of,
                                             build_inference_backend)
from skge_mm.datasets.carla_io import CarlaDataError
from skge_mm.datasets.route_planner import RoutePlanner, road_option_value
from skge_mm.structures import DrivingDataSample

WARNING = 30
#: a fault repeated tick after tick is logged once per this many ticks (1 s)
REPEAT_LOG_TICKS = 20


def _seconds(timestamp: Any) -> float:
    """The tick's simulation time as a float, NaN when it is not a number
    (the fail-safe and the metadata never raise on it)."""
    try:
        return float(timestamp)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def get_entry_point() -> str:
    """Name of the agent class in this module (leaderboard convention)."""
    return 'SKGEAgent'


class SKGEAgent(AutonomousAgent):
    """Drives with a registered driving model, x13's PID agent and fusion.

    Per tick (:meth:`run_step`): decode the sensors (front RGB / depth BGRA,
    GNSS, IMU compass, speed), advance the GPS route planner, build the
    model sample (256² crop, depth in metres, target point in the ego frame
    +x right / -y forward, speed), run the model (:meth:`predict`), and fuse
    x13's PID controls from the predicted waypoints with the network's
    controls (:meth:`control`). Returns a ``carla.VehicleControl`` (or
    ``PlainVehicleControl`` without CARLA). The last tick's details are in
    :attr:`control_metadata` (JSON-ready).

    Fail-safe (docs/reliability.md#agent-fail-safe): a tick whose sensor
    readings are missing, unreadable (a ragged list, strings), not finite,
    out of their physical range or not of the size :meth:`sensors`
    declares, whose GNSS fix jumped farther than the car can drive since
    the last good one (:class:`~.fail_safe.GpsJumpCheck`), whose route has
    no points (or a malformed one), or whose model output is missing, not
    finite or implausible (:func:`~.fail_safe.check_prediction`), is an
    **emergency stop**: brake 1, throttle 0, steer held at the last good
    tick's value; the route planner and the PID windows are left as they
    were. Each is logged in one line with its reason (a fault that
    repeats is logged once per second) and counted in
    :attr:`emergency_stops` (total), :attr:`emergency_reasons` (per kind)
    and :attr:`last_emergency_reason`; that tick's
    ``control_metadata['emergency_stop']`` is True.

    Inference backend (docs/carla.md#inference-backends): the model runs
    through :attr:`inference`, chosen by ``settings.backend``: ``'auto'``
    (default: ONNX Runtime, else compile, else eager, the first that
    passes its check), ``'eager'`` (the model's predict mode),
    ``'compile'`` or ``'onnx'``; a non-eager backend is checked against
    eager at :meth:`configure` and refused
    (:class:`~.inference_backends.BackendParityError`) when its outputs
    differ beyond the documented tolerance (``'auto'`` then tries the
    next).

    Args:
        path_to_conf_file: agent ``.json`` or mmengine ``.py`` config; see
            :func:`load_agent_settings`.
    """

    def setup(self, path_to_conf_file: str) -> None:
        """Read the settings, build and load the model, set up control."""
        self.track = Track.SENSORS
        self.configure(load_agent_settings(path_to_conf_file))

    def configure(self, settings: AgentSettings,
                  model: Optional[torch.nn.Module] = None,
                  inference: Optional[InferenceBackend] = None) -> None:
        """Set up from settings; ``model`` replaces building from config,
        ``inference`` choosing the backend (one already set up and checked
        for this model and these settings: routes that share a model).

        Raises:
            InferenceBackendError: the backend cannot run or fails its
                start-up parity check (one line naming the setting).
        """
        self.settings = settings
        self.model = model if model is not None else build_driver(
            settings.config, settings.checkpoint, settings.device)
        self.inference: InferenceBackend = (
            inference if inference is not None else
            self._choose_backend(settings))
        self.decoder = CarlaSensorDecoder(
            nan_compass_to_zero=settings.nan_compass_to_zero,
            depth_rounding=depth_rounding_of(settings.config))
        self.input_builder = ModelInputBuilder(settings.crop_size)
        self.pid = WaypointPID(clip_delta=settings.clip_delta,
                               max_throttle=settings.max_throttle)
        self.fusion = ControlFusion(settings.control_option, settings.lws,
                                    settings.min_act_thrt,
                                    settings.max_throttle)
        self.route_planner: Optional[RoutePlanner] = None
        self.gps_check = GpsJumpCheck()
        self.step = -1
        self.control_metadata: Dict[str, Any] = {}
        #: (prediction, packed sample) of the last model call, or None
        self.last_prediction: Optional[tuple] = None
        self.camera_sizes = camera_sizes(self.sensors())
        self.emergency_stops = 0
        self.emergency_reasons: Counter = Counter()
        self.last_emergency_reason: Optional[str] = None
        self._last_steer = 0.0
        self._repeats = 0
        self._previous_reason: Optional[str] = None
        #: per-tick drive recorder (docs/carla.md#drive-recordings), or None
        self.recorder: Optional[DriveRecorder] = DriveRecorder(
            settings.save_path) if settings.save_path else None
        print_log(f'SKGEAgent: {type(self.model).__name__} from '
                  f'{settings.config}, control {settings.control_option}',
                  'current')

    def _choose_backend(self, settings: AgentSettings) -> InferenceBackend:
        """The backend of ``settings.backend`` on :attr:`model`, its
        start-up parity check run; ``'auto'``: the first of ONNX Runtime,
        compile, eager that passes (``skge_mm.apis.auto_backend``). Logs
        which backend drives and why each other one was skipped, one line
        each."""
        if settings.backend == 'eager':
            return build_inference_backend('eager', self.model)

        def batch():
            return batch_of(self.model, startup_sample(settings.crop_size))

        if settings.backend == AUTO:
            choice = choose_backend(self.model, batch, settings.onnx_path,
                                    settings.checkpoint)
            for line in choice.log_lines():
                print_log(f'SKGEAgent: {line}', 'current')
            return choice.backend
        inference = build_inference_backend(settings.backend, self.model,
                                            batch(), settings.onnx_path)
        print_log(f'SKGEAgent: inference backend {inference.describe()} '
                  f'passed its start-up parity check (atol '
                  f'{inference.parity.atol:g}; {inference.parity.summary()})'
                  f' in {inference.startup_s:.1f} s', 'current')
        return inference

    def sensors(self) -> List[dict]:
        """x13's rig: RGB + depth (400×300, FOV 100), IMU, GNSS, speed."""
        return x13_sensor_rig()

    def _init_route(self) -> Optional[str]:
        """Build the route planner from the plan; the reason it cannot be
        (no plan, no points, a malformed point), or None."""
        plan = getattr(self, '_global_plan', None)
        if plan is None:
            return ('route: none set; the leaderboard calls set_global_plan '
                    'before the first tick')
        planner = RoutePlanner(self.settings.route_min_distance,
                               self.settings.route_max_distance)
        try:
            planner.set_route(plan, gps=True)
        except ValueError as err:
            return ' '.join(str(err).split())
        self.route_planner = planner
        self.gps_check = GpsJumpCheck()  # a new route: no fix yet
        return None

    @torch.no_grad()
    def predict(self, sample: Dict) -> DrivingDataSample:
        """The model call: one packed sample → its prediction sample.

        ``sample`` is ``dict(inputs=dict(rgb, depth), data_samples=...)``
        (the dataset's contract); it is batched as ``pseudo_collate`` would,
        through the model's data preprocessor, then run by the inference
        backend (:attr:`inference`; ``'eager'``: the model's predict mode).
        """
        return self.inference(batch_of(self.model, sample))[0]

    def control(self, pred: DrivingDataSample, speed: float) -> FusionResult:
        """x13's PID agent on the waypoints, MLP post-processing, fusion.

        Raises:
            UnsafeInputError: the fused controls are not finite; the PID
                windows are then restored to their state before the call.
        """
        mlp = prepare_mlp_controls(float(pred.pred_steer),
                                   float(pred.pred_throttle),
                                   float(pred.pred_brake),
                                   self.settings.max_throttle)
        windows = (list(self.pid.turn.window), list(self.pid.speed.window))
        fused = self.fusion(
            self.pid.step(pred.pred_waypoints.cpu().numpy(), speed), mlp)
        if not all(map(math.isfinite,
                       (fused.steer, fused.throttle, fused.brake))):
            self.pid.turn.window.extend(windows[0])
            self.pid.speed.window.extend(windows[1])
            raise UnsafeInputError('control', 'fused controls: not finite')
        return fused

    def emergency_stop(self, reason: str, timestamp: float,
                       kind: str = 'sensor input') -> Any:
        """This tick's fail-safe control: brake 1, throttle 0, steer held.

        Counts and logs the stop (see the class doc) and records it in
        :attr:`control_metadata`.

        Args:
            reason: one line naming the sensor or output and what is wrong.
            timestamp: the tick's simulation time, s.
            kind: group the stop is counted under.
        """
        self.emergency_stops += 1
        self.emergency_reasons[kind] += 1
        self._repeats = self._repeats + 1 if \
            reason == self._previous_reason else 1
        self.last_emergency_reason = self._previous_reason = reason
        if self._repeats % REPEAT_LOG_TICKS == 1 or REPEAT_LOG_TICKS == 1:
            again = f' ({self._repeats} ticks in a row)' \
                if self._repeats > 1 else ''
            print_log(f'SKGEAgent: emergency stop at step {self.step} '
                      f'(brake 1, throttle 0, steer held at '
                      f'{self._last_steer:.3f}): {reason}{again}', 'current',
                      level=WARNING)
        self.control_metadata = dict(
            step=self.step, timestamp=float(timestamp), emergency_stop=True,
            reason=reason, steer=self._last_steer, throttle=0.0, brake=1.0,
            mode=self.settings.control_option)
        return make_vehicle_control(self._last_steer, 0.0, 1.0)

    def run_step(self, input_data: Dict[str, Any], timestamp: float) -> Any:
        """One tick: sensors → model → fused ``VehicleControl``.

        Bad sensor readings or model outputs give :meth:`emergency_stop`.
        With ``save_path`` set, the tick is recorded
        (docs/carla.md#drive-recordings).
        """
        control = self._tick(input_data, timestamp)
        if self.recorder is not None:
            self.recorder.record(self, input_data, control)
        return control

    def _tick(self, input_data: Dict[str, Any], timestamp: float) -> Any:
        """The tick of :meth:`run_step`, without the recording."""
        self.step += 1
        timestamp = _seconds(timestamp)
        if self.route_planner is None:
            reason = self._init_route()
            if reason is not None:  # tried again each tick
                return self.emergency_stop(reason, timestamp, 'route')
        route = self.route_planner.route.copy()
        try:
            check_readings(input_data, self.decoder.ids, self.camera_sizes)
            frame = self.decoder(input_data)
            check_frame(frame, self.decoder.ids['depth'])
            self.gps_check(frame.position, self.step, timestamp,
                           self.decoder.ids['gps'])
            next_xy, next_cmd = self.route_planner.run_step(frame.position)
            sample = self.input_builder(frame, next_xy,
                                        road_option_value(next_cmd),
                                        self.step)
            pred = self.predict(sample)
            self.last_prediction = (pred, sample)
            check_prediction(pred)
            fused = self.control(pred, frame.speed)
        except (SensorInputError, CarlaDataError) as err:
            self.route_planner.route = route  # as before this tick
            return self.emergency_stop(
                str(err), timestamp, getattr(err, 'kind', 'sensor input'))
        self._last_steer = fused.steer
        self._repeats, self._previous_reason = 0, None
        self.control_metadata = dict(
            step=self.step, timestamp=float(timestamp), **fused.to_dict(),
            emergency_stop=False,
            speed=frame.speed, waypoints=pred.pred_waypoints.cpu().tolist(),
            red_light=float(pred.get('pred_red_light', float('nan'))),
            stop_sign=float(pred.get('pred_stop_sign', float('nan'))),
            car_pos=frame.position.tolist(), next_node=next_xy.tolist(),
            target_point=sample['data_samples'].target_point.tolist())
        return make_vehicle_control(fused.steer, fused.throttle, fused.brake)

    def destroy(self) -> None:
        """Finish the drive recording, free the model (and the GPU cache)
        at the end of a route."""
        if getattr(self, 'recorder', None) is not None:
            self.recorder.close()
        self.model = None
        self.inference = None
        if torch.cuda.is_available():
            torch.cuda.empty_cache()
