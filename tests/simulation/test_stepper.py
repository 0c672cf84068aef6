"""The stepped engine: same results as the fused kernel, pluggable parts, aborts and contacts."""

import numpy as np
import pytest

from omniform.config import load_scenario
from omniform.control.reactive.batch import ReactiveController
from omniform.core import registry
from omniform.core.types import ST_COLLISION, ST_TIMEOUT, ST_UNREACHABLE, STATUS_NAMES, Setup
from omniform.simulation import scoring as S  # noqa: N812
from omniform.simulation.engine import run_batch
from omniform.simulation.plants import KinematicPlant
from omniform.simulation.runner import run_stepped

#: thesis-numerical steps at 1 ms (the thesis' example); these tests compare the engines' loops,
#: which 10 ms steps test as well in a tenth of the time
TEN_MS = "sim.dt=0.01"
NOISY = ["robots.start_noise_sd=1", TEN_MS]
#: with the safety filter the two engines differ (the kernel hands the filter the obstacle points and
#: teammates within controller.safety.range, the stepper its whole observation; docs/safety.md):
#: the comparison is of the law without it
OFF = "controller.safety.enabled=false"


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("thesis-numerical", [*NOISY, "sim.t_max=40", OFF]),
        ("thesis-numerical", [*NOISY, "sim.t_max=40", "controller.centroid=consensus", OFF]),
        ("thesis-numerical", [*NOISY, "sim.t_max=40", "controller.centroid=coordinator", OFF]),
        ("hexagon-field", ["sim.t_max=30", OFF]),
        ("moving-crossing", [OFF]),
        ("wall-gap", [OFF]),
        # 100 robots: the kernel senses teammates from its cell-grid lists (simulation.near), the
        # stepper hands the law every robot; the law must see the same rows in the same order
        ("grid-100", ["sim.t_max=12", OFF]),
    ],
)
def test_stepper_reproduces_fused_kernel(name, overrides):
    """Ideal sensing + reactive + kinematic plant in the stepper is the fused kernel, bit for bit:
    the two share every compiled function, so any difference is a bug in one of the loops."""
    s = load_scenario(name, overrides)
    a = run_batch(s, episodes=5, seed=11, log_episodes=(2,), engine="kernel")
    b = run_batch(s, episodes=5, seed=11, log_episodes=(2,), engine="stepper")
    assert [r.failure for r in a.results] == [r.failure for r in b.results]
    assert a.results == b.results
    ta, tb = a.trajectories[2], b.trajectories[2]
    np.testing.assert_array_equal(ta.positions, tb.positions)
    np.testing.assert_array_equal(ta.commands, tb.commands)
    np.testing.assert_array_equal(ta.zeta, tb.zeta)
    np.testing.assert_array_equal(ta.centroid_reference, tb.centroid_reference)


def test_kernel_engine_refuses_what_it_cannot_run():
    s = load_scenario("thesis-numerical", ["sensing.mode=lidar"])
    with pytest.raises(ValueError, match="fused kernel"):
        run_batch(s, engine="kernel")
    with pytest.raises(ValueError, match="engine must be"):
        run_batch(load_scenario("thesis-numerical"), engine="warp")


def test_unknown_part_is_a_clear_error():
    with pytest.raises(ValueError, match=r"no plant named .nope.; available: .*batch"):
        registry.make_part("plant", "nope", None)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown part kind"):
        registry.register("actuator", "x", "a:b")


class _GiveUp(ReactiveController):
    """Reactive, but declares episode 1 unreachable at step 50."""

    def command(self, step, odom, obs, centroid, active):
        if step == 50:
            self.abort[1] = ST_UNREACHABLE
        return super().command(step, odom, obs, centroid, active)


class _Bump(KinematicPlant):
    """Kinematic, but reports a physical contact in episode 0 at step 20."""

    def __init__(self, setup):
        super().__init__(setup)
        self.contact = np.zeros(setup.episodes, dtype=bool)

    def step(self, step, u, omega, active):
        super().step(step, u, omega, active)
        self.contact[0] = step == 19


def _three_episodes(t_max: float) -> Setup:
    """Three thesis-numerical episodes (seeds 0–2) with the parts above registered."""
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.starts import draw_starts

    registry.register("controller", "test-give-up", _GiveUp)
    registry.register("plant", "test-bump", _Bump)
    s = load_scenario("thesis-numerical", [*NOISY, f"sim.t_max={t_max}"])
    c = compile_scenario(s)
    starts, _ = draw_starts(c.start, 1.0, 0.0, c.world, c.offsets[0], [0, 1, 2], 10)
    return Setup(s, c, starts, [0, 1, 2])


def test_controller_abort_and_plant_contact_end_episodes():
    out = run_stepped(_three_episodes(5), "ideal", "test-give-up", "test-bump")
    status = out.score[:, S.M_STATUS].astype(int).tolist()
    assert status == [ST_COLLISION, ST_UNREACHABLE, ST_TIMEOUT]
    assert out.score[0, S.M_END_TIME] == pytest.approx(0.20)
    assert out.score[1, S.M_END_TIME] == pytest.approx(0.50)
    assert STATUS_NAMES[ST_UNREACHABLE] == "unreachable"


def test_the_running_mask_follows_every_end_and_keeps_what_it_said():
    """``active`` is the scorer's status (running) after every step, whoever ended the episode (the
    plant's contact, the controller's abort); a mask taken earlier still says what it said then."""
    from omniform.simulation.stepper import EpisodeStepper

    st = EpisodeStepper(_three_episodes(1), "ideal", "test-give-up", "test-bump")
    early = st.active
    ended = []
    while not st.done:
        ended.append(st.step())
        assert st.active.tolist() == (st.score[:, S.M_STATUS] == S.ST_RUNNING).tolist()
    assert early.tolist() == [True, True, True]
    assert st.active.tolist() == [False, False, True]
    assert ended[19] == 1 and ended[50] == 1 and sum(ended) == 2  # steps 20 and 51 (abort before step 51)
    st.result()
    assert not st.active.any()  # the horizon closed the last one (timeout)


