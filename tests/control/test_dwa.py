"""DWA: the window, eq. 3.12 admissibility against brute force with exact geometry, the costmap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omniform.control.dwa import params as D  # noqa: N812
from omniform.control.dwa.costmap import (
    FREE_CLEARANCE,
    costmap_cells,
    costmap_origin,
    field_clearance,
    observation_field,
)
from omniform.control.dwa.rollout import choose, evaluate
from omniform.control.dwa.window import make_samples

RES = 0.05


def params(footprint: float = 0.6, samples: tuple[int, int, int] = (9, 9, 5)) -> np.ndarray:
    p = np.zeros(D.N_DWA_PARAMS)
    p[D.V_MAX], p[D.A_MAX], p[D.W_MAX], p[D.ALPHA_MAX] = 0.7, 1.0, 0.8, 2.0
    p[D.PERIOD], p[D.HORIZON], p[D.DT] = 0.1, 20, 0.1
    p[D.FOOTPRINT], p[D.CLEAR_MAX], p[D.DECAY], p[D.FORWARD], p[D.PATH_SCALE] = footprint, 1.0, 4.0, 0.4, 0.5
    p[D.N_VX], p[D.N_VY], p[D.N_W] = samples
    p[D.HAS_PATH] = 1.0
    weights = (1.0, 0.6, 0.4, 0.5, 0.2, 0.5, 0.0, 0.3, 0.6, 1.0)
    for k, w in zip(range(D.W_SIGMA, D.W_GOAL + 1), weights, strict=True):
        p[k] = w
    return p


def rollout(sample: np.ndarray, c: np.ndarray, theta: float, prm: np.ndarray) -> np.ndarray:
    """(H, 2) rollout positions, written independently (plain Python, midpoint rule)."""
    bx, by, w = sample
    x, y, th = float(c[0]), float(c[1]), theta
    out = []
    for _ in range(int(prm[D.HORIZON])):
        tm = th + 0.5 * w * prm[D.DT]
        x += (math.cos(tm) * bx - math.sin(tm) * by) * prm[D.DT]
        y += (math.sin(tm) * bx + math.cos(tm) * by) * prm[D.DT]
        th += w * prm[D.DT]
        out.append((x, y))
    return np.array(out)


def exact_admissible(
    sample: np.ndarray, c: np.ndarray, theta: float, pts: np.ndarray, prm: np.ndarray
) -> bool:
    """Eq. 3.12 with exact distances to the obstacle points: v <= sqrt(2 dist a_max) (clear start)."""
    fp = prm[D.FOOTPRINT]
    speed = math.hypot(sample[0], sample[1])
    traj = rollout(sample, c, theta, prm)
    clear = np.hypot(traj[:, None, 0] - pts[None, :, 0], traj[:, None, 1] - pts[None, :, 1]).min(axis=1) - fp
    hits = np.nonzero(clear < 0.0)[0]
    if len(hits) == 0:
        return True
    dist = speed * hits[0] * prm[D.DT]  # distance covered before the first colliding step
    return speed <= math.sqrt(2.0 * dist * prm[D.A_MAX]) + 1e-12


def scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Obstacle points on random circles, a centroid with positive clearance, a previous velocity."""
    pts = []
    for _ in range(rng.integers(1, 5)):
        o = rng.uniform(-2.5, 2.5, 2)
        r = rng.uniform(0.1, 0.8)
        a = np.linspace(0, 2 * np.pi, 120, endpoint=False)
        pts.append(o + r * np.c_[np.cos(a), np.sin(a)])
    p = np.concatenate(pts)
    while True:
        c = rng.uniform(-1.0, 1.0, 2)
        if np.hypot(*(p - c).T).min() > 0.65 + 2 * RES:
            break
    v0 = rng.uniform(-0.5, 0.5, 2)
    if np.hypot(*v0) > 0.7:
        v0 *= 0.6 / np.hypot(*v0)
    return p, c, v0, float(rng.uniform(-np.pi, np.pi))


