"""Agent-steps per second of the reactive law: the fused batch kernel against a per-robot Python loop.

Scenario: thesis-numerical (4 robots, 2 circular obstacles) with start noise SD = 1 m, a 60 s
horizon and 10 ms steps (the scenario's own 1 ms would only make every run ten times longer; the
cost of a step is what is measured). An agent-step is one robot advanced by one time step; the
kernel's count is taken from each episode's actual end time (episodes finish individually). Two
baselines, measured in the same run: the kernel's whole work (default-variant law, actuator profile
and per-step scoring) written as a per-robot pure-Python loop, whose trajectory is checked against
the kernel's (it agrees to rounding, so both simulate the same thing); and a lighter loop with the
thesis law and no metrics, the earlier baseline, for comparison.

Usage: python benchmarks/bench_reactive.py [--episodes 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numba
import numpy as np

from omniform.config import load_scenario
from omniform.control import params as P  # noqa: N812
from omniform.control.params import build_params
from omniform.simulation.engine import run_batch


def python_loop_baseline(steps: int) -> float:
    """Agent-steps/s of a lighter per-robot Python loop: the thesis-variant law, no metrics."""
    start = [[5.0, 10.0], [5.0, 12.0], [2.0, 10.0], [2.0, 12.0]]
    desired = [[0.0, 0.0], [0.0, 3.0], [-2.0, 0.0], [-2.0, 3.0]]
    nbrs = {0: [1, 2], 1: [0, 3], 2: [0, 3], 3: [1, 2]}
    obstacles = [(4.0, 7.0, 0.75), (1.0, 4.0, 0.75)]
    goal = (-1.0, -1.0)
    c_f, c_p, c_i, c_a, c_z, r_safe, dt = 10.0, 1.0, 0.9, 400.0, 10.0, 0.5, 0.01
    p = [list(x) for x in start]
    v = [[0.0, 0.0] for _ in p]
    zeta = [[0.0, 0.0] for _ in p]
    gamma = [0.0, 0.0]
    t0 = time.perf_counter()
    for _ in range(steps):
        cx = sum(q[0] for q in p) / 4
        cy = sum(q[1] for q in p) / 4
        ex, ey = cx - goal[0], cy - goal[1]
        new_v, dz = [], []
        for i in range(4):
            ux = uy = 0.0
            for j in nbrs[i]:
                ux += c_f * ((p[j][0] - p[i][0]) - (desired[j][0] - desired[i][0]))
                uy += c_f * ((p[j][1] - p[i][1]) - (desired[j][1] - desired[i][1]))
            ax = ay = 0.0
            for ox, oy, r in obstacles:
                dx, dy = p[i][0] - ox, p[i][1] - oy
                n = math.hypot(dx, dy)
                qx, qy = ox + r * dx / n, oy + r * dy / n
                wx, wy = p[i][0] - qx, p[i][1] - qy
                d = math.hypot(wx, wy)
                if d <= r_safe:
                    ax += c_a * wx / (d * d)
                    ay += c_a * wy / (d * d)
            zx = zy = 0.0
            for j in nbrs[i]:
                zx += c_z * (zeta[j][0] - zeta[i][0])
                zy += c_z * (zeta[j][1] - zeta[i][1])
            dz.append((zx + ax, zy + ay))
            ux += -c_p * ex + c_i * gamma[0] + zeta[i][0]
            uy += -c_p * ey + c_i * gamma[1] + zeta[i][1]
            s = math.hypot(ux, uy)
            tx = ty = 0.0
            if s >= 0.03:
                shaped = min(max(s, 0.1 / (1 + math.exp(-(s - 0.04) / 0.0025))), 0.7)
                tx, ty = ux * shaped / s, uy * shaped / s
            dvx, dvy = tx - v[i][0], ty - v[i][1]
            dv = math.hypot(dvx, dvy)
            if dv > dt:
                dvx, dvy = dvx * dt / dv, dvy * dt / dv
            new_v.append((v[i][0] + dvx, v[i][1] + dvy))
        for i in range(4):
            v[i] = list(new_v[i])
            p[i][0] += v[i][0] * dt
            p[i][1] += v[i][1] * dt
            zeta[i][0] += dz[i][0] * dt
            zeta[i][1] += dz[i][1] * dt
        gamma[0] -= ex * dt
        gamma[1] -= ey * dt
    return steps * 4 / (time.perf_counter() - t0)


def python_same_work(scenario, steps: int) -> tuple[float, np.ndarray]:
    """The fused kernel's work, written as a per-robot pure-Python loop: the default-variant law
    (formation, PID group term with anti-windup and filtered derivative, continuous Tee avoidance
    with the tangential push, ζ diffusion with leak and the direct term, robot–robot avoidance),
    the actuator profile, and the per-step scoring (closest points, clearance, separation,
    collisions, formation error, distance errors to robot 0). Circular obstacles only.

    Returns agent-steps/s and the (steps + 1, N, 2) positions, which ``main`` checks against the
    kernel's trajectory so that both sides provably simulate the same thing.
    """
    prm = build_params(scenario)
    g = lambda k: float(prm[k])  # noqa: E731
    start = [list(map(float, x)) for x in scenario.robots.start]
    desired = [list(map(float, x)) for x in scenario.formation.positions]
    n = len(start)
    edges = [tuple(map(int, e)) for e in scenario.formation.edge_array()]
    nbrs: list[list[int]] = [[] for _ in range(n)]
    for i, j in edges:
        nbrs[i].append(j)
        nbrs[j].append(i)
    for row in nbrs:
        row.sort()
    circles = [(float(o.circle.center[0]), float(o.circle.center[1]), float(o.circle.radius))
               for o in scenario.world.obstacles]
    goal = [float(x) for x in scenario.goal.final_goal]
    dt, radius, r_safe, r_rob = g(P.DT), g(P.RADIUS), g(P.R_SAFE), g(P.ROBOT_SAFE)
    c_f, c_a, c_z, c_p, c_i, c_d = g(P.C_F), g(P.C_ALPHA), g(P.C_ZETA), g(P.C_P), g(P.C_I), g(P.C_D)
    leak, tang, windup = g(P.ZETA_LEAK), g(P.TANGENTIAL), g(P.ANTI_WINDUP)
    direct, tau = g(P.DIRECT), g(P.D_TAU)
    dz_, vmin, vmax, amax, wid = g(P.DEADZONE), g(P.MIN_SPEED), g(P.MAX_SPEED), g(P.MAX_ACCEL), g(P.S_WIDTH)
    dstar0 = [math.hypot(desired[j][0] - desired[0][0], desired[j][1] - desired[0][1]) for j in range(n)]

    def avoid(vectors, limit, tangential, gx, gy):
        ax = ay = 0.0
        gn = math.sqrt(gx * gx + gy * gy)
        for dx, dy in vectors:
            d = math.sqrt(dx * dx + dy * dy)
            if d > limit or d < 1e-9:
                continue
            mag = 1.0 / d - d / (limit * limit)
            nx, ny = dx / d, dy / d
            ax += mag * nx
            ay += mag * ny
            if tangential > 0.0 and gn > 0.0:
                tx, ty = -ny, nx
                if tx * gx + ty * gy < 0.0:
                    tx, ty = -tx, -ty
                ax += tangential * mag * tx
                ay += tangential * mag * ty
        return c_a * ax, c_a * ay

    def gaps(vectors, inflate, limit):
        out = []
        for vx, vy in vectors:
            nrm = math.sqrt(vx * vx + vy * vy)
            gap = nrm - inflate
            if nrm > 1e-12 and gap <= limit:
                sc = max(gap, 1e-6) / nrm
                out.append((vx * sc, vy * sc))
        return out

    p = [row[:] for row in start]
    v = [[0.0, 0.0] for _ in range(n)]
    zeta = [[0.0, 0.0] for _ in range(n)]
    gamma = [[0.0, 0.0] for _ in range(n)]
    rho = [[0.0, 0.0] for _ in range(n)]
    e_prev = [[0.0, 0.0] for _ in range(n)]
    min_clear = min_sep = math.inf
    ef_sumsq = 0.0
    dist_err = [[0.0, 0.0] for _ in range(n)]
    history = [[row[:] for row in p]]
    t0 = time.perf_counter()
    for step in range(steps):
        # --- observe and score (what the kernel does every step)
        cps = []
        for i in range(n):
            row = []
            for ox, oy, r in circles:
                vx, vy = p[i][0] - ox, p[i][1] - oy
                nn = math.sqrt(vx * vx + vy * vy)
                row.append((ox + r * vx / nn, oy + r * vy / nn, nn - r))
                min_clear = min(min_clear, nn - r - radius)
            cps.append(row)
        pair = [[math.sqrt((p[i][0] - p[j][0]) ** 2 + (p[i][1] - p[j][1]) ** 2) for j in range(n)]
                for i in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                min_sep = min(min_sep, pair[i][j])
        acc = 0.0
        for i, j in edges:
            ex_ = p[j][0] - p[i][0] - (desired[j][0] - desired[i][0])
            ey_ = p[j][1] - p[i][1] - (desired[j][1] - desired[i][1])
            acc += ex_ * ex_ + ey_ * ey_
        ef_sumsq += acc / len(edges)
        for j in range(1, n):
            err = abs(pair[0][j] - dstar0[j])
            dist_err[j][0] += err
            dist_err[j][1] += err * err
        cx = sum(q[0] / n for q in p)
        cy = sum(q[1] / n for q in p)
        # --- control, robot by robot
        u, dzeta, es = [], [], []
        for i in range(n):
            ufx = ufy = 0.0
            zsx = zsy = 0.0
            for j in nbrs[i]:
                ufx += (p[j][0] - p[i][0]) - (desired[j][0] - desired[i][0])
                ufy += (p[j][1] - p[i][1]) - (desired[j][1] - desired[i][1])
                zsx += zeta[j][0] - zeta[i][0]
                zsy += zeta[j][1] - zeta[i][1]
            ufx *= c_f
            ufy *= c_f
            ex, ey = cx - goal[0], cy - goal[1]
            near = [(p[i][0] - qx, p[i][1] - qy) for qx, qy, d in cps[i] if d - radius <= r_safe]
            uax, uay = avoid(gaps(near, radius, r_safe), r_safe, tang, -ex, -ey)
            others = [(p[i][0] - p[j][0], p[i][1] - p[j][1]) for j in range(n)
                      if j != i and pair[i][j] - 2 * radius <= r_rob]
            urx, ury = avoid(gaps(others, 2 * radius, r_rob), r_rob, 0.0, 0.0, 0.0)
            dzeta.append((c_z * zsx + uax - leak * zeta[i][0], c_z * zsy + uay - leak * zeta[i][1]))
            uox, uoy = zeta[i][0] + direct * uax, zeta[i][1] + direct * uay
            ugx = -c_p * ex + c_i * gamma[i][0] - c_d * rho[i][0]
            ugy = -c_p * ey + c_i * gamma[i][1] - c_d * rho[i][1]
            u.append((ufx + (uox + urx) + ugx, ufy + (uoy + ury) + ugy))
            es.append((ex, ey))
        # --- actuator, integration, controller state
        for i in range(n):
            ux, uy = u[i]
            sp = math.sqrt(ux * ux + uy * uy)
            tx = ty = 0.0
            if sp > 0.0:
                if sp < dz_:
                    shaped = 0.0
                elif sp >= vmin:
                    shaped = min(sp, vmax)
                else:
                    shaped = min(max(sp, vmin / (1.0 + math.exp(-(sp - (dz_ + 4 * wid)) / wid))), vmax)
                tx, ty = ux * shaped / sp, uy * shaped / sp
            dvx, dvy = tx - v[i][0], ty - v[i][1]
            dv = math.sqrt(dvx * dvx + dvy * dvy)
            if dv > amax * dt:
                dvx, dvy = dvx * (amax * dt) / dv, dvy * (amax * dt) / dv
            v[i] = [v[i][0] + dvx, v[i][1] + dvy]
            p[i][0] += v[i][0] * dt
            p[i][1] += v[i][1] * dt
            zeta[i] = [zeta[i][0] + dzeta[i][0] * dt, zeta[i][1] + dzeta[i][1] * dt]
            gx, gy = gamma[i][0] - es[i][0] * dt, gamma[i][1] - es[i][1] * dt
            gn = math.sqrt(gx * gx + gy * gy)
            if gn > windup:
                gx, gy = gx * windup / gn, gy * windup / gn
            gamma[i] = [gx, gy]
            if step == 0:
                e_prev[i] = list(es[i])
            k = dt / max(tau, dt)
            rho[i] = [rho[i][0] + k * ((es[i][0] - e_prev[i][0]) / dt - rho[i][0]),
                      rho[i][1] + k * ((es[i][1] - e_prev[i][1]) / dt - rho[i][1])]
            e_prev[i] = list(es[i])
        history.append([row[:] for row in p])
    rate = steps * n / (time.perf_counter() - t0)
    return rate, np.asarray(history)


def kernel_rate(scenario, episodes: int, repeat: int) -> tuple[float, float]:
    """Best agent-steps/s over ``repeat`` runs, and the mean agent-steps per run."""
    dt = scenario.sim.dt
    best = 0.0
    steps = 0.0
    for r in range(repeat):
        out = run_batch(scenario, episodes=episodes, seed=10_000 * r, log_episodes=())
        steps = sum(round(x.end_time / dt) for x in out.results) * scenario.n_robots
        best = max(best, steps / out.wall_time_s)
    return best, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-steps", type=int, default=3000)
    args = ap.parse_args()
    ten_ms = ["sim.dt=0.01", "sim.t_max=60"]
    s = load_scenario("thesis-numerical", ["robots.start_noise_sd=1.0", "sim.log_every=10", *ten_ms])
    s0 = load_scenario("thesis-numerical", ["sim.log_every=1", *ten_ms])
    run_batch(s, episodes=2)  # compile / load the cached kernel
    print(
        f"machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
        f"numba_threads={numba.get_num_threads()} python={platform.python_version()} numpy={np.__version__}"
    )
    light = max(python_loop_baseline(args.baseline_steps) for _ in range(args.repeat))
    same = 0.0
    for _ in range(args.repeat):
        rate, hist = python_same_work(s0, args.baseline_steps)
        same = max(same, rate)
    ref = run_batch(s0, log_episodes=(0,)).trajectories[0].positions[: args.baseline_steps + 1]
    agree = float(np.abs(hist[: len(ref)] - ref).max())
    print(f"python per-robot loop, same work as the kernel: {same:12,.0f} agent-steps/s"
          f"  (its trajectory vs the kernel's: max |dp| = {agree:.1e} m over {len(ref) - 1} steps)")
    print(f"python per-robot loop, thesis law, no metrics : {light:12,.0f} agent-steps/s")
    for b in (1, args.episodes):
        rate, steps = kernel_rate(s, b, args.repeat)
        print(
            f"fused kernel B={b:<5}      : {rate:14,.0f} agent-steps/s  ({steps:,.0f} agent-steps/run)"
            f"  x{rate / same:,.0f} vs same-work loop, x{rate / light:,.0f} vs light loop"
        )


if __name__ == "__main__":
    main()
