"""Lidar sensing in the stepped engine: scenarios succeed, perception quality, config, summary keys."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from tests.reference.cases import PINNED

from omniform.config import ScenarioError, load_scenario
from omniform.core.types import GroundTruth, Setup
from omniform.experiments.summary import summary_dict
from omniform.simulation.compile import compile_scenario
from omniform.simulation.engine import run_batch
from omniform.simulation.sensors.lidar_sensing import LidarSensing, lidar_config

QUALITY_KEYS = {
    "lidar_scans", "neighbour_error_mean", "neighbour_error_max", "neighbour_samples",
    "missed_neighbours", "false_neighbours", "obstacle_error_mean", "obstacle_error_max",
}


def lidar_run(name: str, episodes: int, *sets: str):  # type: ignore[no-untyped-def]
    return run_batch(load_scenario(name, ["sensing.mode=lidar", *sets]), episodes=episodes)


@pytest.mark.parametrize("name", ["thesis-numerical", "wall-gap", "hexagon-field"])
def test_builtin_scenarios_succeed_with_lidar(name: str) -> None:
    batch = lidar_run(name, 2)
    assert [r.failure for r in batch.results] == [None] * 2
    for r in batch.results:
        # hexagon-field: teammates behind obstacles are sometimes matched to an obstacle arc
        # (a known weakness, see docs/perception.md); the run still succeeds
        if name != "hexagon-field":
            assert r.extras["false_neighbours"] == 0
        assert r.extras["false_neighbours"] <= 0.15 * r.extras["neighbour_samples"]
        assert r.extras["neighbour_error_mean"] < 0.03
        if name != "wall-gap":  # circles; a wall's end seen edge-on is invisible (docs/perception.md)
            assert r.extras["obstacle_error_mean"] is not None and r.extras["obstacle_error_mean"] < 0.03


def test_noise_free_neighbour_error_below_2_cm_and_default_noise_below_5_cm() -> None:
    # the Nexus' 1 m/s² rate limit (PINNED: the numerical example as it was before issue 18 gave it
    # no limit): a robot that changes its velocity at once between scans is a different test
    quiet = lidar_run("thesis-numerical", 1, *PINNED["thesis-numerical"], "sensing.lidar.noise_sd_rel=0",
                      "sensing.lidar.dropout=0")
    noisy = lidar_run("thesis-numerical", 1, *PINNED["thesis-numerical"])
    q, n = quiet.results[0].extras, noisy.results[0].extras
    assert q["neighbour_error_max"] < 0.02 and q["missed_neighbours"] == 0
    assert q["obstacle_error_max"] < 0.01
    assert n["neighbour_error_mean"] < 0.05 and n["neighbour_error_max"] < 0.25
    assert n["neighbour_error_mean"] > q["neighbour_error_mean"]  # the noise is really there


def test_scan_rate_and_noise_seed() -> None:
    # 10 ms steps (the thesis' 1 ms is not what is checked): every 0.5 s falls on a step
    batch = lidar_run("thesis-numerical", 2, "sensing.lidar.rate_hz=2", "sim.dt=0.01")
    for r in batch.results:
        # a scan at t = 0 and then every 0.5 s while the episode runs, 4 robots each
        expected = 4 * (math.floor(r.end_time / 0.5 + 1e-9) + (0 if r.end_time % 0.5 < 1e-9 else 1))
        assert abs(r.extras["lidar_scans"] - expected) <= 4
    # an episode's noise comes from its own seed: episode 1 of a batch = episode 0 of seed + 1
    a = run_batch(load_scenario("thesis-numerical", ["sensing.mode=lidar"]), episodes=2)
    b = run_batch(load_scenario("thesis-numerical", ["sensing.mode=lidar", "sim.seed=1"]), episodes=1)
    assert a.results[1].extras == b.results[0].extras
    c = run_batch(load_scenario("thesis-numerical", ["sensing.mode=lidar", "sensing.lidar.noise_seed=7"]),
                  episodes=1)
    assert c.results[0].extras != a.results[0].extras


def test_summary_has_quality_keys_only_in_lidar_mode() -> None:
    lid = summary_dict(lidar_run("wall-gap", 1))
    ideal = summary_dict(run_batch(load_scenario("wall-gap"), episodes=1))
    assert set(lid["results"][0]) >= QUALITY_KEYS
    assert not QUALITY_KEYS & set(ideal["results"][0])
    json.dumps(lid)  # plain JSON values


def test_sensing_config_defaults_and_errors() -> None:
    s = load_scenario("thesis-numerical", ["sensing.mode=lidar", "sensing.lidar.mount_offset=[0.1, 0]"])
    cfg = lidar_config(s.sensing)
    assert (cfg.beams, cfg.min_range, cfg.max_range, cfg.rate_hz) == (360, 0.15, 12.0, 5.5)
    assert (cfg.noise_sd_rel, cfg.dropout, cfg.shroud_radius) == (0.01, 0.01, 0.1)
    assert cfg.mount_offset == (0.1, 0.0) and cfg.full_circle
    with pytest.raises(ScenarioError, match=r"sensing\.lidar\.min_range: must be < max_range"):
        load_scenario("thesis-numerical", ["sensing.lidar.min_range=20"])
    with pytest.raises(ScenarioError, match=r"sensing\.lidar\.dropout"):
        load_scenario("thesis-numerical", ["sensing.lidar.dropout=1.5"])
    with pytest.raises(ScenarioError, match=r"sensing\.perception\.start_prior"):
        load_scenario("thesis-numerical", ["sensing.perception.start_prior=guess"])
    with pytest.raises(ScenarioError, match=r"sensing\.lidar\.beem"):
        load_scenario("thesis-numerical", ["sensing.lidar.beem=3"])


def test_robots_occlude_and_are_not_obstacles() -> None:
    # a line of three robots: the middle one hides the far one from the first; nobody is an obstacle
    line = "robots.start=[[0, 0], [0.8, 0], [1.6, 0], [0, 0.8]]"
    s = load_scenario("wall-gap", ["sensing.mode=lidar", "sensing.lidar.noise_sd_rel=0",
                                   "sensing.lidar.dropout=0", line])
    c = compile_scenario(s)
    starts = c.start[None].copy()
    sens = LidarSensing(Setup(s, c, starts, [0]))
    pair = np.hypot(*(starts[:, :, None] - starts[:, None]).transpose(3, 0, 1, 2))
    truth = GroundTruth(0, 0.0, starts, np.zeros_like(starts), np.zeros((1, 4)),
                        np.zeros((1, 4, c.world.n_obstacles, 3)), pair, np.zeros((c.world.n_obstacles, 2)),
                        np.ones(1, dtype=bool))
    obs = sens.observe(truth)
    assert obs.robots_count[0, 0] == 2  # robots 1 and 3; robot 2 is behind robot 1
    assert obs.robots_count[0, 1] == 3
    # no teammate shows up as an obstacle point (the walls are 6 m away)
    away = obs.away[0, :, :, :][np.arange(obs.away.shape[2])[None] < obs.away_count[0][:, None]]
    assert (np.hypot(away[:, 0], away[:, 1]) > 4.0).all()


def test_scattered_start_neighbours_identified_by_motion_and_the_batch_succeeds() -> None:
    # the thesis' Monte-Carlo start (SD 1 m around the nominal starts): 3·√2·1 m > acquire_gate, so
    # the start prediction is not used at all and every teammate is identified by its motion; the
    # robots placed in formation (SD 0.03 m) keep the start prediction
    for noise, gate in (("1", 0.0), ("0.03", 1.0)):
        s = load_scenario("thesis-numerical", ["sensing.mode=lidar", f"robots.start_noise_sd={noise}"])
        c = compile_scenario(s)
        sens = LidarSensing(Setup(s, c, c.start[None].copy(), [0]))
        assert sens.tracker_params.acquire_gate == gate
    # before identification by motion 5 of these 40 episodes succeeded (issue 15), teammates
    # missed in 50–99.9 % of the samples and up to 3,250 false ones per episode
    batch = lidar_run("thesis-numerical", 4, "robots.start_noise_sd=1")
    assert [r.failure for r in batch.results] == [None] * 4
    for r in batch.results:
        x = r.extras
        assert x["false_neighbours"] <= 0.01 * x["neighbour_samples"]
        assert x["missed_neighbours"] <= 0.5 * x["neighbour_samples"]  # the first seconds: not yet identified
