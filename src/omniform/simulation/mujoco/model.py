"""A scenario as a MuJoCo model (MJCF): floor, obstacles with height, Nexus robots with lidar shrouds.

What is built (SPEC §2, thesis §4.2):

* a floor plane (drawing only: the robots have no vertical degree of freedom, so gravity and the
  floor contact would only cost time);
* each obstacle with ``mujoco.obstacle_height``: a circle is a cylinder, a convex polygon a prism
  (an inline convex mesh, no file), a wall segment a thin box of ``mujoco.wall_thickness`` for the
  contacts plus two one-sided planes on its centre line, facing both ways, that the lidar sees (so
  the lidar sees the same zero-thickness segment as the 2D engine). A moving obstacle hangs on a
  mocap body at its reference point (circle centre, vertex mean, segment midpoint) that the
  simulator moves along :meth:`omniform.world.world.World.offsets`;
* each robot a rigid box of ``mujoco.body_size`` and ``mujoco.body_mass`` on three joints (slide x,
  slide y, hinge yaw, so the slides stay world-aligned and ``qpos`` is the world pose), driven by
  force-limited velocity servos, with viscous wheel resistance (``wheel_damping``) on the slides, four
  wheels for the picture and the lidar shroud (a cylinder of ``sensing`` shroud radius) on top;
* with a ``payload``, a free box resting on the supporting robots (:mod:`.payload`).

Geom groups: 0 drawing only, 1 what the lidar sees (obstacles, wall planes, shrouds), 2 contact only
(chassis, wall boxes). Contacts: robots collide with each other through the contact bits, and with
each obstacle through an explicit contact pair whose gap (:data:`CLEARANCE_RANGE`) makes MuJoCo report
the chassis–obstacle distance before they touch; obstacles never collide with each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from omniform.config.backend import GROUND_CLEARANCE

__all__ = [
    "CLEARANCE_RANGE", "LIDAR_GROUPS", "MujocoScene", "build_scene", "lidar_shroud_radius", "scene_xml",
]

#: Gap of the robot–obstacle contact pairs (m): MuJoCo (≥ 3.9) reports pairs nearer than margin + gap
#: as contacts but makes forces only below the margin (0), so the collision detector measures the
#: chassis–obstacle clearance whenever it is below this.
CLEARANCE_RANGE = 1.0

#: ``geomgroup`` mask for ray casts: only group 1 (obstacles, wall planes, shrouds).
LIDAR_GROUPS = np.array([0, 1, 0, 0, 0, 0], dtype=np.uint8)

_ROBOT_RGBA = ("0.85 0.33 0.10", "0.00 0.45 0.74", "0.47 0.67 0.19", "0.49 0.18 0.56", "0.93 0.69 0.13",
               "0.30 0.75 0.93", "0.64 0.08 0.18")
_OBSTACLE_RGBA = "0.25 0.30 0.50 1"
_MOVING_RGBA = "0.80 0.45 0.20 1"


@dataclass(frozen=True)
class MujocoScene:
    """A compiled model and where each robot and obstacle lives in it.

    Attributes:
        model: the compiled ``mujoco.MjModel``.
        xml: the MJCF text it was compiled from.
        qpos: (N, 3) int, ``qpos`` addresses of robot i's x, y, yaw (the world pose).
        qvel: (N, 3) int, ``qvel`` addresses of the same joints.
        actuators: (N, 3) int, actuator ids (x, y, yaw velocity servos).
        robot_bodies: (N,) int, body ids.
        chassis: (N,) int, chassis geom ids (the contact geoms of the robots).
        obstacle_of_geom: (ngeom,) int, obstacle index of each contact geom, −1 for none.
        robot_of_geom: (ngeom,) int, robot index of each chassis geom, −1 for none.
        mocap: (K,) int, mocap index of obstacle k, −1 for a static one.
        references: (K, 3) mocap position of each obstacle at zero offset (reference point, z = 0).
        lidar_height: height of the lidar rays above the floor in m.
        body_z: height of the chassis centre in m.
    """

    model: mujoco.MjModel
    xml: str
    qpos: np.ndarray
    qvel: np.ndarray
    actuators: np.ndarray
    robot_bodies: np.ndarray
    chassis: np.ndarray
    obstacle_of_geom: np.ndarray
    robot_of_geom: np.ndarray
    mocap: np.ndarray
    references: np.ndarray
    lidar_height: float
    body_z: float

    @property
    def n_robots(self) -> int:
        return int(self.qpos.shape[0])


def lidar_shroud_radius(scenario: Any) -> float:
    """The shroud radius of the scenario's lidar (the sensing config's, else the RPLidar default)."""
    from omniform.perception.lidar import LidarConfig

    lidar = getattr(scenario.sensing, "lidar", None)
    r = getattr(lidar, "shroud_radius", None)
    return float(LidarConfig().shroud_radius if r is None else r)


def _f(*xs: float) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def _obstacle_xml(k: int, obs: dict, height: float, thickness: float, moving: bool) -> tuple[str, str, tuple]:
    """(geoms, mesh asset, reference point) of obstacle k; coordinates relative to the reference."""
    rgba = _MOVING_RGBA if moving else _OBSTACLE_RGBA
    contact = 'contype="0" conaffinity="0"'  # robot contacts come from explicit pairs
    if obs.get("circle") is not None:
        c = obs["circle"]
        ref = (float(c["center"][0]), float(c["center"][1]))
        geom = (f'<geom name="obs{k}" type="cylinder" size="{_f(float(c["radius"]), height / 2)}" '
                f'pos="0 0 {height / 2:.6g}" group="1" {contact} rgba="{rgba}"/>')
        return geom, "", ref
    if obs.get("polygon") is not None:
        v = np.asarray(obs["polygon"], dtype=float)
        ref = (float(v[:, 0].mean()), float(v[:, 1].mean()))
        rel = v - np.asarray(ref)
        verts = " ".join(f"{_f(x, y, 0.0)} {_f(x, y, height)}" for x, y in rel)
        asset = f'<mesh name="obs{k}_prism" vertex="{verts}"/>'
        geom = f'<geom name="obs{k}" type="mesh" mesh="obs{k}_prism" group="1" {contact} rgba="{rgba}"/>'
        return geom, asset, ref
    s = obs["segment"]
    a = np.asarray(s["from"], dtype=float)
    b = np.asarray(s["to"], dtype=float)
    ref = (float((a[0] + b[0]) / 2), float((a[1] + b[1]) / 2))
    d = (b - a) / np.linalg.norm(b - a)
    half = float(np.linalg.norm(b - a)) / 2
    yaw = math.degrees(math.atan2(d[1], d[0]))
    z = height / 2
    box = (f'<geom name="obs{k}" type="box" size="{_f(half, thickness / 2, z)}" pos="0 0 {z:.6g}" '
           f'euler="0 0 {yaw:.6g}" group="2" {contact} rgba="{rgba}"/>')
    # planes are one-sided for rays (hit from the side the normal points to): one per side
    planes = "".join(
        f'<geom name="obs{k}_face{side}" type="plane" size="{_f(half, z, 0.01)}" pos="0 0 {z:.6g}" '
        f'xyaxes="{_f(sgn * d[0], sgn * d[1], 0, 0, 0, 1)}" group="1" contype="0" conaffinity="0" '
        f'rgba="{rgba}"/>'
        for side, sgn in ((0, 1.0), (1, -1.0))
    )
    return box + planes, "", ref


def _robot_xml(
    i: int, start: np.ndarray, cfg: Any, shroud_r: float, wheel_r: float, wheel_span: float
) -> tuple[str, str]:
    """(body MJCF, its initial ``qpos`` x y yaw) of robot i."""
    length, width, h = (float(x) for x in cfg.body_size)
    sh = float(cfg.shroud_height)
    z = GROUND_CLEARANCE + h / 2
    rgba = _ROBOT_RGBA[i % len(_ROBOT_RGBA)]
    slide = f'damping="{float(cfg.wheel_damping):.6g}"'
    # wheel centres: l_x + l_y = wheel_span with l_x/l_y in the ratio of the chassis sides
    lx = wheel_span * length / (length + width)
    ly = wheel_span - lx
    wheels = "".join(
        f'<geom type="cylinder" size="{_f(wheel_r, 0.02)}" pos="{_f(sx * lx, sy * (ly + 0.03), -h / 2)}" '
        f'euler="90 0 0" group="0" contype="0" conaffinity="0" density="0" rgba="0.15 0.15 0.15 1"/>'
        for sx in (1, -1) for sy in (1, -1)
    )
    return (
        f'<body name="robot{i}" pos="0 0 {z:.6g}">'
        f'<joint name="robot{i}_x" type="slide" axis="1 0 0" {slide}/>'
        f'<joint name="robot{i}_y" type="slide" axis="0 1 0" {slide}/>'
        f'<joint name="robot{i}_yaw" type="hinge" axis="0 0 1"/>'
        f'<geom name="robot{i}_chassis" type="box" size="{_f(length / 2, width / 2, h / 2)}" '
        f'mass="{float(cfg.body_mass):.6g}" group="2" contype="1" conaffinity="1" '
        f'friction="{float(cfg.friction):.6g} 0.005 0.0001" rgba="{rgba} 1"/>'
        f'<geom name="robot{i}_front" type="box" size="0.04 0.04 0.005" '
        f'pos="{_f(length / 2 - 0.05, 0, h / 2)}" '
        f'group="0" contype="0" conaffinity="0" density="0" rgba="1 1 1 1"/>'
        f'<geom name="robot{i}_shroud" type="cylinder" size="{_f(shroud_r, sh / 2)}" '
        f'pos="0 0 {h / 2 + sh / 2:.6g}" group="1" contype="0" conaffinity="0" density="0" '
        f'rgba="0.1 0.1 0.1 1"/>'
        f"{wheels}</body>"
    ), f"{start[0]:.9g} {start[1]:.9g} 0"


def scene_xml(scenario: Any, start: np.ndarray | None = None) -> str:
    """The MJCF text of a scenario (robots at ``start`` (N, 2), default ``robots.start``)."""
    cfg = scenario.mujoco
    dt = float(scenario.sim.dt)
    ratio = dt / float(cfg.timestep)
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ValueError(
            f"sim.dt ({dt:g} s) must be a whole multiple of mujoco.timestep ({float(cfg.timestep):g} s)"
        )
    p0 = np.asarray(scenario.robots.start if start is None else start, dtype=float).reshape(-1, 2)
    height = float(cfg.obstacle_height)
    shroud_r = lidar_shroud_radius(scenario)
    assets: list[str] = []
    world: list[str] = []
    for k, o in enumerate(scenario.world.obstacles):
        d = o.model_dump(by_alias=True)
        moving = bool(d.get("motion"))
        geoms, asset, ref = _obstacle_xml(k, d, height, float(cfg.wall_thickness), moving)
        if asset:
            assets.append(asset)
        if moving:
            world.append(f'<body name="obs{k}_mocap" mocap="true" pos="{_f(*ref, 0.0)}">{geoms}</body>')
        else:
            world.append(f'<frame pos="{_f(*ref, 0.0)}">{geoms}</frame>')
    g = scenario.goal
    tol = float(g.tolerance)
    goal = np.asarray(g.final_goal, dtype=float)
    world.append(f'<geom name="goal" type="cylinder" size="{_f(tol, 0.002)}" pos="{_f(*goal, 0.003)}" '
                 f'group="0" contype="0" conaffinity="0" rgba="0.1 0.8 0.2 0.6"/>')
    for w, pt in enumerate(g.waypoints or []):
        world.append(f'<geom name="waypoint{w}" type="cylinder" size="0.05 0.002" pos="{_f(*pt, 0.004)}" '
                     f'group="0" contype="0" conaffinity="0" rgba="0.1 0.6 0.2 0.8"/>')
    robots = []
    qpos0 = []
    for i in range(len(p0)):
        body, q = _robot_xml(i, p0[i], cfg, shroud_r, float(scenario.robot.wheel_radius),
                             float(scenario.robot.wheel_base))
        robots.append(body)
        qpos0.append(q)
    kv, f = float(cfg.servo_gain), float(cfg.force_limit)
    kw, tq = float(cfg.yaw_servo_gain), float(cfg.torque_limit)
    acts = [f'<velocity name="robot{i}_{a}" joint="robot{i}_{joint}" kv="{gain:.6g}" '
            f'forcerange="{_f(-limit, limit)}" forcelimited="true"/>'
            for i in range(len(p0))
            for a, joint, gain, limit in (("vx", "x", kv, f), ("vy", "y", kv, f), ("wz", "yaw", kw, tq))]
    fr = float(cfg.friction)
    pairs = [f'<pair geom1="robot{i}_chassis" geom2="obs{k}" margin="0" gap="{CLEARANCE_RANGE:.6g}" '
             f'condim="3" friction="{_f(fr, fr, 0.005, 0.0001, 0.0001)}"/>'
             for i in range(len(p0)) for k in range(len(scenario.world.obstacles))]
    if getattr(scenario, "payload", None) is not None:
        from omniform.simulation.mujoco.payload import payload_xml

        body, plate_pairs, plate_q = payload_xml(scenario, p0)
        robots.append(body)
        pairs.append(plate_pairs)
        qpos0.append(plate_q)
    lo, hi = scene_extent(scenario, p0)
    span = float(max(hi - lo) + 5.0)  # wider than any camera view of the scene
    return (
        f'<mujoco model="{scenario.name}">'
        f'<compiler angle="degree"/>'
        f'<option timestep="{float(cfg.timestep):.6g}" integrator="implicitfast"/>'
        f'<visual><global offwidth="{int(cfg.video_size[0])}" offheight="{int(cfg.video_size[1])}"/>'
        f'<quality shadowsize="2048"/><headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/></visual>'
        f'<asset><texture name="grid" type="2d" builtin="checker" width="512" height="512" '
        f'rgb1="0.95 0.95 0.95" rgb2="0.88 0.88 0.88"/>'
        f'<material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>{"".join(assets)}</asset>'
        f'<worldbody><light pos="{_f(*(lo + hi) / 2, 12)}" dir="0 0 -1" directional="true"/>'
        f'<geom name="floor" type="plane" size="{_f(span, span, 0.1)}" pos="{_f(*(lo + hi) / 2, 0)}" '
        f'material="grid" group="0" contype="0" conaffinity="0"/>'
        f'{"".join(world)}{"".join(robots)}</worldbody>'
        f'<contact>{"".join(pairs)}</contact>'
        f'<actuator>{"".join(acts)}</actuator>'
        f'<keyframe><key name="start" qpos="{" ".join(qpos0)}"/></keyframe>'
        f"</mujoco>"
    )


def scene_extent(scenario: Any, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(2,) lower and upper corners of everything worth seeing: starts, goal points, obstacles."""
    pts = [np.asarray(start, dtype=float).reshape(-1, 2), np.asarray(scenario.goal.points, dtype=float)]
    for o in scenario.world.obstacles:
        if o.circle is not None:
            c, r = np.asarray(o.circle.center, dtype=float), float(o.circle.radius)
            pts.append(np.array([c - r, c + r]))
        elif o.polygon is not None:
            pts.append(np.asarray(o.polygon, dtype=float))
        else:
            pts.append(np.asarray([o.segment.from_, o.segment.to], dtype=float))
        if o.motion is not None and o.motion.waypoints:
            pts.append(np.asarray(o.motion.waypoints, dtype=float))
    allp = np.vstack(pts)
    return allp.min(axis=0) - 1.0, allp.max(axis=0) + 1.0


