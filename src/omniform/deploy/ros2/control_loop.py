"""The agent's controller time line: commands at scans and ticks, the state integrated in between.

Between commands the controller's states (ζ, γ, ρ, the reference progress, the consensus
correction) are integrated in sub-steps of the scenario's ``sim.dt`` with the last observation held
(zero-order hold), so the diffusion ζ' = c_ζ Σ w_ij (ζ_j − ζ_i) + u_α stays stable where a single
Euler step of a scan period would not (c_ζ·T·λ_max(L) ≫ 2).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from omniform.core.parts import RobotLaw
from omniform.core.types import RobotObservation

__all__ = ["ControlLoop"]


class ControlLoop:
    """One robot's law stepped on its own clock.

    Args:
        dt: the sub-step (s, ``sim.dt``).
        scan_timeout: the catch-up never integrates more than this (s): a node that stalled longer
            was stopped by its watchdog meanwhile.
        control_period: s between commands from ticks (0: a command per scan only).
        stall_progress: m of progress toward the goal that count as progress (``success.stall_progress``).

    Attributes:
        law: the robot's law (set by :meth:`set_law`); held: the observation it holds (None: stopped).
        t_ctrl: time the state is integrated to (None: stopped); t_event: time of the last command.
        u: (2,) the last command, body frame (m/s).
        best, best_t: the least remaining distance to the goal seen (m) and when (s): the ``stalled``
            warning's clock.
    """

    def __init__(self, dt: float, scan_timeout: float, control_period: float, stall_progress: float):
        self.dt = float(dt)
        self.scan_timeout = float(scan_timeout)
        self.control_period = float(control_period)
        self.stall_progress = float(stall_progress)
        self.held: RobotObservation | None = None
        self.t_ctrl: float | None = None
        self.t_event = -math.inf
        self.stepped = False
        self.u = np.zeros(2)
        self.best = math.inf
        self.best_t = 0.0
        self.goal_length = 0.0

    def set_law(self, law: RobotLaw, goal_length: float) -> None:
        """The law to step from now on (fresh state), for a goal path of ``goal_length`` m."""
        self.law = law
        self.goal_length = float(goal_length)

    def command(
        self, t: float, yaw: float, observe: Callable[[], RobotObservation], force: bool
    ) -> np.ndarray | None:
        """Integrate the law from where it is to t with the observation it held since the last
        command (``sim.dt`` sub-steps), then take the step from t with ``observe()`` (called after
        the catch-up: it reads the law's own estimate) and return its command in the body frame of a
        robot heading ``yaw``. Without ``force`` nothing happens (None) while the state is already
        integrated to t or beyond."""
        h = self.dt
        if self.t_ctrl is None or self.held is None:
            n = 1  # (re)start: a stopped robot's controller did not run meanwhile
            t0 = t
        else:
            n = round((t - self.t_ctrl) / h) + 1
            # catching up more than a scan timeout means the node stalled: the watchdog stopped it
            n = min(n, round(self.scan_timeout / h) + 1)
            t0 = self.t_ctrl
            if n < 1:
                if not force:
                    return None
                n = 1
        held = self.held
        if held is not None:
            for _ in range(n - 1):
                self.law.step(held, h)
        obs = observe()
        ux, uy = self.law.step(obs, h)
        self.held = obs
        self.t_ctrl = t0 + n * h
        self.t_event = t
        self.stepped = True
        self._track_progress(t)
        c, s = math.cos(yaw), math.sin(yaw)
        self.u[:] = (c * ux + s * uy, -s * ux + c * uy)  # world → body frame
        return self.u.copy()

    def stop(self) -> np.ndarray:
        """The robot stops: the law no longer runs (it restarts at the next command); zeros (2,)."""
        self.held = None
        self.t_ctrl = None
        self.u[:] = 0.0
        return self.u.copy()

    def advance(self, scan_period: float) -> None:
        """With ``control_period`` 0 (a command per scan only), integrate the state over the rest of
        the scan period now, with this scan's inputs held, after the command is out, so the next
        scan's command does not wait for it. With ticks the catch-up is a step or two per tick and
        happens in :meth:`command`."""
        if self.held is None or self.t_ctrl is None or self.control_period > 0:
            return
        m = round((self.t_event + scan_period - self.t_ctrl) / self.dt)
        for _ in range(max(m, 0)):
            self.law.step(self.held, self.dt)
        self.t_ctrl += max(m, 0) * self.dt

    def restart_progress(self, t: float) -> None:
        """A new goal: the ``stalled`` clock starts again at t."""
        self.best = math.inf
        self.best_t = t

    def _track_progress(self, t: float) -> None:
        law = self.law
        progress = (self.goal_length - law.ref_s) + float(np.hypot(*(law.estimate - law.reference)))
        if progress < self.best - self.stall_progress:
            self.best = progress
            self.best_t = t
