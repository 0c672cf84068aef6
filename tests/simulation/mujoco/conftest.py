"""Shared helpers of the MuJoCo backend tests (all headless: EGL offscreen rendering)."""

from __future__ import annotations

import os

# before anything imports mujoco, which picks its GL backend on import (as omniform.simulation.mujoco does)
os.environ.setdefault("MUJOCO_GL", "egl")

from typing import Any

import pytest

from omniform.config import scenario_from_dict


def mujoco_scenario(**over: Any):
    """A small two-robot MuJoCo scenario; keyword arguments replace top-level sections."""
    d: dict[str, Any] = {
        "name": "mj-test",
        "robots": {"start": [[0.0, 0.0], [0.0, 3.0]]},
        "formation": {"positions": [[0.0, 0.0], [0.0, 3.0]]},
        "goal": {"position": [5.0, 5.0]},
        "backend": "mujoco",
    }
    d.update(over)
    return scenario_from_dict(d)


@pytest.fixture
def two_robots():
    return mujoco_scenario()
