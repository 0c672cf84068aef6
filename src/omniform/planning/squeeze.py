"""Formations that squeeze through: a scale-and-rotate schedule along the centroid reference.

An opening narrower than the formation (a gate in a wall, a gap between two obstacles) stops a
formation that keeps its designed shape; the disc planner then leads it the long way round, or
nowhere. Here the formation law tracks A(s) p* instead of p*, with A = σ R(θ) a scale σ ≤ 1 and a
rotation θ that depend only on the reference progress s: the scale-and-rotate subset of affine
formation maneuver control (Zhao, "Affine formation maneuver control of multiagent systems",
IEEE TAC 2018). Every robot holds the same schedule — it is part of the shared plan, like the
reference path itself — and evaluates it at its own progress s_i, so the law stays local
(SPEC §1): robot i's formation term compares p_j − p_i with A(s_i)(p*_j − p*_i). With a payload
the formation turns but never scales (σ = 1: the plate is rigid), and the plate's outline (points
every ``planning.resolution`` m round its footprint) must keep ``controller.safe_distance`` from
the obstacles as the bodies must keep it beyond their radius.

Planned once at compile time on the static obstacles (the map every robot is configured with):

1. the centroid path for the narrowest the formation can get: the planner's disc inflation is the
   least half-width of the formation at σ_min (over every direction) plus the clearance of step 2;
2. along that path, every ``planning.resolution`` m, the designed formation placed rigidly at the
   path point (robot i at c + p*_i − mean p*): where a body would come within
   ``controller.safe_distance`` (at least :data:`SQUEEZE_MARGIN`) of an obstacle, in the avoidance
   term's reach, the path is *blocked* for the designed shape; a blocked goal is no squeeze; no
   blocked sample at all is the path with nothing to squeeze (scale 1, rotation 0, no holds: the
   designed shape passes where the disc around it does not);
3. each blocked stretch gets the one transform that clears all of it and ``pad`` m either side
   (its hold) with the least displacement of the outermost robot, ρ_max (|θ| + 1 − σ), among
   rotations 0, ±10°, …, ±90° and scales 1 … σ_min (scales alone with ``sensing.mode: lidar``:
   a formation turned edge-on hides teammates behind each other in the scans; and while the
   formation squeezes the scan tracker drops its formation prior, which predicts the designed
   shape: ``simulation.sensors.lidar_sensing``);
4. the transform is reached over a ramp of ρ_max · max(|θ|, 1 − σ) m of path (the outermost robot
   moves no farther than the centroid), starting ``pad`` before the stretch, and undone over the
   same after it, or by the goal where that comes first (a hold that reaches the goal is no
   squeeze); stretches whose ramps meet are joined into one hold;
5. the whole schedule is checked: every body of the scheduled shape at every sample clears the
   obstacles. Where it does not, ``pad`` grows in 0.5 m steps (up to :data:`MAX_PAD`); then no squeeze.

σ_min = max(``planning.min_scale``, (2 r + ``controller.robot_safe_distance``) / d_min) (the
distance as ``control.params.robot_safe_distance`` resolves it), d_min the least distance between
two desired positions, so a squeeze never asks two bodies to come within
the robot-robot avoidance distance. The engines take the schedule as two more columns of the
reference path (``control.reference.path_shape``); whether it is used is decided with the
planner's engagement (``planning.engage``: reason ``squeeze``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omniform.config import Scenario
from omniform.config.planning import FOOTPRINT_MARGIN
from omniform.control.params import robot_safe_distance
from omniform.planning.engage import DETOUR
from omniform.world.geometry import signed_distances
from omniform.world.world import World

#: rotations tried (deg) and how many scales between 1 and σ_min
ROTATIONS_DEG = tuple(range(-90, 91, 10))
N_SCALES = 6
#: the least clearance (m) a squeezed body keeps beyond its radius (when controller.safe_distance is less)
SQUEEZE_MARGIN = 0.15
#: how far (m) the hold may extend beyond a blocked stretch before the squeeze is given up
MAX_PAD = 4.0
PAD_STEP = 0.5


@dataclass(frozen=True)
class Squeeze:
    """A planned squeeze.

    Attributes:
        path: (W, 4) the centroid reference: x, y (m), the formation's scale σ and rotation θ (rad)
            at each vertex, linear in arc length between vertices.
        length: the path's length (m).
        scale: the least σ of the schedule.
        rotation: the largest |θ| of the schedule (rad).
        holds: (H, 2) arc lengths (m) between which the formation is held squeezed.
    """

    path: np.ndarray
    length: float
    scale: float
    rotation: float
    holds: np.ndarray

    def summary(self) -> dict[str, object]:
        """The run summary's ``planning.squeeze`` object."""
        return {
            "scale": round(self.scale, 4),
            "rotation_deg": round(math.degrees(self.rotation), 2),
            "holds": [[round(float(a), 3), round(float(b), 3)] for a, b in self.holds],
            "length": round(self.length, 3),
        }


