"""Cross-field checks of a scenario that need the physics: what cannot succeed, and what might not.

:func:`scenario_errors` lists what makes every episode fail or every run impossible (the
:class:`~omniform.config.scenario_model.Scenario` validator raises them, path-named);
:func:`scenario_warnings` lists what may defeat the run without making it impossible (the
commands log them on stderr and ``run`` adds them to its summary). Units: metres, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .common import Problem, dist, fmt_num, fmt_point
from .limits import MAX_PLAN_CELLS, MAX_STEPS, MAX_SUBSTEPS
from .payload import payload_errors

if TYPE_CHECKING:
    from .obstacles import ObstacleConfig
    from .scenario_model import Scenario

#: Smallest principal moment of inertia of the MuJoCo chassis (kg m^2): MuJoCo's compiler refuses
#: moving bodies below mjMINVAL = 1e-15; 1e-12 keeps three orders of magnitude of margin.
MIN_INERTIA = 1e-12

#: Controllers whose command holds the formation term u^f updated every step (eq. 3.3, 3.14).
FORMATION_LAWS = ("reactive", "dwa")


def scenario_errors(s: Scenario) -> list[Problem]:
    """Problems that make the scenario impossible to run or to succeed, as ``(path, message)``."""
    found: list[Problem] = []
    found += _rate_errors(s)
    found += _dwa_errors(s)
    found += _mujoco_errors(s)
    found += _stability_errors(s)
    found += _planning_errors(s)
    found += _goal_errors(s)
    found += payload_errors(s)
    return found


def scenario_warnings(s: Scenario) -> list[Problem]:
    """What may keep episodes from succeeding, or make success meaningless, with why."""
    found: list[Problem] = []
    found += _goal_warnings(s)
    if s.success.settle_time >= s.sim.t_max:
        found.append(
            (
                "success.settle_time",
                f"{fmt_num(s.success.settle_time)} s is not shorter than sim.t_max = "
                f"{fmt_num(s.sim.t_max)} s: "
                "no episode can succeed (fine for a run cut short on purpose)",
            )
        )
    if s.sensing.mode == "lidar":
        found += _lidar_warnings(s)
    found += _robot_safe_warnings(s)
    found += _mujoco_body_warnings(s)
    return found


def _mujoco_body_warnings(s: Scenario) -> list[Problem]:
    """MuJoCo's chassis larger than the body disc the controllers keep apart (``robots.radius``
    given smaller than the chassis' circumradius; not given, it is that circumradius)."""
    if s.backend != "mujoco":
        return []
    ln, w = float(s.mujoco.body_size[0]), float(s.mujoco.body_size[1])
    need = s.mujoco.body_circumradius
    if float(s.robots.radius) >= need - 0.01:
        return []
    return [
        (
            "robots.radius",
            f"{fmt_num(float(s.robots.radius))} m is smaller than the MuJoCo chassis' circumradius "
            f"({fmt_num(round(need, 3))} m for mujoco.body_size {fmt_num(ln)} x {fmt_num(w)} m): the "
            "controllers keep smaller discs apart than the bodies that collide; leave robots.radius "
            "out for the chassis' own",
        )
    ]


def _robot_safe_warnings(s: Scenario) -> list[Problem]:
    """A ``controller.robot_safe_distance`` the desired formation itself breaks: the robots push
    each other off in the formation they are asked to hold (the default avoids it)."""
    from omniform.control.params import formation_body_gap, resolve_fixes

    given = s.controller.robot_safe_distance
    if given is None or s.controller.type not in FORMATION_LAWS:
        return []
    if not resolve_fixes(s.controller).robot_avoidance:
        return []
    gap = formation_body_gap(s)
    if float(given) < gap:
        return []
    return [
        (
            "controller.robot_safe_distance",
            f"{fmt_num(float(given))} m is not less than the least gap between two robot bodies in the "
            f"desired formation ({fmt_num(gap)} m): the robots push each other off in the formation "
            "itself, which usually ends in a limit cycle (stalled); leave it out for the default "
            "min(0.3, 0.9 x that gap)",
        )
    ]


