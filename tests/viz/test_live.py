"""The live view (issue 16): ``omniform run --live`` streams one episode to Foxglove's WebSocket
protocol. A plain WebSocket client (not the SDK) connects, checks the advertised channels and
decodes the messages itself: the scene updates' protobuf with a wire-format reader written here,
the formation messages' JSON."""

from __future__ import annotations

import asyncio
import json
import os
import struct
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import websockets

import omniform
from omniform.cli.main import main
from omniform.config import scenario_from_dict
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.experiments.outputs import scene_from_scenario
from omniform.viz.live import TOPICS, LiveView

#: the subprotocol foxglove-sdk 0.30's server speaks (it refuses the older foxglove.websocket.v1)
SUBPROTOCOL = "foxglove.sdk.v1"
SCENARIO = "exp2-two-obstacles"
SEED = 3


# --- a protobuf wire-format reader (proto3: absent fields are zero) ---------------------------


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def fields(buf: bytes) -> Iterator[tuple[int, Any]]:
    """(field number, value) of one message: ints, doubles, floats or bytes (sub-messages)."""
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 1:
            value, i = struct.unpack_from("<d", buf, i)[0], i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            value, i = buf[i : i + n], i + n
        elif wire == 5:
            value, i = struct.unpack_from("<f", buf, i)[0], i + 4
        else:
            raise ValueError(f"wire type {wire}")
        yield number, value


def _all(buf: bytes, number: int) -> list[Any]:
    return [v for f, v in fields(buf) if f == number]


def _xyz(buf: bytes) -> np.ndarray:
    """A Vector3 / Point3 (x = 1, y = 2, z = 3)."""
    out = np.zeros(3)
    for f, v in fields(buf):
        out[f - 1] = v
    return out


def entities(update: bytes) -> dict[str, bytes]:
    """SceneUpdate.entities (field 2) by SceneEntity.id (field 3)."""
    return {_all(e, 3)[0].decode(): e for e in _all(update, 2)}


def cylinders(entity: bytes) -> list[tuple[np.ndarray, np.ndarray]]:
    """(position, size) of SceneEntity.cylinders (field 10): pose (1) → position (1), size (2)."""
    out = []
    for c in _all(entity, 10):
        pose = _all(c, 1)[0]
        out.append((_xyz(_all(pose, 1)[0]), _xyz(_all(c, 2)[0])))
    return out


def line_points(entity: bytes) -> list[np.ndarray]:
    """Points (field 5) of each of SceneEntity.lines (field 11), (P, 3)."""
    return [np.array([_xyz(p) for p in _all(line, 5)]).reshape(-1, 3) for line in _all(entity, 11)]


# --- a Foxglove WebSocket client --------------------------------------------------------------


async def collect(port: int, publish: Any = None, timeout: float = 120.0) -> tuple[dict, dict[str, list]]:
    """Connect, subscribe to every advertised channel and gather the messages by topic until the
    server closes (or, with ``publish``, call it once subscribed and gather one message per topic)."""
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as ws:
        channels: dict[int, dict] = {}
        while len(channels) < len(TOPICS):
            msg = json.loads(await asyncio.wait_for(ws.recv(), timeout))
            if msg["op"] == "advertise":
                channels.update({c["id"]: c for c in msg["channels"]})
        subs = [{"id": k + 1, "channelId": cid} for k, cid in enumerate(channels)]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        by_sub = {s["id"]: channels[s["channelId"]]["topic"] for s in subs}
        got: dict[str, list] = {t: [] for t in TOPICS.values()}
        if publish is not None:
            await asyncio.sleep(0.5)  # the subscription reaches the server
            publish()
        try:
            while publish is None or any(not v for v in got.values()):
                data = await asyncio.wait_for(ws.recv(), timeout)
                if isinstance(data, bytes) and data[0] == 0x01:  # message data
                    sub = struct.unpack_from("<I", data, 1)[0]
                    got[by_sub[sub]].append(data[13:])  # after op, subscription id, timestamp
        except websockets.ConnectionClosed:
            pass
        return {c["topic"]: c for c in channels.values()}, got


def formation_error(p: np.ndarray, desired: np.ndarray, edges: np.ndarray) -> float:
    """e_f = sqrt(mean over edges ‖(p_j − p_i) − (p*_j − p*_i)‖²), SPEC §5, written out again here."""
    total = 0.0
    for i, j in edges:
        d = (p[j] - p[i]) - (desired[j] - desired[i])
        total += float(d @ d)
    return float(np.sqrt(total / len(edges)))


# --- the tests --------------------------------------------------------------------------------


