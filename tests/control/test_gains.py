"""The diffusion gain bounded for the comms delay (control.gains.diffusion_gain), by hand."""

from __future__ import annotations

import math

import pytest

from omniform.config import load_scenario
from omniform.control.gains import diffusion_gain, gains_used
from omniform.control.params import C_ZETA, build_params


def test_no_delay_keeps_the_gain_as_given() -> None:
    s = load_scenario("hexagon-field", ["comms.loss=0.2"])
    assert diffusion_gain(s) == 10.0
    assert build_params(s)[C_ZETA] == 10.0


def test_delay_caps_the_gain_at_half_the_delayed_consensus_bound() -> None:
    # hexagon-field's graph is the 6-cycle with its three diameters, K_{3,3}: Laplacian eigenvalues
    # 0, 3, 3, 3, 3, 6, so λ_max = 6 and the cap is π / (4 · 6 · τ)
    s = load_scenario("hexagon-field", ["comms.delay=0.08", "comms.jitter=0.02"])
    want = math.pi / (4 * 6 * 0.1)
    assert diffusion_gain(s) == pytest.approx(want, rel=1e-12)
    assert build_params(s)[C_ZETA] == pytest.approx(want, rel=1e-12)
    assert gains_used(s)["c_zeta"] == pytest.approx(want, abs=1e-6)
    # a gain already below the cap is kept
    low = load_scenario("hexagon-field", ["comms.delay=0.1", "controller.gains.c_zeta=1"])
    assert diffusion_gain(low) == 1.0


def test_mujoco_servo_lag_caps_the_formation_gain() -> None:
    # by hand: τ = 20 kg / 1000 N·s/m = 0.02 s; the thesis square (4-cycle, d_i = 2) gets
    # 1 / (8 · 0.02 · 2) = 3.125 /s instead of 15; the hexagon (d_i = 3) 1 / (8 · 0.02 · 3)
    from omniform.control.gains import formation_gains

    s = load_scenario("exp1-square", ["backend=mujoco"])
    assert formation_gains(s) == pytest.approx([3.125] * 4, rel=1e-12)
    g = gains_used(s)
    assert g["c_f"] == [3.125] * 4 and g["plant_lag_s"] == 0.02
    hexagon = load_scenario("hexagon-field", ["backend=mujoco"])
    assert formation_gains(hexagon) == pytest.approx([1 / (8 * 0.02 * 3)] * 6, rel=1e-12)
    # a stiffer servo (servo_gain 4000: τ = 5 ms) allows 12.5 /s
    stiff = load_scenario("exp1-square", ["backend=mujoco", "mujoco.servo_gain=4000"])
    assert formation_gains(stiff) == pytest.approx([12.5] * 4, rel=1e-12)


def test_no_lag_bound_in_2d_off_or_in_the_thesis_variant() -> None:
    from omniform.control.gains import formation_gains

    assert gains_used(load_scenario("exp1-square"))["plant_lag_s"] == 0.0
    assert list(formation_gains(load_scenario("exp1-square"))) == [15.0] * 4
    off = load_scenario("exp1-square", ["backend=mujoco", "controller.fixes.lag_gain=0"])
    assert list(formation_gains(off)) == [15.0] * 4
    thesis = load_scenario("exp1-square", ["backend=mujoco", "controller.variant=thesis"])
    assert list(formation_gains(thesis)) == [15.0] * 4


def test_the_lag_bound_damps_the_fastest_mode_critically() -> None:
    # second method: the modes of c L through the lag, τ s² + s + c λ = 0, for the square's λ_max = 4
    # (Gershgorin's 2 d_i is exact for the 4-cycle): at the bound the roots are real and equal, at
    # twice the gain they are complex (the formation rings)
    import numpy as np

    from omniform.control.gains import lag_gain

    tau = 0.02
    c = lag_gain(15.0, tau, 2.0, 1.0)
    roots = np.roots([tau, 1.0, c * 4.0])
    assert np.allclose(roots.imag, 0.0) and roots.real[0] == pytest.approx(roots.real[1], rel=1e-6)
    assert np.abs(np.roots([tau, 1.0, 2 * c * 4.0]).imag).max() > 0


def test_lidar_broadcast_under_comms_bounds_the_formation_gain_for_its_delay() -> None:
    # lidar mode with the broadcast odometry: the teammates' motion between scans reaches the
    # formation term through those messages, so the sampled-data bound runs on dt + delay + jitter;
    # hexagon-field's K_{3,3} gives d_i = 3: κ / (2 · (0.01 + 0.08 + 0.02) · 3) with κ as resolved
    from omniform.control.gains import formation_gains
    from omniform.control.params import resolve_fixes

    base = ["sensing.mode=lidar", "sensing.perception.broadcast_motion=true"]
    s = load_scenario("hexagon-field", [*base, "comms.delay=0.08", "comms.jitter=0.02"])
    kappa = resolve_fixes(s.controller).sampled_gain
    c_f = float(s.controller.gains.c_f)
    want = min(c_f, kappa / (2 * 0.11 * 3))
    assert want < c_f
    assert formation_gains(s) == pytest.approx([want] * 6, rel=1e-12)
    assert gains_used(s)["c_f"] == pytest.approx([want] * 6, abs=1e-6)
    # ideal sensing measures the neighbours itself: no messages in that loop, no bound from them
    ideal = load_scenario("hexagon-field", ["comms.delay=0.08", "comms.jitter=0.02"])
    assert formation_gains(ideal) == pytest.approx(formation_gains(load_scenario("hexagon-field")), rel=1e-12)
