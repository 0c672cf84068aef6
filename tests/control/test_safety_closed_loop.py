"""The safety filter in closed loop: point robots with the Nexus actuator model driven straight at
walls, circles, moving discs and each other by nominal commands that ignore them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests.control.safety_reference import Tables, safety_params

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.filter import BRAKING, FILTERED
from omniform.control.safety.tracking import WX, WY, slot
from omniform.models.actuator import actuate
from omniform.world.geometry import closest_on_circle, closest_on_segment

RADIUS = 0.2


@dataclass
class Obstacle:
    """A segment (a, b) or a disc (centre a, radius) moving at ``vel`` (m/s)."""

    a: np.ndarray
    b: np.ndarray | None = None
    radius: float = 0.0
    vel: tuple[float, float] = (0.0, 0.0)

    def closest(self, p: np.ndarray, t: float) -> np.ndarray:
        shift = t * np.asarray(self.vel)
        a = self.a + shift
        if self.b is not None:
            return np.array(closest_on_segment(p[0], p[1], a[0], a[1], *(self.b + shift)))
        return np.array(closest_on_circle(p[0], p[1], a[0], a[1], self.radius)[:2])


def _actuate(u: tuple[float, float], v: np.ndarray, prm: np.ndarray) -> np.ndarray:
    return np.array(
        actuate(
            u[0], u[1], v[0], v[1], prm[S.PERIOD], True, prm[S.DEADZONE], prm[S.MIN_SPEED], prm[S.V_MAX],
            prm[S.A_MAX], prm[S.S_WIDTH],
        )
    )


@dataclass
class Run:
    """What :func:`drive_at` measured: the least clearance of the body to the obstacles' surfaces
    (m), the steps with status FILTERED and BRAKING, the final position (m)."""

    least: float
    filtered: int
    braking: int
    end: np.ndarray


def drive_at(
    obstacles: list[Obstacle], start: tuple[float, float], goal: tuple[float, float], speed: float,
    prm: np.ndarray, seconds: float,
) -> Run:
    """One robot commanded at ``speed`` straight to ``goal`` for ``seconds``, filtered."""
    dt = prm[S.PERIOD]
    tab = Tables(prm, 1, len(obstacles), 0)
    p = np.array(start, dtype=float)
    least = math.inf
    braking = filtered = 0
    for k in range(int(seconds / dt)):
        t = k * dt
        for j, ob in enumerate(obstacles):
            tab.away[0, j] = p - ob.closest(p, t)
        tab.n_away[0] = len(obstacles)
        tab.odom[0] = p
        e = np.asarray(goal) - p
        u_nom = speed * e / max(np.linalg.norm(e), 1e-9)
        ux, uy, status, _ = tab.command(0, u_nom[0], u_nom[1])
        tab.swap()
        braking += status == BRAKING
        filtered += status == FILTERED
        tab.vel[0] = _actuate((ux, uy), tab.vel[0], prm)
        p = p + tab.vel[0] * dt
        least = min(least, *(np.linalg.norm(p - ob.closest(p, t + dt)) - RADIUS for ob in obstacles))
    return Run(least, filtered, braking, p)


PERIODS = st.sampled_from([0.01, 0.05])


@settings(max_examples=12, deadline=None)
@given(
    period=PERIODS,
    speed=st.floats(0.3, 3.0),
    offset=st.floats(-0.3, 0.3),
    angle=st.floats(-0.6, 0.6),
)
def test_never_closer_than_the_margin_to_a_wall(period: float, speed: float, offset: float, angle: float):
    prm = safety_params(radius=RADIUS, period=period)
    # a wall across the path at x = 2, tilted by ``angle``; the goal is behind it
    c, s = math.cos(angle), math.sin(angle)
    wall = Obstacle(np.array([2.0 - 3 * s, offset - 3 * c]), np.array([2.0 + 3 * s, offset + 3 * c]))
    run = drive_at([wall], (0.0, 0.0), (4.0, 0.0), speed, prm, 2.0 + 2.0 / min(speed, 0.7))
    assert run.least >= prm[S.MARGIN] - 1e-9
    assert run.least < prm[S.MARGIN] + 0.05  # it did drive up to the wall


@settings(max_examples=12, deadline=None)
@given(period=PERIODS, speed=st.floats(0.3, 3.0), offset=st.floats(-0.4, 0.4), r=st.floats(0.2, 1.0))
def test_never_closer_than_the_margin_to_a_circle(period: float, speed: float, offset: float, r: float):
    prm = safety_params(radius=RADIUS, period=period)
    disc = Obstacle(np.array([2.0 + r, offset]), radius=r)
    run = drive_at([disc], (0.0, 0.0), (6.0, 0.0), speed, prm, 2.0 + 2.0 / min(speed, 0.7))
    assert run.least >= prm[S.MARGIN] - 1e-9


@settings(max_examples=15, deadline=None)
@given(
    period=PERIODS,
    speed=st.floats(0.3, 2.0),
    heading=st.floats(0.0, 2 * math.pi),
    obstacle_speed=st.floats(0.0, 0.35),  # at most half the robots' 0.7 m/s
    r=st.floats(0.2, 0.6),
)
def test_never_closer_than_the_margin_to_a_moving_disc(
    period: float, speed: float, heading: float, obstacle_speed: float, r: float
):
    prm = safety_params(radius=RADIUS, period=period)
    # the disc is aimed to pass the middle of the robot's path at the time the robot gets there,
    # coming from any direction
    t_meet = 2.0 / min(speed, 0.7)
    vel = (obstacle_speed * math.cos(heading), obstacle_speed * math.sin(heading))
    centre = np.array([2.0, 0.0]) - t_meet * np.asarray(vel)
    clear = r + RADIUS + 0.5  # the start is clear of the disc by 0.5 m at least
    if np.linalg.norm(centre) < clear:
        out = centre / np.linalg.norm(centre) if np.linalg.norm(centre) > 1e-6 else np.array([0.0, 1.0])
        centre = clear * out
    disc = Obstacle(centre, radius=r, vel=vel)
    run = drive_at([disc], (0.0, 0.0), (4.0, 0.0), speed, prm, 8.0)
    # the estimate of the disc's velocity may trail while the robot swings round it (the closest
    # point's tangential motion is no measurement), which the margin must cover: at most 2 mm of
    # it in 300 random chases (docs/safety.md)
    assert run.least >= prm[S.MARGIN] - 0.005


def test_corner_between_two_walls():
    prm = safety_params(radius=RADIUS)
    walls = [Obstacle(np.array([2.0, -3.0]), np.array([2.0, 3.0])), Obstacle(np.array([-3.0, 1.0]), np.array([3.0, 1.0]))]  # noqa: E501
    run = drive_at(walls, (0.0, 0.0), (4.0, 2.0), 1.0, prm, 6.0)
    assert prm[S.MARGIN] - 1e-9 <= run.least < prm[S.MARGIN] + 0.02
    assert run.braking == 0  # both barriers are met at once (braking_share)


def test_static_obstacles_do_not_slow_a_robot_passing_by():
    # a circle 0.25 m beyond the margin beside the path: the filter never acts, the robot drives by
    # at the speed polygon's 0.694 m/s (0.7 cos(π/24)) after its 0.7 s ramp
    prm = safety_params(radius=RADIUS)
    disc = Obstacle(np.array([2.0, 1.0]), radius=0.5)
    run = drive_at([disc], (0.0, 0.0), (9.0, 0.0), 0.7, prm, 5.0)
    assert run.least == pytest.approx(0.3, abs=1e-3)
    assert run.filtered == run.braking == 0
    assert run.end[0] > 0.694 * (5.0 - 0.7)


def _two_robots(prm: np.ndarray, v1: float, filtered1: bool, seconds: float) -> tuple[float, float, float]:
    """Robots at (−1, 0) and (1, 0) commanded at each other (robot 1 at ``v1`` m/s, filtered or
    not); returns the least body gap, the largest x of robot 0's body and the least of robot 1's."""
    dt = prm[S.PERIOD]
    tab = Tables(prm, 2, 0, 1)
    p = np.array([[-1.0, 0.0], [1.0, 0.0]])
    least, x0, x1 = math.inf, -math.inf, math.inf
    for _ in range(int(seconds / dt)):
        tab.odom[:] = p
        tab.robots[0, 0] = p[0] - p[1]
        tab.robots[1, 0] = p[1] - p[0]
        tab.n_robots[:] = 1
        u0 = tab.command(0, 0.7, 0.0)
        u1 = tab.command(1, -v1, 0.0) if filtered1 else (-v1, 0.0)
        tab.swap()
        tab.vel[0] = _actuate(u0[:2], tab.vel[0], prm)
        tab.vel[1] = _actuate(u1[:2], tab.vel[1], prm)
        p = p + tab.vel * dt
        least = min(least, np.linalg.norm(p[0] - p[1]) - 2 * RADIUS)
        x0, x1 = max(x0, p[0, 0] + RADIUS), min(x1, p[1, 0] - RADIUS)
    return least, x0, x1


def test_two_robots_head_on_never_cross_the_middle():
    prm = safety_params(radius=RADIUS)
    least, x0, x1 = _two_robots(prm, 0.7, True, 5.0)
    margin = prm[S.MARGIN]
    assert least >= margin - 1e-9
    assert x0 <= -margin / 2 + 1e-9
    assert x1 >= margin / 2 - 1e-9
    assert least < margin + 0.02  # they did close up


def test_a_teammate_that_does_not_filter_is_avoided_by_its_estimated_velocity():
    # robot 1 pushes on at 0.3 m/s regardless; robot 0 sees it coming and backs off
    prm = safety_params(radius=RADIUS)
    least, _, _ = _two_robots(prm, 0.3, False, 8.0)
    assert least >= prm[S.MARGIN] - 1e-9


def test_velocity_estimates_converge():
    prm = safety_params(radius=RADIUS)
    dt = prm[S.PERIOD]
    w = np.array([0.25, -0.1])
    disc = Obstacle(np.array([1.5, 0.5]), radius=0.4, vel=(w[0], w[1]))
    tab = Tables(prm, 1, 1, 1)
    for k in range(300):  # 3 s: 15 time constants of the default 5/s
        t = k * dt
        tab.away[0, 0] = -disc.closest(np.zeros(2), t)
        tab.robots[0, 0] = -(np.array([-1.0, -1.0]) + t * w)  # a teammate moving at w
        tab.n_away[0] = tab.n_robots[0] = 1
        tab.command(0, 0.0, 0.0)
        tab.swap()
    o_obs, o_rob = slot(1, 0, False), slot(1, 0, True)
    n = tab.away[0, 0] / np.linalg.norm(tab.away[0, 0])
    w_obs = tab.state[0, [o_obs + WX, o_obs + WY]]
    # the closest point slides along the disc, but its displacement along n is the disc's: the
    # approach speed n·w, which the barrier uses, converges (the part along the tangent only as far
    # as n has turned)
    assert abs(n @ w_obs - n @ w) < 0.02 * np.linalg.norm(w)
    assert np.allclose(tab.state[0, [o_rob + WX, o_rob + WY]], w, atol=1e-6)
