"""The top-level Python API: what ``omniform run`` does, from Python, with a cheap ``import omniform``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import omniform
from omniform.cli.main import main

FAST = ["controller.safety.enabled=false", "sim.t_max=40"]


def test_run_gives_the_cli_summary_and_typed_records(capsys: pytest.CaptureFixture[str]) -> None:
    result = omniform.run("exp2-two-obstacles", episodes=3, seed=4, overrides=FAST)
    assert (
        main(
            [
                "run",
                "exp2-two-obstacles",
                "-n",
                "3",
                "--seed",
                "4",
                "--json",
                "-q",
                *[a for o in FAST for a in ("--set", o)],
            ]
        )
        == 0
    )
    cli = json.loads(capsys.readouterr().out)
    mine = dict(result.summary)
    assert mine.pop("wall_time_s") >= 0 and cli.pop("wall_time_s") >= 0
    assert mine == cli
    assert isinstance(result, omniform.RunResult)
    assert all(isinstance(e, omniform.EpisodeResult) for e in result.episodes)
    assert [e.seed for e in result.episodes] == [4, 5, 6]
    assert result.success_rate == sum(e.success for e in result.episodes) / 3


def test_run_logs_trajectories_and_takes_a_scenario_object() -> None:
    scenario = omniform.load_scenario("exp2-two-obstacles", FAST)
    result = omniform.run(scenario, episodes=2, seed=0, overrides=["sim.t_max=5"], log_episodes=[1])
    assert result.scenario.sim.t_max == 5
    assert set(result.trajectories) == {1}
    assert result.trajectories[1].t[-1] <= 5.0


def test_make_setup_draws_the_starts_run_draws() -> None:
    setup = omniform.make_setup("exp2-two-obstacles", episodes=3, seed=10)
    stepper = omniform.EpisodeStepper(setup, "ideal", "reactive", "batch")
    assert list(setup.seeds) == [10, 11, 12] and setup.starts.shape == (3, 4, 2)
    first = omniform.run("exp2-two-obstacles", episodes=3, seed=10, overrides=FAST, log_episodes=[2])
    np.testing.assert_allclose(first.trajectories[2].positions[0], setup.starts[2])
    assert not stepper.done


def test_bad_arguments_are_refused_with_the_option_named() -> None:
    with pytest.raises(ValueError, match="episodes must be between 1"):
        omniform.run("exp2-two-obstacles", episodes=0)
    with pytest.raises(ValueError, match="seed must be a whole number"):
        omniform.make_setup("exp2-two-obstacles", seed=1.5)  # type: ignore[arg-type]
    with pytest.raises(omniform.ScenarioError, match="c_ff"):
        omniform.run("exp2-two-obstacles", overrides=["controller.gains.c_ff=1"])
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = omniform.nope  # type: ignore[attr-defined]


def test_import_omniform_leaves_the_engines_unimported() -> None:
    code = "import sys, omniform; print(sorted(m for m in sys.modules if m.startswith('omniform.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    loaded = eval(out)
    assert "omniform.simulation.engine" not in loaded and "omniform.api" not in loaded
    assert "omniform.envs" not in loaded
