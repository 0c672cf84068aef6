"""The simulated 2D lidar: ray casting batched over (episodes, robots, beams), noise, dropouts.

The lidar's parameters and beam geometry are :class:`omniform.perception.lidar.LidarConfig` (the
same description a real lidar gets); this module makes the scans a simulated one reports, in its
conventions (ROS ``sensor_msgs/LaserScan``: beam ``j`` at ``first_angle + j·angle_increment`` in
the lidar frame, ranges in m, ``inf`` for no return).

What the rays hit: circles, polygon edges and wall segments of the world (shifted by the obstacle
offsets of the current time) and the lidar shrouds of the *other* robots (circles of radius
``shroud_radius`` centred on their positions), so robots occlude each other. A robot never sees
its own shroud.

Noise is reproducible and independent of thread scheduling: every beam draws from a counter-based
hash of (episode seed, step, robot, beam), so episode ``b``'s scan depends only on its own seed and
the step counter, not on the batch size. :func:`measure_row` is that range model; the MuJoCo
backend applies it to its own ray casts (:mod:`omniform.simulation.mujoco.lidar`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from scipy.special import ndtri

from omniform.comms.channel import mix64
from omniform.perception.lidar import TWO_PI, LidarConfig, beam_angles
from omniform.world.geometry import KIND_CIRCLE, KIND_POLYGON

__all__ = ["NORMAL_TABLE", "episode_seeds", "measure_row", "scan", "scan_world"]


# --- counter-based random numbers (splitmix64 finalizer: ``comms.channel.mix64``) ---------

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_S32 = np.uint64(32)
_LO32 = np.uint64(0xFFFFFFFF)
_INV32 = 1.0 / 4294967296.0

# standard normal quantiles on a uniform grid; a uniform u maps to the linear interpolation at
# u·cells, which is the normal distribution truncated at ±3.8σ (exact to the table's resolution)
_NORMAL_CELLS = 4096
NORMAL_TABLE = ndtri(np.clip(np.arange(_NORMAL_CELLS + 1) / _NORMAL_CELLS, 0.25 / _NORMAL_CELLS,
                             1.0 - 0.25 / _NORMAL_CELLS))


@njit(cache=True, inline="always", error_model="numpy")
def _unit32(z: np.uint64) -> float:
    """A float in (0, 1) from the low 32 bits of z."""
    return (float(np.uint32(z)) + 0.5) * _INV32


# --- ray casting ----------------------------------------------------------------------------------


@njit(cache=True, inline="always", error_model="numpy")
def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


@njit(cache=True, inline="always", error_model="numpy")
def _ray_circle(ux: float, uy: float, vx: float, vy: float, r: float) -> float:
    """Distance along the unit ray u (from the origin) to the circle centred at v, or inf."""
    b = ux * vx + uy * vy
    c = vx * vx + vy * vy - r * r
    disc = b * b - c
    if disc < 0.0:
        return np.inf
    s = math.sqrt(disc)
    t = b - s
    if t < 0.0:
        t = b + s  # origin inside the circle: the exit point
    return t if t >= 0.0 else np.inf


@njit(cache=True, inline="always", error_model="numpy")
def _ray_segment(ux: float, uy: float, ax: float, ay: float, ex: float, ey: float) -> float:
    """Distance along the unit ray u to the segment a → a + e (relative to the origin), or inf."""
    den = ux * ey - uy * ex
    if den == 0.0:
        return np.inf
    t = (ax * ey - ay * ex) / den
    s = (ax * uy - ay * ux) / den
    if t < 0.0 or s < 0.0 or s > 1.0:
        return np.inf
    return t


@njit(cache=True, inline="always", error_model="numpy")
def _window(
    phi_lo: float, phi_hi: float, shift: int, amin: float, inc: float, beams: int
) -> tuple[int, int]:
    """Beam index range [lo, hi] whose angles lie in [phi_lo, phi_hi] + shift·2π (clamped)."""
    lo = math.ceil((phi_lo + shift * TWO_PI - amin) / inc - 1e-9)
    hi = math.floor((phi_hi + shift * TWO_PI - amin) / inc + 1e-9)
    if lo < 0:
        lo = 0
    if hi > beams - 1:
        hi = beams - 1
    return lo, hi


@njit(cache=True, inline="always", error_model="numpy")
def _cast_circle(
    out: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, vx: float, vy: float, r: float,
    amin: float, inc: float, max_range: float,
) -> None:
    """Min-update ``out`` with the beams that hit the circle centred at v (lidar frame)."""
    beams = out.shape[0]
    d = math.sqrt(vx * vx + vy * vy)
    if d - r > max_range:
        return
    if d <= r:  # inside: every beam hits the boundary from within
        for j in range(beams):
            t = _ray_circle(cos_t[j], sin_t[j], vx, vy, r)
            if t < out[j]:
                out[j] = t
        return
    phi = math.atan2(vy, vx)
    hw = math.asin(r / d)
    for shift in range(-1, 2):
        lo, hi = _window(phi - hw, phi + hw, shift, amin, inc, beams)
        for j in range(lo, hi + 1):
            t = _ray_circle(cos_t[j], sin_t[j], vx, vy, r)
            if t < out[j]:
                out[j] = t


@njit(cache=True, inline="always", error_model="numpy")
def _cast_segment(
    out: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, ax: float, ay: float, bx: float, by: float,
    amin: float, inc: float, max_range: float,
) -> None:
    """Min-update ``out`` with the beams that hit the segment a-b (lidar frame)."""
    beams = out.shape[0]
    ex = bx - ax
    ey = by - ay
    den = ex * ex + ey * ey
    s = 0.0
    if den > 0.0:
        s = min(1.0, max(0.0, -(ax * ex + ay * ey) / den))
    cx = ax + s * ex
    cy = ay + s * ey
    if cx * cx + cy * cy > max_range * max_range:
        return
    pa = math.atan2(ay, ax)
    delta = _wrap(math.atan2(by, bx) - pa)
    lo_a = min(pa, pa + delta)
    hi_a = max(pa, pa + delta)
    for shift in range(-1, 2):
        lo, hi = _window(lo_a, hi_a, shift, amin, inc, beams)
        for j in range(lo, hi + 1):
            t = _ray_segment(cos_t[j], sin_t[j], ax, ay, ex, ey)
            if t < out[j]:
                out[j] = t


@njit(cache=True, inline="always", error_model="numpy")
def _faces(segs: np.ndarray, s: int, sx: float, sy: float, orient: float) -> bool:
    """Whether polygon edge s (shifted by (sx, sy) into lidar-origin coordinates) faces the origin."""
    ax = segs[s, 0] + sx
    ay = segs[s, 1] + sy
    ex = segs[s, 2] - segs[s, 0]
    ey = segs[s, 3] - segs[s, 1]
    side = ax * ey - ay * ex  # = cross(e, origin − a): < 0 when the origin is right of a → b
    return side * orient < 0.0  # right of a counter-clockwise edge (orient > 0) is outside


@njit(cache=True, inline="always", error_model="numpy")
def _cast_outline(
    row: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, segs: np.ndarray, s0: int, s1: int,
    convex: bool, dx: float, dy: float, ox: float, oy: float, cl: float, sl: float,
    amin: float, inc: float, max_range: float,
) -> None:
    """Min-update ``row`` with the beams that hit the world segments s0..s1 − 1 (a wall or a
    polygon's edges), moved by the obstacle offset (dx, dy), seen from the lidar at (ox, oy) whose
    frame is rotated by (cos, sin) = (cl, sl) from the world's."""
    # a convex polygon seen from outside is first hit on an edge facing the lidar: skip the back
    # edges (orientation from the signed area)
    cull = convex
    orient = 0.0
    front = 0
    if cull:
        for s in range(s0, s1):
            orient += segs[s, 0] * segs[s, 3] - segs[s, 2] * segs[s, 1]
        for s in range(s0, s1):
            if _faces(segs, s, dx - ox, dy - oy, orient):
                front += 1
        cull = front > 0
    for s in range(s0, s1):
        if cull and not _faces(segs, s, dx - ox, dy - oy, orient):
            continue
        wax = segs[s, 0] + dx - ox
        way = segs[s, 1] + dy - oy
        wbx = segs[s, 2] + dx - ox
        wby = segs[s, 3] + dy - oy
        _cast_segment(row, cos_t, sin_t, cl * wax + sl * way, -sl * wax + cl * way,
                      cl * wbx + sl * wby, -sl * wbx + cl * wby, amin, inc, max_range)


@njit(cache=True, inline="always", error_model="numpy")
def beam_range(
    t: float,
    base: np.uint64,
    beam: np.uint64,
    min_range: float,
    max_range: float,
    noise_sd_rel: float,
    dropout: float,
    normal_table: np.ndarray,
) -> float:
    """The range one beam reports for the true range t (the noise model every caster uses).

    One hash per beam, from the scan's ``base`` and the beam's index: 32 bits decide the dropout,
    32 bits the Gaussian range noise of ``noise_sd_rel`` · t (inverse-CDF table); outside
    [min_range, max_range] the beam reports inf.
    """
    if t > max_range:
        return np.inf
    h = mix64(base + beam * _GOLDEN)
    if _unit32(h >> _S32) < dropout:
        return np.inf
    if noise_sd_rel > 0.0:
        x = _unit32(h & _LO32) * _NORMAL_CELLS
        c = int(x)
        z = normal_table[c] + (x - c) * (normal_table[c + 1] - normal_table[c])
        t = t + noise_sd_rel * t * z
    return np.inf if (t < min_range or t > max_range) else t


@njit(cache=True, inline="always", error_model="numpy")
def measure_row(
    row: np.ndarray,
    seed: np.uint64,
    step: np.uint64,
    robot: int,
    min_range: float,
    max_range: float,
    noise_sd_rel: float,
    dropout: float,
    normal_table: np.ndarray,
) -> None:
    """What robot ``robot``'s lidar reports for the true ranges ``row`` (beams,) in m, in place.

    Noise-free: readings outside [min_range, max_range] become inf. Otherwise every beam goes
    through :func:`beam_range`, its hash keyed by the episode's ``seed``, the scan counter ``step``
    and the beam's index among all robots' beams.
    """
    beams = row.shape[0]
    if not (noise_sd_rel > 0.0 or dropout > 0.0):
        for j in range(beams):
            t = row[j]
            if t < min_range or t > max_range:
                row[j] = np.inf
        return
    base = mix64(seed ^ mix64(step * _GOLDEN + _GOLDEN))
    row0 = np.uint64(robot * beams + 1)
    for j in range(beams):
        row[j] = beam_range(
            row[j], base, row0 + np.uint64(j), min_range, max_range, noise_sd_rel, dropout, normal_table
        )


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def _scan_kernel(
    kinds: np.ndarray,
    circles: np.ndarray,
    segs: np.ndarray,
    seg_range: np.ndarray,
    offsets: np.ndarray,
    positions: np.ndarray,
    headings: np.ndarray,
    cos_t: np.ndarray,
    sin_t: np.ndarray,
    mount_x: float,
    mount_y: float,
    mount_yaw: float,
    amin: float,
    inc: float,
    min_range: float,
    max_range: float,
    shroud_r: float,
    noise_sd_rel: float,
    dropout: float,
    seeds: np.ndarray,
    step: np.uint64,
    normal_table: np.ndarray,
    out: np.ndarray,
) -> None:
    """Every robot's scan of every episode into ``out`` (B, N, beams), parallel over both (:func:`scan`)."""
    B = positions.shape[0]
    N = positions.shape[1]
    K = kinds.shape[0]
    for q in prange(B * N):
        b = q // N
        i = q % N
        row = out[b, i]
        row[:] = np.inf
        yaw = headings[b, i]
        cy = math.cos(yaw)
        sy = math.sin(yaw)
        # lidar origin in the world and the world → lidar-frame rotation
        ox = positions[b, i, 0] + cy * mount_x - sy * mount_y
        oy = positions[b, i, 1] + sy * mount_x + cy * mount_y
        lyaw = yaw + mount_yaw
        cl = math.cos(lyaw)
        sl = math.sin(lyaw)
        for k in range(K):
            dx = offsets[b, k, 0]
            dy = offsets[b, k, 1]
            if kinds[k] == KIND_CIRCLE:
                wx = circles[k, 0] + dx - ox
                wy = circles[k, 1] + dy - oy
                _cast_circle(row, cos_t, sin_t, cl * wx + sl * wy, -sl * wx + cl * wy, circles[k, 2],
                             amin, inc, max_range)
            else:
                _cast_outline(row, cos_t, sin_t, segs, seg_range[k, 0], seg_range[k, 1],
                              kinds[k] == KIND_POLYGON, dx, dy, ox, oy, cl, sl, amin, inc, max_range)
        if shroud_r > 0.0:
            for m in range(N):
                if m == i:
                    continue
                wx = positions[b, m, 0] - ox
                wy = positions[b, m, 1] - oy
                _cast_circle(row, cos_t, sin_t, cl * wx + sl * wy, -sl * wx + cl * wy, shroud_r,
                             amin, inc, max_range)
        measure_row(row, seeds[b], step, i, min_range, max_range, noise_sd_rel, dropout, normal_table)


def episode_seeds(rng: np.random.Generator, episodes: int) -> np.ndarray:
    """(episodes,) uint64 noise seeds drawn from ``rng`` (one per episode, fixed for the run)."""
    return rng.integers(0, np.iinfo(np.int64).max, size=episodes, dtype=np.int64).astype(np.uint64)


def scan(
    kinds: np.ndarray,
    circles: np.ndarray,
    segments: np.ndarray,
    seg_range: np.ndarray,
    positions: np.ndarray,
    headings: np.ndarray | None = None,
    offsets: np.ndarray | None = None,
    cfg: LidarConfig | None = None,
    rng: np.random.Generator | None = None,
    seeds: np.ndarray | None = None,
    step: int = 0,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Simulated lidar scans of every robot in every episode.

    Args:
        kinds, circles, segments, seg_range: the world arrays (see :class:`omniform.world.world.World`).
        positions: (B, N, 2) robot positions in the world in m (also the shroud centres).
        headings: (B, N) robot yaw in rad; zero when omitted.
        offsets: (K, 2) obstacle displacements at the current time (same for every episode) or
            (B, K, 2) per episode; zero when omitted.
        cfg: the lidar; :class:`LidarConfig` defaults when omitted.
        rng: draws the per-episode noise seeds for this call when ``seeds`` is not given
            (consumes ``rng``, so successive calls differ and a seeded generator reproduces them).
        seeds: (B,) integer per-episode noise seeds; together with ``step`` they fix the noise, so
            the batch simulator passes the same seeds every call and increments ``step``.
        step: scan counter mixed into the noise with ``seeds``.
        out: optional (B, N, beams) float64 output buffer.

    Returns:
        (B, N, beams) ranges in m, ``inf`` for no return; beam ``j`` at
        ``cfg.first_angle + j * cfg.angle_increment`` in the lidar frame.

    Without ``rng`` and ``seeds`` a noisy lidar uses fresh OS entropy (not reproducible).
    """
    cfg = LidarConfig() if cfg is None else cfg
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[2] != 2:
        raise ValueError(f"positions must be (B, N, 2), got shape {pos.shape}")
    B, N = pos.shape[:2]
    # copies, always writable: a broadcast view that needs no copy (B = 1) is read-only, which numba
    # compiles as another signature (a first run of two episodes compiled for 11 s after a warm-up
    # of one)
    hd = np.zeros((B, N)) if headings is None else np.broadcast_to(
        np.asarray(headings, dtype=np.float64), (B, N)).copy()
    kinds_a = np.ascontiguousarray(kinds, dtype=np.int64)
    K = kinds_a.shape[0]
    circ = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    segs = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 4)
    sr = np.ascontiguousarray(seg_range, dtype=np.int64).reshape(-1, 2)
    if circ.shape[0] != K or sr.shape[0] != K:
        raise ValueError(f"circles {circ.shape} and seg_range {sr.shape} must have K={K} rows")
    if offsets is None:
        off = np.zeros((B, K, 2))
    else:
        o = np.asarray(offsets, dtype=np.float64)
        if o.ndim == 2:
            o = o[None]
        if o.shape[1:] != (K, 2) or o.shape[0] not in (1, B):
            raise ValueError(
                f"offsets must be (K, 2) or (B, K, 2) with K={K}, B={B}; got {np.shape(offsets)}")
        off = np.broadcast_to(o, (B, K, 2)).copy()
    if seeds is not None:
        sd = np.asarray(seeds).astype(np.uint64).reshape(-1)
        if sd.shape[0] != B:
            raise ValueError(f"seeds must have one entry per episode ({B}), got {sd.shape[0]}")
    else:
        gen = rng if rng is not None else np.random.default_rng()
        sd = episode_seeds(gen, B)
    res = np.empty((B, N, cfg.beams)) if out is None else out
    if res.shape != (B, N, cfg.beams) or res.dtype != np.float64:
        raise ValueError(f"out must be float64 {(B, N, cfg.beams)}, got {res.dtype} {res.shape}")
    ang = beam_angles(cfg)
    _scan_kernel(
        kinds_a, circ, segs, sr, off, pos, hd,
        np.cos(ang), np.sin(ang),
        float(cfg.mount_offset[0]), float(cfg.mount_offset[1]), float(cfg.mount_yaw),
        cfg.first_angle, cfg.angle_increment, float(cfg.min_range), float(cfg.max_range),
        float(cfg.shroud_radius), float(cfg.noise_sd_rel), float(cfg.dropout),
        np.ascontiguousarray(sd), np.uint64(step), NORMAL_TABLE, res,
    )
    return res


def scan_world(
    world: object,
    positions: np.ndarray,
    headings: np.ndarray | None = None,
    time: float | None = None,
    cfg: LidarConfig | None = None,
    rng: np.random.Generator | None = None,
    seeds: np.ndarray | None = None,
    step: int = 0,
) -> np.ndarray:
    """:func:`scan` for a :class:`omniform.world.world.World`, its moving obstacles placed at ``time`` s."""
    offsets = None
    if time is not None and world.n_obstacles:  # type: ignore[attr-defined]
        offsets = world.offsets(np.array([time]))[0]  # type: ignore[attr-defined]
    return scan(
        world.kinds, world.circles, world.segments, world.seg_range,  # type: ignore[attr-defined]
        positions, headings=headings, offsets=offsets, cfg=cfg, rng=rng, seeds=seeds, step=step,
    )
