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
    # (197/200 measured); 20 episodes each, seeds 0–19, the filter's edge bound (B5) off
    tight = ["planning.margin=0", "payload.hold_formation=false"]
    rigid = run_batch(load_scenario("dense-plate", tight), episodes=20, log_episodes=())
    own_push = load_scenario("dense-plate", [*tight, "controller.fixes.direct=1"])
    own = run_batch(own_push, episodes=20, log_episodes=())
    assert delivered(rigid) >= 18
    assert delivered(own) <= 2


def test_the_edge_bound_keeps_the_plate_on_against_the_robots_own_pushes() -> None:
    # the same own pushes with the safety filter's edge bound (payload.hold_formation, the default):
    # every edge's error stays within b = 5.8 cm, under which the plate cannot drop (Claim 4)
    own = ["planning.margin=0", "controller.fixes.direct=1"]
    held = run_batch(load_scenario("dense-plate", own), episodes=20, log_episodes=())
    assert delivered(held) >= 19
    assert max(r.extras["payload_max_offset"] for r in held.results) < 0.1  # δ


def delivered(batch: object) -> int:
    """Episodes that reached the goal with the payload on."""
    return sum(r.success and not r.extras["payload_dropped"] for r in batch.results)  # type: ignore[attr-defined]