def field_for(pts: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float, float]:
    n = costmap_cells(7.0, RES)
    x0, y0 = costmap_origin(c[0], c[1], n, RES)
    occ = np.zeros((n, n), dtype=bool)
    sq = np.zeros((n, n))
    f = np.zeros((n, n))
    # one remembered frame of bare points (zero normals: each point marked alone)
    q = np.ascontiguousarray(pts[None], dtype=np.float64)
    got = observation_field(
        q, np.zeros_like(q), np.zeros(q.shape[:2]), np.array([len(pts)]), c[0], c[1], False, RES, f, occ, sq
    )
    assert got == (x0, y0)
    return f, x0, y0


@pytest.mark.parametrize("seed", range(25))
def test_never_picks_an_inadmissible_sample(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts, c, v0, theta = scene(rng)
    prm = params()
    f, x0, y0 = field_for(pts, c)
    goal = c + rng.uniform(-4, 4, 2)
    path = np.array([c, goal])
    cum = np.array([0.0, float(np.hypot(*(goal - c)))])
    w0 = float(rng.uniform(-0.5, 0.5))
    samples = make_samples(theta, v0[0], v0[1], w0, prm)
    cost = np.empty(len(samples))
    adm = np.empty(len(samples), dtype=bool)
    evaluate(
        samples,
        f,
        x0,
        y0,
        RES,
        c[0],
        c[1],
        theta,
        v0[0],
        v0[1],
        w0,
        0.0,
        0.0,
        path,
        cum,
        0,
        1,
        0,
        *goal,
        prm,
        cost,
        adm,
    )
    exact = np.array([exact_admissible(s, c, theta, pts, prm) for s in samples])
    # the costmap is conservative: nothing inadmissible in exact geometry is ever admitted
    assert not np.any(adm & ~exact)
    vx, vy, w, ok = choose(
        f, x0, y0, RES, c[0], c[1], theta, v0[0], v0[1], w0, 0.0, 0.0, path, cum, 0, 1, 0, *goal, prm
    )
    if not ok:
        assert not adm.any()
        return
    ct, st = math.cos(theta), math.sin(theta)
    body = np.array([ct * vx + st * vy, -st * vx + ct * vy])
    k = int(
        np.argmin(
            np.abs(samples[:, 0] - body[0]) + np.abs(samples[:, 1] - body[1]) + np.abs(samples[:, 2] - w)
        )
    )
    assert np.allclose(samples[k], [*body, w], atol=1e-9)
    assert exact[k], "chosen sample violates eq. 3.12"
    # it is the cheapest admissible sample, within the dynamic window and the speed limit
    assert cost[k] == pytest.approx(cost[adm].min())
    assert math.hypot(vx - v0[0], vy - v0[1]) <= prm[D.A_MAX] * prm[D.PERIOD] + 1e-9
    assert math.hypot(vx, vy) <= prm[D.V_MAX] + 1e-9
    assert abs(w - w0) <= prm[D.ALPHA_MAX] * prm[D.PERIOD] + 1e-9


def test_head_on_wall_brakes_instead_of_hitting() -> None:
    """Driving at full speed at a wall 0.5 m beyond the footprint: the stop must stay possible."""
    prm = params(footprint=0.6)
    wall = np.c_[np.full(200, 1.1), np.linspace(-3, 3, 200)]
    c = np.zeros(2)
    v = np.array([0.7, 0.0])
    w = 0.0
    path = np.array([[0.0, 0.0], [5.0, 0.0]])
    cum = np.array([0.0, 5.0])
    for _ in range(60):
        f, x0, y0 = field_for(wall, c)
        vx, vy, w, _ = choose(
            f, x0, y0, RES, c[0], c[1], 0.0, v[0], v[1], w, 0.0, 0.0, path, cum, 0, 1, 0, 5.0, 0.0, prm
        )
        v = np.array([vx, vy])
        c = c + v * prm[D.PERIOD]
        assert 1.1 - c[0] - prm[D.FOOTPRINT] >= 0.0
    assert np.hypot(*v) < 0.75


def test_costmap_field_never_exceeds_the_true_distance() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-2, 2, (300, 2))
    c = np.array([0.1, -0.2])
    f, x0, y0 = field_for(pts, c)
    q = rng.uniform(-3.4, 3.4, (2000, 2)) + c
    true = np.hypot(q[:, None, 0] - pts[None, :, 0], q[:, None, 1] - pts[None, :, 1]).min(axis=1)
    got = np.array([field_clearance(f, x0, y0, RES, x, y) for x, y in q])
    inside = got < FREE_CLEARANCE
    assert inside.mean() > 0.95
    assert np.all(got[inside] <= true[inside] + 1e-12)
    assert np.all(got[inside] >= true[inside] - 2 * math.sqrt(2) * RES - 1e-12)


