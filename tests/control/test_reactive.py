"""Each term of the reactive law against values worked out by hand."""

import math

import numpy as np
import pytest

from omniform.control.reactive.terms import avoidance_input, clamp_norm, formation_term, group_term, zeta_rate


def test_formation_term_hand_value():
    # robot 0 at (0, 0) with neighbours at (1, 0.5) and (0, 2); desired offsets (1, 0) and (0, 3)
    rel = np.array([[1.0, 0.5], [0.0, 2.0], [9.0, 9.0]])
    des = np.array([[1.0, 0.0], [0.0, 3.0], [0.0, 0.0]])
    w = np.array([1.0, 2.0, 5.0])
    ux, uy = formation_term(rel, des, w, 2, 10.0)  # third row is padding and must be ignored
    # c_f Σ w ((p_j − p_i) − (p*_j − p*_i)) = 10·(1·(0, 0.5) + 2·(0, −1)) = (0, −15)
    assert (ux, uy) == pytest.approx((0.0, -15.0))


def test_thesis_alpha_inside_and_outside_safe_distance():
    # circle centre (0, 0), radius 1; robot at (1.3, 0): p* = (1, 0), d = 0.3
    away = np.array([[0.3, 0.0]])
    ax, ay = avoidance_input(away, 1, 0.5, 400.0, False, 0.0, 0.0, 0.0)
    assert ax == pytest.approx(400.0 * 0.3 / 0.09)
    assert ay == pytest.approx(0.0)
    # just outside R_safe nothing, just inside the thesis' jump to c_α/R_safe
    assert avoidance_input(np.array([[0.5001, 0.0]]), 1, 0.5, 400.0, False, 0.0, 0.0, 0.0) == (0.0, 0.0)
    ax, _ = avoidance_input(np.array([[0.4999, 0.0]]), 1, 0.5, 400.0, False, 0.0, 0.0, 0.0)
    assert ax == pytest.approx(800.0, rel=1e-3)


def test_continuous_alpha_vanishes_at_safe_distance():
    ax, _ = avoidance_input(np.array([[0.3, 0.0]]), 1, 0.5, 400.0, True, 0.0, 0.0, 0.0)
    assert ax == pytest.approx(400.0 * (1 / 0.3 - 0.3 / 0.25))
    ax, _ = avoidance_input(np.array([[0.4999, 0.0]]), 1, 0.5, 400.0, True, 0.0, 0.0, 0.0)
    assert abs(ax) < 0.5  # the thesis form jumps to 800 here


def test_tangential_component_points_to_goal_side():
    # obstacle below the robot (away = +y); goal to the upper right → tangent +x
    away = np.array([[0.0, 0.25]])
    ax, ay = avoidance_input(away, 1, 0.5, 1.0, False, 0.5, 1.0, 0.2)
    assert ay == pytest.approx(1 / 0.25)
    assert ax == pytest.approx(0.5 / 0.25)
    ax, _ = avoidance_input(away, 1, 0.5, 1.0, False, 0.5, -1.0, 0.2)
    assert ax == pytest.approx(-0.5 / 0.25)


def test_sum_over_obstacles():
    away = np.array([[0.25, 0.0], [0.0, -0.4], [0.6, 0.0]])  # the third is beyond R_safe
    ax, ay = avoidance_input(away, 3, 0.5, 2.0, False, 0.0, 0.0, 0.0)
    assert (ax, ay) == pytest.approx((2.0 / 0.25, -2.0 / 0.4))


def test_zeta_rate_hand_value():
    znb = np.array([[1.0, 0.0], [0.0, 2.0]])
    w = np.array([1.0, 0.5])
    dzx, dzy = zeta_rate(0.5, 0.5, znb, w, 2, 10.0, 3.0, -1.0, 0.0)
    # c_ζ Σ w (ζ_j − ζ_i) + u_α = 10·((0.5, −0.5) + 0.5·(−0.5, 1.5)) + (3, −1)
    assert (dzx, dzy) == pytest.approx((10 * 0.25 + 3.0, 10 * 0.25 - 1.0))
    dzx, _ = zeta_rate(0.5, 0.5, znb, w, 2, 10.0, 3.0, -1.0, 2.0)
    assert dzx == pytest.approx(10 * 0.25 + 3.0 - 1.0)


def test_zeta_diffusion_conserves_the_sum():
    # ζ' = −c_ζ (L ⊗ I) ζ on a path graph 0-1-2 keeps Σ ζ_i (the thesis' windup)
    zeta = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, -2.0]])
    nbrs = {0: [1], 1: [0, 2], 2: [1]}
    rates = []
    for i in range(3):
        znb = zeta[nbrs[i]]
        rates.append(zeta_rate(zeta[i, 0], zeta[i, 1], znb, np.ones(len(znb)), len(znb), 5.0, 0.0, 0.0, 0.0))
    assert np.sum(rates, axis=0) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_group_term_pid():
    ux, uy = group_term(2.0, -1.0, 0.5, 0.0, 0.1, 0.0, 1.0, 0.9, 2.0)
    assert (ux, uy) == pytest.approx((-2.0 + 0.45 - 0.2, 1.0))


def test_clamp_norm():
    assert clamp_norm(3.0, 4.0, 1.0) == pytest.approx((0.6, 0.8))
    assert clamp_norm(3.0, 4.0, 0.0) == (3.0, 4.0)
    assert math.hypot(*clamp_norm(0.1, 0.1, 1.0)) == pytest.approx(math.hypot(0.1, 0.1))


def test_group_scale_keeps_formation_authority():
    from omniform.control.reactive.terms import group_scale

    # v = (0.5, 0), g = (0, 10), max 0.7: ‖(0.5, 10 s)‖ = 0.7 → s = sqrt(0.49 − 0.25)/10
    assert group_scale(0.5, 0.0, 0.0, 10.0, 0.7) == pytest.approx(math.sqrt(0.24) / 10)
    assert group_scale(0.1, 0.0, 0.2, 0.0, 0.7) == 1.0
    assert group_scale(0.9, 0.0, 1.0, 0.0, 0.7) == 0.0
