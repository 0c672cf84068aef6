"""The payload keys through the engines and the run summary: kernel and stepper agree, delivered rate."""

from __future__ import annotations

import json

import pytest

from omniform.cli.main import main
from omniform.config import load_scenario
from omniform.experiments.summary import summary_dict
from omniform.simulation.engine import run_batch

FAST = ["controller.safety.enabled=false", "sim.t_max=12"]
KEYS = {
    "payload_dropped",
    "payload_drop_time",
    "payload_drop_cause",
    "payload_max_offset",
    "payload_max_slip",
    "payload_min_margin",
    "payload_max_tilt",
}


def test_kernel_and_stepper_give_the_same_payload_keys() -> None:
    s = load_scenario("exp2-plate", FAST)
    kernel = run_batch(s, episodes=3, log_episodes=(), engine="kernel")
    stepper = run_batch(s, episodes=3, log_episodes=(), engine="stepper")
    for a, b in zip(kernel.results, stepper.results, strict=True):
        pa = {k: v for k, v in a.extras.items() if k.startswith("payload")}
        pb = {k: v for k, v in b.extras.items() if k.startswith("payload")}
        assert set(pa) == KEYS and pa == pb


def test_a_plate_with_no_margin_drops_and_is_not_delivered() -> None:
    # a 0.81 m plate leaves 5 mm between the robots' centres and its edges: the 3 cm start noise of
    # exp2 puts a robot outside at the start or within the first moments in most episodes
    s = load_scenario("exp2-plate", [*FAST, "payload.size=[0.81, 0.81, 0.02]"])
    batch = run_batch(s, episodes=8, log_episodes=())
    dropped = [r.extras["payload_dropped"] for r in batch.results]
    assert sum(dropped) >= 6
    for r in batch.results:
        if r.extras["payload_dropped"]:
            assert r.extras["payload_drop_cause"] == "footprint"
            assert r.extras["payload_min_margin"] < 0
    d = summary_dict(batch)
    delivered = sum(r.success and not r.extras["payload_dropped"] for r in batch.results)
    assert d["delivered_rate"] == pytest.approx(delivered / 8)
    assert d["payload_drop_rate"] == pytest.approx(sum(dropped) / 8)
    assert d["delivered_rate"] <= d["success_rate"]


def test_without_a_payload_there_are_no_payload_keys() -> None:
    batch = run_batch(load_scenario("exp2-two-obstacles", FAST), episodes=2, log_episodes=())
    assert not any(k.startswith("payload") for r in batch.results for k in r.extras)
    assert "delivered_rate" not in summary_dict(batch)


def test_json_summary_has_the_keys(capsys: pytest.CaptureFixture[str]) -> None:
    main(["run", "exp1-plate", "-n", "2", "--json", *[x for kv in FAST for x in ("--set", kv)]])
    out = json.loads(capsys.readouterr().out)
    # 12 s do not finish the square (no success, so nothing is delivered) but nothing drops
    assert out["payload_drop_rate"] == 0.0 and out["delivered_rate"] == out["success_rate"]
    for r in out["results"]:
        assert set(r) >= KEYS
        assert r["payload_dropped"] is False and r["payload_max_tilt"] == 0.0
        # the 3 cm start noise stays well inside the 0.1 m margin
        assert 0 < r["payload_max_offset"] < 0.1 and r["payload_min_margin"] > 0
