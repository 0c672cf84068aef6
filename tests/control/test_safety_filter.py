"""The safety filter's one-step answers: hand-computed cases, and random scenes against quadprog."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
from tests.control.safety_reference import (
    Tables,
    allowance,
    barrier_halfplanes,
    limit_halfplanes,
    reference_qp,
    safety_params,
    verdict,
)
from tests.control.safety_reference import allowed_speed as allowed_speed_ref

from omniform.control.safety import params as S  # noqa: N812
from omniform.control.safety.barrier import allowed_speed, braking_distance
from omniform.control.safety.filter import BRAKING, FILTERED, LIMITED, UNCHANGED, brake
from omniform.control.safety.guard import NO_INDEX
from omniform.control.safety.tracking import FIRST, N_OBS, P11, P22, QX, QY, UX, UY, WX, WY, slot
from omniform.models.actuator import actuate

RADIUS = 0.2
PRM = safety_params(profile=False, radius=RADIUS)
A_EFF = PRM[S.BRAKING] * PRM[S.A_MAX] * math.cos(math.pi / PRM[S.SIDES])
T = PRM[S.DELAY]
MARGIN = PRM[S.MARGIN]


def test_allowed_speed_solves_the_braking_equation():
    for d in (0.0, 1e-6, 0.01, 0.0484, 0.5, 3.0):
        s = allowed_speed(d, T, A_EFF)
        assert s * T + s * s / (2 * A_EFF) == pytest.approx(d, rel=1e-12, abs=1e-15)
        assert braking_distance(s, T, A_EFF) == pytest.approx(d, rel=1e-12, abs=1e-15)
    # C¹ at the margin: slope 1/T on both sides; inside it the robot must move out, at most a·T/2
    eps = 1e-12
    assert allowed_speed(eps, T, A_EFF) / eps == pytest.approx(1 / T, rel=1e-6)
    assert allowed_speed(-eps, T, A_EFF) / -eps == pytest.approx(1 / T)
    assert allowed_speed(-1.0, T, A_EFF) == pytest.approx(-0.5 * A_EFF * T)
    # the test's own reference agrees (it is what the quadprog comparisons build on)
    for d in (-0.02, 0.0, 0.3, 2.0):
        assert allowed_speed(d, T, A_EFF) == pytest.approx(allowed_speed_ref(d, PRM), rel=1e-12)


def _one_robot(away: list[list[float]], vel: tuple[float, float], prm: np.ndarray = PRM) -> Tables:
    tab = Tables(prm, 1, len(away), 0)
    tab.away[0, : len(away)] = np.reshape(away, (-1, 2))
    tab.n_away[0] = len(away)
    tab.vel[0] = vel
    return tab


def test_one_obstacle_straight_ahead_allows_the_braking_speed():
    # gap d = 0.0938 m beyond the margin: s = a(−T + √(T² + 2d/a)) ≈ 0.30 m/s
    d = 0.0938
    s = A_EFF * (-T + math.sqrt(T * T + 2 * d / A_EFF))
    assert s == pytest.approx(0.300, abs=1e-3)
    dist = d + RADIUS + MARGIN
    tab = _one_robot([[-dist, 0.0]], (s + 0.005, 0.0))  # the wall point is straight ahead (+x)
    ux, uy, status, h = tab.command(0, 0.7, 0.0)
    assert status == FILTERED
    assert ux == pytest.approx(s, abs=1e-12)
    assert uy == pytest.approx(0.0, abs=1e-12)
    assert h == pytest.approx(0.0, abs=1e-12)  # the barrier is exactly active
    # sideways the nominal command is free: the barrier only limits the approach
    ux, uy, status, _ = tab.command(0, s, 0.004)
    assert (ux, uy, status) == (pytest.approx(s), pytest.approx(0.004), UNCHANGED)


def test_corner_between_two_walls_is_a_vertex_of_both_barriers():
    # walls x = 0 and y = 0, robot at (0.35, 0.3): closest points (0, 0.3) and (0.35, 0)
    px, py = 0.35, 0.3
    sx = allowed_speed(px - RADIUS - MARGIN, T, A_EFF)
    sy = allowed_speed(py - RADIUS - MARGIN, T, A_EFF)
    tab = _one_robot([[px, 0.0], [0.0, py]], (-sx, -sy))
    ux, uy, status, h = tab.command(0, -1.0, -1.0)  # straight into the corner
    assert status == FILTERED
    assert (ux, uy) == (pytest.approx(-sx, abs=1e-12), pytest.approx(-sy, abs=1e-12))
    assert h == pytest.approx(0.0, abs=1e-12)


def test_two_robots_head_on_each_take_half():
    dist = 1.0
    tab = Tables(PRM, 2, 0, 1)
    tab.odom[:] = [[-dist / 2, 0.0], [dist / 2, 0.0]]
    tab.robots[0, 0] = [-dist, 0.0]
    tab.robots[1, 0] = [dist, 0.0]
    tab.n_robots[:] = 1
    s = allowed_speed(dist - 2 * RADIUS - MARGIN, T, A_EFF)
    tab.vel[:] = [[s / 2, 0.0], [-s / 2, 0.0]]
    u0 = tab.command(0, 0.7, 0.0)
    u1 = tab.command(1, -0.7, 0.0)
    assert u0[:3] == (pytest.approx(s / 2, abs=1e-12), pytest.approx(0.0, abs=1e-12), FILTERED)
    assert u1[:3] == (pytest.approx(-s / 2, abs=1e-12), pytest.approx(0.0, abs=1e-12), FILTERED)
    # together they close at s: the barrier of the pair is exactly active
    assert u0[3] == pytest.approx(0.0, abs=1e-12)
    # a teammate seen to close at more than its half: the robot takes the rest (B4's second term)
    tab.robots_vel[0, 0] = [-0.8 * s, 0.0]
    tab.robots_vel_known[0, 0] = True
    tab.vel[0] = [0.2 * s, 0.0]
    u0 = tab.command(0, 0.7, 0.0)
    assert u0[0] == pytest.approx(0.2 * s, abs=1e-12)


def test_infeasible_when_boxed_in_brakes_at_the_acceleration_limit():
    # obstacles 1 cm inside the margin on both sides: each asks to move out at a·T/2
    gap = RADIUS + MARGIN - 0.01
    tab = _one_robot([[gap, 0.0], [-gap, 0.0]], (0.3, 0.0))
    ux, uy, status, h = tab.command(0, 0.5, 0.0)
    assert status == BRAKING
    a_t = PRM[S.A_MAX] * PRM[S.PERIOD]
    assert (ux, uy) == (pytest.approx(0.3 - a_t), 0.0)
    assert h < 0
    # with the Nexus profile the braking velocity 0.04 m/s is commanded as the S-curve's inverse
    prm = safety_params(radius=RADIUS)
    tab = _one_robot([[gap, 0.0], [-gap, 0.0]], (0.05, 0.0), prm)
    ux, uy, status, _ = tab.command(0, 0.5, 0.0)
    assert status == BRAKING
    assert 0.03 < ux < 0.04
    assert _nexus(ux, uy, 0.05, 0.0, prm) == (pytest.approx(0.04, abs=1e-12), 0.0)


def least_violation_lp(g1: np.ndarray, h1: np.ndarray, g2: np.ndarray, h2: np.ndarray) -> float:
    """min over u with G2 u ≤ h2 of max_k (G1 u − h1)_k, by scipy's LP (variables u, t)."""
    from scipy.optimize import linprog

    a = np.vstack([np.column_stack([g1, -np.ones(len(g1))]), np.column_stack([g2, np.zeros(len(g2))])])
    out = linprog([0.0, 0.0, 1.0], A_ub=a, b_ub=np.concatenate([h1, h2]), bounds=[(None, None)] * 3)
    assert out.status == 0, out.message
    return float(out.x[2])


