"""visualization_msgs/MarkerArray of the bridge's world, for RViz or Foxglove (fixed frame ``world``).

Namespaces: ``obstacles`` (cylinders for circles, line strips for polygons and walls), ``safe``
(the safe circles: every obstacle's outline grown by ``controller.safe_distance``, where avoidance
starts), ``robots`` (body discs, or shroud discs for point robots), ``edges`` (the formation graph
between the robots' true positions), ``goal`` (the final goal with its tolerance, and the waypoint
path) and ``scans`` (each robot's lidar returns as points in the world frame, so scans show without
TF).
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from omniform.deploy.ros2.bridge_sim import BridgeSim
from omniform.deploy.ros2.msgs import point, stamp
from omniform.perception import beam_angles
from omniform.world.geometry import KIND_CIRCLE, KIND_POLYGON

__all__ = ["world_markers"]

WORLD = "world"
_CIRCLE_POINTS = 48


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _marker(ns: str, mid: int, kind: int, t: float, color: ColorRGBA, lifetime: float) -> Marker:
    m = Marker()
    m.header.frame_id = WORLD
    m.header.stamp = stamp(t)
    m.ns = ns
    m.id = mid
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = color
    m.lifetime = Duration(sec=int(lifetime), nanosec=int((lifetime % 1.0) * 1e9))
    return m


def _ring(cx: float, cy: float, r: float) -> list:
    a = np.linspace(0.0, 2.0 * math.pi, _CIRCLE_POINTS + 1)
    return [point(cx + r * math.cos(x), cy + r * math.sin(x), 0.01) for x in a]


def _offset_chain(segs: np.ndarray, grow: float) -> list:
    """Outline of a polyline grown by ``grow``: the boundary of its Minkowski sum with a disc (sampled)."""
    a, b = segs[:, None, :2], segs[:, None, 2:]
    arr = (a + np.linspace(0.0, 1.0, 9)[None, :, None] * (b - a)).reshape(-1, 2)  # 9 points a segment
    ang = np.linspace(0.0, 2.0 * math.pi, 33)[:-1]
    ring = arr[:, None, :] + grow * np.stack([np.cos(ang), np.sin(ang)], axis=1)[None]
    cand = ring.reshape(-1, 2)
    # keep the candidate points that are (nearly) exactly `grow` away from the chain: the outline
    d = np.full(len(cand), np.inf)
    for x0, y0, x1, y1 in segs:
        e = np.array([x1 - x0, y1 - y0])
        den = float(e @ e) or 1.0
        s = np.clip(((cand - [x0, y0]) @ e) / den, 0.0, 1.0)
        q = np.array([x0, y0]) + s[:, None] * e
        d = np.minimum(d, np.hypot(*(cand - q).T))
    keep = cand[d >= grow - 1e-6]
    return [point(x, y, 0.01) for x, y in keep]


def world_markers(sim: BridgeSim, scans: np.ndarray | None = None, lifetime: float = 1.0) -> MarkerArray:
    """The bridge's MarkerArray now (``scans``: (N, beams) latest ranges, optional)."""
    t = sim.t
    w = sim.world
    off = sim.obstacle_offsets()
    safe = float(sim.scenario.controller.safe_distance)
    out = MarkerArray()
    ms = out.markers
    for k in range(w.n_obstacles):
        ox, oy = off[k]
        if w.kinds[k] == KIND_CIRCLE:
            cx, cy, r = w.circles[k]
            m = _marker("obstacles", k, Marker.CYLINDER, t, _color(0.5, 0.5, 0.5), lifetime)
            m.pose.position = point(cx + ox, cy + oy, 0.25)
            m.scale.x = m.scale.y = 2.0 * float(r)
            m.scale.z = 0.5
            ms.append(m)
            s = _marker("safe", k, Marker.LINE_STRIP, t, _color(1.0, 0.6, 0.0, 0.8), lifetime)
            s.scale.x = 0.02
            s.points = _ring(cx + ox, cy + oy, float(r) + safe)
            ms.append(s)
        else:
            a, b = w.seg_range[k]
            segs = w.segments[a:b] + np.array([ox, oy, ox, oy])
            m = _marker("obstacles", k, Marker.LINE_STRIP, t, _color(0.3, 0.3, 0.3), lifetime)
            m.scale.x = 0.05
            m.points = [point(x0, y0, 0.02) for x0, y0, _, _ in segs] + [
                point(segs[-1, 2], segs[-1, 3], 0.02)
            ]
            if w.kinds[k] == KIND_POLYGON:
                m.points.append(point(segs[0, 0], segs[0, 1], 0.02))
            ms.append(m)
            s = _marker("safe", k, Marker.POINTS, t, _color(1.0, 0.6, 0.0, 0.8), lifetime)
            s.scale.x = s.scale.y = 0.03
            s.points = _offset_chain(segs, safe)
            ms.append(s)
    body = sim.radius if sim.radius > 0 else sim.lidar.shroud_radius
    p = sim.position
    for i in range(sim.n):
        m = _marker("robots", i, Marker.CYLINDER, t, _color(0.1, 0.4, 0.9, 0.9), lifetime)
        m.pose.position = point(p[i, 0], p[i, 1], 0.1)
        m.scale.x = m.scale.y = 2.0 * body
        m.scale.z = 0.2
        ms.append(m)
    e = _marker("edges", 0, Marker.LINE_LIST, t, _color(0.1, 0.8, 0.2), lifetime)
    e.scale.x = 0.02
    for i, j in sim.edges:
        e.points += [point(p[i, 0], p[i, 1], 0.2), point(p[j, 0], p[j, 1], 0.2)]
    ms.append(e)
    gx, gy = sim.goal_path[-1]
    g = _marker("goal", 0, Marker.CYLINDER, t, _color(0.9, 0.1, 0.1, 0.4), lifetime)
    g.pose.position = point(gx, gy, 0.01)
    g.scale.x = g.scale.y = 2.0 * float(sim.scenario.goal.tolerance)
    g.scale.z = 0.02
    ms.append(g)
    if len(sim.goal_path) > 1:
        path = _marker("goal", 1, Marker.LINE_STRIP, t, _color(0.9, 0.1, 0.1, 0.8), lifetime)
        path.scale.x = 0.02
        path.points = [point(x, y, 0.01) for x, y in sim.goal_path]
        ms.append(path)
    if scans is not None:
        cfg = sim.lidar
        ang = beam_angles(cfg, body_frame=True)
        for i in range(sim.n):
            r = scans[i]
            ok = np.isfinite(r)
            yaw = sim.yaw[i]
            c, s_ = math.cos(yaw), math.sin(yaw)
            mx, my = cfg.mount_offset
            lx = mx + r[ok] * np.cos(ang[ok])
            ly = my + r[ok] * np.sin(ang[ok])
            wx = p[i, 0] + c * lx - s_ * ly
            wy = p[i, 1] + s_ * lx + c * ly
            m = _marker("scans", i, Marker.POINTS, t, _color(1.0, 0.0, 1.0, 0.7), lifetime)
            m.scale.x = m.scale.y = 0.03
            m.points = [point(x, y, 0.15) for x, y in zip(wx, wy, strict=True)]
            ms.append(m)
    return out