def prefer(squeeze: Squeeze | None, footprint_length: float | None) -> bool:
    """Whether the squeeze is taken: it exists, and the footprint's own path does not or is more
    than :data:`planning.engage.DETOUR` times as long."""
    if squeeze is None:
        return False
    return footprint_length is None or DETOUR * squeeze.length <= footprint_length


def smallest_scale(scenario: Scenario, offsets: np.ndarray) -> float:
    """σ_min (module docstring) for the centred desired positions ``offsets`` (N, 2)."""
    diff = offsets[:, None, :] - offsets[None, :, :]
    dist = np.hypot(diff[..., 0], diff[..., 1])
    d_min = float(dist[np.triu_indices(len(offsets), 1)].min())
    r = float(scenario.robots.radius)
    need = (2.0 * r + robot_safe_distance(scenario)) / max(d_min, 1e-9)
    return float(min(1.0, max(float(scenario.planning.min_scale), need)))


def _half_width(points: np.ndarray, scale: float, need: np.ndarray) -> float:
    """The least half-width (m) over every direction of the points ``scale`` · points (P, 2), each
    widened by its clearance ``need`` (P,)."""
    ang = np.radians(np.arange(0.0, 180.0, 2.0))
    normals = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return float((scale * np.abs(points @ normals.T) + need[:, None]).max(axis=0).min())


def plate_outline(s: Scenario, step: float) -> np.ndarray:
    """(P, 2) points every ``step`` m round the payload's footprint, relative to the centre of the
    desired positions (its corners included)."""
    assert s.payload is not None
    hx, hy = float(s.payload.size[0]) / 2, float(s.payload.size[1]) / 2
    ox, oy = (float(v) for v in s.payload.offset)
    xs = np.linspace(-hx, hx, max(2, math.ceil(2 * hx / step) + 1))
    ys = np.linspace(-hy, hy, max(2, math.ceil(2 * hy / step) + 1))
    edge = [np.column_stack([xs, np.full_like(xs, y)]) for y in (-hy, hy)]
    edge += [np.column_stack([np.full_like(ys, x), ys]) for x in (-hx, hx)]
    return np.concatenate(edge) + np.array([ox, oy])


