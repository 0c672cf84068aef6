"""Parts by name: registering makes a name valid in YAML; plugins and shapes; clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from omniform.config import ScenarioError, load_scenario, scenario_from_dict
from omniform.core import registry

BASE = {
    "robots": {"start": [[0, 0], [0, 1]]},
    "formation": {"positions": [[0, 0], [0, 1]]},
    "goal": {"position": [3, 0.5]},
    "sim": {"t_max": 5},
}


@pytest.fixture(autouse=True)
def _restore_registry():
    """Registrations made by a test do not leak into others."""
    saved = registry.snapshot()
    yield
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)


def test_unregistered_names_are_refused_with_what_is_registered() -> None:
    with pytest.raises(ScenarioError, match=r"controller.type: unknown controller 'mpc'; registered: dwa,"):
        scenario_from_dict({**BASE, "controller": {"type": "mpc"}})
    with pytest.raises(ScenarioError, match=r"sensing.mode: unknown sensing mode 'sonar'; registered: id"):
        scenario_from_dict({**BASE, "sensing": {"mode": "sonar"}})
    with pytest.raises(ScenarioError, match=r"backend: unknown backend 'gazebo'; registered: batch, mujoco"):
        scenario_from_dict({**BASE, "backend": "gazebo"})
    with pytest.raises(ValueError, match="unknown part kind"):
        registry.register("actuator", "x", "a:b")


def test_registering_a_controller_makes_it_valid_and_runnable() -> None:
    from omniform.simulation.engine import run_batch

    class Still:
        """A law that never moves: everything it must have, nothing more."""

        v_dwa = None
        unreachable = False
        c_f = 0.0
        ref_s = 0.0
        goal_reached_reference = True
        reference = np.zeros(2)

        def __init__(self, scenario, robot, **_):
            self.robot = robot
            self.neighbours = (1 - robot,)
            self.zeta = np.zeros(2)
            self.estimate = np.zeros(2)

        def reset(self) -> None: ...

        def step(self, obs, dt=None):
            return np.zeros(2)

    registry.register("controller", "test-still", robot=Still)
    s = scenario_from_dict({**BASE, "controller": {"type": "test-still"}})
    r = run_batch(s, episodes=2).results
    assert [x.failure for x in r] == ["stalled", "stalled"] or all(x.path_length == [0.0, 0.0] for x in r)
    assert all(x.path_length == [0.0, 0.0] for x in r)


def test_plugin_errors_name_the_plugin(tmp_path: Path) -> None:
    (tmp_path / "broken.py").write_text("raise RuntimeError('boom')\n")
    text = "plugins: [missing.py, broken.py, 3]\nrobots: {start: [[0, 0], [0, 1]]}\n"
    text += "formation: {positions: [[0, 0], [0, 1]]}\ngoal: {position: [3, 0]}\n"
    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(tmp_path / "s.yaml")
    msg = str(err.value)
    assert "plugins[0]: no such plugin file 'missing.py'" in msg
    assert "plugins[1]: importing 'broken.py' failed (line 1): RuntimeError: boom" in msg
    assert "plugins[2]: expected a file path or module name, got 3" in msg


def test_a_registered_shape_is_lowered_and_its_errors_have_paths(tmp_path: Path) -> None:
    (tmp_path / "tri.py").write_text(
        "import omniform\nfrom pydantic import BaseModel, ConfigDict\n"
        "class Tri(BaseModel):\n    model_config = ConfigDict(extra='forbid')\n    at: tuple[float, float]\n"
        "    def lower(self):\n        x, y = self.at\n"
        "        return [{'polygon': [[x, y], [x + 1, y], [x, y + 1]]},\n"
        "                {'circle': {'center': [x, y - 2], 'radius': 0.2}}]\n"
        "omniform.register_shape('tri', Tri)\n"
    )
    body = "robots: {start: [[0, 0], [0, 1]]}\nformation: {positions: [[0, 0], [0, 1]]}\n"
    body += "goal: {position: [9, 0]}\n"
    (tmp_path / "ok.yaml").write_text(
        "plugins: [tri.py]\n" + body + "world: {obstacles: [{tri: {at: [4, 3]}, motion: {velocity: [0, 1]}}]}"
    )
    s = load_scenario(tmp_path / "ok.yaml")
    kinds = [o.kind for o in s.world.obstacles]
    assert kinds == ["polygon", "circle"]
    assert all(o.motion is not None for o in s.world.obstacles)
    assert s.world.obstacles[0].polygon == [(4.0, 3.0), (5.0, 3.0), (4.0, 4.0)]
    (tmp_path / "bad.yaml").write_text(
        "plugins: [tri.py]\n" + body + "world: {obstacles: [{circle: {center: [5, 5], radius: 1}}, "
        "{tri: {at: [1]}}]}\n"
    )
    with pytest.raises(ScenarioError, match=r"world.obstacles\[1\].tri.at"):
        load_scenario(tmp_path / "bad.yaml")
