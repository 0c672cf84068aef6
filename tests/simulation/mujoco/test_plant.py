"""The MuJoCo plant and lidar sensing in the stepped engine: the same controllers, physical outcomes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from omniform.cli.main import main
from omniform.config import load_scenario
from omniform.simulation.engine import run_batch

from .conftest import mujoco_scenario


def test_the_velocity_profile_runs_before_the_servos():
    # 0.5 m/s through the Nexus profile: 1 m/s² ramp for 0.5 s, then cruise; 2 s give 0.875 m
    # (closed form), less the servo lag of a few mm
    s = mujoco_scenario(
        robots={"start": [[0, 0], [0, 3]]}, formation={"positions": [[0, 0], [0, 3]]},
        goal={"position": [0.0, 1.5]},
        controller={"terms": {"formation": False, "group": False, "avoidance": False}},
        sim={"t_max": 2.0},
    )
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.mujoco.plant import MujocoPlant
    from omniform.simulation.stepper import Setup

    starts = np.asarray(s.robots.start, dtype=float)[None]
    pl = MujocoPlant(Setup(s, compile_scenario(s), starts, [0]))
    u = np.array([[[0.5, 0.0], [0.0, 0.05]]])  # robot 1 asks for 0.05 m/s: lifted to 0.1 (S-curve)
    for k in range(200):
        pl.step(k, u, np.zeros((1, 2)), np.ones(1, dtype=bool))
    assert pl.position[0, 0, 0] == pytest.approx(0.875, abs=0.03)
    assert pl.velocity[0, 1, 1] == pytest.approx(0.1, abs=0.005)
    assert pl.odometry().position is pl.physics.odom_position


@pytest.mark.parametrize("name", ["thesis-numerical", "exp2-two-obstacles"])
def test_builtin_scenarios_succeed_in_mujoco_with_ideal_sensing(name):
    flat = run_batch(load_scenario(name), log_episodes=())
    phys = run_batch(load_scenario(name, ["backend=mujoco"]), log_episodes=())
    r, f = phys.results[0], flat.results[0]
    assert r.success and r.failure is None
    assert r.extras["backend"] == "mujoco" and r.extras["contact"] is None
    # the rigid bodies follow the kinematic model closely: same arrival within 5 s
    assert r.time_to_goal == pytest.approx(f.time_to_goal, abs=5.0)
    assert r.extras["body_clearance"] is None or r.extras["body_clearance"] > 0


def test_exp2_succeeds_in_mujoco_with_lidar_sensing():
    # the formation gain for a 5.5 Hz lidar (docs/mujoco.md: c_f = 15, tuned on ideal sensing,
    # oscillates on scans 0.18 s apart)
    s = load_scenario("exp2-two-obstacles",
                      ["backend=mujoco", "sensing.mode=lidar", "controller.gains.c_f=3"])
    r = run_batch(s, log_episodes=()).results[0]
    assert r.success, r
    assert r.extras["lidar_scans"] > 0 and r.extras["contact"] is None
    assert r.extras["neighbour_error_mean"] < 0.03


def test_driving_without_avoidance_ends_in_a_physical_collision():
    s = load_scenario("thesis-numerical", ["backend=mujoco", "controller.terms.avoidance=false"])
    r = run_batch(s, log_episodes=()).results[0]
    assert r.failure == "collision"
    c = r.extras["contact"]
    assert c["other"].startswith("obstacle") and c["depth"] > 0
    # the contact is where the run ended, on the obstacle's surface (centre (4, 7) or (1, 4), r 0.75)
    assert r.end_time == pytest.approx(c["time"], abs=0.011)
    centre = np.array([[4, 7], [1, 4]])[int(c["other"].split()[1])]
    assert np.hypot(*(np.asarray(c["position"]) - centre)) == pytest.approx(0.75, abs=0.02)


def test_cli_run_in_mujoco_writes_the_summary_and_an_mp4(tmp_path, capsys):
    code = main(["run", "exp1-square", "--set", "backend=mujoco", "--set", "sim.t_max=10",
                 "--set", "mujoco.video_size=[320, 240]", "--json", "--out", str(tmp_path)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["results"][0]["backend"] == "mujoco"
    video = tmp_path / "episode0000_mujoco.mp4"
    import imageio.v3 as iio

    frames = list(iio.imiter(video))
    assert len(frames) >= 9 and frames[0].shape == (240, 320, 3)


def test_cli_names_a_bad_mujoco_setting(capsys):
    code = main(["run", "exp1-square", "--set", "backend=mujoco", "--set", "mujoco.timestep=0.003"])
    assert code == 2
    assert "must be a whole multiple of mujoco.timestep" in capsys.readouterr().err


def test_a_cut_corner_is_scored_as_waypoint_in_mujoco_too():
    # the scorer is the stepped engine's, whatever the plant: exp1 with its reference at 0.7 m/s
    # makes the reactive formation cut all three corners on the rigid bodies as on the 2D plant
    s = load_scenario("exp1-square", ["backend=mujoco", "goal.speed=0.7"])
    r = run_batch(s, log_episodes=()).results[0]
    assert r.failure == "waypoint" and not r.success
    assert r.waypoints_missed == 3
    assert r.max_path_deviation is not None and r.max_path_deviation > 0.25


def test_the_same_setup_run_twice_or_split_gives_the_same_episodes():
    """A stepped MuJoCo run shares one physics between the plant and the sensing; running the same
    ``Setup`` again starts a new one from the starts (the second run reused the stepped world and
    gave other paths), and splitting the batch over two threads changes nothing."""
    from omniform.core.types import Setup
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.engine import engine_for
    from omniform.simulation.runner import run_stepped
    from omniform.simulation.starts import draw_starts

    s = load_scenario("exp2-two-obstacles", ["backend=mujoco", "sensing.mode=lidar", "sim.t_max=1"])
    c = compile_scenario(s)
    seeds = [3, 4, 5, 6]
    starts, _ = draw_starts(c.start, 0.3, float(s.robots.radius), c.world, c.offsets[0], seeds, 10)
    setup = Setup(s, c, starts, seeds)
    parts = engine_for(s)
    first = run_stepped(setup, *parts, workers=1)
    again = run_stepped(setup, *parts, workers=1)
    split = run_stepped(setup, *parts, workers=2)
    for other in (again, split):
        np.testing.assert_array_equal(first.path_len, other.path_len)
        np.testing.assert_array_equal(first.score, other.score)
        assert first.extras == other.extras
    assert first.path_len.min() > 0.05  # the robots moved


def test_the_run_table_says_what_the_clearance_is_in_mujoco():
    """The table's clearance is centre to boundary with MuJoCo's contact check (the body disc is
    not scored): a line under it says so and gives the chassis' least clearance; the batch
    engine's table has no such line."""
    from omniform.experiments.summary import summary_table

    s = load_scenario("exp2-two-obstacles", ["backend=mujoco", "sim.t_max=12"])
    phys = run_batch(s, episodes=2, log_episodes=())
    body = [r.extras["body_clearance"] for r in phys.results]
    assert all(b is not None for b in body)
    lines = summary_table(phys).splitlines()
    assert lines[-1] == (
        "body       clearance above: centre to boundary (contact checked physically); "
        f"chassis' least {min(body):.3f} m"
    )
    for r, b in zip(phys.results, body, strict=True):  # the chassis lies between centre and boundary
        assert r.min_obstacle_clearance is not None and 0.0 < b < r.min_obstacle_clearance
    flat = run_batch(load_scenario("exp2-two-obstacles", ["sim.t_max=12"]), episodes=2, log_episodes=())
    assert not any(line.startswith("body ") for line in summary_table(flat).splitlines())
