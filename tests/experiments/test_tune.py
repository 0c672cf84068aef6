"""Optuna tuning: seeded, resumable through its storage, reports the best with a Wilson interval."""

from __future__ import annotations

from pathlib import Path

import pytest

from omniform.experiments.tune import format_result, parse_param, tune
from omniform.metrics.stats import wilson_interval

OVERRIDES = ["robots.start_noise_sd=1.0", "sim.t_max=80"]


def test_tune_resumes_from_storage(tmp_path: Path) -> None:
    storage = f"sqlite:///{tmp_path / 'tune.db'}"
    params = [parse_param("c_f=5:15"), parse_param("c_alpha=200:600:log")]
    kw = {"episodes": 6, "params": params, "overrides": OVERRIDES, "storage": storage}
    first = tune("thesis-numerical", trials=3, **kw)  # type: ignore[arg-type]
    assert first.trials == 3 and first.baseline is not None
    assert first.best.objective >= first.baseline.objective
    again = tune("thesis-numerical", trials=4, **kw)  # type: ignore[arg-type]
    assert again.study_name == first.study_name and again.trials == 4
    assert again.best.objective >= first.best.objective
    assert again.best.interval == wilson_interval(again.best.successes, 6)
    assert 5 <= again.best_params["c_f"] <= 15 and 200 <= again.best_params["c_alpha"] <= 600
    text = format_result(again)
    assert "controller.gains.c_f = " in text and "Wilson 95 %" in text


def test_param_errors() -> None:
    assert parse_param("controller.gains.c_zeta=1:9:log").key == "controller.gains.c_zeta"
    with pytest.raises(ValueError, match="did you mean 'c_f'"):
        parse_param("c_ff=1:2")
    with pytest.raises(ValueError, match="LO < HI"):
        parse_param("c_f=3:2")
