"""``omniform compare``: same seeds for both approaches, a verdict that follows the numbers, figures."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from omniform.cli.main import main
from omniform.config import load_scenario
from omniform.experiments import compare as C  # noqa: N812
from omniform.simulation.engine import BatchResult, EpisodeResult, run_batch


def _ep(b: int, success: bool, rmse: float = 0.1, t: float = 10.0, clear: float = 0.3) -> EpisodeResult:
    return EpisodeResult(
        episode=b,
        seed=b,
        success=success,
        failure=None if success else "stalled",
        time_to_goal=t if success else None,
        min_obstacle_clearance=clear,
        min_robot_separation=1.0,
        formation_rmse=rmse,
        max_formation_error=rmse,
        final_formation_error=0.0,
        distance_rmse_to_robot0=[rmse, 2 * rmse],
        distance_sd_to_robot0=[rmse / 2, rmse],
        path_length=[1.0, 1.0, 1.0],
        end_time=t if success else 30.0,
        failure_position=None if success else [1.0, 2.0],
        start_redraws=0,
    )


def _approach(name: str, successes: int, n: int = 100, **kw: float) -> C.ApproachResult:
    scenario = load_scenario("exp1-square")
    eps = [_ep(b, b < successes, **kw) for b in range(n)]
    return C.ApproachResult(name, scenario, BatchResult("exp1-square", name, eps, 1.0))


def test_disjoint_success_intervals_decide() -> None:
    better, why = C.verdict(_approach("reactive", 55), _approach("dwa", 99))
    assert better == "dwa"
    assert "higher success" in why and "reactive 55/100, dwa 99/100" in why and "stalled 45" in why


def test_same_success_then_the_metrics_decide() -> None:
    a = _approach("reactive", 98, rmse=0.02, t=30.0, clear=0.10)
    b = _approach("dwa", 99, rmse=0.05, t=25.0, clear=0.20)
    better, why = C.verdict(a, b)
    # dwa wins time and clearance, reactive only formation RMSE: 2 against 1
    assert better == "dwa"
    assert why.startswith("same success within the Wilson intervals")
    assert "shorter time to goal (30.0 vs 25.0 s)" in why
    assert "reactive has lower formation RMSE (0.0200 vs 0.0500 m)" in why
    # a tie on the count goes to the lower formation RMSE
    c = _approach("dwa", 99, rmse=0.05, t=25.0, clear=0.10)
    assert C.verdict(a, c)[0] == "reactive"


def test_unavailable_and_hopeless() -> None:
    a = _approach("reactive", 10)
    missing = C.ApproachResult("dwa", None, None, "not available: no controller named 'dwa'")
    assert C.verdict(a, missing) == ("reactive", "dwa not available: no controller named 'dwa'")
    assert C.verdict(_approach("reactive", 0), _approach("dwa", 0))[0] is None


def test_compute_per_robot_step() -> None:
    # 100 episodes of 10 s at dt = 0.01 s (1000 steps each), 4 robots, 1 s wall time
    r = _approach("reactive", 100, t=10.0)
    assert r.ms_per_robot_step == pytest.approx(1000.0 / (100 * 1000 * 4))
    assert r.distance_table() == [
        (pytest.approx(0.1), pytest.approx(0.05)),
        (pytest.approx(0.2), pytest.approx(0.1)),
    ]


def test_compare_matches_run_on_the_same_seeds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            "exp1-square",
            "-n",
            "3",
            "--seed",
            "7",
            "--approaches",
            "reactive",
            "--out",
            str(out),
            "-q",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    data = json.loads((out / "compare.json").read_text())
    (entry,) = data["scenarios"]
    ref = run_batch(load_scenario("exp1-square"), episodes=3, seed=7)
    got = entry["reactive"]
    assert got["successes"] == sum(r.success for r in ref.results)
    assert got["formation_rmse_median"] == pytest.approx(np.median([r.formation_rmse for r in ref.results]))
    want = np.mean([r.distance_rmse_to_robot0 for r in ref.results], axis=0)
    assert [row[0] for row in got["distance_rmse_sd_to_robot0"]] == pytest.approx(list(want))
    # the markdown has the row and Table 5.3 with the thesis' values; one approach alone gets no
    # verdict (it was printed as "neither — " with no reason)
    assert "| exp1-square | reactive" in text and "0.0138 / 0.0062" in text
    assert "Verdicts" not in text and "neither" not in text
    assert (out / "compare.md").read_text() == text
    img = mpimg.imread(out / "exp1-square_reactive.png")
    assert img.shape[0] > 500 and img.shape[1] > 500 and float(np.std(img)) > 0.01


def test_an_approach_that_cannot_run_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    real = C.run_batch

    def fake(scenario, **kw):  # type: ignore[no-untyped-def]
        if scenario.controller.type == "dwa":
            raise ValueError("no controller named 'dwa'")
        return real(scenario, **kw)

    monkeypatch.setattr(C, "run_batch", fake)
    text, (comp,), _ = C.run_compare(["exp1-square"], episodes=2, seed=0)
    assert comp.better == "reactive"
    assert comp.results["dwa"].error == "not available: no controller named 'dwa'"
    assert "| exp1-square | dwa | not available |" in text


def test_bad_input_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "exp1-square", "--approaches", "reactive,mpc"]) == 2
    assert "unknown approach 'mpc'" in capsys.readouterr().err
    assert main(["compare", "no-such-world", "-n", "2"]) == 2
    assert "not a built-in scenario" in capsys.readouterr().err
    assert main(["compare", "exp1-square", "-n", "0"]) == 2
    assert "--episodes must be at least 1" in capsys.readouterr().err
    assert main(["compare"]) == 2
    assert "at least one scenario" in capsys.readouterr().err
