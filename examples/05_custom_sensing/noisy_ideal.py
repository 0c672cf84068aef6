"""A sensing part registered from a plugin: ideal sensing with Gaussian noise on every measured
vector (neighbours, obstacle points, other robots), 3 cm SD, reproducible per episode seed.

A sensing part gets the run's ``Setup`` once and the ground truth every step, and returns every
robot's local observation (``omniform.core.types.Observation``); this one reuses the built-in
ideal part and perturbs what it measured.
"""

from __future__ import annotations

import numpy as np

import omniform
from omniform.simulation.sensors.ideal import IdealSensing

SD = 0.03  # m


class NoisyIdeal(IdealSensing):
    def __init__(self, setup):
        super().__init__(setup)
        self.rng = [np.random.default_rng(int(s) + 7919) for s in setup.seeds]

    def observe(self, truth):
        o = super().observe(truth)
        for b in np.flatnonzero(truth.active):
            for arr in (o.rel, o.away, o.robots):
                arr[b] += self.rng[b].normal(0.0, SD, arr[b].shape)
        return o


omniform.register("sensing", "noisy-ideal", NoisyIdeal, doc="example: ideal + 3 cm Gaussian noise")