@pytest.mark.parametrize("mode", ["ideal", "lidar"])
def test_split_over_processes_gives_the_same_episodes(mode):
    """Episodes are independent: stepping them in two processes changes nothing, logs included."""
    from omniform.simulation.compile import compile_scenario
    from omniform.simulation.starts import draw_starts

    s = load_scenario("thesis-numerical", [*NOISY, "sim.t_max=6", f"sensing.mode={mode}"])
    c = compile_scenario(s)
    seeds = list(range(5, 11))
    starts, _ = draw_starts(c.start, 1.0, 0.0, c.world, c.offsets[0], seeds, 10)
    setup = Setup(s, c, starts, seeds)
    done = []
    one = run_stepped(setup, mode, "reactive", "batch", logged=[1, 4], workers=1)
    two = run_stepped(
        setup, mode, "reactive", "batch", logged=[1, 4], workers=2, progress=done.append
    )
    np.testing.assert_array_equal(one.score, two.score)
    np.testing.assert_array_equal(one.path_len, two.path_len)
    np.testing.assert_array_equal(one.log, two.log)
    assert one.extras == two.extras
    assert sum(done) == 6


class _Breaks(KinematicPlant):
    """Kinematic, but fails at step 5 in the slice whose first episode is ``broken``."""

    broken = 0
    steps: list[int] = []  # steps taken by the other slice's plant  # noqa: RUF012

    def __init__(self, setup):
        super().__init__(setup)
        self.first = setup.first_episode

    def step(self, step, u, omega, active):
        if self.first == _Breaks.broken and step == 5:
            raise RuntimeError("plant broke at step 5")
        if self.first != _Breaks.broken:
            _Breaks.steps.append(step)
        super().step(step, u, omega, active)


@pytest.mark.parametrize("broken", [0, 2])
def test_a_failing_slice_fails_the_run_and_stops_the_others(broken):
    """A part's error in one slice (the first or the second) is the run's error, and the other
    slices stop within a few steps instead of running their episodes to the end (here 2000 steps)."""
    from omniform.simulation.compile import compile_scenario

    registry.register("plant", "test-breaks", _Breaks)
    s = load_scenario("thesis-numerical", [TEN_MS, "sim.t_max=20"])
    c = compile_scenario(s)
    seeds = list(range(4))
    setup = Setup(s, c, np.stack([c.start] * 4), seeds)
    _Breaks.steps.clear()
    _Breaks.broken = broken
    with pytest.raises(RuntimeError, match="plant broke at step 5"):
        run_stepped(setup, "ideal", "reactive", "test-breaks", workers=2)
    assert len(_Breaks.steps) < 1000  # none at all when the failure came before its first step


@pytest.mark.parametrize("controller", ["reactive", "dwa"])
def test_the_global_plan_reaches_the_trajectory(controller):
    """exp3 plans around the corridor: the logged trajectory carries that path, ending at the goal."""
    s = load_scenario("exp3-corridor", ["sim.t_max=2", f"controller.type={controller}"])
    assert s.planning.enabled is True
    traj = run_batch(s, log_episodes=(0,)).trajectories[0]
    path = traj.planned_path
    assert path is not None and len(path) >= 3  # a detour, not the straight line
    assert path[-1] == pytest.approx(list(s.goal.final_goal), abs=0.05)
    plain = run_batch(load_scenario("exp1-square", ["sim.t_max=1"]), log_episodes=(0,)).trajectories[0]
    assert plain.planned_path is None


def test_a_large_batch_runs_on_numbas_workqueue_layer_too():
    """numba's workqueue layer (where neither TBB nor OpenMP loads) aborts the process when two
    threads run parallel regions at once: there the batch is stepped in one slice."""
    import os
    import subprocess
    import sys

    code = (
        "from omniform.config import load_scenario\n"
        "from omniform.simulation.engine import run_batch\n"
        "import numba\n"
        "s = load_scenario('exp2-two-obstacles', ['sensing.mode=lidar', 'sim.t_max=1'])\n"
        "r = run_batch(s, episodes=64, seed=1, log_episodes=())\n"
        "print(numba.threading_layer(), len(r.results))\n"
    )
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["workqueue", "64"]


def test_the_stepped_engine_records_the_least_barrier_value():
    """The safety filter's least barrier value h = d - b(c) reaches the summary from the stepped
    engine too (it was None in every stepped run while the law was inlined into the parallel loop
    of ``step_batch``). With ideal sensing both engines give the same figure; exp2's robots pass
    the obstacles on the margin (h = 0 to rounding; seed 6 at -1.2 mm), and the filter is active
    in every episode, so h <= 0 with the lidar too."""
    s = load_scenario("exp2-two-obstacles", ["sim.t_max=15"])
    kernel = run_batch(s, episodes=3, seed=4, engine="kernel")
    stepped = run_batch(s, episodes=3, seed=4, engine="stepper")
    lidar_s = load_scenario("exp2-two-obstacles", ["sim.t_max=15", "sensing.mode=lidar"])
    lidar = run_batch(lidar_s, episodes=3, seed=4)
    for k, st, li in zip(kernel.results, stepped.results, lidar.results, strict=True):
        assert k.extras["safety_activity"] > 0
        assert -0.01 < k.extras["min_barrier"] <= 1e-12
        assert st.extras["min_barrier"] == k.extras["min_barrier"]
        assert li.extras["min_barrier"] is not None and li.extras["min_barrier"] <= 1e-12
