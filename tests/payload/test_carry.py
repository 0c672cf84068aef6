"""With a payload the team avoids as one body: the robots' own avoidance acts only through the
diffused ζ (controller.fixes.direct 0 unless set), so each push is shared (docs/transport.md)."""

from __future__ import annotations

from omniform.config import load_scenario
from omniform.control.params import DIRECT, build_params
from omniform.simulation.engine import run_batch


def test_a_payload_turns_direct_avoidance_off_unless_set() -> None:
    assert build_params(load_scenario("exp2-two-obstacles"))[DIRECT] == 1.0
    assert build_params(load_scenario("exp2-plate"))[DIRECT] == 0.0
    assert build_params(load_scenario("exp2-plate", ["controller.fixes.direct=0.5"]))[DIRECT] == 0.5


def test_the_shared_push_keeps_the_plate_on_the_tight_plan() -> None:
    # dense-plate on dense's own plan (planning margin 0, through the gaps): the robots' own pushes
    # squeeze the square and drop the plate (0/200 measured); shared through ζ the plate stays on
    # (197/200 measured); 20 episodes each, seeds 0–19
    tight = ["planning.margin=0"]
    rigid = run_batch(load_scenario("dense-plate", tight), episodes=20, log_episodes=())
    own_push = load_scenario("dense-plate", [*tight, "controller.fixes.direct=1"])
    own = run_batch(own_push, episodes=20, log_episodes=())

    def delivered(batch: object) -> int:
        return sum(r.success and not r.extras["payload_dropped"] for r in batch.results)  # type: ignore[attr-defined]

    assert delivered(rigid) >= 18
    assert delivered(own) <= 2
