"""The ROS agent's safety without DDS: every command within the robot's limits, bad input a named
fault that brakes the robot and clears when good input returns (hypothesis fuzz of the core)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from omniform.config import load_scenario
from omniform.deploy.ros2.agent_settings import AgentSettings
from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.command_limit import CommandLimit
from omniform.deploy.ros2.core import AgentCore
from omniform.deploy.ros2.input_check import jump_bound

SCENARIO = load_scenario("wall-gap")  # actuator: 0.7 m/s, 1 m/s²; robot 0 at (0.5, -0.5), neighbours 1, 2
V_MAX, A_MAX = 0.7, 1.0
#: the warnings that stop the robot (the rest, stalled and unreachable, only inform)
STOPS = {"waiting", "scan_stale", "odom_stale", "scan_invalid", "blind", "odom_invalid", "odom_jump",
         "neighbour_invalid", "neighbour_lost", "neighbour_halted"}  # fmt: skip


# --- the clamp, against numbers worked out by hand -----------------------------------------------


def test_speed_clamp_and_ramp_from_rest() -> None:
    lim = CommandLimit(0.7, 1.0, 0.02)
    # wall-gap's first command is c_p × 12 m ≈ 13 m/s: clipped to 0.7 m/s, then it may rise by
    # 1 m/s² × 0.02 s (one command period) from rest
    np.testing.assert_allclose(lim(np.array([13.0, 0.0]), 0.0), [0.02, 0.0])
    np.testing.assert_allclose(lim(np.array([13.0, 0.0]), 0.02), [0.04, 0.0])
    np.testing.assert_allclose(lim(np.array([13.0, 0.0]), 0.10), [0.12, 0.0])  # + 1 × 0.08
    # (3, 4) m/s is 5 m/s: clipped to (0.42, 0.56); 0.5 s later the change (0.30, 0.56), 0.6353 m/s
    # long, is cut to 0.5 m/s: (0.12, 0) + (0.30, 0.56) × 0.5 / 0.635295 = (0.356111, 0.440740)
    np.testing.assert_allclose(lim(np.array([3.0, 4.0]), 0.60), [0.356111, 0.440740], atol=1e-6)
    # a command within both limits passes unchanged
    np.testing.assert_allclose(lim(np.array([0.36, 0.44]), 0.61), [0.36, 0.44])


def test_brake_at_the_acceleration_limit() -> None:
    lim = CommandLimit(0.7, 1.0, 0.1)
    for k in range(8):
        lim(np.array([0.7, 0.0]), 0.1 * k)  # up to 0.7 m/s after 0.7 s
    np.testing.assert_allclose(lim.u, [0.7, 0.0])
    # braking from 0.7 m/s at 1 m/s², 0.1 s steps: 0.6, 0.5, ... 0 at 0.7 s, not at once
    speeds = [float(lim.brake(0.7 + 0.1 * k)[0]) for k in range(1, 9)]
    np.testing.assert_allclose(speeds, [0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0, 0.0], atol=1e-12)
    assert not lim.moving and lim.stopping_time() == pytest.approx(0.7)


def test_clamp_edge_cases() -> None:
    lim = CommandLimit(0.7, 1.0, 0.02)
    lim(np.array([0.02, 0.0]), 0.0)
    # a time that goes backwards (a scan answered after a later tick) allows no change
    np.testing.assert_allclose(lim(np.array([0.5, 0.0]), -0.1), [0.02, 0.0])
    # a non-finite command is a stop: toward zero at the limit
    np.testing.assert_allclose(lim(np.array([np.nan, 1.0]), 0.01), [0.01, 0.0])
    # after a gap longer than a base driver's command timeout (0.5 s) the base has stopped: the ramp
    # starts from zero again
    np.testing.assert_allclose(lim(np.array([0.7, 0.0]), 0.01 + 0.6), [0.02, 0.0])
    # no acceleration limit (max_accel None): only the speed is clipped, and a stop is immediate
    free = CommandLimit(0.7, None, 0.02)
    np.testing.assert_allclose(free(np.array([0.0, -13.0]), 0.0), [0.0, -0.7])
    np.testing.assert_allclose(free.brake(0.001), [0.0, 0.0])
    with pytest.raises(ValueError, match="max_accel"):
        CommandLimit(0.7, 0.0, 0.02)


def test_jump_bound_by_hand() -> None:
    # one 50 Hz odometry period at 0.7 m/s: 0.1 + 2 × 0.7 × 0.02 = 0.128 m; yaw 0.1 + 2 × (0.7 / 0.3) × 0.02
    d, yaw = jump_bound(0.02, 0.7, 1.0, 0.3, 0.25)
    assert d == pytest.approx(0.128) and yaw == pytest.approx(0.1 + 2 * 0.7 / 0.3 * 0.02)
    # a long gap counts only until the robot has stopped: 0.25 s stale + 0.7 / 2 s braking = 0.6 s
    assert jump_bound(100.0, 0.7, 1.0, 0.3, 0.25)[0] == pytest.approx(0.1 + 2 * 0.7 * 0.6)


# --- the core: limits and named faults -------------------------------------------------------------


@pytest.fixture(scope="module")
def start_scan() -> np.ndarray:
    """Robot 0's scan at wall-gap's start (its teammates' shrouds and the walls in view)."""
    sim = BridgeSim(SCENARIO)
    assert sim.observe()
    return np.array(sim.scans.ranges[0], dtype=np.float64)


def _status(a: AgentCore, t: float) -> dict:
    d = a.status(t)
    json.dumps(d)  # what the node publishes: it must serialise
    return d


def _codes(a: AgentCore, t: float) -> list[str]:
    return [w["code"] for w in _status(a, t)["warnings"]]


def test_first_command_on_wall_gap_is_within_the_limits(start_scan: np.ndarray) -> None:
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    u = a.on_scan(start_scan, 0.0)
    # the law asks for ~13 m/s toward the goal; published: from rest, 1 m/s² × one 20 ms period
    assert 0.0 < np.hypot(*u) <= A_MAX * 0.02 + 1e-12
    assert _status(a, 0.0)["state"] == "moving"


@pytest.mark.parametrize(
    ("first", "code", "cause"),
    [
        (np.full(360, np.nan), "blind", "NaN"),
        (np.full(360, np.inf), "blind", "inf"),
        (np.zeros(0), "scan_invalid", "no ranges"),
        (np.full(180, 2.0), "scan_invalid", "180 ranges, the lidar 360"),
    ],
)
def test_bad_first_scan_is_a_named_fault_and_clears(
    start_scan: np.ndarray, first: np.ndarray, code: str, cause: str
) -> None:
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    u = a.on_scan(first, 0.0)
    assert np.all(u == 0.0)
    st_ = _status(a, 0.0)
    assert st_["state"] == "waiting"
    w = {x["code"]: x["message"] for x in st_["warnings"]}
    assert code in w and cause in w[code] and "USB" not in w[code]
    a.on_odom(0.5, -0.5, 0.0, 0.1)
    assert np.hypot(*a.on_scan(start_scan, 0.1)) > 0
    assert _status(a, 0.1)["state"] == "moving" and not set(_codes(a, 0.1)) & STOPS


def test_unreadable_laserscan_geometry_is_a_fault() -> None:
    # the node reads the lidar geometry from the first scan; angle_increment 0 cannot be read
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    u = a.reject_scan(0.0, "unusable LaserScan: 360 ranges, angle_increment 0.0: stopped")
    assert np.all(u == 0.0)
    st_ = _status(a, 0.0)
    assert st_["state"] == "waiting" and "angle_increment 0.0" in st_["warnings"][1]["message"]


def test_wrong_length_scan_names_its_cause_not_the_usb(start_scan: np.ndarray) -> None:
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    t = 0.0
    for k in range(10):
        t = 0.02 * k
        a.on_odom(0.5, -0.5, 0.0, t)
        a.on_scan(start_scan, t) if k == 0 else a.on_tick(t)
    moving = np.hypot(*a.limit.u)
    assert moving > 0.1
    a.on_odom(0.5, -0.5, 0.0, t + 0.02)
    u = a.on_scan(np.full(359, 2.0), t + 0.02)
    # brakes at 1 m/s² (not at once), and says why
    assert np.hypot(*u) == pytest.approx(moving - A_MAX * 0.02)
    w = {x["code"]: x["message"] for x in _status(a, t + 0.02)["warnings"]}
    assert list(w) == ["scan_invalid"]
    assert "359 ranges" in w["scan_invalid"] and "USB" not in w["scan_invalid"]
    # for longer than the scan timeout: still scan_invalid, not scan_stale (scans do arrive)
    for k in range(1, 40):
        a.on_odom(0.5, -0.5, 0.0, t + 0.02 * (k + 1))
        if k % 9 == 0:
            a.on_scan(np.full(359, 2.0), t + 0.02 * (k + 1))
        a.on_tick(t + 0.02 * (k + 1))
    assert _codes(a, t + 0.8) == ["scan_invalid"] and np.all(a.limit.u == 0.0)


def test_nan_and_jumping_odometry_are_faults(start_scan: np.ndarray) -> None:
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    a.on_scan(start_scan, 0.0)
    a.on_odom(np.nan, -0.5, 0.0, 0.02)
    w = {x["code"]: x["message"] for x in _status(a, 0.02)["warnings"]}
    assert list(w) == ["odom_invalid"] and "x is NaN" in w["odom_invalid"]
    assert a.on_tick(0.02) is not None and np.all(a.limit.u == 0.0)  # braked from 0.02 m/s
    a.on_odom(0.5, -0.5, 0.0, 0.04)
    assert not _codes(a, 0.04)
    # 1.2 m in 20 ms; 0.5 m/s would be 0.01 m
    a.on_odom(1.7, -0.5, 0.0, 0.06)
    w = {x["code"]: x["message"] for x in _status(a, 0.06)["warnings"]}
    assert list(w) == ["odom_jump"] and "jumped 1.20 m" in w["odom_jump"]
    # a reset odometry stays refused (the robot cannot have moved that far), the glitch clears
    a.on_odom(1.7, -0.5, 0.0, 5.0)
    assert "odom_jump" in _codes(a, 5.0)
    a.on_odom(0.51, -0.5, 0.0, 5.02)
    assert "odom_jump" not in _codes(a, 5.02)


def test_invalid_neighbour_broadcast_stops_until_a_valid_one(start_scan: np.ndarray) -> None:
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    a.on_odom(0.5, -0.5, 0.0, 0.0)
    a.on_neighbour_zeta(1, np.nan, 0.0, 0.0)
    a.on_neighbour_zeta(3, np.nan, 0.0, 0.0)  # not a graph neighbour of robot 0: ignored
    a.on_scan(start_scan, 0.0)
    w = {x["code"]: x["message"] for x in _status(a, 0.0)["warnings"]}
    assert list(w) == ["neighbour_invalid"] and "robot 1" in w["neighbour_invalid"]
    a.on_neighbour_zeta(1, 0.0, 0.0, 0.02, halt=2.5)  # a halt level is a whole number
    assert _codes(a, 0.02) == ["neighbour_invalid"]
    a.on_neighbour_zeta(1, 0.0, 0.0, 0.04)
    assert _codes(a, 0.04) == []


# --- the fuzz ----------------------------------------------------------------------------------------

_scans = st.one_of(
    st.tuples(st.just("blind"), st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -1.0, 1e9])).map(
        lambda k: ("blind", np.full(360, k[1]))
    ),
    st.integers(0, 720).filter(lambda n: n != 360).map(lambda n: ("scan_invalid", np.full(n, 2.0))),
    hnp.arrays(np.float64, 360, elements=st.floats(allow_nan=True, allow_infinity=True)).map(
        lambda r: ("any", r)
    ),
    st.just(("stamp_back", None)),
)
_odoms = st.one_of(
    st.tuples(st.integers(0, 5), st.sampled_from([np.nan, np.inf, -np.inf])).map(lambda k: ("field", k)),
    st.tuples(st.floats(0.2, 1e4), st.floats(0, 2 * math.pi)).map(lambda k: ("jump", k)),
    st.floats(0.3, 3.0).map(lambda k: ("yaw", k)),
    st.floats(1e6, 1e300).map(lambda k: ("huge", k)),
    st.just(("back", None)),
)
_floats = st.floats(allow_nan=True, allow_infinity=True)
_neighbours = st.one_of(
    st.tuples(st.sampled_from([1, 2, 3, -1, 7]), _floats, _floats, _floats).map(lambda k: ("zeta", k)),
    hnp.arrays(np.float64, st.tuples(st.integers(0, 5), st.integers(0, 9)), elements=_floats).map(
        lambda r: ("motion", r)
    ),
    hnp.arrays(np.float64, st.integers(0, 30), elements=_floats).map(lambda r: ("motion", r)),
    st.tuples(st.sampled_from([1, 2]), _floats, _floats).map(lambda k: ("centroid", k)),
)
_events = st.lists(st.one_of(_scans.map(lambda e: ("scan", e)), _odoms.map(lambda e: ("odom", e)),
                             _neighbours.map(lambda e: ("nbr", e))), min_size=1, max_size=8)  # fmt: skip


