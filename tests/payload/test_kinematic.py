"""The 2D engines' kinematic payload check against motions whose outcome is known in closed form."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from omniform.config import scenario_from_dict
from omniform.simulation import payload as PL  # noqa: N812

from .test_config import SQUARE

DT = 0.01
CORNERS = np.array(SQUARE["formation"]["positions"], dtype=float)  # the 0.8 m square, centred


def tables(**payload: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = copy.deepcopy(SQUARE)
    d["payload"] = {"size": [1, 1, 0.02], **payload}
    return PL.payload_tables(scenario_from_dict(d))


def run(positions: np.ndarray, tabs: tuple[np.ndarray, np.ndarray, np.ndarray]) -> dict[str, Any]:
    """The check over positions (T, N, 2), one row per step of DT, as the engines call it."""
    prm, idx, q = tabs
    st = np.zeros(PL.STATE_SIZE)
    for k in range(positions.shape[0]):
        PL.payload_step(k, np.ascontiguousarray(positions[k]), prm, idx, q, st)
    return PL.payload_summary(st, DT)


def rot(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_rigid_motion_carries_the_payload() -> None:
    # drive 3 m while turning the whole square by 40 degrees, slowly (accelerations << mu g)
    t = np.arange(2001) * DT
    s = 0.5 - 0.5 * np.cos(math.pi * t / t[-1])  # smooth 0 -> 1
    pos = np.stack([CORNERS @ rot(0.7 * x).T + np.array([3 * x, 0.0]) for x in s])
    out = run(pos, tables())
    assert out["payload_dropped"] is False and out["payload_drop_cause"] is None
    assert out["payload_max_offset"] < 1e-9 and out["payload_max_slip"] < 1e-9
    assert out["payload_min_margin"] == pytest.approx(0.1)  # the robots stay 0.1 m inside the footprint
    assert out["payload_max_tilt"] == 0.0


def test_spreading_formation_drops_when_a_robot_leaves_the_footprint() -> None:
    # the square grows by 1 % per step: the corners (0.4 m out) pass the plate's edge (0.5 m) once
    # 0.4 (1 + 0.01 k) > 0.5, i.e. at step k = 26 (25 gives exactly 0.5: still under it)
    pos = np.stack([CORNERS * (1 + 0.01 * k) for k in range(60)])
    out = run(pos, tables())
    assert out["payload_dropped"] is True and out["payload_drop_cause"] == "footprint"
    assert out["payload_drop_time"] == pytest.approx(26 * DT)
    # each corner moved 0.26 * 0.4 * sqrt(2) m away from its place under the plate
    assert out["payload_max_offset"] == pytest.approx(0.26 * 0.4 * math.sqrt(2))
    assert out["payload_min_margin"] == pytest.approx(0.5 - 0.4 * 1.26)


def kabsch_places(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The points p (M, 2) in the frame of the least-squares rigid fit of q onto p (SVD form)."""
    pc, qc = p.mean(axis=0), q.mean(axis=0)
    u, _, vt = np.linalg.svd((q - qc).T @ (p - pc))
    r = (u @ np.diag([1.0, np.linalg.det(u @ vt)]) @ vt).T
    t = pc - r @ qc
    return (p - t) @ r


def inside_triangle(tri: np.ndarray) -> bool:
    """Whether the origin lies strictly inside the triangle tri (3, 2) (barycentric signs)."""

    def cross(a: np.ndarray, b: np.ndarray) -> float:
        return float(a[0] * b[1] - a[1] * b[0])

    signs = [cross(tri[(k + 1) % 3] - tri[k], -tri[k]) for k in range(3)]
    return all(x > 0 for x in signs) or all(x < 0 for x in signs)


def test_centre_of_mass_leaving_the_support_polygon() -> None:
    # supports 0, 1, 2 (a right triangle) with the centre of mass 0.1/sqrt(2) m inside its hypotenuse
    # (robot 0 to robot 2); robot 2 rolls along the plate's far side towards robot 1, turning the
    # hypotenuse over the centre of mass while staying under the plate
    tabs = tables(robots=[0, 1, 2], offset=[0.05, 0.05])
    steps = 800
    pos = np.repeat(CORNERS[None], steps, axis=0).copy()
    pos[:, 2, 0] += np.arange(steps) * 0.001
    out = run(pos, tabs)
    assert out["payload_dropped"] is True and out["payload_drop_cause"] == "support"
    k = round(out["payload_drop_time"] / DT)
    q = tabs[2]
    # an independent fit (SVD) agrees on the step: the centre is inside the triangle before, outside at k
    assert inside_triangle(kabsch_places(pos[k - 1, :3], q))
    assert not inside_triangle(kabsch_places(pos[k, :3], q))


def test_slip_beyond_mu_g_matches_the_closed_form() -> None:
    # the team accelerates at a = 1 m/s^2 for T = 0.5 s with mu g = 0.5 m/s^2 (limit_accel off): the
    # payload lags, then catches up; its largest slip is (a - mu g) T^2 a / (2 mu g) = 0.125 m
    mu = 0.5 / 9.81
    a, t_acc = 1.0, 0.5
    t = np.arange(400) * DT
    x = np.where(t < t_acc, 0.5 * a * t**2, 0.5 * a * t_acc**2 + a * t_acc * (t - t_acc))
    pos = np.stack([CORNERS + np.array([xi, 0.0]) for xi in x])
    tabs = tables(friction=mu, limit_accel=False, size=[3, 1, 0.02])  # long enough not to drop
    out = run(pos, tabs)
    assert out["payload_dropped"] is False
    expected = (a - 0.5) * t_acc**2 * a / (2 * 0.5)
    assert expected == 0.125
    assert out["payload_max_slip"] == pytest.approx(expected, abs=0.005)
    assert out["payload_max_offset"] == pytest.approx(expected, abs=0.005)


def test_slip_drops_a_plate_that_is_too_short() -> None:
    mu = 0.5 / 9.81
    t = np.arange(400) * DT
    x = np.where(t < 1.0, 0.5 * t**2, 0.5 + (t - 1.0))
    pos = np.stack([CORNERS + np.array([xi, 0.0]) for xi in x])
    out = run(pos, tables(friction=mu, limit_accel=False))
    # slipping back, the front robots leave the 1 m plate once the slip passes 0.1 m
    assert out["payload_dropped"] is True and out["payload_drop_cause"] == "footprint"
    # slip(t) = (a - mu g) t^2 / 2 = 0.25 t^2 = 0.1 at t = 0.632 s
    assert out["payload_drop_time"] == pytest.approx(math.sqrt(0.4), abs=0.02)


def test_below_mu_g_nothing_slips() -> None:
    t = np.arange(400) * DT
    x = np.where(t < 1.0, 0.5 * t**2, 0.5 + (t - 1.0))
    pos = np.stack([CORNERS + np.array([xi, 0.0]) for xi in x])
    out = run(pos, tables(friction=1.1 / 9.81, limit_accel=False))  # mu g = 1.1 > 1
    assert out["payload_dropped"] is False and out["payload_max_slip"] < 1e-9


def test_replay_of_a_logged_trajectory() -> None:
    pos = np.stack([CORNERS * (1 + 0.01 * k) for k in range(40)])
    track = PL.payload_track(pos, DT, tables())
    assert track.shape == (40, 3)
    np.testing.assert_allclose(track[:26, 0], 0.01 * np.arange(26) * 0.4 * math.sqrt(2), atol=1e-12)
    assert np.all(np.isnan(track[27:]))