def test_window_samples() -> None:
    prm = params(samples=(10, 10, 10))
    s = make_samples(0.3, 0.2, -0.1, 0.0, prm)
    body0 = np.array(
        [math.cos(0.3) * 0.2 + math.sin(0.3) * -0.1, -math.sin(0.3) * 0.2 + math.cos(0.3) * -0.1]
    )
    assert np.all(np.hypot(*(s[:, :2] - body0).T) <= 0.1 + 1e-9)
    # 0.22 m/s cannot stop within one period at 1 m/s^2; 0.05 m/s can, and gets the stop sample
    assert not np.any(np.all(s[:, :2] == 0.0, axis=1))
    slow = make_samples(0.0, 0.05, 0.0, 0.0, prm)
    assert np.any(np.all(slow[:, :2] == 0.0, axis=1))
    assert len(s) <= 10 * 10 * 10 + 2 * 10


def test_progress_follows_a_path_that_returns_to_its_start() -> None:
    """Waypoints around a square back to the start: the progress moves along, never jumps ahead."""
    from omniform.control.dwa.path import progress

    path = np.array([[0.01, 0.0], [0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]])
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    s = 0.0
    for x in np.linspace(0.0, 1.0, 50):
        s = progress(path, cum, len(path), x, 0.01, s, 2.0)
        assert s == pytest.approx(cum[1] + x, abs=0.02)
    for y in np.linspace(0.0, 2.0, 50):
        s = progress(path, cum, len(path), 2.0, y, s, 2.0)
        assert s == pytest.approx(cum[2] + y, abs=0.02)


def _drive_to_goal_in_consensus(prm: np.ndarray, decisions: int) -> np.ndarray:
    """Closed loop of one centroid whose neighbours always broadcast its own last velocity (the
    formation in agreement), no obstacles, no planned path, passing 1.9 m beside the goal at
    full speed. (decisions, 2) centroid positions."""
    free = np.full((8, 8), FREE_CLEARANCE)
    path = np.array([[-8.0, 0.0], [0.0, 0.0]])
    cum = np.array([0.0, 8.0])
    c = np.array([0.1, 1.9])
    v = np.array([0.69, 0.0])
    w = theta = 0.0
    out = []
    for _ in range(decisions):
        vx, vy, w, ok = choose(
            free,
            -50.0,
            -50.0,
            20.0,
            c[0],
            c[1],
            theta,
            v[0],
            v[1],
            w,
            v[0],
            v[1],
            path,
            cum,
            0,
            1,
            0,
            0.0,
            0.0,
            prm,
        )
        assert ok
        v = np.array([vx, vy])
        theta += w * prm[D.PERIOD]
        c = c + v * prm[D.PERIOD]
        out.append(c)
    return np.array(out)


