"""What flows between the parts of an episode, each step (docs/architecture.md).

Shapes: B episodes, N robots, K graph-neighbour slots (``formation.graph.neighbour_table``), M obstacle
points, R other robots. Vectors are in world-aligned axes with the robot at the origin; a sensing
that measures in the robot frame rotates by the robot's own heading. Units: m, s, rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from omniform.comms.plan import LinkPlan
    from omniform.config import Scenario
    from omniform.world.world import World

# Episode outcome codes (the scorer's ``sc[M_STATUS]``); plain ints so compiled code can read them.
(
    ST_RUNNING,
    ST_SUCCESS,
    ST_COLLISION,
    ST_TIMEOUT,
    ST_STALLED,
    ST_FORMATION,
    ST_UNREACHABLE,
    ST_WAYPOINT,
    ST_TRAPPED,
) = range(9)
#: ``failure`` of the run summary for each code (None: still running, or success)
STATUS_NAMES = (
    None, None, "collision", "timeout", "stalled", "formation", "unreachable", "waypoint", "trapped",
)


class Status:
    """The outcome codes as one namespace (``Status.UNREACHABLE`` is ``ST_UNREACHABLE``)."""

    RUNNING = ST_RUNNING
    SUCCESS = ST_SUCCESS
    COLLISION = ST_COLLISION
    TIMEOUT = ST_TIMEOUT
    STALLED = ST_STALLED
    FORMATION = ST_FORMATION
    UNREACHABLE = ST_UNREACHABLE
    WAYPOINT = ST_WAYPOINT
    TRAPPED = ST_TRAPPED


@dataclass
class Observation:
    """Every robot's local observation at one step (B episodes at once).

    Attributes:
        rel: (B, N, K, 2) p_j − p_i for graph-neighbour slot k.
        rel_valid: (B, N, K) bool; False where the neighbour is not seen (its weight becomes 0).
        away: (B, N, M, 2) p_i − q for the obstacle boundary points q the robot senses.
        away_count: (B, N) valid rows of ``away``.
        robots: (B, N, R, 2) p_i − p_j for the other robots the robot senses (any robot, centres).
        robots_count: (B, N) valid rows of ``robots``.
        away_static: (B, N, M) bool or None: rows of ``away`` whose motion is no measure of the
            obstacle's (a scan's cluster edge, ``perception.obstacles.closest_obstacles``); the
            safety filter takes them as static. None: every row is a closest point (ideal sensing).
    """

    rel: np.ndarray
    rel_valid: np.ndarray
    away: np.ndarray
    away_count: np.ndarray
    robots: np.ndarray
    robots_count: np.ndarray
    away_static: np.ndarray | None = None

    @classmethod
    def empty(cls, b: int, n: int, k: int, m: int, r: int) -> Observation:
        """Zeroed arrays for B episodes, N robots, K neighbour slots, M obstacle points, R robots."""
        return cls(
            rel=np.zeros((b, n, max(k, 1), 2)),
            rel_valid=np.zeros((b, n, max(k, 1)), dtype=np.bool_),
            away=np.zeros((b, n, max(m, 1), 2)),
            away_count=np.zeros((b, n), dtype=np.int64),
            robots=np.zeros((b, n, max(r, 1), 2)),
            robots_count=np.zeros((b, n), dtype=np.int64),
        )


@dataclass
class RobotObservation:
    """What one robot knows at one control step (a backend that runs robot by robot builds it).

    Attributes:
        position: (2,) own position from odometry (m).
        rel: (K, 2) p_j − p_i of each graph neighbour, in the order of the law's ``neighbours``.
        rel_valid: (K,) bool, False where the neighbour is not seen (lost); None: all seen.
        away: (M, 2) p_i − q for the obstacle boundary points q the robot senses.
        robots: (R, 2) p_i − p_j for the other robots it senses (centres), for robot–robot avoidance.
        zeta_nbr: (K, 2) the neighbours' last broadcast ζ_j (None: nothing arrived yet, zeros).
        estimate_nbr: (K, 2) the neighbours' broadcast centroid estimates (``consensus`` only).
        centroid: (2,) the central coordinator's centroid (``coordinator`` only, the thesis' master).
        v_dwa_nbr: (K, 2) the neighbours' last broadcast DWA velocities (DWA only; None: zeros).
        velocity: (2,) own measured velocity (odometry, m/s), for the safety filter (None: not
            measured; the filter then takes the velocity its previous command drives).
        robots_vel: (R, 2) the broadcast world velocities (m/s) of the robots in ``robots``, row by
            row, NaN rows where none arrived (None: none at all); the safety filter uses them
            instead of estimating the teammates' velocities from how ``robots`` changes.
        away_static: (M,) bool, rows of ``away`` the safety filter takes as static (a scan's
            cluster edges, ``Observation.away_static``); None: none.
    """

    position: np.ndarray
    rel: np.ndarray
    rel_valid: np.ndarray | None = None
    away: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    robots: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    zeta_nbr: np.ndarray | None = None
    estimate_nbr: np.ndarray | None = None
    centroid: np.ndarray | None = None
    v_dwa_nbr: np.ndarray | None = None
    velocity: np.ndarray | None = None
    robots_vel: np.ndarray | None = None
    away_static: np.ndarray | None = None


@dataclass
class Odometry:
    """What each robot knows of itself: position (B, N, 2), velocity (B, N, 2), heading (B, N)."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray


