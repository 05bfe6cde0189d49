"""x13's four policy-fusion modes of the PID and MLP agents.

See docs/evaluation.md#driving-agent.
"""
from dataclasses import asdict, dataclass
from typing import Any, Dict, Sequence, Tuple

import numpy as np

#: fusion modes (x13's ``CONTROL_OPTION``)
FUSION_MODES = ('one_of', 'both_must', 'pid_only', 'mlp_only')
#: the fusion mode when none is chosen: the paper's own
DEFAULT_FUSION_MODE = 'one_of'
#: x13's throttle ceiling: no setting may raise the throttle above it
MAX_THROTTLE_CEILING = 0.75
#: x13's converged MGN weights [wp, steer, throttle, brake] (its config lws)
X13_LWS = (0.999884128570556, 1.00005769729614, 0.999974191188812,
           1.00002384185791)


def control_weights_from_lws(
        lws: Sequence[float]) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """PID and MLP weights per control from the MGN task weights.

    ``cw_pid[i] = lw_wp / (lw_wp + lw_i)`` for i = steer, throttle, brake and
    ``cw_mlp = 1 - cw_pid``. x13's lws give cw_pid ≈ (0.4999566, 0.4999775,
    0.4999651).

    Args:
        lws: the 4 weights ``[wp, steer, throttle, brake]``.

    Returns:
        ``(cw_pid, cw_mlp)``, each (steer, throttle, brake).
    """
    if len(lws) != 4:
        raise ValueError('control_weights_from_lws: lws needs 4 values '
                         f'[wp, steer, throttle, brake], got {len(lws)}')
    lw_wp = float(lws[0])
    cw_pid = tuple(lw_wp / (lw_wp + float(lw)) for lw in lws[1:])
    return cw_pid, tuple(1.0 - w for w in cw_pid)


@dataclass
class Controls:
    """Steer [-1, 1] (right > 0), throttle [0, 0.75], brake [0, 1]."""

    steer: float
    throttle: float
    brake: float


def prepare_mlp_controls(steer: float, throttle: float, brake: float,
                         max_throttle: float = 0.75) -> Controls:
    """The agent's post-processing of the network's control head.

    Steer clipped to [-1, 1], throttle to [0, max_throttle], and brake
    **rounded** to the nearest integer (``np.round``, half to even), as in
    x13's agent; nothing is clipped inside the network.
    """
    return Controls(steer=float(np.clip(steer, -1.0, 1.0)),
                    throttle=float(np.clip(throttle, 0.0, max_throttle)),
                    brake=float(np.round(brake)))


@dataclass
class FusionResult:
    """Final controls plus what each agent proposed (for logs / metadata).

    ``pid`` / ``mlp`` are the inputs as given (e.g. a ``PIDOutput``, which
    also carries the PID agent's angle, desired speed and aim point).
    """

    steer: float
    throttle: float
    brake: float
    mode: str
    pid: Any
    mlp: Controls

    def to_dict(self) -> Dict:
        """JSON-ready dict."""
        return asdict(self)


class ControlFusion:
    """Combine the PID and MLP agents' controls with one of x13's modes.

    With ``mix(c) = cw_pid[c] * pid_c + cw_mlp[c] * mlp_c`` (steer clipped to
    [-1, 1], throttle to [0, max_throttle]), ``stop = clip(cw_pid_b * 1 +
    cw_mlp_b * mlp_brake, 0, 1)`` and "active" meaning throttle >=
    ``min_act_thrt``:

    - ``one_of``: both active → mixed steer / throttle, brake 0; only the
      PID active → PID steer / throttle, brake 0; only the MLP active →
      MLP steer / throttle, brake 0; neither → mixed steer, throttle 0,
      brake ``stop``.
    - ``both_must``: mixed, brake 0; if either is inactive: throttle 0,
      brake ``stop`` (steer stays mixed).
    - ``pid_only``: the PID values; if inactive: throttle 0, brake 1.
    - ``mlp_only``: the MLP values; if inactive: throttle 0, brake
      ``mlp_brake`` (the rounded network output, as x13 has it).

    Args:
        mode: one of :data:`FUSION_MODES`.
        lws: MGN weights ``[wp, steer, throttle, brake]`` giving
            cw_pid / cw_mlp (see :func:`control_weights_from_lws`).
        min_act_thrt: throttle at or above which an agent counts as
            driving (0.2).
        max_throttle: throttle ceiling (0.75).
    """

    def __init__(self, mode: str = DEFAULT_FUSION_MODE,
                 lws: Sequence[float] = X13_LWS, min_act_thrt: float = 0.2,
                 max_throttle: float = 0.75) -> None:
        if mode not in FUSION_MODES:
            raise ValueError(f'ControlFusion: mode {mode!r} is not one of '
                             f'{FUSION_MODES}')
        self.mode = mode
        self.cw_pid, self.cw_mlp = control_weights_from_lws(lws)
        self.min_act_thrt = min_act_thrt
        self.max_throttle = max_throttle

    def _mix(self, index: int, pid: float, mlp: float) -> float:
        return self.cw_pid[index] * pid + self.cw_mlp[index] * mlp

    def __call__(self, pid: Any, mlp: Controls) -> FusionResult:
        """Fuse one tick's PID and (already prepared) MLP controls.

        Args:
            pid: anything with float ``steer``, ``throttle``, ``brake``
                (:class:`Controls`, ``PIDOutput``).
            mlp: the network's controls after :func:`prepare_mlp_controls`.
        """
        mixed_steer = float(np.clip(self._mix(0, pid.steer, mlp.steer),
                                    -1.0, 1.0))
        mixed_throttle = float(np.clip(
            self._mix(1, pid.throttle, mlp.throttle), 0.0, self.max_throttle))
        stop_brake = float(np.clip(self._mix(2, 1.0, mlp.brake), 0.0, 1.0))
        pid_on = pid.throttle >= self.min_act_thrt
        mlp_on = mlp.throttle >= self.min_act_thrt
        steer, throttle, brake = mixed_steer, mixed_throttle, 0.0
        if self.mode == 'one_of':
            if pid_on and not mlp_on:
                steer, throttle = pid.steer, pid.throttle
            elif mlp_on and not pid_on:
                steer, throttle = mlp.steer, mlp.throttle
            elif not (pid_on or mlp_on):
                throttle, brake = 0.0, stop_brake
        elif self.mode == 'both_must':
            if not (pid_on and mlp_on):
                throttle, brake = 0.0, stop_brake
        else:
            own, on = (pid, pid_on) if self.mode == 'pid_only' else \
                (mlp, mlp_on)
            steer, throttle = own.steer, own.throttle
            if not on:
                throttle = 0.0
                brake = 1.0 if self.mode == 'pid_only' else mlp.brake
        return FusionResult(steer=float(steer), throttle=float(throttle),
                            brake=float(brake), mode=self.mode, pid=pid,
                            mlp=mlp)