def test_pinned_robot_moves_sideways_out_of_the_pinch():
    # obstacles 1 cm inside the margin ahead and behind, the robot at rest, its law asking to go
    # sideways: no command meets both barriers, braking would keep it in place; the least-violation
    # command breaks both barriers equally (u_x = 0) and moves it sideways at the acceleration limit
    gap = RADIUS + MARGIN - 0.01
    tab = _one_robot([[gap, 0.0], [-gap, 0.0]], (0.0, 0.0))
    ux, uy, status, _ = tab.command(0, 0.0, 0.5)
    assert status == BRAKING
    a_t = PRM[S.A_MAX] * PRM[S.PERIOD]
    assert ux == pytest.approx(0.0, abs=1e-6)
    # the acceleration K-gon's edge straight ahead lies at a·T·cos(π/K)
    assert uy == pytest.approx(a_t * math.cos(math.pi / PRM[S.SIDES]), abs=1e-9)


def test_a_static_obstacle_is_kept_before_an_approaching_one():
    # an obstacle point ahead at the braking gap for 0.305 m/s, the robot driving at 0.3 m/s
    # toward it, and one 0.6 m behind coming at 0.8 m/s: no command keeps both barriers; the
    # fallback keeps the static one (its barrier exactly active) and breaks the approaching one
    # least, where a uniform relaxation of both would drive into the static obstacle
    s_ahead = 0.305
    d_ahead = s_ahead * T + s_ahead**2 / (2 * A_EFF)
    ahead = [-(d_ahead + RADIUS + MARGIN), 0.0]
    behind, w_behind = [0.6, 0.0], [0.8, 0.0]
    tab = _one_robot([ahead, behind], (0.3, 0.0))
    # the tracker's state: both points seen last step where they are, the one behind at 0.8 m/s
    # (P = 0: the estimate is held as it is this step)
    tab.state[0, FIRST] = 0.0
    tab.state[0, N_OBS] = 2
    tab.state[0, UX : UY + 1] = [0.3, 0.0]
    for k, (row, w) in enumerate([(ahead, [0.0, 0.0]), (behind, w_behind)]):
        o = slot(2, k, False)
        tab.state[0, o + QX : o + QY + 1] = -np.asarray(row)
        tab.state[0, o + WX : o + WY + 1] = w
        tab.state[0, o + P11 : o + P22 + 1] = 0.0
    ux, uy, status, _ = tab.command(0, 0.7, 0.0)
    assert status == BRAKING
    g1, h1 = barrier_halfplanes(
        PRM, np.array([ahead, behind]), np.zeros((0, 2)), np.array([[0.0, 0.0], w_behind]), np.zeros((0, 2))
    )
    g2, h2 = limit_halfplanes(PRM, 0.3, 0.0)
    assert g1[0] @ [ux, uy] == pytest.approx(h1[0], abs=1e-6)  # at the static barrier, not beyond
    assert ux == pytest.approx(s_ahead, abs=1e-6)
    # the approaching obstacle's barrier broken no more than any command keeping the rest can (LP)
    got = g1[1] @ [ux, uy] - h1[1]
    best = least_violation_lp(g1[1:], h1[1:], np.vstack([g1[:1], g2]), np.concatenate([h1[:1], h2]))
    assert got == pytest.approx(best, abs=1e-5)
    # the uniform relaxation of both rows would have broken the static one
    assert least_violation_lp(g1, h1, g2, h2) > 0.0