def build_scene(scenario: Any, start: np.ndarray | None = None) -> MujocoScene:
    """Compile a scenario's MuJoCo model (robots at ``start`` (N, 2), default ``robots.start``).

    Raises:
        ValueError: ``sim.dt`` is not a multiple of ``mujoco.timestep``, or MuJoCo rejects the model.
    """
    xml = scene_xml(scenario, start)
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:  # MuJoCo's compiler errors
        raise ValueError(f"MuJoCo could not build the scenario's model: {exc}") from None
    n = len(scenario.robots.start)
    name = mujoco.mj_name2id
    J, A, B, G = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_BODY,
                  mujoco.mjtObj.mjOBJ_GEOM)
    joints = np.array([[name(model, J, f"robot{i}_{a}") for a in ("x", "y", "yaw")] for i in range(n)])
    qpos = model.jnt_qposadr[joints]
    qvel = model.jnt_dofadr[joints]
    acts = np.array([[name(model, A, f"robot{i}_{a}") for a in ("vx", "vy", "wz")] for i in range(n)])
    bodies = np.array([name(model, B, f"robot{i}") for i in range(n)])
    chassis = np.array([name(model, G, f"robot{i}_chassis") for i in range(n)])
    obstacle_of_geom = -np.ones(model.ngeom, dtype=np.int64)
    robot_of_geom = -np.ones(model.ngeom, dtype=np.int64)
    robot_of_geom[chassis] = np.arange(n)
    n_obs = len(scenario.world.obstacles)
    mocap = -np.ones(n_obs, dtype=np.int64)
    refs = np.zeros((n_obs, 3))
    for k in range(n_obs):
        obstacle_of_geom[name(model, G, f"obs{k}")] = k
        bid = name(model, B, f"obs{k}_mocap")
        if bid >= 0:
            mocap[k] = model.body_mocapid[bid]
            refs[k] = model.body_pos[bid]
    chassis_h = float(scenario.mujoco.body_size[2])
    return MujocoScene(
        model=model,
        xml=xml,
        qpos=qpos,
        qvel=qvel,
        actuators=acts,
        robot_bodies=bodies,
        chassis=chassis,
        obstacle_of_geom=obstacle_of_geom,
        robot_of_geom=robot_of_geom,
        mocap=mocap,
        references=refs,
        lidar_height=GROUND_CLEARANCE + chassis_h + float(scenario.mujoco.shroud_height) / 2,
        body_z=GROUND_CLEARANCE + chassis_h / 2,
    )
