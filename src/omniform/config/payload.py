"""The payload carried on top of the formation (scenario key ``payload``; docs/transport.md).

A rigid box (a plate when its height is small) rests on the top plates of the supporting robots.
Its footprint is placed in the frame of the desired positions: its centre (and centre of mass) at
the desired centroid plus ``offset``, its sides along the x and y axes of that frame. Units:
metres, kilograms, seconds.

Geometry rules checked here (path-named errors): every supporting robot's desired position lies
inside the footprint, at least three of them not on one line, and the centre of mass strictly inside
their convex support polygon, so that a formation holding its desired shape carries the payload.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pydantic import Field, model_validator

from .common import Bool, Int, Num, Point, Problem, Size3, StrictModel, fmt_num, fmt_point, problem

if TYPE_CHECKING:
    from .scenario_model import Scenario

#: Standard gravity (m/s^2), for the friction limit μ g.
GRAVITY = 9.81


class PayloadConfig(StrictModel):
    """A rigid payload resting on the robots (scenario key ``payload``; absent = none)."""

    size: Size3 = Field(
        description="Extents [length along x, width along y, height] (m) in the frame of "
        "formation.positions, each > 0. Required.",
    )
    mass: Num = Field(default=5.0, gt=0, description="Mass (kg), uniform; default 5.")
    friction: Num = Field(
        default=0.5,
        gt=0,
        description="Friction coefficient μ between the payload and the robots' top plates (static "
        "and sliding alike); the payload slides once the team accelerates faster than μ g; default 0.5.",
    )
    offset: Point = Field(
        default=(0.0, 0.0),
        description="Position of the payload's centre relative to the centroid of formation.positions "
        "[x, y] (m); default [0, 0].",
    )
    robots: list[Int] | None = Field(
        default=None,
        description="Indices of the robots that carry it (each under the footprint); default null = "
        "every robot.",
    )
    limit_accel: Bool = Field(
        default=True,
        description="Cap actuator.max_accel at μ g (the static friction limit), so the applied "
        "velocities never change faster than friction can follow; false keeps actuator.max_accel (the "
        "payload may slide); default true.",
    )
    hold_formation: Bool = Field(
        default=True,
        description="The safety filter keeps every formation edge's error within the bound under which "
        "the payload cannot drop (barrier B5, docs/transport.md), as far as the collision barriers let "
        "it; false leaves the formation to the control law; default true.",
    )

    @model_validator(mode="after")
    def _check(self) -> PayloadConfig:
        if min(self.size) <= 0:
            raise problem("size", f"extents must be > 0, got {[fmt_num(x) for x in self.size]}")
        if self.robots is not None:
            if len(self.robots) < 3:
                raise problem(
                    "robots",
                    f"needs at least 3 robots to carry a payload (a support polygon), got {len(self.robots)}",
                )
            seen: set[int] = set()
            for k, i in enumerate(self.robots):
                if i in seen:
                    raise problem(f"robots[{k}]", f"robot {i} is listed twice")
                seen.add(i)
        return self

    @property
    def friction_accel(self) -> float:
        """μ g (m/s^2): the largest acceleration static friction lets the payload follow."""
        return float(self.friction) * GRAVITY


def support_robots(s: Scenario) -> list[int]:
    """Indices of the robots that carry the payload (``payload.robots``, default every robot)."""
    assert s.payload is not None
    return list(range(s.n_robots)) if s.payload.robots is None else list(s.payload.robots)


def plate_frame(s: Scenario) -> np.ndarray:
    """(M, 2) desired positions of the supporting robots relative to the payload's centre (m)."""
    assert s.payload is not None
    d = s.formation.position_array()
    centre = d.mean(axis=0) + np.asarray(s.payload.offset, dtype=np.float64)
    return d[support_robots(s)] - centre


def hull_depth(points: np.ndarray) -> float:
    """Depth (m) of the origin inside the convex hull of ``points`` (M, 2): the least distance to a
    hull edge, > 0 inside, <= 0 on or outside the hull (and 0 for a hull without area)."""
    from omniform.simulation.payload import support_depth

    q = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    return float(support_depth(q, np.arange(q.shape[0]), 0.0, 0.0, 0.0))