def test_speed_and_acceleration_limits_alone():
    tab = _one_robot([], (0.0, 0.0))
    ux, uy, status, h = tab.command(0, 13.0, 0.0)  # a law's 13 m/s far from the goal
    a_t = PRM[S.A_MAX] * PRM[S.PERIOD]
    assert status == LIMITED
    assert math.hypot(ux, uy) <= a_t + 1e-15
    assert h == math.inf
    tab.vel[0] = [0.7, 0.0]
    ux, uy, status, _ = tab.command(0, 13.0, 0.0)
    assert status == LIMITED
    assert ux == pytest.approx(0.7 * math.cos(math.pi / PRM[S.SIDES]))


def _nexus(ux: float, uy: float, vx: float, vy: float, prm: np.ndarray) -> tuple[float, float]:
    """The velocity the Nexus actuator model drives one period after command u from v."""
    return actuate(
        ux, uy, vx, vy, prm[S.PERIOD], True, prm[S.DEADZONE], prm[S.MIN_SPEED], prm[S.V_MAX], prm[S.A_MAX],
        prm[S.S_WIDTH],
    )


def test_commands_drive_the_filtered_velocity_through_the_profile():
    prm = safety_params(radius=RADIUS)  # the Nexus profile: 0.03 deadzone, 0.1 min speed
    assert allowance(prm) == pytest.approx(0.04 * 0.01 + 0.04**2 / 2)  # 1.2 mm
    # s(d) ≈ 0.040 m/s: a command of 0.040 would be lifted to 0.048 m/s; the filter commands the
    # S-curve's inverse, which drives 0.040
    d = 0.002
    s = allowed_speed(d, T, A_EFF)
    tab = _one_robot([[-(d + RADIUS + MARGIN + allowance(prm)), 0.0]], (0.045, 0.0), prm)
    ux, uy, status, h = tab.command(0, 0.7, 0.0)
    assert status == FILTERED
    assert 0.03 < ux < s
    assert _nexus(ux, uy, 0.045, 0.0, prm) == (pytest.approx(s, abs=1e-12), 0.0)
    assert h == pytest.approx(0.0, abs=1e-12)
    # a velocity below the deadzone is no command's: from 0.035 m/s toward s(d) = 0.027 the filter
    # takes a full a·T step (commanding a reversal the profile passes as given)
    d = braking_distance(0.027, T, A_EFF)
    tab = _one_robot([[-(d + RADIUS + MARGIN + allowance(prm)), 0.0]], (0.035, 0.0), prm)
    ux, uy, status, _ = tab.command(0, 0.7, 0.0)
    assert status == FILTERED
    assert ux <= -prm[S.MIN_SPEED]
    assert _nexus(ux, uy, 0.035, 0.0, prm) == (pytest.approx(0.025), 0.0)
    assert tab.new_state[0, UX] == pytest.approx(0.025)  # the next acceleration limit starts there


