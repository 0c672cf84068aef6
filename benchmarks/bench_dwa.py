"""DWA decision time per robot against the number of samples, horizon 20, numba against numpy.

One decision = the robot's local costmap (6 m square, 0.05 m cells, from 4 circular obstacles seen
as 480 boundary points) plus the window, all rollouts, eq. 3.12 and every cost term. The baseline
is the same rollouts and terms written with vectorized numpy (all samples at once), measured in
the same run; both must pick the same sample. Target: <= 2 ms per robot at 1000 samples x 20.

Usage: python benchmarks/bench_dwa.py [--repeat 200]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections.abc import Callable

import numba
import numpy as np

from omniform.control.dwa import params as D  # noqa: N812
from omniform.control.dwa.costmap import FREE_CLEARANCE, costmap_cells, costmap_origin, observation_field
from omniform.control.dwa.rollout import choose
from omniform.control.dwa.window import make_samples

RES = 0.05
AGREE = np.array([0.5, 0.05])  # the neighbours' mean DWA velocity (agreement term)
TARGETS = (500, 1000, 2000)


def lattice_for(target: int) -> tuple[int, int, int]:
    """The n x n x m lattice (m in 8..12) whose dynamic window holds closest to ``target`` samples (the
    window is a disc, so an n x n lattice keeps about pi/4 of its points)."""
    best = (10, 10, 10)
    err = math.inf
    for k in range(4, 40):
        for m in range(8, 13):
            lat = (k, k, m)
            got = len(make_samples(0.2, 0.4, 0.1, 0.1, params(lat)))
            if abs(got - target) < err:
                best, err = lat, abs(got - target)
    return best


def params(samples: tuple[int, int, int]) -> np.ndarray:
    p = np.zeros(D.N_DWA_PARAMS)
    p[D.V_MAX], p[D.A_MAX], p[D.W_MAX], p[D.ALPHA_MAX] = 0.7, 1.0, 0.8, 2.0
    p[D.PERIOD], p[D.HORIZON], p[D.DT] = 0.1, 20, 0.1
    p[D.FOOTPRINT], p[D.CLEAR_MAX], p[D.DECAY], p[D.FORWARD], p[D.PATH_SCALE] = 0.86, 1.0, 4.0, 0.4, 0.5
    p[D.N_VX], p[D.N_VY], p[D.N_W] = samples
    p[D.HAS_PATH] = 1.0
    p[D.W_AGREEMENT] = 1.0
    for k, w in zip(
        range(D.W_SIGMA, D.W_GOAL + 1), (1.0, 0.6, 0.4, 0.5, 0.2, 0.5, 0.0, 0.3, 0.6, 1.0), strict=True
    ):
        p[k] = w
    return p


def numpy_choose(
    samples: np.ndarray,
    f: np.ndarray,
    x0: float,
    y0: float,
    c: np.ndarray,
    theta: float,
    v0: np.ndarray,
    w0: float,
    path: np.ndarray,
    cum: np.ndarray,
    target: np.ndarray,
    prm: np.ndarray,
) -> int:
    """Index of the best sample, every sample at once in numpy (the same terms as
    ``control.dwa.rollout.evaluate``)."""
    h, dt = int(prm[D.HORIZON]), prm[D.DT]
    bx, by, w = samples[:, 0:1], samples[:, 1:2], samples[:, 2:3]
    k = np.arange(1, h + 1)[None, :]
    tm = theta + (k - 0.5) * w * dt
    x = c[0] + np.cumsum((np.cos(tm) * bx - np.sin(tm) * by) * dt, axis=1)
    y = c[1] + np.cumsum((np.sin(tm) * bx + np.cos(tm) * by) * dt, axis=1)

    def look(px: np.ndarray, py: np.ndarray) -> np.ndarray:
        col = np.floor((px - x0) / RES).astype(int)
        row = np.floor((py - y0) / RES).astype(int)
        ok = (row >= 0) & (col >= 0) & (row < f.shape[0]) & (col < f.shape[1])
        return np.where(
            ok, f[np.clip(row, 0, f.shape[0] - 1), np.clip(col, 0, f.shape[1] - 1)], FREE_CLEARANCE
        )

    fp = prm[D.FOOTPRINT]
    cl = look(x, y) - fp
    cl0 = float(look(np.array([c[0]]), np.array([c[1]]))[0]) - fp
    speed = np.hypot(bx, by)[:, 0]
    hit = cl < min(0.0, cl0) - 1e-9
    first = np.where(hit.any(axis=1), hit.argmax(axis=1) + 1, 0)
    t_c = (first - 1) * dt
    a, al, per = prm[D.A_MAX], prm[D.ALPHA_MAX], prm[D.PERIOD]
    adm = (first == 0) | (
        (cl0 >= 0)
        & (speed * per + speed**2 / (2 * a) <= speed * t_c + 1e-12)
        & (np.abs(w[:, 0]) <= 2 * al * (t_c - per) + 1e-12)
    )

    def query(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a0, d = path[:-1], np.diff(path, axis=0)
        den = np.maximum((d**2).sum(axis=1), 1e-300)
        t = np.clip(((px[:, None] - a0[:, 0]) * d[:, 0] + (py[:, None] - a0[:, 1]) * d[:, 1]) / den, 0, 1)
        dist = np.hypot(px[:, None] - a0[:, 0] - t * d[:, 0], py[:, None] - a0[:, 1] - t * d[:, 1])
        g = dist + cum[-1] - (cum[:-1] + t * np.diff(cum))
        return dist.min(axis=1), g.min(axis=1)

    _, g0 = query(np.array([c[0]]), np.array([c[1]]))
    th = theta + w[:, 0] * h * dt
    ex = np.cos(th) * bx[:, 0] - np.sin(th) * by[:, 0]
    ey = np.sin(th) * bx[:, 0] + np.cos(th) * by[:, 0]
    sp = np.maximum(speed, 1e-300)
    moving = speed > 1e-9
    ux, uy = ex / sp, ey / sp
    xe, ye = x[:, -1], y[:, -1]
    fx = np.where(moving, xe + prm[D.FORWARD] * ux, xe)
    fy = np.where(moving, ye + prm[D.FORWARD] * uy, ye)
    gx, gy = target[0] - xe, target[1] - ye
    gn = np.hypot(gx, gy)
    cosang = np.clip((ux * gx + uy * gy) / np.maximum(gn, 1e-300), -1, 1)
    heading = np.where(moving, np.where(gn > 1e-9, np.arccos(cosang) / math.pi, 0.0), 0.5)
    vmax = prm[D.V_MAX]
    reach = vmax * h * dt
    v_t = min(vmax, math.sqrt(2 * a * max(float(g0[0]), 0.0)))
    clear_term = 1 - np.clip(cl.min(axis=1), 0, prm[D.CLEAR_MAX]) / prm[D.CLEAR_MAX]
    cost = prm[D.W_SIGMA] * (
        prm[D.W_HEADING] * heading
        + prm[D.W_CLEARANCE] * clear_term
        + prm[D.W_VELOCITY] * np.abs(speed - v_t) / vmax
    )
    wx = math.cos(theta) * bx[:, 0] - math.sin(theta) * by[:, 0]
    wy = math.sin(theta) * bx[:, 0] + math.cos(theta) * by[:, 0]
    sp0 = math.hypot(*v0)
    osc = np.where(
        moving & (sp0 > 1e-9), 0.5 * (1 - (wx * v0[0] + wy * v0[1]) / (sp * max(sp0, 1e-300))), 0.0
    )
    osc = osc + np.where(w[:, 0] * w0 < 0, 0.25, 0.0) + 0.5 * np.abs(w[:, 0]) / max(prm[D.W_MAX], 1e-9)
    worst = np.exp(-prm[D.DECAY] * np.maximum(cl, 0)).max(axis=1)
    d_end, g_end = query(xe, ye)
    d_front, _ = query(fx, fy)
    cost = cost + prm[D.W_OSCILLATION] * osc + prm[D.W_OBSTACLE] * worst
    cost = cost + prm[D.W_GOAL_FRONT] * np.hypot(target[0] - fx, target[1] - fy) / reach
    cost = cost + (prm[D.W_ALIGNMENT] * d_front + prm[D.W_PATH] * d_end) / prm[D.PATH_SCALE]
    cost = cost + prm[D.W_GOAL] * (g_end - g0) / reach
    if np.hypot(*AGREE) > 0.05:
        beyond = np.maximum(np.hypot(wx - AGREE[0], wy - AGREE[1]) - prm[D.A_MAX] * prm[D.PERIOD], 0.0)
        cost = cost + prm[D.W_AGREEMENT] * beyond / vmax
    cost = np.where(adm, cost, np.inf)
    return int(np.argmin(cost))


def best_time(fn: Callable[[], object], repeat: int, blocks: int = 5) -> float:
    """Seconds per call: the fastest of ``blocks`` blocks of ``repeat`` calls (the least disturbed by
    other jobs on a shared machine)."""
    best = math.inf
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeat)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args()
    numba.set_num_threads(1)
    a = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    circles = [(2.0, 0.6, 0.5), (1.5, -1.8, 0.4), (-1.0, 2.0, 0.6), (3.0, -0.5, 0.3)]
    pts = np.concatenate([np.c_[x + r * np.cos(a), y + r * np.sin(a)] for x, y, r in circles])
    c, theta, v0, w0 = np.array([0.0, 0.0]), 0.2, np.array([0.4, 0.1]), 0.1
    path = np.array([[0.0, 0.0], [2.0, -0.6], [5.0, -0.6], [8.0, 1.0]])
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    target = np.array([1.5, -0.45])
    n = costmap_cells(6.0, RES)
    occ, sq, f = np.zeros((n, n), dtype=bool), np.zeros((n, n)), np.zeros((n, n))
    # the points as one remembered frame of bare points (zero normals: each marked alone)
    frame = np.ascontiguousarray(pts[None])
    normals, shifts, counts = np.zeros_like(frame), np.zeros(frame.shape[:2]), np.array([len(pts)])

    def costmap() -> None:
        observation_field(frame, normals, shifts, counts, c[0], c[1], False, RES, f, occ, sq)

    print(
        f"machine: {platform.machine()}  cpus={os.cpu_count()} numba_threads=1 "
        f"python={platform.python_version()} numpy={np.__version__}  load={os.getloadavg()[0]:.1f}"
    )
    print(f"costmap {n}x{n} cells, {len(pts)} obstacle points, horizon 20 x 0.1 s")
    for total in TARGETS:
        lattice = lattice_for(total)
        prm = params(lattice)
        x0, y0 = costmap_origin(c[0], c[1], n, RES)

        def numba_decision(
            prm: np.ndarray = prm, x0: float = x0, y0: float = y0
        ) -> tuple[float, float, float, bool]:
            costmap()
            return choose(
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
                AGREE[0],
                AGREE[1],
                path,
                cum,
                0,
                len(path) - 1,
                0,  # a window short of a waypoint and the goal (the obstacle case)
                target[0],
                target[1],
                prm,
            )

        vx, vy, w, _ = numba_decision()  # compile
        samples = make_samples(theta, v0[0], v0[1], w0, prm)
        best = numpy_choose(samples, f, x0, y0, c, theta, v0, w0, path, cum, target, prm)
        ct, st = math.cos(theta), math.sin(theta)
        bxy = samples[best]
        assert np.allclose([ct * bxy[0] - st * bxy[1], st * bxy[0] + ct * bxy[1], bxy[2]], [vx, vy, w]), (
            "disagree"
        )
        t_nb = best_time(numba_decision, args.repeat)

        def numpy_decision(prm: np.ndarray = prm, x0: float = x0, y0: float = y0) -> int:
            costmap()
            s = make_samples(theta, v0[0], v0[1], w0, prm)
            return numpy_choose(s, f, x0, y0, c, theta, v0, w0, path, cum, target, prm)

        t_np = best_time(numpy_decision, max(10, args.repeat // 10))
        print(
            f"{len(samples):5d} samples {lattice}: numba {t_nb * 1e3:6.3f} ms/robot   "
            f"numpy {t_np * 1e3:7.3f} ms/robot   x{t_np / t_nb:.1f} vs numpy   "
            f"{'meets' if t_nb <= 2e-3 else 'misses'} 2 ms target"
        )


if __name__ == "__main__":
    main()