@dataclass
class GroundTruth:
    """The simulator's state at a step, for sensing and scoring only (never for a controller).

    Attributes:
        step, t: step index and time (s).
        position, velocity: (B, N, 2); yaw: (B, N).
        closest: (B, N, K, 3) closest boundary point (x, y) of every obstacle to every robot, distance.
        distances: (B, N, N) robot centre distances.
        offsets: (K, 2) obstacle displacements from their scenario geometry.
        active: (B,) bool, episodes still running.
    """

    step: int
    t: float
    position: np.ndarray
    velocity: np.ndarray
    yaw: np.ndarray
    closest: np.ndarray
    distances: np.ndarray
    offsets: np.ndarray
    active: np.ndarray


@dataclass(frozen=True)
class Compiled:
    """A scenario turned into the arrays every engine reads (``simulation.compile.compile_scenario``).

    Attributes:
        world: the obstacles in array form.
        start: (N, 2) nominal starts; desired: (N, 2) desired positions p*_i.
        desired_rel: (N, K, 2) p*_j − p*_i per neighbour slot; nbr, nbr_w, nbr_cnt: the neighbour table.
        offsets: (T + 1, K_obs, 2) obstacle displacements at every step.
        ref_path, ref_cum: (W, 2) the centroid reference and its cumulative arc lengths.
        params: the parameter vector (``control.params``), effective gains included.
        c_f: (N,) each robot's effective formation gain (``control.gains``).
        safety: the safety filter's parameter vector (``control.safety.params``) for the
            simulators' loop (period ``sim.dt``, no latency).
        n_steps, log_every: the horizon in steps and the logging period in steps.
        links: the ``comms`` section (loss, delay, failures; ``comms.plan.LinkPlan``).
        goal_path: (W', 2) the goal's waypoints the scorer checks, (0, 2) for a point goal.
        payload: the kinematic payload check's tables (``simulation.payload.payload_tables``);
            None = no payload.
        takeover: the takeover planner's tables (``planning.takeover.takeover_tables``)
            when ``params[TAKEOVER]`` arms it; None = no takeover.
    """

    world: World
    start: np.ndarray
    desired: np.ndarray
    desired_rel: np.ndarray
    nbr: np.ndarray
    nbr_w: np.ndarray
    nbr_cnt: np.ndarray
    offsets: np.ndarray
    ref_path: np.ndarray
    ref_cum: np.ndarray
    params: np.ndarray
    c_f: np.ndarray
    safety: np.ndarray
    n_steps: int
    log_every: int
    links: LinkPlan
    goal_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    payload: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    takeover: tuple[Any, ...] | None = None


@dataclass
class Setup:
    """What a part's factory gets: the scenario, its compiled arrays, the episodes' starts and seeds."""

    scenario: Scenario
    compiled: Compiled
    starts: np.ndarray
    seeds: Sequence[int]
    first_episode: int = 0  # index in the whole run of this setup's episode 0 (runs split over processes)

    @property
    def episodes(self) -> int:
        return int(self.starts.shape[0])

    @property
    def robots(self) -> int:
        return int(self.starts.shape[1])