class _Published:
    """An independent check of every command the node would publish: speed ≤ 0.7 m/s, change ≤
    1 m/s² × the time since the last one (from rest after a gap over 0.5 s, over one period)."""

    def __init__(self) -> None:
        self.u = np.zeros(2)
        self.t: float | None = None

    def __call__(self, u: np.ndarray | None, t: float) -> None:
        if u is None:
            return
        assert u.shape == (2,) and np.all(np.isfinite(u))
        assert np.hypot(*u) <= V_MAX + 1e-12
        if self.t is None or t - self.t > 0.5:
            assert np.hypot(*u) <= A_MAX * 0.02 + 1e-12
        else:
            assert np.hypot(*(u - self.u)) <= A_MAX * max(t - self.t, 0.0) + 1e-12
        self.u, self.t = u.copy(), t if self.t is None else max(self.t, t)


def _good_step(a: AgentCore, t: float, scan: np.ndarray | None, pub: _Published, k: int) -> None:
    a.on_odom(0.5, -0.5, 0.0, t)
    for j in a.neighbours:
        a.on_neighbour_zeta(j, 0.0, 0.0, t)
    if scan is not None and k % 9 == 0:  # 5.5 Hz scans between 50 Hz ticks
        pub(a.on_scan(scan, t), t)
        a.advance()
    else:
        pub(a.on_tick(t), t)
    if k % 5 == 0 and not a.check(t)[0]:  # the node's 10 Hz watchdog
        pub(a.brake(t), t)