def _run_live() -> tuple[subprocess.Popen, int]:
    cmd = [
        sys.executable, "-m", "omniform.cli.main", "run", SCENARIO, "--seed", str(SEED), "--live",
        "--live-port", "0", "--live-speed", "10", "--live-wait", "60", "--json", "-q",
    ]  # fmt: skip
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stderr is not None
    for line in proc.stderr:
        if line.startswith("live view: ws://"):
            return proc, int(line.split()[2].rsplit(":", 1)[1])
    proc.wait()
    raise AssertionError(f"no live view address (exit {proc.returncode})")


def test_run_live_streams_the_episode_to_a_websocket_client() -> None:
    proc, port = _run_live()
    try:
        channels, got = asyncio.run(collect(port))
        out, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0
    s = omniform.load_scenario(SCENARIO)
    n = len(s.formation.positions)
    assert set(channels) == set(TOPICS.values())
    for key in ("robots", "obstacles", "paths"):
        assert (channels[TOPICS[key]]["schemaName"], channels[TOPICS[key]]["encoding"]) == (
            "foxglove.SceneUpdate",
            "protobuf",
        )
    assert channels[TOPICS["formation"]]["encoding"] == "json"

    robots = [entities(m) for m in got[TOPICS["robots"]]]
    formation = [json.loads(m) for m in got[TOPICS["formation"]]]
    # one message per topic and frame, at speed / rate = 10 / 30 sim s = 33 steps of 10 ms apart
    assert len(robots) == len(formation) == len(got[TOPICS["paths"]]) > 50
    t = np.array([f["t"] for f in formation])
    assert t[0] == 0.0 and np.diff(t[:-1]) == pytest.approx(np.full(len(t) - 2, 0.33))
    for frame in robots:
        assert sorted(k for k in frame if k.startswith("robot/")) == [f"robot/{i}" for i in range(n)]
    # body discs of the scenario's radius, and the positions give the formation error the scorer sent
    desired = np.asarray(s.formation.positions)
    edges = s.formation.edge_array()
    for frame, msg in zip(robots, formation, strict=True):
        bodies = [cylinders(frame[f"robot/{i}"])[0] for i in range(n)]
        assert all(size[0] == pytest.approx(2 * s.robots.radius) for _, size in bodies)
        p = np.array([pos[:2] for pos, _ in bodies])
        assert msg["formation_error"] == pytest.approx(formation_error(p, desired, edges), abs=1e-9)
    # the safe circle: radius body + R_safe around the robot
    ring = line_points(robots[0]["robot/0"])[0][:, :2]
    centre = cylinders(robots[0]["robot/0"])[0][0][:2]
    r_safe = s.robots.radius + s.controller.safe_distance
    assert np.linalg.norm(ring - centre, axis=1) == pytest.approx(np.full(len(ring), r_safe))

    # the obstacles where the scenario puts them, with their size
    obstacles = entities(got[TOPICS["obstacles"]][-1])
    for k, o in enumerate(s.world.obstacles):
        (pos, size) = cylinders(obstacles[f"obstacle/{k}"])[0]
        assert pos[:2] == pytest.approx(o.circle.center) and size[0] == pytest.approx(2 * o.circle.radius)
    # each trail ends where its robot is
    paths = entities(got[TOPICS["paths"]][-1])
    last = np.array([cylinders(robots[-1][f"robot/{i}"])[0][0][:2] for i in range(n)])
    for i in range(n):
        assert line_points(paths[f"path/{i}"])[0][-1, :2] == pytest.approx(last[i])
    assert {"reference", "reference/now", "goal"} <= set(paths)

    # the live episode is episode 0 of --seed: the same as a plain run; the last message is its end
    summary = json.loads(out)
    plain = omniform.run(SCENARIO, episodes=1, seed=SEED).episodes[0]
    res = summary["results"][0]
    assert summary["episodes"] == 1 and res["success"] == plain.success is True
    assert res["time_to_goal"] == pytest.approx(plain.time_to_goal)
    assert formation[-1]["outcome"] == "success" and formation[-2]["outcome"] == "running"
    assert formation[-1]["formation_rmse"] == pytest.approx(plain.formation_rmse, rel=1e-9)
    assert formation[-1]["max_formation_error"] == pytest.approx(plain.max_formation_error, rel=1e-9)