def _along(points: np.ndarray, cum: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(S, 2) the points at arc lengths ``s`` along the polyline ``points`` (P, 2)."""
    return np.stack([np.interp(s, cum, points[:, 0]), np.interp(s, cum, points[:, 1])], axis=1)


def _transformed(offsets: np.ndarray, sigma: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(S, N, 2) σ_s R(θ_s) offsets for each sample s."""
    c = sigma * np.cos(theta)
    s = sigma * np.sin(theta)
    x = offsets[None, :, 0]
    y = offsets[None, :, 1]
    return np.stack([c[:, None] * x - s[:, None] * y, s[:, None] * x + c[:, None] * y], axis=2)


class _Clearance:
    """Least signed distance of points to the world's static obstacles."""

    def __init__(self, world: World):
        self.world = world
        self.static = ~np.asarray(world.moving, dtype=bool)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        if self.world.n_obstacles == 0 or not self.static.any():
            return np.full(points.shape[:-1], np.inf)
        return signed_distances(self.world, points)[..., self.static].min(axis=-1)


def _candidates(sigma_min: float, rotate: bool) -> list[tuple[float, float]]:
    """(σ, θ) pairs ordered by the outermost robot's displacement |θ| + 1 − σ (then |θ|); scales
    alone unless ``rotate``."""
    scales = np.unique(np.round(np.linspace(1.0, sigma_min, N_SCALES), 6))
    pairs = [(float(s), math.radians(t)) for s in scales for t in (ROTATIONS_DEG if rotate else (0,))]
    pairs = [p for p in pairs if not (p[0] == 1.0 and p[1] == 0.0)]
    return sorted(pairs, key=lambda p: (abs(p[1]) + 1.0 - p[0], abs(p[1]), -p[1]))


@dataclass
class _Stretch:
    k0: int
    k1: int
    sigma: float = 1.0
    theta: float = 0.0


def _runs(blocked: np.ndarray) -> list[_Stretch]:
    """The contiguous runs of True in ``blocked`` (S,)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], blocked.astype(np.int8), [0]])))
    return [_Stretch(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _choose(
    st: _Stretch,
    arc: np.ndarray,
    centres: np.ndarray,
    offsets: np.ndarray,
    cands: list,
    need: np.ndarray,
    fn: _Clearance,
    pad: float,
) -> bool:
    """Give the stretch the first candidate that clears every sample of its hold (the stretch and
    ``pad`` m either side); False when none does."""
    c = centres[(arc >= arc[st.k0] - pad) & (arc <= arc[st.k1] + pad)]
    for sig, th in cands:
        place = c[:, None, :] + _transformed(offsets, np.array([sig]), np.array([th]))
        if (fn(place) - need).min() >= 0.0:
            st.sigma, st.theta = sig, th
            return True
    return False


def _knots(stretches: list[_Stretch], s: np.ndarray, rho: float, pad: float) -> np.ndarray:
    """(4H, 3) knots (arc length, σ, θ) of the schedule: ramp in, hold, ramp out per stretch."""
    rows = []
    for st in stretches:
        ramp = max(rho * max(abs(st.theta), 1.0 - st.sigma), PAD_STEP)
        a, b = s[st.k0] - pad, s[st.k1] + pad
        rows += [(a - ramp, 1.0, 0.0), (a, st.sigma, st.theta), (b, st.sigma, st.theta), (b + ramp, 1.0, 0.0)]
    return np.array(rows, dtype=float).reshape(-1, 3)


def _schedule(
    runs: list[_Stretch],
    s: np.ndarray,
    centres: np.ndarray,
    offsets: np.ndarray,
    cands: list,
    need: np.ndarray,
    fn: _Clearance,
    rho: float,
    pad: float,
) -> np.ndarray | None:
    """The knots for ``runs`` at this ``pad`` (stretches whose ramps meet joined), or None when a
    stretch has no transform that clears it."""
    stretches = [_Stretch(r.k0, r.k1) for r in runs]
    while True:
        for st in stretches:
            if not _choose(st, s, centres, offsets, cands, need, fn, pad):
                return None
        knots = _knots(stretches, s, rho, pad)
        merged: list[_Stretch] = []
        for j, st in enumerate(stretches):
            if merged and knots[4 * j, 0] <= knots[4 * j - 1, 0]:
                merged[-1] = _Stretch(merged[-1].k0, st.k1)
            else:
                merged.append(st)
        if len(merged) == len(stretches):
            return knots
        stretches = merged


def squeeze_path(scenario: Scenario, world: World, start: np.ndarray) -> Squeeze | None:
    """The squeeze for ``scenario`` from the start centroid ``start`` (2,), or None: switched off
    (``planning.squeeze``), not the reactive controller, no path even for the squeezed formation,
    the designed shape never blocked along it, the goal blocked, or no schedule that checks
    (module docstring)."""
    s = scenario
    if not s.planning.squeeze or s.controller.type != "reactive" or s.n_robots < 2:
        return None
    desired = np.asarray(s.formation.positions, dtype=float)
    offsets = desired - desired.mean(axis=0)
    # out of the avoidance term's reach: a squeeze that leaves less had the formation swing in
    # front of the gap (randomized gates, tuning worlds 0-19: 55/60 with 0.15 m, stalled)
    extra = max(float(s.controller.safe_distance), SQUEEZE_MARGIN) + float(s.planning.margin)
    need = np.full(len(offsets), float(s.robots.radius) + FOOTPRINT_MARGIN + extra)
    sigma_min = smallest_scale(s, offsets)
    if s.payload is not None:  # a rigid body on top: turns only, its outline clears the obstacles too
        outline = plate_outline(s, float(s.planning.resolution))
        offsets = np.concatenate([offsets, outline])
        need = np.concatenate([need, np.full(len(outline), extra)])
        sigma_min = 1.0
    return _plan(s, world, start, offsets, need, sigma_min)


def _plan(
    s: Scenario, world: World, start: np.ndarray, offsets: np.ndarray, need: np.ndarray, sigma_min: float
) -> Squeeze | None:
    """:func:`squeeze_path` for the points ``offsets`` (P, 2) around the formation's centre that
    keep ``need`` (P,) m from the obstacles' boundaries."""
    from omniform.planning.scenario import plan_reference

    rho = float(np.hypot(offsets[:, 0], offsets[:, 1]).max())
    planned = plan_reference(s, world, start, inflation=_half_width(offsets, sigma_min, need))
    if planned is None:
        return None
    total = planned.length
    step = float(s.planning.resolution)
    arc = np.unique(np.concatenate([np.arange(0.0, total, step), [total]]))
    centres = _along(planned.points, planned.cum, arc)
    fn = _Clearance(world)
    blocked = (fn(centres[:, None, :] + offsets[None]) - need).min(axis=1) < 0.0
    if blocked[-1]:
        return None
    if not blocked.any():  # the designed shape passes where its disc does not: nothing to squeeze
        return _build(planned.points, planned.cum, np.zeros((0, 3)))
    # lidar: scales only — a formation turned edge-on hides teammates behind each other in the
    # scans (narrow-gate turned 80°, lidar: 2D 197/200, MuJoCo 10/12 with one collision, up to 34
    # false neighbours per episode; round the wall 200/200 and 8/8, none)
    cands = _candidates(sigma_min, s.sensing.mode != "lidar")
    runs = _runs(blocked)
    pad = PAD_STEP
    while pad <= MAX_PAD + 1e-9:
        knots = _schedule(runs, arc, centres, offsets, cands, need, fn, rho, pad)
        if knots is None:
            return None
        # the last ramp out ends at the goal at the latest (faster there; the check below decides)
        knots[-1, 0] = min(knots[-1, 0], total)
        if knots[-2, 0] < knots[-1, 0]:
            sig = np.interp(arc, knots[:, 0], knots[:, 1])
            th = np.interp(arc, knots[:, 0], knots[:, 2])
            if (fn(centres[:, None, :] + _transformed(offsets, sig, th)) - need).min() >= 0.0:
                return _build(planned.points, planned.cum, knots)
        pad += PAD_STEP
    return None


def _build(points: np.ndarray, cum: np.ndarray, knots: np.ndarray) -> Squeeze:
    """The (W, 4) reference: the path's vertices and the knots inside it, with σ and θ at each."""
    total = float(cum[-1])
    inner = knots[:, 0][(knots[:, 0] > 0.0) & (knots[:, 0] < total)]
    arc = np.unique(np.concatenate([cum, inner]))
    xy = _along(points, cum, arc)
    if len(knots) == 0:
        return Squeeze(np.ascontiguousarray(np.column_stack([xy, np.ones(len(arc)), np.zeros(len(arc))])),
                       total, 1.0, 0.0, np.zeros((0, 2)))  # fmt: skip
    sig = np.interp(arc, knots[:, 0], knots[:, 1])
    th = np.interp(arc, knots[:, 0], knots[:, 2])
    path = np.ascontiguousarray(np.column_stack([xy, sig, th]))
    holds = knots.reshape(-1, 4, 3)[:, 1:3, 0]
    return Squeeze(path, total, float(sig.min()), float(np.abs(th).max()), np.clip(holds, 0.0, total))


def reactive_reference(scenario: Scenario, world: World, start: np.ndarray) -> np.ndarray:
    """The reactive controller's planned reference from ``start`` (2,): the squeeze's (W, 4) path
    where :func:`prefer` takes it (``planning.squeeze``), else the footprint's (P, 2) path.

    Raises:
        UnreachableGoalError: neither exists (after the warning on the log).
    """
    from omniform.planning.scenario import plan_reference, planned_reference

    start = np.asarray(start, dtype=float)
    tight = plan_reference(scenario, world, start)
    sq = squeeze_path(scenario, world, start)
    if prefer(sq, None if tight is None else tight.length):
        assert sq is not None
        return sq.path
    return tight.points if tight is not None else planned_reference(scenario, world, start)