def _bad(a: AgentCore, event: tuple, t: float, scan: np.ndarray, pub: _Published) -> str | None:
    """Feed one bad message at time t; the warning code it must raise (None: none required)."""
    kind, (what, arg) = event
    if kind == "scan":
        if what == "stamp_back":
            # published now (the node's clock); the stamp is −inf before the first scan: not finite
            pub(a.on_scan(scan, a.scan_t - 1.0, t), t)
            return "scan_invalid"
        pub(a.on_scan(arg, t), t)
        return None if what == "any" else what
    if kind == "odom":
        v = [0.5, -0.5, 0.0, 0.0, 0.0, 0.0]
        stamp = t
        if what == "field":
            v[arg[0]] = arg[1]
        elif what == "jump":
            v[0] += arg[0] * math.cos(arg[1])
            v[1] += arg[0] * math.sin(arg[1])
        elif what == "yaw":
            v[2] = arg
        elif what == "huge":
            v[0] = arg
        else:
            stamp = t - 0.5
        a.on_odom(v[0], v[1], v[2], stamp, v[3], v[4], v[5])
        if what in ("jump", "yaw") and a.odom.pose is None:
            return None  # a first pose cannot jump
        return "odom_jump" if what in ("jump", "yaw") else "odom_invalid"
    if what == "zeta":
        j, zx, zy, halt = arg
        a.on_neighbour_zeta(j, zx, zy, t, halt)
        valid = all(map(math.isfinite, (zx, zy, halt))) and halt >= 0 and halt == int(halt)
        valid = valid and max(abs(zx), abs(zy)) <= 1e5
        return None if valid or j not in a.neighbours else "neighbour_invalid"
    if what == "motion":
        a.on_motion(arg, t)
    else:
        a.on_neighbour_centroid(arg[0], arg[1], arg[2])
    return None


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(events=_events, bad_first=st.booleans(), spacing=st.integers(1, 12))
def test_fuzzed_bad_input_never_raises_never_exceeds_the_limits_and_recovers(
    start_scan: np.ndarray, events: list, bad_first: bool, spacing: int
) -> None:
    a = AgentCore(SCENARIO, AgentSettings(robot=0))
    pub = _Published()
    k = 0
    t = 0.0
    if not bad_first:  # moving before the bad input comes
        for k in range(30):
            t = 0.02 * k
            _good_step(a, t, start_scan, pub, k)
        assert _status(a, t)["state"] == "moving"
    for event in events:
        for _ in range(spacing):  # good odometry and neighbours (no scans) between the bad messages
            k += 1
            t = 0.02 * k
            _good_step(a, t, None, pub, k)
        code = _bad(a, event, t, start_scan, pub)
        st_ = _status(a, t)
        if code is not None:
            assert code in [w["code"] for w in st_["warnings"]], (event, st_["warnings"])
            assert st_["state"] != "moving"
        pub(a.on_tick(t), t)
    for _ in range(100):  # 2 s of good input
        k += 1
        t = 0.02 * k
        _good_step(a, t, start_scan, pub, k)
    st_ = _status(a, t)
    assert st_["state"] == "moving", st_["warnings"]
    assert not {w["code"] for w in st_["warnings"]} & STOPS
    assert np.hypot(*a.limit.u) > 0.1  # driving again, toward the goal
