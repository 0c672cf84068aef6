"""The command line as a user runs it: exit codes, JSON contract, files written."""

import json
import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from omniform.cli.main import main

SPEC_TOP = {"scenario", "controller", "episodes", "success_rate", "wall_time_s", "results"}
SPEC_RESULT = {
    "episode",
    "seed",
    "success",
    "failure",
    "time_to_goal",
    "min_obstacle_clearance",
    "min_robot_separation",
    "formation_rmse",
    "max_formation_error",
    "final_formation_error",
    "distance_rmse_to_robot0",
    "path_length",
}


def test_run_json_is_the_spec_object(capsys):
    assert (
        main(
            [
                "run",
                "thesis-numerical",
                "--json",
                "--episodes",
                "3",
                "--seed",
                "5",
                "--set",
                "robots.start_noise_sd=0.5",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= SPEC_TOP
    assert out["scenario"] == "thesis-numerical" and out["controller"] == "reactive" and out["episodes"] == 3
    assert [r["seed"] for r in out["results"]] == [5, 6, 7]
    for r in out["results"]:
        assert set(r) >= SPEC_RESULT
        assert len(r["distance_rmse_to_robot0"]) == 3 and len(r["path_length"]) == 4
    assert out["success_rate"] == sum(r["success"] for r in out["results"]) / 3


def test_scenarios_lists_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("thesis-numerical", "hexagon-field", "moving-crossing", "wall-gap"):
        assert name in out


def test_bad_input_is_a_clear_error_not_a_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "robots: {start: [[0, 0], [1, 0]]}\nformation: {positions: [[0, 0], [1, 0]]}\n"
        "goal: {position: [1, 1]}\ncontroler: {}\n"
    )
    for args in (
        ["run", "no-such-scenario"],
        ["run", str(bad)],
        ["run", "thesis-numerical", "--set", "controller.gains.c_ff=3"],
        ["run", "thesis-numerical", "--set", "sim.dt=nan"],
        ["run", "thesis-numerical", "--episodes", "0"],
    ):
        p = subprocess.run([sys.executable, "-m", "omniform.cli.main", *args], capture_output=True, text=True)
        assert p.returncode == 2, args
        assert "Traceback" not in p.stderr and p.stderr.startswith("error:"), p.stderr
    p = subprocess.run(
        [sys.executable, "-m", "omniform.cli.main", "run", str(bad)], capture_output=True, text=True
    )
    assert "controler" in p.stderr and "controller" in p.stderr


def test_out_writes_figures_animation_and_trajectories(tmp_path: Path, capsys):
    out = tmp_path / "run"
    argv = ["run", "thesis-numerical", "--out", str(out), "--set", "sim.t_max=12", "--set", "sim.dt=0.01",
            "--set", "sim.log_every=10"]
    assert main([*argv, "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(
        [
            "summary.json",
            "episode0000_trajectories.npz",
            "episode0000_paths.png",
            "episode0000_distance_errors.png",
            "episode0000_clearance.png",
            "episode0000_animation.gif",
        ]
    )
    img = mpimg.imread(out / "episode0000_paths.png")
    assert img.ndim == 3 and img.shape[0] > 300 and img.std() > 0.05
    data = np.load(out / "episode0000_trajectories.npz")
    assert data["positions"].shape[1:] == (4, 2)
    assert data["wheel_speeds"].shape[1:] == (4, 4)
    # 12 s at dt 0.01 logged every 10 steps
    assert len(data["t"]) == 120
    assert json.loads((out / "summary.json").read_text())["episodes"] == 1
