"""Stall reporting: when and where an episode stalled, in the JSON and as warnings on stderr."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from omniform.cli.main import main
from omniform.config import load_scenario
from omniform.experiments.summary import failure_warnings, summary_dict
from omniform.simulation.engine import BatchResult, EpisodeResult, run_batch

# A wall across the whole way: the formation presses against it and stops making progress.
BLOCKED = """\
name: blocked
robots:
  start: [[0, -0.5], [0, 0.5], [-1, -0.5], [-1, 0.5]]
formation:
  positions: [[0, 0], [0, 1], [-1, 0], [-1, 1]]
  edges: [[0, 1], [1, 3], [3, 2], [2, 0]]
goal: {position: [8, 0]}
world:
  obstacles:
    - segment: {from: [3, -30], to: [3, 30]}
sim: {t_max: 60, log_every: 1}
success: {stall_time: 5, stall_progress: 0.1}
planning: {enabled: false}  # auto would plan around the wall's end
"""


def _result(episode: int, failure: str | None, t: float, pos: list[float] | None) -> EpisodeResult:
    return EpisodeResult(
        episode=episode,
        seed=episode,
        success=failure is None,
        failure=failure,
        time_to_goal=t if failure is None else None,
        min_obstacle_clearance=0.3,
        min_robot_separation=1.0,
        formation_rmse=0.1,
        max_formation_error=0.2,
        final_formation_error=0.0,
        distance_rmse_to_robot0=[0.0],
        distance_sd_to_robot0=[0.0],
        path_length=[1.0, 1.0],
        end_time=t,
        failure_position=pos,
        start_redraws=0,
    )


def test_one_line_per_stalled_or_unreachable_episode() -> None:
    batch = BatchResult(
        "w",
        "reactive",
        [
            _result(0, None, 20.0, None),
            _result(1, "collision", 5.0, [0.0, 0.0]),
            _result(2, "stalled", 41.23, [2.104, 3.396]),
            _result(3, "unreachable", 0.0, [1.0, -1.0]),
        ],
        1.0,
    )
    assert failure_warnings(batch) == [
        "episode 2 stalled at t = 41.2 s near (2.10, 3.40)",
        "episode 3 unreachable at t = 0.0 s near (1.00, -1.00)",
    ]
    rows = summary_dict(batch)["results"]
    assert [r["failure_time"] for r in rows] == [None, 5.0, 41.23, 0.0]


def test_many_failures_are_summarised() -> None:
    results = [_result(b, "stalled", 10.0 + b, [float(b), 1.0]) for b in range(12)]
    results.append(_result(12, "unreachable", 0.0, [100.0, 1.0]))
    lines = failure_warnings(BatchResult("w", "reactive", results, 1.0), limit=5)
    assert len(lines) == 6
    assert lines[4] == "episode 4 stalled at t = 14.0 s near (4.00, 1.00)"
    # the other 8: episodes 5..11 stalled (t 15..21, x 5..11) and 12 unreachable (t 0, x 100)
    assert lines[5].startswith(
        "... and 8 more episodes (stalled: 7, unreachable: 1) between t = 0.0 and 21.0 s"
    )
    assert "median place (8.50, 1.00)" in lines[5]


def test_stall_time_and_place_match_the_trajectory(tmp_path: Path) -> None:
    p = tmp_path / "blocked.yaml"
    p.write_text(BLOCKED, encoding="utf-8")
    scenario = load_scenario(p)
    batch = run_batch(scenario, episodes=1, log_episodes=(0,))
    (r,) = batch.results
    assert r.failure == "stalled"
    traj = batch.trajectories[0]
    # recompute the stall rule from the logged centroid: the best distance to the goal must improve
    # by 0.1 m within 5 s; the episode ends 5 s after the last such improvement
    dist = np.linalg.norm(traj.centroid - np.array([8.0, 0.0]), axis=1)
    best, best_t = np.inf, 0.0
    for t, d in zip(traj.t, dist, strict=True):
        if d < best - 0.1:
            best, best_t = d, t
    assert r.failure_time == pytest.approx(best_t + 5.0, abs=0.02)
    assert r.failure_position is not None
    # the place is the centroid when the stall was detected (the last logged sample is one step before)
    np.testing.assert_allclose(r.failure_position, traj.centroid[-1], atol=0.02)
    assert r.failure_position[0] < 3.0  # in front of the wall


def test_run_warns_on_stderr_with_the_json_values(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "blocked.yaml"
    p.write_text(BLOCKED, encoding="utf-8")
    assert main(["run", str(p), "--json", "-n", "2", "--quiet"]) == 0
    out, err = capsys.readouterr()
    rows = json.loads(out)["results"]
    found = re.findall(r"warning: episode (\d+) stalled at t = ([\d.]+) s near \(([-\d.]+), ([-\d.]+)\)", err)
    assert len(found) == 2
    for (ep, t, x, y), row in zip(found, rows, strict=True):
        assert int(ep) == row["episode"] and row["failure"] == "stalled"
        assert float(t) == pytest.approx(row["failure_time"], abs=0.05)
        assert [float(x), float(y)] == pytest.approx(row["failure_position"], abs=0.005)
