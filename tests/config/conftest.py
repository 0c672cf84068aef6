"""Shared helpers for the scenario configuration tests."""

from __future__ import annotations

import copy
from typing import Any

import pytest

MINIMAL: dict[str, Any] = {
    "robots": {"start": [[0, 0], [1, 0], [0, 1]]},
    "formation": {"positions": [[0, 0], [1, 0], [0, 1]]},
    "goal": {"position": [10, 0]},
}


@pytest.fixture
def minimal() -> dict[str, Any]:
    """A fresh copy of the smallest valid scenario mapping."""
    return copy.deepcopy(MINIMAL)
