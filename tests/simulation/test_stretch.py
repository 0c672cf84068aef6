"""The compiled steps between lidar scans (simulation.stretch) step exactly as the stepper's parts do."""

import dataclasses

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.core.types import Setup
from omniform.simulation import stretch as ST  # noqa: N812
from omniform.simulation.compile import compile_scenario
from omniform.simulation.runner import run_stepped
from omniform.simulation.starts import draw_starts

PARTS = ("lidar", "reactive", "batch")


def build_setup(scenario, episodes, seed, takeover=None):
    """``episodes`` episodes of ``scenario`` from seed ``seed`` on, starts drawn as the engine does
    (``takeover``: the planner's takeover time, s, as ``compile_scenario``'s)."""
    c = compile_scenario(scenario, takeover)
    seeds = list(range(seed, seed + episodes))
    sd = float(scenario.robots.start_noise_sd)
    starts, _ = draw_starts(c.start, sd, 0.0, c.world, c.offsets[0], seeds, 10)
    return Setup(scenario, c, starts, seeds)


def _run(scenario, episodes, seed, logged, compiled, monkeypatch, takeover=None, workers=1):
    """The stepped run of ``scenario`` with the between-scan steps compiled or stepped from Python."""
    with monkeypatch.context() as m:
        calls = []
        real = ST.between_scans

        def counted(*a):
            out = real(*a)
            calls.append(int(out[0]) - int(a[0]))
            return out

        m.setattr(ST, "between_scans", counted)
        if not compiled:
            m.setattr(ST.Stretch, "applies", staticmethod(lambda stepper: False))
        setup = build_setup(scenario, episodes, seed, takeover)
        out = run_stepped(setup, *PARTS, logged=logged, workers=workers)
    return out, calls


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("exp2-two-obstacles", ["sim.t_max=12"]),
        # the robots' own centroid estimates (no coordinator), and a DWA-free world with walls
        ("exp3-corridor", ["sim.t_max=10", "controller.centroid=consensus"]),
        # a robot dies at 3 s (comms with no loss; without the broadcast odometry no relay runs):
        # the scorer's and the log's reference follow the live robots from then on
        ("hexagon-field", ["sim.t_max=8", "comms.failures=[{robot: 2, at: 3.0}]",
                           "sensing.perception.broadcast_motion=false"]),
    ],
)
def test_compiled_stretch_is_the_stepped_loop(name, overrides, monkeypatch):
    s = load_scenario(name, ["sensing.mode=lidar", *overrides])
    a, calls = _run(s, 4, 21, (0, 3), True, monkeypatch)
    b, none = _run(s, 4, 21, (0, 3), False, monkeypatch)
    assert none == []
    # it ran nearly every step: all but the scan steps (a scan every 1 / 5.5 Hz)
    n_steps = round(float(s.sim.t_max) / float(s.sim.dt))
    assert sum(calls) > 0.85 * n_steps
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


def test_the_planner_takes_over_inside_a_stretch_as_it_does_step_by_step(monkeypatch):
    """With the planner's takeover armed at 0.5 s of no progress it takes over in every episode
    of exp2 (the maximum of 3 times), each at a step inside a stretch, which hands it back to
    Python at the step it falls due."""
    s = load_scenario("exp2-two-obstacles", ["sensing.mode=lidar", "sim.t_max=20"])
    a, _ = _run(s, 3, 5, (1,), True, monkeypatch, takeover=0.5)
    b, _ = _run(s, 3, 5, (1,), False, monkeypatch, takeover=0.5)
    assert [x["takeovers"] for x in a.extras] == [3, 3, 3]
    assert a.extras == b.extras
    np.testing.assert_array_equal(a.score, b.score)
    np.testing.assert_array_equal(a.log, b.log)
    np.testing.assert_array_equal(a.log_ref, b.log_ref)


def test_the_slices_of_a_split_batch_run_it_too(monkeypatch):
    """A batch split over two threads (the default from 256 robots) steps each slice with the
    compiled stretch, and gives the same episodes as one slice stepped from Python."""
    s = load_scenario("exp2-two-obstacles", ["sensing.mode=lidar", "sim.t_max=6"])
    a, calls = _run(s, 6, 3, (1, 4), True, monkeypatch, workers=2)
    b, _ = _run(s, 6, 3, (1, 4), False, monkeypatch, workers=1)
    assert sum(calls) >= 2 * 0.85 * 600  # both slices, nearly every step
    for f in ("score", "path_len", "dist_err", "log", "log_zeta", "log_ref"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.extras == b.extras


def test_it_applies_only_to_the_parts_it_reproduces():
    from omniform.simulation.stepper import EpisodeStepper

    lidar = build_setup(load_scenario("exp2-two-obstacles", ["sensing.mode=lidar"]), 2, 1)
    assert ST.Stretch.applies(EpisodeStepper(lidar, *PARTS))
    assert not ST.Stretch.applies(EpisodeStepper(lidar, "lidar", "dwa", "batch"))
    ideal = build_setup(load_scenario("exp2-two-obstacles"), 2, 1)
    assert not ST.Stretch.applies(EpisodeStepper(ideal, "ideal", "reactive", "batch"))