# --------------------------------------------------------------------------------------------
# Rates and step counts


def _rate_errors(s: Scenario) -> list[Problem]:
    dt = float(s.sim.dt)
    rate = float(s.sensing.lidar.rate_hz)
    if s.sensing.mode == "lidar" and rate * dt > 1.0 + 1e-9:
        return [
            (
                "sensing.lidar.rate_hz",
                f"{fmt_num(rate)} Hz scans more often than once per step (sim.dt = {fmt_num(dt)} s); "
                f"the simulators scan at most 1/sim.dt = {fmt_num(1.0 / dt)} Hz",
            )
        ]
    return []


def _dwa_errors(s: Scenario) -> list[Problem]:
    if s.controller.type != "dwa":
        return []
    if s.actuator.max_accel is None and s.controller.dwa.max_accel is None:
        # the dynamic window and eq. 3.12 are built on a finite acceleration
        return [
            (
                "controller.dwa.max_accel",
                "the DWA needs an acceleration limit (m/s^2) and actuator.max_accel is null "
                "(no limit): give controller.dwa.max_accel",
            )
        ]
    period = float(s.controller.dwa.period)
    if period > float(s.sim.t_max):
        return [
            (
                "controller.dwa.period",
                f"{fmt_num(period)} s between decisions is longer than the run (sim.t_max = "
                f"{fmt_num(s.sim.t_max)} s): DWA would decide once, at the start",
            )
        ]
    return []


def _mujoco_errors(s: Scenario) -> list[Problem]:
    if s.backend != "mujoco":
        return []
    h = float(s.mujoco.timestep)
    ratio = float(s.sim.dt) / h
    if round(ratio) > MAX_SUBSTEPS:
        return [
            (
                "mujoco.timestep",
                f"{fmt_num(h)} s gives {ratio:.3g} physics steps per sim.dt = {fmt_num(s.sim.dt)} s; at most "
                f"{MAX_SUBSTEPS} (a larger timestep, or a smaller sim.dt)",
            )
        ]
    ln, w, z = (float(x) for x in s.mujoco.body_size)
    inertia = float(s.mujoco.body_mass) * min(ln * ln + w * w, w * w + z * z, ln * ln + z * z) / 12.0
    if inertia < MIN_INERTIA:
        return [
            (
                "mujoco.body_mass",
                f"{fmt_num(s.mujoco.body_mass)} kg in a {fmt_num(ln)} x {fmt_num(w)} x {fmt_num(z)} m "
                f"chassis gives a moment of inertia of {inertia:.3g} kg m^2; MuJoCo needs bodies above "
                f"{MIN_INERTIA:g} (a heavier or larger body)",
            )
        ]
    steps = float(s.sim.t_max) / h
    if steps > MAX_STEPS:
        return [
            (
                "mujoco.timestep",
                f"sim.t_max / mujoco.timestep = {steps:.3g} physics steps per episode; at most "
                f"{MAX_STEPS:.0e} "
                "(a larger timestep or a shorter sim.t_max)",
            )
        ]
    return []


# --------------------------------------------------------------------------------------------
# The formation loop


def _formation_lambda(s: Scenario, c_f: np.ndarray) -> float:
    """λ_max of C L (C = diag of the robots' gains): real, as C L is similar to C^½ L C^½."""
    lap = s.formation.laplacian()
    sq = np.sqrt(np.maximum(c_f, 0.0))
    return float(np.linalg.eigvalsh(sq[:, None] * lap * sq[None, :]).max())