def payload_errors(s: Scenario) -> list[Problem]:
    """The payload's geometry problems: unknown robots, robots outside the footprint, the centre of
    mass not strictly inside the support polygon."""
    pl = s.payload
    if pl is None:
        return []
    found: list[Problem] = []
    n = s.n_robots
    for k, i in enumerate(pl.robots or []):
        if not 0 <= i < n:
            found.append((f"payload.robots[{k}]", f"robot {i} does not exist (robots are 0..{n - 1})"))
    if found:
        return found
    q = plate_frame(s)
    hx, hy = float(pl.size[0]) / 2, float(pl.size[1]) / 2
    for i, (x, y) in zip(support_robots(s), q, strict=True):
        if abs(x) > hx or abs(y) > hy:
            found.append(
                (
                    "payload.offset" if pl.robots is None else "payload.robots",
                    f"robot {i} (desired position {fmt_point(s.formation.positions[i])}) is not under the "
                    f"payload: it sits at {fmt_point((float(x), float(y)))} m from the payload's centre, "
                    f"outside the {fmt_num(2 * hx)} x {fmt_num(2 * hy)} m footprint (a larger payload.size, "
                    "another payload.offset, or payload.robots naming the robots under it)",
                )
            )
    if found:
        return found
    depth = hull_depth(q)
    if not depth > 1e-9:
        found.append(
            (
                "payload.offset",
                f"the payload's centre of mass (offset {fmt_point(pl.offset)} m from the desired centroid) "
                "is not inside the support polygon of the robots under it "
                + ("(they lie on one line)" if _collinear(q) else f"(depth {fmt_num(depth)} m)")
                + ": it would tip over at once",
            )
        )
    return found


def _collinear(q: np.ndarray) -> bool:
    d = q - q[0]
    return bool(np.all(np.abs(d[:, 0, None] * d[None, :, 1] - d[:, 1, None] * d[None, :, 0]) < 1e-12))


def capped_actuator(s: Scenario) -> object | None:
    """The actuator section with ``max_accel`` capped at μ g when the payload asks for it
    (``payload.limit_accel``) and the limit is above it; None when nothing changes."""
    pl = s.payload
    if pl is None or not pl.limit_accel:
        return None
    cap = pl.friction_accel
    if s.actuator.accel_limit <= cap:
        return None
    return s.actuator.model_copy(update={"max_accel": cap})


def support_margin(s: Scenario) -> float:
    """δ (m): the largest displacement every supporting robot may have from its place under the
    payload before the payload can drop: the least of the footprint margin (robot to the
    footprint's edge) and the support margin (depth of the centre of mass in the support polygon)
    (docs/transport.md)."""
    assert s.payload is not None
    q = plate_frame(s)
    hx, hy = float(s.payload.size[0]) / 2, float(s.payload.size[1]) / 2
    foot = float(np.min(np.minimum(hx - np.abs(q[:, 0]), hy - np.abs(q[:, 1]))))
    return min(foot, hull_depth(q))


def formation_error_bound(s: Scenario) -> float:
    """The formation error e_f (SPEC §5, m) below which no supporting robot can be farther than
    :func:`support_margin` from its place under the best rigid fit: δ · sqrt(λ₂(L) / E), with E the
    number of edges and λ₂ the algebraic connectivity of the (unweighted) graph (docs/transport.md);
    0 for a disconnected graph."""
    edges = s.formation.edge_array()
    n = s.n_robots
    lap = np.zeros((n, n))
    for a, b in edges:
        lap[a, a] += 1
        lap[b, b] += 1
        lap[a, b] -= 1
        lap[b, a] -= 1
    lam2 = float(np.sort(np.linalg.eigvalsh(lap))[1])
    if lam2 <= 1e-12 or len(edges) == 0:
        return 0.0
    return support_margin(s) * math.sqrt(lam2 / len(edges))


def edge_error_bound(s: Scenario) -> float:
    """b (m): the bound on every graph edge's error ‖(p_i − p_j) − (p*_i − p*_j)‖ under which no
    supporting robot is farther than :func:`support_margin` δ from its place under the best rigid
    fit: δ · sqrt(|S| / W_S), W_S = Σ over pairs i < j of supporting robots of d_G(i, j)², d_G the
    hop distance in the formation graph (docs/transport.md, Claim 4); 0 for a disconnected graph.
    The safety filter keeps it with the barrier (B5) of ``control.safety.barrier.edge_rows``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    n = s.n_robots
    edges = s.formation.edge_array()
    if len(edges) == 0:
        return 0.0
    adj = csr_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    hops = shortest_path(adj, directed=False, unweighted=True)
    sup = support_robots(s)
    sub = hops[np.ix_(sup, sup)]
    if not np.isfinite(sub).all():
        return 0.0
    w = float(np.sum(np.triu(sub, 1) ** 2))
    return support_margin(s) * math.sqrt(len(sup) / w) if w > 0 else 0.0
