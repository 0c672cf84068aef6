"""The MuJoCo model of a scenario: what is built, and clear errors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from omniform.config import builtin_names, load_scenario
from omniform.simulation.mujoco.model import build_scene

from .conftest import mujoco_scenario


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_scenario_builds(name):
    s = load_scenario(name, ["backend=mujoco"])
    sc = build_scene(s)
    m = sc.model
    n = s.n_robots
    # x, y, yaw joint and one velocity servo each per robot; nothing else moves but a payload (a free
    # joint: 7 qpos, 6 dof)
    plate = s.payload is not None
    assert (m.nq, m.nv, m.nu) == (3 * n + 7 * plate, 3 * n + 6 * plate, 3 * n)
    moving = [o.is_moving for o in s.world.obstacles]
    assert m.nmocap == sum(moving)
    assert np.count_nonzero(sc.obstacle_of_geom >= 0) == len(s.world.obstacles)
    # the start keyframe puts every robot at its scenario start, heading 0
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    for i, p in enumerate(s.robots.start):
        assert d.xpos[sc.robot_bodies[i], :2] == pytest.approx(p, abs=1e-9)
        assert d.qpos[sc.qpos[i, 2]] == 0.0
    # the Nexus body: 20 kg box of 0.425 x 0.375 x 0.1 m
    assert m.body_mass[sc.robot_bodies[0]] == pytest.approx(20.0)
    assert 2 * m.geom_size[sc.chassis[0]] == pytest.approx([0.425, 0.375, 0.1])


def test_geometry_of_each_obstacle_kind():
    s = mujoco_scenario(
        world={"obstacles": [
            {"circle": {"center": [3, 1], "radius": 0.5}},
            {"polygon": [[-3, -1], [-2, -1.5], [-1.5, -0.5]]},
            {"segment": {"from": [-4, 4], "to": [4, 4]}},
        ]},
        mujoco={"obstacle_height": 0.8, "wall_thickness": 0.04},
    )
    sc = build_scene(s)
    m = sc.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    G = mujoco.mjtObj.mjOBJ_GEOM
    cyl = mujoco.mj_name2id(m, G, "obs0")
    assert m.geom_type[cyl] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert m.geom_size[cyl, :2] == pytest.approx([0.5, 0.4])
    assert d.geom_xpos[cyl] == pytest.approx([3, 1, 0.4])
    prism = mujoco.mj_name2id(m, G, "obs1")
    assert m.geom_type[prism] == mujoco.mjtGeom.mjGEOM_MESH
    wall = mujoco.mj_name2id(m, G, "obs2")
    assert m.geom_type[wall] == mujoco.mjtGeom.mjGEOM_BOX
    assert 2 * m.geom_size[wall] == pytest.approx([8.0, 0.04, 0.8])
    assert d.geom_xpos[wall] == pytest.approx([0, 4, 0.4])


def test_dt_not_a_multiple_of_the_physics_step_is_a_clear_error():
    s = mujoco_scenario(sim={"dt": 0.0125}, mujoco={"timestep": 0.005})
    with pytest.raises(ValueError, match=r"sim.dt \(0.0125 s\) must be a whole multiple of mujoco.timestep"):
        build_scene(s)


def test_low_obstacles_are_rejected_by_the_config():
    from omniform.config import ScenarioError

    with pytest.raises(ScenarioError, match="obstacle_height"):
        mujoco_scenario(mujoco={"obstacle_height": 0.15})
