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
