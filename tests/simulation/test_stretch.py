"""A lidar run's compiled calls (simulation.stretch) step exactly as the stepper's parts do."""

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
    """The stepped run of ``scenario`` with the compiled calls or stepped from Python; also the
    steps each compiled call made (``calls``)."""
    from omniform.simulation.stepper import EpisodeStepper

    with monkeypatch.context() as m:
        calls = []
        real = ST.between_scans
        real_step = EpisodeStepper.step

        def counted(*a):
            out = real(*a)
            calls.append(int(out[0]) - int(a[0]))
            return out

        def python_step(self):
            calls.append(0)  # a step from Python
            return real_step(self)

        m.setattr(ST, "between_scans", counted)
        m.setattr(EpisodeStepper, "step", python_step)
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
        # to the goal: the episodes end one by one (29-31 s), the later scans cast for some only
        ("exp2-two-obstacles", []),
    ],
)
def test_compiled_stretch_is_the_stepped_loop(name, overrides, monkeypatch):
    s = load_scenario(name, ["sensing.mode=lidar", *overrides])
    a, calls = _run(s, 4, 21, (0, 3), True, monkeypatch)
    b, steps = _run(s, 4, 21, (0, 3), False, monkeypatch)
    # every step compiled (none from Python), and the other run every step from Python
    assert 0 not in calls and sum(calls) == len(steps) and set(steps) == {0}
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
    assert 0 not in calls and sum(calls) == 2 * 600  # both slices, every step compiled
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


def test_one_episode_and_many_compile_as_one_signature():
    """The references of a batch of one are writable copies like those of more: a read-only
    broadcast view is another numba signature, and after ``omniform warmup`` (batches of one) a
    user's first lidar run of 100 episodes compiled its stepping calls for 16 s."""
    import numba

    from omniform.planning.takeover import References

    path, cum = np.zeros((3, 2)), np.arange(3.0)
    one, many = References(path, cum, 1), References(path, cum, 5)
    assert one.paths.flags.writeable and one.cums.flags.writeable
    assert numba.typeof(one.paths) == numba.typeof(many.paths) == numba.typeof(np.zeros((2, 3, 2)))
    assert numba.typeof(one.cums) == numba.typeof(many.cums) == numba.typeof(np.zeros((2, 3)))