def test_from_rest_the_robot_accelerates_through_the_deadzone():
    prm = safety_params(radius=RADIUS)
    tab = _one_robot([], (0.0, 0.0), prm)
    v = np.zeros(2)
    for _ in range(20):
        tab.vel[0] = v
        ux, uy, status, _ = tab.command(0, 13.0, 0.0)
        tab.swap()
        assert status == LIMITED
        v = np.array(_nexus(ux, uy, v[0], v[1], prm))
    # at the acceleration limit from the first step on: three full a·T steps to the deadzone
    # (0.01 m/s each), then the polygon's inradius a·T·cos(π/K) per step
    assert v[0] == pytest.approx(0.03 + 17 * 0.01 * math.cos(math.pi / prm[S.SIDES]), abs=1e-9)
    assert v[1] == 0.0


def test_disabled_filter_and_bad_nominal_command():
    off = PRM.copy()
    off[S.ENABLED] = 0.0
    tab = _one_robot([[-0.3, 0.0]], (0.0, 0.0), off)
    tab.state[0] = np.arange(tab.state.shape[1])
    assert tab.command(0, 13.0, 2.0) == (13.0, 2.0, UNCHANGED, math.inf)
    assert tab.new_state[0].tolist() == tab.state[0].tolist()
    tab = _one_robot([[-0.3, 0.0]], (0.2, 0.0))
    assert tab.command(0, math.nan, 0.0)[:3] == (0.0, 0.0, BRAKING)


def test_moving_point_velocity_enters_the_barrier():
    tab = _one_robot([[-1.0, 0.0]], (0.0, 0.0))
    tab.command(0, 0.0, 0.0)
    tab.swap()
    step = 0.003  # the point came 3 mm closer in one period: 0.3 m/s toward the robot
    tab.away[0, 0] = [-1.0 + step, 0.0]
    tab.command(0, 0.0, 0.0)
    g = min(1.0, PRM[S.VEL_GAIN] * PRM[S.PERIOD])
    o = slot(1, 0, False)
    w = step / PRM[S.PERIOD]
    # the first measurement along n = (−1, 0) counts with weight g: w = (−g·0.3, 0)
    assert tab.new_state[0, o + WX] == pytest.approx(-g * w)
    assert tab.new_state[0, o + WY] == 0.0
    # the gap is shortened by escape_time × the approach speed ĉ = n·w = g·0.3
    d = 1.0 - step - RADIUS - MARGIN - PRM[S.ESCAPE] * g * w
    assert tab.rows[0, 2] == pytest.approx(allowed_speed(d, T, A_EFF) - g * w)


def test_payload_edge_row_keeps_the_edge_error_within_its_bound():
    # robot 0 and its graph neighbour, designed 1 m apart along x, now 1.03 m: edge error 3 cm
    # against a bound of 5 cm; both drive at 0.3 m/s along +x, robot 0's law asks it to stop. The
    # error grows at u_1 − u_0: the robot keeps its half, ê·(u − m) ≤ σ·s(b − ‖e‖), ê = (−1, 0),
    # m = the pair's mean velocity, so it may slow by σ·s(0.02 m) only
    prm = PRM_SLOW.copy()
    prm[S.EDGE_BOUND] = 0.05
    tab = Tables(prm, 1, 1, 1)
    tab.vel[0] = [0.3, 0.0]
    tab.robots[0, 0] = [-1.03, 0.0]
    tab.n_robots[0] = 1
    tab.robots_vel[0, 0] = [0.3, 0.0]
    tab.robots_vel_known[0, 0] = True
    rel = np.array([[[1.03, 0.0]]])
    desired = np.array([[[1.0, 0.0]]])
    tab.form = (rel, np.ones((1, 1), dtype=bool), desired, np.ones(1, dtype=np.int64), 1.0, 0.0, NO_INDEX)
    ux, uy, status, _ = tab.command(0, 0.0, 0.0)
    slowest = 0.3 - PRM_SLOW[S.SHARE] * allowed_speed_ref(0.05 - 0.03, PRM_SLOW)
    assert status == FILTERED
    assert (ux, uy) == (pytest.approx(slowest, abs=1e-9), pytest.approx(0.0, abs=1e-9))
    # without the payload bound the robot slows by the whole acceleration step
    tab.prm = PRM_SLOW
    ux, _, status, _ = tab.command(0, 0.0, 0.0)
    assert ux < slowest - 0.04 and status == LIMITED
    # the same formation turned by 90° (the shape A of a squeeze): the designed offset is along +y,
    # so the 1.03 m along x is an error of √(1² + 1.03²) ≫ 5 cm and the row asks for the way back
    tab.prm = prm
    tab.form = (rel, np.ones((1, 1), dtype=bool), desired, np.ones(1, dtype=np.int64), 0.0, 1.0, NO_INDEX)
    ux, uy, _, _ = tab.command(0, 0.0, 0.0)
    e = np.array([0.0, 1.0]) - rel[0, 0]
    assert (np.array([ux, uy]) - 0.3 * np.array([1.0, 0.0])) @ (e / np.linalg.norm(e)) < 0