def _stability_errors(s: Scenario) -> list[Problem]:
    """The sampled formation loop x_{k+1} = (I − T C L) x_k diverges when T λ_max(C L) >= 2.

    T is the period the formation term's inputs are updated at (``sim.dt``, or the scan period in
    lidar mode without the motion broadcast), C the gains the robots use (``control.gains``).
    """
    if s.controller.type not in FORMATION_LAWS or not s.controller.terms.formation:
        return []
    from omniform.control.gains import formation_gains, robot_degrees, simulator_timing

    timing = simulator_timing(s)
    period = timing.period  # Euler's step; a message delay on top is the gains' bound's business
    c_f = formation_gains(s, timing)
    # Gershgorin: every eigenvalue of C L is at most max_i 2 c_i d_i, so most scenarios skip the eig
    if period * float(np.max(2.0 * c_f * robot_degrees(s))) < 2.0:
        return []
    lam = _formation_lambda(s, c_f)
    if period * lam < 2.0:
        return []
    scan = s.sensing.mode == "lidar" and not s.sensing.perception.broadcast_motion
    what = "sensing.lidar.rate_hz" if scan else "sim.dt"
    step = (
        f"the scan period T = 1/rate_hz = {fmt_num(period)} s"
        if scan
        else f"T = sim.dt = {fmt_num(period)} s"
    )
    lam_l = float(np.linalg.eigvalsh(s.formation.laplacian()).max())
    return [
        (
            what,
            f"the formation loop is unstable at {step}: T·λ_max(C·L) = {period * lam:.3g} (c_f = "
            f"{fmt_num(float(c_f.max()))}, λ_max(L) = {fmt_num(lam_l)}), and explicit Euler steps of the "
            f"formation term need it below 2; use T < {fmt_num(2.0 / lam)} s or a smaller "
            "controller.gains.c_f (controller.fixes.sampled_gain bounds c_f by the period)",
        )
    ]


# --------------------------------------------------------------------------------------------
# Goal, waypoints and planning bounds


def _slack(s: Scenario) -> float:
    """How far (m) a robot may be from its spot in a successful episode.

    The centroid is within ``goal.tolerance`` of the goal; with formation error e_f the robots'
    deviations δ_i from the desired offsets (Σ δ_i = 0) satisfy |δ_i| <= sqrt((N − 1) E) e_f
    (along a path of at most N − 1 edges, each edge deviation at most sqrt(E) e_f).
    """
    n = s.n_robots
    e = len(s.formation.edge_list())
    return float(s.goal.tolerance) + math.sqrt((n - 1) * e) * float(s.success.formation_tolerance)


def _static(s: Scenario) -> list[tuple[int, ObstacleConfig]]:
    return [(k, o) for k, o in enumerate(s.world.obstacles) if not o.is_moving]


def _blocked_spots(s: Scenario, goal: Sequence[float]) -> list[tuple[int, int, float]]:
    """``(robot, obstacle, depth)`` for every robot body that overlaps a static obstacle at its spot."""
    r = float(s.robots.radius)
    d = s.formation.position_array()
    spots = np.asarray(goal, dtype=float) + d - d.mean(axis=0)  # the desired formation, centroid at goal
    out = []
    for i, q in enumerate(spots):
        for k, o in _static(s):
            depth = r - o.signed_distance((float(q[0]), float(q[1])))
            if depth > 0:
                out.append((i, k, depth))
    return out


def _goal_path(s: Scenario) -> str:
    return "goal.position" if s.goal.position is not None else f"goal.waypoints[{len(s.goal.points) - 1}]"


