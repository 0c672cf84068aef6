"""Moving obstacles: displacement over time along a constant velocity or a waypoint path."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def polyline_point(path: np.ndarray, s: np.ndarray | float, loop: bool = False) -> np.ndarray:
    """Point at arc length ``s`` along a polyline.

    Args:
        path: (W, 2) vertices; with ``loop`` the last vertex connects back to the first.
        s: arc length(s) in m, any shape; clamped to the path's ends unless ``loop``.

    Returns:
        (..., 2) points, ``s``'s shape plus a last axis of 2.
    """
    pts = np.asarray(path, dtype=np.float64)
    if loop:
        pts = np.vstack([pts, pts[:1]])
    s_arr = np.asarray(s, dtype=np.float64)
    if len(pts) == 1:
        return np.broadcast_to(pts[0], (*s_arr.shape, 2)).copy()
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    total = cum[-1]
    if total <= 0.0:
        return np.broadcast_to(pts[0], (*s_arr.shape, 2)).copy()
    s_arr = np.mod(s_arr, total) if loop else np.clip(s_arr, 0.0, total)
    idx = np.clip(np.searchsorted(cum, s_arr, side="right") - 1, 0, len(lengths) - 1)
    frac = np.where(lengths[idx] > 0, (s_arr - cum[idx]) / np.where(lengths[idx] > 0, lengths[idx], 1.0), 0.0)
    return pts[idx] + frac[..., None] * seg[idx]


def motion_offsets(reference: np.ndarray, motion: Mapping | None, times: np.ndarray) -> np.ndarray:
    """Displacement of one obstacle at each time.

    Args:
        reference: (2,) the obstacle's reference point (circle centre, polygon vertex mean, segment
            midpoint) at t = 0.
        motion: ``None`` (static), ``{"velocity": [vx, vy]}`` or
            ``{"waypoints": [[x, y], ...], "speed": v, "loop": bool}``; waypoints are where the reference
            point goes, starting from where it is at t = 0 (with ``loop`` it returns there).
        times: (T,) times in s.

    Returns:
        (T, 2) displacement in m.
    """
    t = np.asarray(times, dtype=np.float64)
    if not motion:
        return np.zeros((len(t), 2))
    if motion.get("velocity") is not None:
        return t[:, None] * np.asarray(motion["velocity"], dtype=np.float64)[None, :]
    path = np.vstack(
        [np.asarray(reference, dtype=np.float64)[None, :], np.asarray(motion["waypoints"], float)]
    )
    pos = polyline_point(path, float(motion["speed"]) * t, loop=bool(motion.get("loop", False)))
    return pos - np.asarray(reference, dtype=np.float64)[None, :]
