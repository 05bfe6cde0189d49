"""x13's PID controllers and its waypoint-following PID agent.

See docs/evaluation.md#driving-agent.
"""
from collections import deque
from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: lateral (steer) gains and window of x13 / the TransFuser-2021 expert
TURN_GAINS = dict(k_p=1.25, k_i=0.75, k_d=0.3, n=40)
#: longitudinal (throttle) gains and window
SPEED_GAINS = dict(k_p=5.0, k_i=0.5, k_d=1.0, n=40)


class PIDController:
    """Discrete PID over a fixed-length error window, exactly as x13's.

    The window is a ``deque`` of length ``n`` that starts **full of zeros**;
    each :meth:`step` appends the error, then the integral term is the mean
    of the whole window (zeros included) and the derivative term is the last
    error minus the previous one. No time step, no anti-windup.

    Args:
        k_p: proportional gain.
        k_i: integral gain (on the window mean).
        k_d: derivative gain (on the last difference).
        n: window length (x13: 40).
    """

    def __init__(self, k_p: float = 1.0, k_i: float = 0.0, k_d: float = 0.0,
                 n: int = 20) -> None:
        if n < 2:
            raise ValueError(f'PIDController: window n must be >= 2, got {n}')
        self.k_p, self.k_i, self.k_d = k_p, k_i, k_d
        self.window: deque = deque([0.0] * n, maxlen=n)

    def step(self, error: float) -> float:
        """Push one error and return the control output (unclipped)."""
        self.window.append(float(error))
        integral = float(np.mean(self.window))
        derivative = self.window[-1] - self.window[-2]
        return self.k_p * error + self.k_i * integral + self.k_d * derivative

    def reset(self) -> None:
        """Refill the window with zeros."""
        self.window.extend([0.0] * self.window.maxlen)


@dataclass
class PIDOutput:
    """What the waypoint PID agent computed for one tick.

    Attributes:
        steer: [-1, 1], positive = right.
        throttle: [0, max_throttle].
        brake: always 0.0 (x13's PID agent never brakes by itself).
        angle: steering error fed to the lateral PID, in units of 90°.
        desired_speed: m/s, from the first two waypoints.
        delta: clipped speed error fed to the longitudinal PID, m/s.
        aim: float [2] aim point (forward = +y after the flip), metres.
    """

    steer: float
    throttle: float
    brake: float
    angle: float
    desired_speed: float
    delta: float
    aim: tuple


class WaypointPID:
    """x13's PID agent: predicted waypoints + speed → steer and throttle.

    1. Flip the waypoint y so that forward is +y.
    2. ``aim`` = mean of the first two waypoints;
       ``angle = degrees(pi/2 - atan2(aim_y, aim_x)) / 90`` (right > 0);
       lateral PID on ``angle``, clipped to [-1, 1].
    3. ``desired_speed = 2 * ||wp1 - wp2||`` (waypoints are 0.5 s apart);
       ``delta = clip(desired_speed - speed, 0, clip_delta)``; longitudinal
       PID on ``delta``, clipped to [0, max_throttle].

    Args:
        turn_gains: lateral PID ``dict(k_p, k_i, k_d, n)``.
        speed_gains: longitudinal PID ``dict(k_p, k_i, k_d, n)``.
        clip_delta: largest speed error passed to the speed PID, m/s (0.25).
        max_throttle: throttle ceiling (0.75).
        waypoint_spacing_s: time between waypoints, s (0.5).
    """

    def __init__(self, turn_gains: dict = TURN_GAINS,
                 speed_gains: dict = SPEED_GAINS, clip_delta: float = 0.25,
                 max_throttle: float = 0.75,
                 waypoint_spacing_s: float = 0.5) -> None:
        self.turn = PIDController(**turn_gains)
        self.speed = PIDController(**speed_gains)
        self.clip_delta = clip_delta
        self.max_throttle = max_throttle
        self.waypoint_spacing_s = waypoint_spacing_s

    def step(self, waypoints: Sequence, speed: float) -> PIDOutput:
        """One control tick.

        Args:
            waypoints: float [K >= 2, 2] predicted waypoints in the ego frame
                (+x right, -y forward, metres).
            speed: current speed, m/s.
        """
        wp = np.array(waypoints, dtype=np.float64).reshape(-1, 2)
        if len(wp) < 2:
            raise ValueError('WaypointPID: needs at least 2 waypoints, got '
                             f'{len(wp)}')
        wp[:, 1] *= -1
        aim = (wp[0] + wp[1]) / 2.0
        angle = float(np.degrees(np.pi / 2 - np.arctan2(aim[1], aim[0]))) / 90
        steer = float(np.clip(self.turn.step(angle), -1.0, 1.0))
        desired_speed = float(np.linalg.norm(wp[0] - wp[1])) / \
            self.waypoint_spacing_s
        delta = float(np.clip(desired_speed - speed, 0.0, self.clip_delta))
        throttle = float(np.clip(self.speed.step(delta), 0.0,
                                 self.max_throttle))
        return PIDOutput(steer=steer, throttle=throttle, brake=0.0,
                         angle=angle, desired_speed=desired_speed,
                         delta=delta, aim=tuple(float(a) for a in aim))

    def reset(self) -> None:
        """Forget the error history of both controllers."""
        self.turn.reset()
        self.speed.reset()