def _world_box(s: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Corners (m) of the box around the starts, the goal points and the obstacles at t = 0."""
    pts = [np.asarray(s.robots.start, dtype=float), np.asarray(s.goal.points, dtype=float)]
    for o in s.world.obstacles:
        if o.circle is not None:
            c, rad = np.asarray(o.circle.center), o.circle.radius
            pts.append(np.array([c - rad, c + rad]))
        elif o.polygon is not None:
            pts.append(np.asarray(o.polygon, dtype=float))
        elif o.segment is not None:
            pts.append(np.asarray([o.segment.from_, o.segment.to], dtype=float))
    allp = np.concatenate([p.reshape(-1, 2) for p in pts])
    return allp.min(axis=0), allp.max(axis=0)


def _goal_errors(s: Scenario) -> list[Problem]:
    found: list[Problem] = []
    goal = s.goal.final_goal
    slack = _slack(s)
    for i, k, depth in _blocked_spots(s, goal):
        if depth > slack:
            found.append(
                (
                    _goal_path(s),
                    f"cannot succeed: with the formation's centroid at the goal {fmt_point(goal)}, robot "
                    f"{i}'s body lies {fmt_num(depth)} m inside world.obstacles[{k}] "
                    f"({s.world.obstacles[k].kind}), more than goal.tolerance + "
                    f"sqrt((N-1)·E)·success.formation_tolerance = {fmt_num(slack)} m "
                    "allow; move the goal or the obstacle",
                )
            )
    lo, hi = _world_box(s)
    span = float(np.hypot(*(hi - lo)))
    if s.goal.tolerance > span:
        found.append(
            (
                "goal.tolerance",
                f"{fmt_num(s.goal.tolerance)} m is larger than the whole world ({fmt_num(span)} m across the "
                "starts, goal and obstacles): every episode would count as reached without moving",
            )
        )
    return found


def _goal_warnings(s: Scenario) -> list[Problem]:
    found: list[Problem] = []
    goal = s.goal.final_goal
    slack = _slack(s)
    for i, k, depth in _blocked_spots(s, goal):
        if depth <= slack:
            found.append(
                (
                    _goal_path(s),
                    f"with the centroid at the goal, robot {i}'s body overlaps world.obstacles[{k}] by "
                    f"{fmt_num(depth)} m: success is only possible at the edge of goal.tolerance and "
                    "success.formation_tolerance",
                )
            )
    inside = [k for k, o in _static(s) if o.signed_distance(goal) < 0]
    if inside and not _blocked_spots(s, goal):
        k = inside[0]
        found.append(
            (
                _goal_path(s),
                f"the goal {fmt_point(goal)} lies inside world.obstacles[{k}] ({s.world.obstacles[k].kind}): "
                "the robots' places around it are free, but the formation has to straddle the obstacle "
                "to get there, which the reactive law rarely manages",
            )
        )
    for w, point in enumerate(s.goal.points[:-1]):
        blocked = _blocked_spots(s, point)
        if blocked:
            i, k, depth = max(blocked, key=lambda b: b[2])
            found.append(
                (
                    f"goal.waypoints[{w}]",
                    f"with the centroid at this waypoint, robot {i}'s body lies {fmt_num(depth)} m inside "
                    f"world.obstacles[{k}]: the formation cannot pass through it and may miss the waypoint",
                )
            )
    centroid = np.asarray(s.robots.start, dtype=float).mean(axis=0)
    away = dist((float(centroid[0]), float(centroid[1])), goal)
    if 0 < away <= s.goal.tolerance:
        found.append(
            (
                "goal.tolerance",
                f"{fmt_num(s.goal.tolerance)} m covers the start centroid ({fmt_num(away)} m from the goal): "
                "episodes count as reached without moving toward it",
            )
        )
    return found


def _planning_errors(s: Scenario) -> list[Problem]:
    p = s.planning
    if p.enabled is False:
        return []
    found: list[Problem] = []
    if p.bounds is not None:
        (x0, y0), (x1, y1) = p.bounds
        centroid = np.asarray(s.robots.start, dtype=float).mean(axis=0)
        named = [("the start centroid", (float(centroid[0]), float(centroid[1])))]
        named += [(f"goal point {k}", q) for k, q in enumerate(s.goal.points)]
        for what, q in named:
            if not (x0 <= q[0] <= x1 and y0 <= q[1] <= y1):
                found.append(
                    (
                        "planning.bounds",
                        f"{what} {fmt_point(q)} lies outside the planning grid "
                        f"[[{fmt_num(x0)}, {fmt_num(y0)}], "
                        f"[{fmt_num(x1)}, {fmt_num(y1)}]]: no path can reach it; enlarge planning.bounds "
                        "(or remove them to derive the grid from the world)",
                    )
                )
        return found
    if p.enabled != True:  # noqa: E712 (auto: a grid too large is declined when deciding)
        return found
    # the derived grid: the box around starts, goal points and obstacles, padded; noisy starts
    # widen it by a few SDs at run time
    lo, hi = _world_box(s)
    pad = float(p.padding) + 4.0 * float(s.robots.start_noise_sd)
    w, h = (float(x) + 2 * pad for x in hi - lo)
    cells = (w / p.resolution + 1) * (h / p.resolution + 1)  # Python floats: inf, not an overflow
    if cells > MAX_PLAN_CELLS:
        found.append(
            (
                "planning.resolution",
                f"{fmt_num(p.resolution)} m gives a planning grid of about {cells:.3g} cells over the "
                f"{fmt_num(w)} x {fmt_num(h)} m world; at most {MAX_PLAN_CELLS:.3g} (use a coarser grid)",
            )
        )
    return found


# --------------------------------------------------------------------------------------------
# Lidar


def _lidar_warnings(s: Scenario) -> list[Problem]:
    cfg = s.sensing.lidar
    found: list[Problem] = []
    d = s.formation.position_array()
    far = max(float(np.hypot(*(d[j] - d[i]))) for i, j in s.formation.edge_list())  # farthest neighbour
    spacing = float(cfg.fov) / int(cfg.beams)
    shroud = float(cfg.shroud_radius)
    seen = 2.0 * math.asin(min(1.0, shroud / far)) if shroud > 0 else 0.0
    if spacing > seen:
        found.append(
            (
                "sensing.lidar.beams",
                f"{cfg.beams} beams over {fmt_num(cfg.fov)} rad are {fmt_num(spacing)} rad apart, wider "
                "than a "
                f"teammate's shroud ({fmt_num(shroud)} m) seen from {fmt_num(far)} m ({fmt_num(seen)} rad): "
                "neighbours fall between beams, and their estimates come from the start prior and the "
                "broadcast odometry instead of the scans",
            )
        )
    if cfg.max_range < far:
        found.append(
            (
                "sensing.lidar.max_range",
                f"{fmt_num(cfg.max_range)} m is shorter than the desired distance to a graph neighbour "
                f"({fmt_num(far)} m): that neighbour is out of range in formation",
            )
        )
    # the lidar returns nothing nearer than min_range: beyond the body's edge that is a blind band
    off = float(np.hypot(*cfg.mount_offset))
    edge = float(s.robots.radius) - off  # the body's edge seen from the lidar, at its nearest
    if float(cfg.min_range) > edge + 1e-9:
        found.append(
            (
                "sensing.lidar.min_range",
                f"{fmt_num(cfg.min_range)} m reaches {fmt_num(float(cfg.min_range) - edge)} m beyond the "
                f"robot's body (robots.radius {fmt_num(s.robots.radius)} m, the lidar {fmt_num(off)} m "
                "off its centre): an obstacle that close returns nothing, so a robot can touch what its "
                "lidar no longer sees (a point robot, radius 0, sees nothing within min_range)",
            )
        )
    noise = float(cfg.noise_sd_rel) * far
    if noise > float(s.sensing.perception.gate):
        found.append(
            (
                "sensing.lidar.noise_sd_rel",
                f"a range noise SD of {fmt_num(noise)} m at the neighbour distance {fmt_num(far)} m exceeds "
                f"sensing.perception.gate = {fmt_num(s.sensing.perception.gate)} m: scans will rarely match "
                "a tracked neighbour",
            )
        )
    return found