def test_bridge_stepper_is_shown_as_it_moves() -> None:
    """The ROS bridge publishes its own ``BridgeSim`` stepper through the same view."""
    s = scenario_from_dict(
        {
            "name": "t",
            "robots": {"start": [[0.0, 0.0], [2.0, 0.0]], "radius": 0.2},
            "formation": {"positions": [[0.0, 0.0], [2.0, 0.0]]},
            "goal": {"position": [20.0, 0.0]},
            "sim": {"dt": 0.01, "t_max": 30.0},
        }
    )
    sim = BridgeSim(s)
    for _ in range(100):
        sim.set_command(1, 0.0, 0.3, 0.0)
        sim.step()
    view = LiveView(scene_from_scenario(s), port=0, speed=0)
    try:
        _, got = asyncio.run(collect(view.port, publish=lambda: view.publish(sim.stepper)))
    finally:
        view.close()
    frame = entities(got[TOPICS["robots"]][0])
    p = np.array([cylinders(frame[f"robot/{i}"])[0][0][:2] for i in range(2)])
    np.testing.assert_allclose(p, sim.position, atol=1e-12)
    assert p[1, 1] > 0.2  # robot 1 drove sideways
    assert json.loads(got[TOPICS["formation"]][0])["t"] == pytest.approx(1.0)


def test_ros_bridge_streams_its_world() -> None:
    """``omniform ros sim --live-port``: the bridge node (no agents: the robots stay at their starts)
    sends a frame every ``/markers`` period (0.5 sim s), in its own ROS_DOMAIN_ID."""
    from omniform.deploy.ros2.env import dds_environment

    cmd = [
        sys.executable, "-m", "omniform.cli.main", "ros", "sim", SCENARIO, "--rate", "1", "--wait", "0",
        "--live-port", "0", "--set", "sim.t_max=4", "--json",
    ]  # fmt: skip
    env = dds_environment(domain_id=20 + (os.getpid() * 3 + 13) % 80)
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stderr is not None
    try:
        port = next(int(ln.rsplit(":", 1)[1]) for ln in proc.stderr if "live view: ws://" in ln)
        _, got = asyncio.run(collect(port))
        out, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0
    final = np.asarray(json.loads(out)["ros"]["final_position"])
    t = [json.loads(m)["t"] for m in got[TOPICS["formation"]]]
    assert len(t) >= 4 and np.diff(t) == pytest.approx(np.full(len(t) - 1, 0.5))
    frame = entities(got[TOPICS["robots"]][-1])
    p = np.array([cylinders(frame[f"robot/{i}"])[0][0][:2] for i in range(len(final))])
    np.testing.assert_allclose(p, final, atol=1e-4)  # the summary rounds to 0.1 mm


def test_taken_port_and_missing_package_are_clear_errors(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    view = LiveView(scene_from_scenario(omniform.load_scenario(SCENARIO)), port=0)
    port = view.port
    try:
        assert main(["run", SCENARIO, "--live", "--live-port", str(port)]) == 2
    finally:
        view.close()
    err = capsys.readouterr().err
    assert f"port {port} on 127.0.0.1 is in use" in err and "Traceback" not in err
    monkeypatch.setitem(sys.modules, "foxglove", None)  # as if foxglove-sdk were not installed
    assert main(["run", SCENARIO, "--live"]) == 2
    assert "needs the foxglove-sdk package: pip install 'omniform[live]'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-n", "5"], "--live runs one episode"),
        (["--live-speed", "-1"], "--live-speed must be a number >= 0"),
        (["--live-hold", "nan"], "--live-hold must be a number >= 0"),
        (["--live-port", "70000"], "--live-port must be between 0 and"),
    ],
)
def test_bad_live_options(args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", SCENARIO, "--live", *args]) == 2
    assert message in capsys.readouterr().err


def test_docs_name_the_topics() -> None:
    text = (Path(__file__).parents[2] / "docs" / "live.md").read_text(encoding="utf-8")
    assert all(f"`{t}`" in text for t in TOPICS.values())


def test_closing_gives_a_connected_client_time_for_the_last_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    # the final frame (the episode's outcome) was lost once on a loaded machine when the server
    # stopped at once: with a client subscribed, close waits at least DRAIN wall seconds
    import omniform.viz.live as live

    slept: list[float] = []
    monkeypatch.setattr(live.time, "sleep", slept.append)

    class Sinks:
        def __init__(self, on: bool) -> None:
            self.on = on

        def has_sinks(self) -> bool:
            return self.on

    for subscribed, published, hold, want in ((True, 5, 0.0, [live.DRAIN]), (True, 5, 3.0, [3.0]),
                                               (False, 5, 0.0, []), (True, 0, 0.0, [])):
        view = LiveView(scene_from_scenario(omniform.load_scenario(SCENARIO)), port=0, speed=0)
        view.channels = {**view.channels, "robots": Sinks(subscribed)}
        view.published = published
        view.close(hold)
        assert slept == want, (subscribed, published, hold)
        slept.clear()