@pytest.mark.parametrize("weight", [1.5, 3.0])
def test_agreement_is_no_inertia_within_one_window_step(weight: float) -> None:
    """Neighbours that agree with the robot add nothing to its cost inside the dynamic window, so
    the goal still turns a formation that is in agreement (planner off: before the dead band the
    pull toward the neighbours' last velocities held exp2's formation on its course past the goal,
    4/4 stalled)."""
    prm = params()
    prm[D.HAS_PATH] = 0.0
    prm[D.W_AGREEMENT] = weight
    free = np.full((8, 8), FREE_CLEARANCE)
    path = np.array([[-8.0, 0.0], [0.0, 0.0]])
    cum = np.array([0.0, 8.0])
    args = (free, -50.0, -50.0, 20.0, 0.1, 1.9, 0.0, 0.69, 0.0, 0.0, 0.69, 0.0, path, cum, 0, 1, 0, 0.0, 0.0)
    with_agreement = choose(*args, prm)
    prm0 = prm.copy()
    prm0[D.W_AGREEMENT] = 0.0
    assert with_agreement == choose(*args, prm0)
    # neighbours far from the robot's velocity (more than a window step) do pull it toward them
    far = (*args[:10], 0.0, 0.69, *args[12:])
    pulled = choose(*far, prm)
    free_choice = choose(*far, prm0)
    assert pulled[:2] != free_choice[:2]
    assert math.hypot(pulled[0], pulled[1] - 0.69) < math.hypot(free_choice[0], free_choice[1] - 0.69)
    # closed loop: the centroid reaches the goal (0, 0) and stays near it
    traj = _drive_to_goal_in_consensus(prm, 300)
    dist = np.hypot(*traj.T)
    assert dist.min() < 0.1
    assert dist[-50:].max() < 0.2


def test_locate_does_not_pass_a_corner_before_reaching_it() -> None:
    """The heading target and the goal term's window stop at the next waypoint (a stop) until the
    centroid estimate is within the pass radius of it; then they move on to the next leg."""
    from omniform.control.dwa.path import locate, pad_paths, pad_stops, stop_lengths

    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.0]])
    paths, cums, counts = pad_paths([square])
    stops, n_stops = pad_stops([stop_lengths(square, square[1:])])
    assert list(stops[0, : n_stops[0]]) == [2.0, 4.0, 6.0]
    s = [1.0]

    def at(x: float, y: float) -> tuple[tuple[int, int, int], tuple[float, float]]:
        """Locate (x, y) from the last progress (lookahead 1.5 m, rollout reach 1.4 m, stop radius
        0.1 m): the window (k0, k1, end) and the heading target."""
        s[0], k0, k1, end, tx, ty = locate(
            paths[0], cums[0], counts[0], stops[0], n_stops[0], x, y, s[0], 1.5, 1.4, 0.1
        )
        return (k0, k1, end), (tx, ty)

    # inside the square, nearer the second leg than the corner: the nearest-point progress would
    # be 2.5 m (on the second leg), but the corner (2, 0) was not reached
    window, target = at(1.8, 0.5)
    assert s[0] == 2.0
    assert target == (2.0, 0.0)
    assert window == (0, 1, 1)  # only the first leg, ending at a stop
    # at the corner: passed; the target is 1.5 m up the second leg, and the window (rollout reach
    # 1.4 m + 0.5 m) ends on the second leg, short of the next stop (2, 2)
    window, target = at(1.95, 0.0)
    assert 2.0 < s[0] < 2.0 + 1e-5
    assert target == pytest.approx((2.0, 1.5))
    assert window == (0, 2, 0)
    # 1.5 m up the second leg the window reaches the stop (2, 2) and not the third leg
    window, target = at(2.0, 1.5)
    assert s[0] == pytest.approx(3.5)
    assert target == (2.0, 2.0)
    assert window == (1, 2, 1)
    # on the last leg the window ends at the path's end
    s[0] = 6.0 + 1e-6
    window, _ = at(0.0, 1.0)
    assert s[0] == pytest.approx(7.0)
    assert window == (3, 4, 2)
