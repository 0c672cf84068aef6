"""The limits every ``cmd_vel`` the agent publishes keeps: the robot's top speed and acceleration.

The law's command is not what a base can do: the reactive law's first command is c_p times the
distance to the goal (13 m/s on wall-gap), and the simulated actuator is the only thing that clipped
it before. A real base is told exactly what the agent publishes, so the agent limits the command at
the point of publication, from the scenario's ``actuator``:

* speed: ‖(vx, vy)‖ ≤ ``max_speed`` (the direction is kept, as ``models/actuator.py`` does);
* acceleration: ‖u_k − u_{k−1}‖ ≤ ``max_accel`` · (t_k − t_{k−1}) between two published commands
  (body frame, the frame of the message; the heading is not controlled, so body and world axes
  turn together only as slowly as the heading drifts). A braking robot therefore slows at
  ``max_accel`` instead of being told to stop at once. ``max_accel`` None or inf: no rate limit.

A base driver stops on its own when no command arrived for its command timeout (0.5 s, as the
bridge's :class:`~omniform.deploy.ros2.bridge_sim.HeldCommands`), so after a longer gap the ramp
starts again from zero; the first command ramps from zero over one command period.
The angular rate is always 0 (the agent does not control the heading): nothing to bound.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BASE_TIMEOUT", "CommandLimit"]

#: s after which a base driver stops by itself without a new command (docs/ros2.md, the bridge's too)
BASE_TIMEOUT = 0.5


class CommandLimit:
    """Speed and acceleration limit on the published body-frame command (vx, vy).

    Args:
        max_speed: m/s, > 0.
        max_accel: m/s², > 0; None or inf: no rate limit.
        period: s the first command (and the first after a gap over :data:`BASE_TIMEOUT`) may ramp
            over: the agent's command period.

    Attributes:
        u: (2,) the last published command (m/s); t: when (s), None before the first.
    """

    def __init__(self, max_speed: float, max_accel: float | None, period: float):
        if not (math.isfinite(max_speed) and max_speed > 0):
            raise ValueError(f"max_speed must be a positive finite number of m/s, got {max_speed}")
        accel = math.inf if max_accel is None else float(max_accel)
        if not accel > 0:
            raise ValueError(f"max_accel must be > 0 m/s² (or None: no limit), got {max_accel}")
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive finite number of seconds, got {period}")
        self.max_speed = float(max_speed)
        self.max_accel = accel
        self.period = float(period)
        self.u = np.zeros(2)
        self.t: float | None = None

    @property
    def moving(self) -> bool:
        """The last published command was not zero."""
        return bool(self.u[0] != 0.0 or self.u[1] != 0.0)

    def __call__(self, u: np.ndarray, t: float) -> np.ndarray:
        """The command (2,) to publish at time t (s) for the wanted command u (2,) in m/s.

        A non-finite u counts as zero (brake). Times that go backwards (a scan answered after a
        later tick) and a non-finite t allow no change.
        """
        want = np.asarray(u, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(want)):
            want = np.zeros(2)
        s = math.hypot(want[0], want[1])
        if s > self.max_speed:
            want = want * (self.max_speed / s)
        if math.isfinite(self.max_accel):
            gap = math.inf if self.t is None else (t - self.t if math.isfinite(t) else 0.0)
            if gap > BASE_TIMEOUT:
                prev, dt = np.zeros(2), self.period  # the base has stopped by itself meanwhile
            else:
                prev, dt = self.u, max(gap, 0.0)
            d = want - prev
            dn = math.hypot(d[0], d[1])
            lim = self.max_accel * dt
            if dn > lim:
                limited = prev + d * (lim / dn)
                # within rounding of the wanted command (a stop reached this period): exactly that
                gap_left = math.hypot(want[0] - limited[0], want[1] - limited[1])
                want = want if gap_left < 1e-12 else limited
        self.u = want
        if math.isfinite(t):
            self.t = t if self.t is None else max(self.t, t)
        return want.copy()

    def brake(self, t: float) -> np.ndarray:
        """The command (2,) at time t of a robot told to stop: toward zero at ``max_accel``."""
        return self(np.zeros(2), t)

    def stopping_time(self) -> float:
        """s the robot takes to stop from ``max_speed`` (0 without a rate limit)."""
        return self.max_speed / self.max_accel
