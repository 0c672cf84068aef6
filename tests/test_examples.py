"""Every example of ``examples/`` runs as its README says, and does what its comment claims."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(list(args), cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_01_runs_a_builtin_from_python() -> None:
    out = _run(sys.executable, "examples/01_run_a_builtin/run.py")
    assert out.returncode == 0, out.stderr
    assert "/200 succeeded" in out.stdout


@pytest.mark.parametrize(
    ("folder", "episodes"),
    [
        ("02_scenario_file", 1),
        ("03_custom_controller", 1),
        ("04_custom_obstacle_shape", 1),
        ("05_custom_sensing", 4),
    ],
)
def test_scenario_examples_succeed_from_the_cli(folder: str, episodes: int) -> None:
    cmd = [str(BIN / "omniform"), "run", f"examples/{folder}/scenario.yaml", "-n", str(episodes), "--json"]
    out = _run(*cmd, "-q")
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["success_rate"] == 1.0, summary["results"]


@pytest.mark.parametrize(
    ("folder", "says"),
    [
        ("06_python_api", "exp2-two-obstacles: 100% succeeded"),
        ("07_gymnasium", "1000 episodes of random commands: 1000 ended"),
        ("08_pettingzoo", "outcome: success"),
    ],
)
def test_python_examples_run(folder: str, says: str) -> None:
    out = _run(sys.executable, f"examples/{folder}/run.py")
    assert out.returncode == 0, out.stderr
    assert says in out.stdout


def test_every_example_folder_is_tested() -> None:
    folders = sorted(p.name for p in (ROOT / "examples").iterdir() if p.is_dir())
    assert folders == [
        "01_run_a_builtin", "02_scenario_file", "03_custom_controller", "04_custom_obstacle_shape",
        "05_custom_sensing", "06_python_api", "07_gymnasium", "08_pettingzoo",
    ]