#: a 0.1 s period (the ROS agent's): an acceleration polygon of 0.1 m/s that barriers cut in all ways
PRM_SLOW = safety_params(profile=False, radius=RADIUS, period=0.1)
point = st.tuples(st.floats(0.22, 0.8), st.floats(0.0, 2 * math.pi)).map(
    lambda p: (p[0] * math.cos(p[1]), p[0] * math.sin(p[1]))
)


@settings(max_examples=150, deadline=None)
@given(
    unom=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    vel=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    obstacles=st.lists(point, max_size=6),
    mates=st.lists(point, max_size=4),
    mate_vel=st.lists(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)), min_size=4, max_size=4),
)
def test_filter_agrees_with_quadprog(
    unom: tuple[float, float],
    vel: tuple[float, float],
    obstacles: list[tuple[float, float]],
    mates: list[tuple[float, float]],
    mate_vel: list[tuple[float, float]],
) -> None:
    tab = Tables(PRM_SLOW, 1, 6, 4)
    tab.vel[0] = vel
    tab.away[0, : len(obstacles)] = np.reshape(obstacles, (-1, 2))
    tab.n_away[0] = len(obstacles)
    tab.robots[0, : len(mates)] = np.reshape(mates, (-1, 2))
    tab.n_robots[0] = len(mates)
    tab.robots_vel[0] = mate_vel
    tab.robots_vel_known[0] = True
    g1, h1 = barrier_halfplanes(
        PRM_SLOW, np.array(obstacles).reshape(-1, 2), np.array(mates).reshape(-1, 2),
        np.zeros((len(obstacles), 2)), np.array(mate_vel)[: len(mates)],
    )
    g2, h2 = limit_halfplanes(PRM_SLOW, *vel)
    g, h = np.vstack([g1, g2]), np.concatenate([h1, h2])
    feasible = verdict(g, h)
    assume(feasible is not None)
    ux, uy, status, h_min = tab.command(0, *unom)
    event(("unchanged", "limited", "filtered", "braking")[status])
    if not feasible:
        # braking at the acceleration limit, or a full step out of the most broken barrier where
        # that breaks the barriers less
        assert status == BRAKING
        a_t = PRM_SLOW[S.A_MAX] * PRM_SLOW[S.PERIOD]
        assert math.hypot(ux - vel[0], uy - vel[1]) <= a_t + 1e-12
        b = np.array(brake(vel[0], vel[1], PRM_SLOW))
        got = (g1 @ [ux, uy] - h1).max(initial=-np.inf)
        assert got <= (g1 @ b - h1).max(initial=-np.inf) + 1e-12
        # and no more than the least violation any command within the limits can reach (an LP)
        assert got <= least_violation_lp(g1, h1, g2, h2) + 1e-5
        return
    ref = reference_qp(np.array(unom), g, h)
    assert ref is not None
    assert (ux, uy) == (pytest.approx(ref[0], abs=1e-6), pytest.approx(ref[1], abs=1e-6))
    assert status != BRAKING
    # h_min ≥ 0 unless a constraint asks to leave the margin (d < 0)
    gaps = [np.linalg.norm(p) - RADIUS - MARGIN for p in obstacles] + [
        np.linalg.norm(p) - 2 * RADIUS - MARGIN for p in mates
    ]
    if min(gaps, default=1.0) >= 0:
        assert h_min >= -1e-9
