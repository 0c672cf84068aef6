"""The agent's own odometry and the motion broadcast that relays every robot's odometry over the graph.

Every robot publishes its odometry pose and world velocity together with the newest rows it heard
from its graph neighbours (:meth:`MotionRelay.rows`), so a teammate's odometry reaches every robot
hop by hop over the formation graph — no robot listens to anyone but its graph neighbours. The
agent uses only displacements of a teammate's relayed poses (so the odometry frames need not agree):
they move the held neighbour estimates between scans and let the trackers predict a teammate hidden
behind an obstacle.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MOTION_FIELDS", "MotionRelay", "OwnOdometry"]

#: the columns of a motion broadcast row (:meth:`MotionRelay.rows`)
MOTION_FIELDS = ("robot", "t", "x", "y", "yaw", "vx", "vy")
#: a relayed row farther out (m) or faster (m/s) than this is no robot of a lab: ignored
MAX_RELAY_COORD = 1.0e5
MAX_RELAY_SPEED = 100.0


class OwnOdometry:
    """The robot's latest odometry, in the scenario's world frame.

    Args:
        origin: (x, y, yaw) of the odometry frame in the world frame (m, rad).
        timeout: s beyond which the pose is not extrapolated further (the odometry timeout).

    Attributes:
        pose: (x, y, yaw) in the world frame, None before the first message.
        vel: (vx, vy, wz): world velocity (m/s) and yaw rate (rad/s).
        t: time of the latest message (s); −inf before the first.
    """

    def __init__(self, origin: tuple[float, float, float], timeout: float):
        self.origin = origin
        self.timeout = float(timeout)
        self.pose: tuple[float, float, float] | None = None
        self.vel = (0.0, 0.0, 0.0)
        self.t = -math.inf

    def to_world(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """A pose (x, y, yaw) of the odometry frame in the world frame (m, rad)."""
        ox, oy, oyaw = self.origin
        c, s = math.cos(oyaw), math.sin(oyaw)
        return ox + c * x - s * y, oy + s * x + c * y, yaw + oyaw

    def update(self, x: float, y: float, yaw: float, t: float, vx: float, vy: float, wz: float) -> None:
        """Odometry at time t: pose in the odometry frame, twist (vx, vy, wz) in the body frame."""
        self.pose = self.to_world(x, y, yaw)
        cy, sy = math.cos(self.pose[2]), math.sin(self.pose[2])
        self.vel = (cy * vx - sy * vy, sy * vx + cy * vy, wz)
        self.t = t

    def at(self, t: float) -> tuple[float, float, float]:
        """The pose extrapolated to time t with the odometry's own twist (at most ``timeout``).

        Scans and odometry arrive on separate topics, so the latest odometry can be older (or
        newer) than the scan; a local centroid estimate that lags by a different amount on every
        robot would bend the formation by the group term's disagreement.
        """
        assert self.pose is not None
        dt = min(max(t - self.t, -self.timeout), self.timeout)
        x, y, yaw = self.pose
        vx, vy, wz = self.vel
        return x + vx * dt, y + vy * dt, yaw + wz * dt


class MotionRelay:
    """The newest relayed pose of every robot (world frame), and the rows this robot broadcasts.

    Args:
        robot: this robot's index i; n: number of robots.
        others: every other robot, in the order of the tracks.
        use: whether the relayed poses move anything (``broadcast_motion``).
        motion_timeout: s after which a relayed pose is too old to use.
        extrapolate: s a relayed pose is extrapolated with its velocity at most (the odometry timeout).

    Attributes:
        heard: (N, 6) per robot t, x, y, yaw, vx, vy of its newest row (NaN: never heard).
    """

    def __init__(
        self, robot: int, n: int, others: list[int], use: bool, motion_timeout: float, extrapolate: float
    ):
        self.robot = robot
        self.others = others
        self.use = use
        self.motion_timeout = float(motion_timeout)
        self.extrapolate = float(extrapolate)
        self.heard = np.full((n, 6), np.nan)

    def on_motion(self, rows: np.ndarray, t: float | None = None) -> int:
        """A graph neighbour's broadcast: rows (robot, t, x, y, yaw, vx, vy), its own odometry pose
        and world velocity and the newest it heard of every other robot (see :meth:`rows`), heard
        at time t (None: not known).

        Keeps the newest row per robot; rows about this robot, unknown robots, with non-finite
        values, beyond :data:`MAX_RELAY_COORD` or :data:`MAX_RELAY_SPEED`, or stamped more than
        ``motion_timeout`` after t (a row from the future would never be replaced) are ignored.
        Returns how many rows were ignored. Raises ValueError for an array that is not (R, 7).
        """
        a = np.asarray(rows, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != len(MOTION_FIELDS):
            raise ValueError(f"motion rows must be (R, {len(MOTION_FIELDS)}), got shape {a.shape}")
        n = self.heard.shape[0]
        latest = math.inf if t is None else t + self.motion_timeout
        ignored = 0
        for row in a:
            j = int(row[0]) if math.isfinite(row[0]) else -1
            plausible = (
                np.all(np.isfinite(row))
                and max(abs(row[2]), abs(row[3])) <= MAX_RELAY_COORD
                and math.hypot(row[5], row[6]) <= MAX_RELAY_SPEED
                and row[1] <= latest
            )
            if not plausible or j != row[0] or not 0 <= j < n or j == self.robot:
                ignored += int(j != self.robot)  # a robot's own row relayed back is normal
                continue
            if not self.heard[j, 0] >= row[1]:  # NaN (never heard) or older
                self.heard[j] = row[1:]
        return ignored

    def rows(self, t: float, own: OwnOdometry) -> np.ndarray:
        """(R, 7) rows this robot broadcasts at time t: its own odometry pose extrapolated to t and
        world velocity, then the newest row it heard of every other robot (relayed, so a robot's
        odometry reaches every robot of a connected graph, hop by hop, through graph neighbours
        only). Empty before the first odometry."""
        if own.pose is None:
            return np.zeros((0, len(MOTION_FIELDS)))
        x, y, yaw = own.at(t)
        known = np.flatnonzero(np.isfinite(self.heard[:, 0]))
        out = np.empty((1 + known.size, len(MOTION_FIELDS)))
        out[0] = [float(self.robot), t, x, y, yaw, own.vel[0], own.vel[1]]
        out[1:, 0] = known
        out[1:, 1:] = self.heard[known]
        return out

    def others_at(self, t: float) -> np.ndarray:
        """(T, 2) world positions of every other robot at time t from their relayed odometry
        (extrapolated with their velocity, at most ``extrapolate``); NaN rows where nothing recent
        enough was heard or the relay is not used."""
        h = self.heard[self.others]
        if not self.use:
            return np.full((len(self.others), 2), np.nan)
        age = t - h[:, 0]
        lim = self.extrapolate
        dt = np.clip(age, -lim, lim)
        out = h[:, 1:3] + h[:, 4:6] * dt[:, None]
        out[~(age <= self.motion_timeout)] = np.nan  # also NaN ages: never heard
        return out

    def others_velocity(self, t: float) -> np.ndarray:
        """(T, 2) world velocities (m/s) of every other robot from their relayed odometry, NaN rows
        where nothing recent enough was heard (as :meth:`others_at`) or the relay is not used."""
        h = self.heard[self.others]
        if not self.use:
            return np.full((len(self.others), 2), np.nan)
        out = h[:, 4:6].copy()
        out[~(t - h[:, 0] <= self.motion_timeout)] = np.nan
        return out
