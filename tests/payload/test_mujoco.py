"""The payload as a MuJoCo body and the 2D check agree on motions both can run (same commands)."""

from __future__ import annotations

import copy
import math
import os
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from omniform.config import scenario_from_dict
from omniform.core.types import Setup
from omniform.simulation.compile import compile_scenario
from omniform.simulation.mujoco.model import build_scene
from omniform.simulation.stepper import EpisodeStepper

from .test_config import SQUARE


def scenario(backend: str, seconds: float, actuator: dict[str, Any] | None = None, **payload: Any) -> Any:
    d = copy.deepcopy(SQUARE)
    if actuator is not None:
        d["actuator"] = actuator
    d["goal"] = {"position": [50, 0]}  # far away: the episode runs its whole horizon
    d["payload"] = {"size": [1, 1, 0.02], "mass": 5, **payload}
    d["backend"] = backend
    d["sim"] = {"t_max": seconds}
    d["success"] = {"stall_time": None}
    d["controller"] = {"safety": {"enabled": False}}
    return scenario_from_dict(d)


def drive(s: Any, command: Any) -> dict[str, Any]:
    """Run one episode with the commands command(k) -> (N, 2) from outside; its payload keys."""
    c = compile_scenario(s)
    starts = np.asarray(s.robots.start, dtype=float)[None]
    st = EpisodeStepper(Setup(s, c, starts, [0]), "ideal", None, str(s.backend))
    n = s.n_robots
    while not st.done:
        st.act(np.asarray(command(st.step_index), dtype=float)[None], np.zeros((1, n)))
    return st.result().extras[0]


def both(seconds: float, command: Any, **payload: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    return (
        drive(scenario("batch", seconds, **payload), command),
        drive(scenario("mujoco", seconds, **payload), command),
    )


def test_the_payload_body_rests_on_the_chassis_tops() -> None:
    s = scenario("mujoco", 1.0)
    sc = build_scene(s)
    m = sc.model
    n = s.n_robots
    # the robots' joints first, then the payload's free joint (7 qpos, 6 dof); no actuator of its own
    assert (m.nq, m.nv, m.nu) == (3 * n + 7, 3 * n + 6, 3 * n)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    assert m.body_mass[body] == pytest.approx(5.0)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    # the chassis top is 0.05 + 0.1 m above the floor: the 2 cm plate's centre 1 cm above that
    assert d.xpos[body] == pytest.approx([0.0, 0.0, 0.16], abs=1e-9)


def test_gentle_drive_neither_drops() -> None:
    # 0.3 m/s through the profile (1 m/s^2 << mu g = 4.9 m/s^2): the plate rides along in both
    flat, phys = both(3.0, lambda k: np.tile([0.3, 0.0], (4, 1)))
    assert flat["payload_dropped"] is False and phys["payload_dropped"] is False
    assert flat["payload_max_offset"] < 1e-9
    # MuJoCo's soft contacts let the plate creep by millimetres, no more; it stays level
    assert phys["payload_max_offset"] < 0.01 and phys["payload_max_tilt"] < 1.0
    assert phys["payload_min_margin"] == pytest.approx(0.1, abs=0.01)


def test_acceleration_beyond_mu_g_drops_it_in_both() -> None:
    # mu g = 0.196 m/s^2 against 5 m/s^2 to 0.7 m/s: the 2D slip reaches 0.1 m (the footprint margin)
    # after about 0.3 s, far before the team's speed is matched; in MuJoCo the plate slides off the back
    over: dict[str, Any] = {"friction": 0.02, "limit_accel": False, "actuator": {"max_accel": 5.0}}
    flat_s, phys_s = scenario("batch", 4.0, **over), scenario("mujoco", 4.0, **over)
    assert flat_s.actuator.max_accel == 5.0  # the cap is off

    def go(k: int) -> np.ndarray:
        return np.tile([0.7, 0.0], (4, 1))

    flat, phys = drive(flat_s, go), drive(phys_s, go)
    assert flat["payload_dropped"] is True and flat["payload_drop_cause"] == "footprint"
    assert phys["payload_dropped"] is True
    assert flat["payload_drop_time"] <= phys["payload_drop_time"]


def test_spreading_formation_drops_it_in_both() -> None:
    # every robot drives outward along its diagonal at 0.1 m/s: the 2D check drops the plate when the
    # centres pass its edge (0.1 m in x and y, after 1.41 s); the chassis tops hold it longer (until
    # their inner edges pass it, 0.3125 m in x after 4.4 s), then it falls between them
    out = np.array(SQUARE["formation"]["positions"], dtype=float)
    u = 0.1 * out / np.linalg.norm(out, axis=1, keepdims=True)
    flat, phys = both(6.0, lambda k: u)
    assert flat["payload_dropped"] is True and flat["payload_drop_cause"] == "footprint"
    assert flat["payload_drop_time"] == pytest.approx(math.sqrt(2), abs=0.1)
    assert phys["payload_dropped"] is True
    assert phys["payload_drop_time"] == pytest.approx(4.4, abs=0.5)


def test_the_video_draws_the_payload_on_the_robots() -> None:
    from omniform.config import load_scenario
    from omniform.simulation.mujoco.render import SceneRenderer

    plate, bare = (load_scenario(n, ["backend=mujoco"]) for n in ("exp2-plate", "exp2-two-obstacles"))
    p = np.asarray(plate.robots.start, dtype=float) + np.array([3.0, 0.5])
    r, r0 = SceneRenderer(plate), SceneRenderer(bare)
    try:
        img, img0 = r.frame(p), r0.frame(p)
        body = mujoco.mj_name2id(r.scene.model, mujoco.mjtObj.mjOBJ_BODY, "payload")
        # placed where it rests on the robots' logged positions, on the chassis tops
        assert r.data.xpos[body] == pytest.approx([3.0, 0.5, 0.16], abs=1e-9)
    finally:
        r.close()
        r0.close()
    assert np.abs(img.astype(int) - img0.astype(int)).sum(axis=2).astype(bool).sum() > 200
