"""A formation stalled in a corridor whose exit a disc closes, in lidar mode with the safety filter
(the default variant): the robots swing into the corners between the walls and the disc. Two
faults of the lidar observation let them touch the disc or a wall (12 of these 30 episodes
before): the corner between a wall and the disc was one scan cluster with one closest point (the
wall's; perception.obstacles.obstacle_points), and between scans a wall's closest point was moved
as a fixed point, so that sliding along the wall looked like moving away from it
(perception.obstacles.moved_away)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import yaml

from omniform.config import load_scenario
from omniform.simulation.engine import run_batch

CORRIDOR = {
    "name": "corridor-closed",
    "robots": {
        "start": [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]],
        "start_noise_sd": 0.03,
        "radius": 0.29,
    },
    "formation": {
        "positions": [[0.4, -0.4], [0.4, 0.4], [-0.4, 0.4], [-0.4, -0.4]],
        "edges": [[0, 1], [1, 2], [2, 3], [3, 0]],
    },
    "goal": {"waypoints": [[0, 0], [13, 0]], "speed": 0.3, "tolerance": 0.1},
    "world": {
        "obstacles": [
            {"segment": {"from": [3, 1.5], "to": [9, 1.5]}},
            {"segment": {"from": [3, -1.5], "to": [9, -1.5]}},
            {"circle": {"center": [9, 0], "radius": 1.6}},  # parked across the exit
        ]
    },
    "controller": {
        "gains": {"c_f": 15, "c_p": 0.3, "c_i": 0.1, "c_alpha": 20, "c_zeta": 10},
        "safe_distance": 0.3,
        "robot_safe_distance": 0.2,
        "fixes": {"zeta_leak": 5.0},
    },
    "actuator": {"max_speed": 0.7, "max_accel": 1.0, "deadzone": 0.03, "min_speed": 0.1},
    "planning": {"enabled": False, "takeover": None},
    "sensing": {"mode": "lidar"},
    "sim": {"t_max": 60},
}


def test_no_robot_touches_the_corridor_or_the_disc(tmp_path: Path) -> None:
    path = tmp_path / "corridor.yaml"
    path.write_text(yaml.safe_dump(CORRIDOR, sort_keys=False))
    results = run_batch(load_scenario(str(path)), episodes=30, seed=9000).results
    failures = Counter(r.failure for r in results)
    assert failures["collision"] == 0, failures
    assert min(r.min_obstacle_clearance for r in results) > 0.0
    # the team cannot pass (the planner is off): it stalls in front of the disc, it does not get
    # through by some other way
    assert not any(r.success for r in results)
