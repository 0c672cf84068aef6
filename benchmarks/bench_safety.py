"""Cost of the safety filter per robot-step, compiled, against a QP solver on the same problems.

Problems: one robot with M obstacle points and R' teammates at random (0.22–0.8 m from its centre,
random directions), teammates' velocities broadcast (±0.5 m/s), own velocity ±0.5 m/s, nominal
command ±3 m/s, the Nexus limits (0.7 m/s, 1 m/s², 24-gons) at the scan period 0.1 s, actuator
profile off (so the answer is the QP's). The compiled filter (``safe_command``: velocity tracking,
barrier rows, exact QP, least barrier value) runs every problem in one compiled loop; the reference
builds the same half-planes in numpy (tests/control/safety_reference.py) and solves them with
quadprog through qpsolvers. Answers on every problem whose feasibility is not degenerate must agree
to 1e-6 m/s; infeasible ones must brake (both checked, counts printed).

Usage: PYTHONPATH=src:. python benchmarks/bench_safety.py [--problems 2000] [--points 6] [--mates 4]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit
from tests.control.safety_reference import (
    Tables,
    barrier_halfplanes,
    limit_halfplanes,
    reference_qp,
    safety_params,
    verdict,
)

from omniform.control.safety.filter import BRAKING, safe_command


@njit  # not cached: its build inlines the filter, whose changes its own source would not show
def _run_all(
    unom: np.ndarray, vel: np.ndarray, away: np.ndarray, robots: np.ndarray, mate_vel: np.ndarray,
    n_away: np.ndarray, n_rob: np.ndarray, state0: np.ndarray, rows: np.ndarray, poly: np.ndarray,
    prm: np.ndarray, out: np.ndarray,
) -> None:
    """safe_command on every problem k (each a first step from the state table state0)."""
    known = np.ones((1, robots.shape[1]), dtype=np.bool_)
    static = np.zeros((1, away.shape[1]), dtype=np.bool_)
    # no graph neighbours (no payload edge rows)
    table = np.zeros((1, 1, 2))
    no_index = np.zeros((1, 0), dtype=np.int64)
    form = (table, np.zeros((1, 1), dtype=np.bool_), table, np.zeros(1, dtype=np.int64), 1.0, 0.0, no_index)
    st = state0.copy()
    nst = state0.copy()
    odom = np.zeros((1, 2))
    for k in range(unom.shape[0]):
        for a in range(st.shape[1]):
            st[0, a] = state0[0, a]
        x, y, status, h = safe_command(
            0, unom[k, 0], unom[k, 1], odom, vel[k : k + 1], away[k : k + 1], n_away[k : k + 1],
            robots[k : k + 1], n_rob[k : k + 1], mate_vel[k : k + 1], known, static, st, nst, rows, poly, prm,
            form,
        )
        out[k, 0] = x
        out[k, 1] = y
        out[k, 2] = status
        out[k, 3] = h


def _timed(prm: np.ndarray, tab: Tables, unom: np.ndarray, vel: np.ndarray, away: np.ndarray,
           robots: np.ndarray, mate_vel: np.ndarray, n_away: np.ndarray, n_rob: np.ndarray,
           sel: np.ndarray) -> float:
    """Best of 5 of the compiled filter per problem (s) over the problems ``sel`` only."""
    part = [np.ascontiguousarray(x[sel]) for x in (unom, vel, away, robots, mate_vel, n_away, n_rob)]
    out = np.zeros((int(sel.sum()), 4))
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        _run_all(*part, tab.state, tab.rows, tab.poly, prm, out)
        best = min(best, time.perf_counter() - t0)
    return best / len(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--problems", type=int, default=2000)
    ap.add_argument("--points", type=int, default=6)
    ap.add_argument("--mates", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    prm = safety_params(profile=False, radius=0.2, period=0.1)
    rng = np.random.default_rng(a.seed)
    k, m, r = a.problems, a.points, a.mates

    def polar(shape: tuple[int, ...]) -> np.ndarray:
        rad = rng.uniform(0.22, 0.8, shape)
        phi = rng.uniform(0, 2 * math.pi, shape)
        return np.stack([rad * np.cos(phi), rad * np.sin(phi)], axis=-1)

    away, robots = polar((k, m)), polar((k, r))
    mate_vel = rng.uniform(-0.5, 0.5, (k, r, 2))
    vel = rng.uniform(-0.5, 0.5, (k, 2))
    unom = rng.uniform(-3, 3, (k, 2))
    n_away = rng.integers(0, m + 1, k)
    n_rob = rng.integers(0, r + 1, k)
    tab = Tables(prm, 1, m, r)
    out = np.zeros((k, 4))
    args = (unom, vel, away, robots, mate_vel, n_away, n_rob, tab.state, tab.rows, tab.poly, prm, out)
    _run_all(*args)  # compile
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        _run_all(*args)
        best = min(best, time.perf_counter() - t0)
    t_filter = best / k
    t0 = time.perf_counter()
    agree = infeasible = degenerate = 0
    worst = 0.0
    for j in range(k):
        g1, h1 = barrier_halfplanes(
            prm, away[j, : n_away[j]], robots[j, : n_rob[j]], np.zeros((n_away[j], 2)),
            mate_vel[j, : n_rob[j]],
        )
        g2, h2 = limit_halfplanes(prm, *vel[j])
        g, h = np.vstack([g1, g2]), np.concatenate([h1, h2])
        ok = verdict(g, h)
        ref = reference_qp(unom[j], g, h)
        if ok is None:
            degenerate += 1
        elif not ok:
            infeasible += 1
            assert out[j, 2] == BRAKING, f"problem {j}: infeasible, but the filter did not brake"
        else:
            assert ref is not None
            e = float(np.max(np.abs(out[j, :2] - ref)))
            worst = max(worst, e)
            assert e <= 1e-6, f"problem {j}: filter {out[j, :2]} vs quadprog {ref} ({e:.2e})"
            agree += 1
    t_ref = (time.perf_counter() - t0) / k
    feasible = np.array([out[j, 2] != BRAKING for j in range(k)])
    split = {name: _timed(prm, tab, unom, vel, away, robots, mate_vel, n_away, n_rob, sel)
             for name, sel in (("feasible", feasible), ("infeasible", ~feasible)) if sel.any()}
    print(f"problems {k} (M <= {m} obstacle points, R' <= {r} teammates): {agree} agree with quadprog "
          f"(largest difference {worst:.1e} m/s), {infeasible} infeasible and braking, "
          f"{degenerate} degenerate")
    print(f"compiled filter: {t_filter * 1e6:.2f} us per robot-step (" + ", ".join(
        f"{name} {t * 1e6:.2f} us" for name, t in split.items()) + ")")
    print(f"numpy half-planes + quadprog (qpsolvers): {t_ref * 1e6:.1f} us per robot-step")
    print(f"ratio: {t_ref / t_filter:.0f}x")


if __name__ == "__main__":
    main()
