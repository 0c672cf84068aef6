"""A live view: one episode streamed to Foxglove over its WebSocket protocol while it runs.

:class:`LiveView` starts the ``foxglove-sdk`` WebSocket server (its own ``foxglove.Context``, so
nothing else of the process is streamed) and publishes, at a fixed wall-clock rate, what an
:class:`~omniform.simulation.stepper.EpisodeStepper` holds for one episode (fixed frame ``world``):

* ``/omniform/robots`` (``foxglove.SceneUpdate``): per robot ``robot/<i>`` its body disc, its safe
  circle (radius body + ``controller.safe_distance``: an obstacle boundary inside it turns the
  avoidance on) and its index; ``formation/edges`` the formation graph between the true positions;
* ``/omniform/obstacles`` (``SceneUpdate``): per obstacle ``obstacle/<k>`` its shape where it is now
  and its safe outline (the obstacle grown by ``safe_distance``, the thesis' "circle around the
  circles");
* ``/omniform/paths`` (``SceneUpdate``): ``path/<i>`` each robot's trail so far, ``reference`` the
  centroid reference path with ``reference/now`` its current point, ``goal`` the goal disc
  (tolerance) and the waypoints, ``plan`` the controller's global plan when it has one (DWA);
* ``/omniform/formation`` (JSON, schema :data:`FORMATION_SCHEMA`): sim time ``t`` (s), the formation
  error e_f now, its RMSE and maximum so far (m, SPEC §5), the least obstacle clearance and robot
  separation so far (m) and the outcome (``running`` until the episode ends); plot
  ``/omniform/formation.formation_error`` against ``/omniform/formation.t``.

Pacing: :meth:`LiveView.on_step` sleeps so that sim time runs ``speed`` times as fast as the wall
clock (``speed`` 0: as fast as it computes). See ``docs/live.md``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from omniform.core.types import STATUS_NAMES
from omniform.viz.scene import ObstacleDrawing, SceneDrawing, safe_outline

log = logging.getLogger("omniform.live")
#: wall seconds a connected client gets to receive the queued frames before the server stops
DRAIN = 1.0

__all__ = ["DEFAULT_PORT", "FORMATION_SCHEMA", "TOPICS", "LiveView", "LiveViewError"]

#: Foxglove's default WebSocket port (its "Open connection" dialog proposes it)
DEFAULT_PORT = 8765
FRAME = "world"
TOPICS = {
    "robots": "/omniform/robots",
    "obstacles": "/omniform/obstacles",
    "paths": "/omniform/paths",
    "formation": "/omniform/formation",
}
_NUMBER = {"type": ["number", "null"]}
#: JSON schema of the ``/omniform/formation`` messages (lengths in m, time in s)
FORMATION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "title": "omniform.Formation",
    "properties": {
        "t": {"type": "number"},
        "formation_error": {"type": "number"},
        "formation_rmse": {"type": "number"},
        "max_formation_error": {"type": "number"},
        "min_obstacle_clearance": _NUMBER,
        "min_robot_separation": _NUMBER,
        "outcome": {"type": "string"},
    },
}
MAX_TRAIL = 4000  # points per robot trail; beyond it every other point is dropped
_POINT_BODY = 0.05  # m, drawn body radius of point robots (robots.radius 0)


class LiveViewError(OSError):
    """The live view cannot start: ``foxglove-sdk`` is not installed, or the port is taken."""


def _sdk() -> Any:
    try:
        import foxglove
        import foxglove.channels
        import foxglove.messages
    except ImportError as exc:
        raise LiveViewError(
            "the live view needs the foxglove-sdk package: pip install 'omniform[live]' "
            f"(import failed: {exc})"
        ) from exc
    return foxglove


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class LiveView:
    """The Foxglove WebSocket server of one episode's live view.

    Args:
        scene: what to draw besides the robots (``experiments.outputs.scene_from_scenario``).
        port: TCP port (0: any free one, then see :attr:`port`); default 8765.
        host: address to listen on; default 127.0.0.1 (this machine only).
        speed: sim seconds per wall second for :meth:`on_step` (0: no pacing); default 1.
        rate: scene messages per wall second (Hz); default 30.
        wait: wall seconds :meth:`on_step` waits at the first step for a client to subscribe.

    Raises:
        LiveViewError: foxglove-sdk is missing, or the server cannot listen on ``host:port``.
    """

    def __init__(
        self,
        scene: SceneDrawing,
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        speed: float = 1.0,
        rate: float = 30.0,
        wait: float = 0.0,
    ) -> None:
        if not (math.isfinite(speed) and speed >= 0):
            raise ValueError(f"the live view's speed must be a number >= 0, got {speed!r}")
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"the live view's rate must be a number > 0, got {rate!r}")
        fx = _sdk()
        logging.getLogger("foxglove").setLevel(logging.WARNING)  # the view says where it listens
        self._fx = fx
        self.scene, self.speed, self.rate, self.wait = scene, float(speed), float(rate), float(wait)
        self.context = fx.Context()
        try:
            self.server = fx.start_server(name="omniform", host=host, port=port, context=self.context)
        except RuntimeError as exc:
            if "in use" in str(exc):
                raise LiveViewError(
                    f"live view: port {port} on {host} is in use (another live view or a Foxglove bridge?); "
                    "choose another with --live-port (0 picks a free one)"
                ) from exc
            raise LiveViewError(f"live view: cannot listen on {host}:{port}: {exc}") from exc
        ch = fx.channels
        self.channels = {
            "robots": ch.SceneUpdateChannel(TOPICS["robots"], context=self.context),
            "obstacles": ch.SceneUpdateChannel(TOPICS["obstacles"], context=self.context),
            "paths": ch.SceneUpdateChannel(TOPICS["paths"], context=self.context),
            "formation": fx.Channel(TOPICS["formation"], schema=FORMATION_SCHEMA, context=self.context),
        }
        self.host = host
        self.trails: list[list[tuple[float, float]]] = []
        self.published = 0
        self._wall0: float | None = None
        self._every = 1

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.port)

    @property
    def url(self) -> str:
        """The WebSocket address to open in Foxglove."""
        return f"ws://{self.host}:{self.port}"

    # --- driving -------------------------------------------------------------------------------

    def on_step(self, stepper: Any) -> None:
        """Publish every ``speed / rate`` sim seconds (and at the end), then wait for the wall clock.

        Called with the stepper after the start and after every step (``omniform.run(..., on_step=)``).
        """
        if self._wall0 is None:
            period = (self.speed if self.speed > 0 else 1.0) / self.rate
            self._every = max(1, round(period / stepper.dt))
            self._wait_for_client()
            self._wall0 = time.perf_counter()
        if stepper.step_index % self._every == 0 or stepper.done:
            self.publish(stepper)
        if self.speed > 0:
            ahead = self._wall0 + stepper.t / self.speed - time.perf_counter()
            if ahead > 0:
                time.sleep(ahead)

    def _wait_for_client(self) -> None:
        if self.wait <= 0:
            return
        log.info("live view: waiting up to %g s for a Foxglove client at %s", self.wait, self.url)
        end = time.perf_counter() + self.wait
        while time.perf_counter() < end and not self.channels["robots"].has_sinks():
            time.sleep(0.05)

    def close(self, hold: float = 0.0) -> None:
        """Keep serving the last scene for ``hold`` wall seconds, then stop the server; with a client
        connected at least :data:`DRAIN` s, so the frames queued for it (the final one with the
        episode's outcome) leave before the server stops (on a loaded machine the last frame was
        lost when the server stopped at once)."""
        if self.published and self.channels["robots"].has_sinks():
            hold = max(hold, DRAIN)
        if hold > 0:
            time.sleep(hold)
        self.server.stop()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- the messages --------------------------------------------------------------------------

    def publish(self, stepper: Any, episode: int = 0) -> None:
        """Publish episode ``episode`` of ``stepper`` now (all four topics)."""
        p = np.asarray(stepper.plant.position[episode], dtype=float)
        c = stepper.setup.compiled
        if len(self.trails) != len(p):
            self.trails = [[] for _ in range(len(p))]
        for trail, (x, y) in zip(self.trails, p, strict=True):
            trail.append((float(x), float(y)))
            if len(trail) > MAX_TRAIL:
                del trail[1:-1:2]
        m = self._fx.messages
        stamp = m.Timestamp.from_epoch_secs(time.time())
        offsets = np.asarray(c.offsets[min(stepper.step_index, len(c.offsets) - 1)], dtype=float)
        self.channels["robots"].log(m.SceneUpdate(entities=self._robots(p, stamp)))
        self.channels["obstacles"].log(m.SceneUpdate(entities=self._obstacles(offsets, stamp)))
        self.channels["paths"].log(m.SceneUpdate(entities=self._paths(stepper, episode, stamp)))
        self.channels["formation"].log(formation_message(stepper, episode))
        self.published += 1

    def _entity(self, eid: str, stamp: Any, **prims: Any) -> Any:
        return self._fx.messages.SceneEntity(timestamp=stamp, frame_id=FRAME, id=eid, **prims)

    def _line(self, pts: np.ndarray, color: tuple[float, ...], z: float, width: float, kind: str) -> Any:
        m = self._fx.messages
        return m.LinePrimitive(
            type=getattr(m.LinePrimitiveLineType, kind),
            thickness=width,
            points=[m.Point3(x=float(x), y=float(y), z=z) for x, y in np.asarray(pts).reshape(-1, 2)],
            color=_color(m, color),
        )

    def _strip(self, pts: np.ndarray, color: tuple[float, ...], z: float) -> Any:
        return self._line(pts, color, z, 0.02, "LineStrip")

    def _disc(self, x: float, y: float, r: float, height: float, color: tuple[float, ...]) -> Any:
        m = self._fx.messages
        return m.CylinderPrimitive(
            pose=_pose(m, x, y, height / 2),
            size=m.Vector3(x=2 * r, y=2 * r, z=height),
            bottom_scale=1.0,
            top_scale=1.0,
            color=_color(m, color),
        )

    def _robots(self, p: np.ndarray, stamp: Any) -> list[Any]:
        m = self._fx.messages
        sc = self.scene
        body = sc.robot_radius if sc.robot_radius > 0 else _POINT_BODY
        ring = _circle(sc.robot_radius + sc.safe_distance)
        out = []
        for i, (x, y) in enumerate(p):
            label = m.TextPrimitive(
                pose=_pose(m, x, y, 0.35), billboard=True, font_size=14.0, scale_invariant=True,
                color=_color(m, (1, 1, 1, 1)), text=str(i),
            )  # fmt: skip
            out.append(
                self._entity(
                    f"robot/{i}",
                    stamp,
                    cylinders=[self._disc(x, y, body, 0.2, (0.1, 0.4, 0.9, 0.9))],
                    lines=[self._strip(ring + np.array([x, y]), (1.0, 0.6, 0.0, 0.9), 0.02)],
                    texts=[label],
                )
            )
        e = sc.edges
        pairs = np.stack([p[e[:, 0]], p[e[:, 1]]], axis=1).reshape(-1, 2) if len(e) else np.zeros((0, 2))
        edges = self._line(pairs, (0.1, 0.8, 0.2, 1), 0.25, 0.03, "LineList")
        out.append(self._entity("formation/edges", stamp, lines=[edges]))
        return out

    def _obstacles(self, offsets: np.ndarray, stamp: Any) -> list[Any]:
        out = []
        for k, obs in enumerate(self.scene.obstacles):
            now = obs.translated(offsets[k]) if k < len(offsets) else obs
            prims = _obstacle_prims(self, now)
            if self.scene.safe_distance > 0:
                outline = safe_outline(now, self.scene.safe_distance)
                prims["lines"].append(self._strip(outline, (1.0, 0.2, 0.1, 0.8), 0.01))
            out.append(self._entity(f"obstacle/{k}", stamp, **prims))
        return out

    def _paths(self, stepper: Any, episode: int, stamp: Any) -> list[Any]:
        from omniform.control.reference import path_point

        out = [
            self._entity(f"path/{i}", stamp, lines=[self._strip(np.asarray(t), (0.3, 0.6, 1.0, 0.8), 0.02)])
            for i, t in enumerate(self.trails)
        ]
        # the episode's reference: the compiled one, or the planner's after it took over
        path, cum = stepper.refs.paths[episode], stepper.refs.cums[episode]
        ref = np.asarray(path, dtype=float)[:, :2]  # a squeeze's scale and rotation not drawn
        now = path_point(path, cum, float(stepper.ref_min()[episode]))
        m = self._fx.messages
        dot = m.SpherePrimitive(pose=_pose(m, now[0], now[1], 0.05), size=m.Vector3(x=0.1, y=0.1, z=0.1),
                                color=_color(m, (0.6, 0.2, 0.8, 1)))  # fmt: skip
        out.append(self._entity("reference", stamp, lines=[self._strip(ref, (0.6, 0.2, 0.8, 0.7), 0.01)]))
        out.append(self._entity("reference/now", stamp, spheres=[dot]))
        sc = self.scene
        gx, gy = sc.goal
        disc = self._disc(gx, gy, sc.goal_tolerance, 0.02, (0.9, 0.1, 0.1, 0.4))
        goal: dict[str, list[Any]] = {"cylinders": [disc]}
        if sc.waypoints is not None and len(sc.waypoints) > 1:
            goal["lines"] = [self._strip(sc.waypoints, (0.9, 0.1, 0.1, 0.8), 0.01)]
        out.append(self._entity("goal", stamp, **goal))
        ctrl = stepper.controller
        plan = ctrl.planned_path(episode) if ctrl is not None and hasattr(ctrl, "planned_path") else None
        if plan is not None and len(plan):
            line = self._strip(np.asarray(plan), (0.2, 0.2, 0.2, 0.8), 0.01)
            out.append(self._entity("plan", stamp, lines=[line]))
        return out


def formation_message(stepper: Any, episode: int = 0) -> dict[str, Any]:
    """The ``/omniform/formation`` message of episode ``episode`` now (:data:`FORMATION_SCHEMA`)."""
    from omniform.simulation import scoring as S  # noqa: N812

    sc = stepper.score[episode]
    samples = max(float(sc[S.M_SAMPLES]), 1.0)
    code = int(sc[S.M_STATUS])
    outcome = "running" if stepper.active[episode] else (STATUS_NAMES[code] or "success")
    return {
        "t": float(stepper.t),
        "formation_error": float(sc[S.M_EF_FINAL]),
        "formation_rmse": float(math.sqrt(sc[S.M_EF_SUMSQ] / samples)),
        "max_formation_error": float(sc[S.M_EF_MAX]),
        "min_obstacle_clearance": _finite(float(sc[S.M_MIN_CLEARANCE])),
        "min_robot_separation": _finite(float(sc[S.M_MIN_SEPARATION])),
        "outcome": outcome,
    }


def _obstacle_prims(view: LiveView, obs: ObstacleDrawing) -> dict[str, list[Any]]:
    """Shape primitives of one obstacle where it is now: a grey column for a circle, a line loop for
    a polygon, a line for a wall segment."""
    if obs.kind == "circle":
        x, y = obs.points[0]
        return {"cylinders": [view._disc(x, y, obs.radius, 0.5, (0.5, 0.5, 0.5, 1.0))], "lines": []}
    pts = obs.points if obs.kind == "segment" else np.vstack([obs.points, obs.points[:1]])
    return {"lines": [view._line(pts, (0.3, 0.3, 0.3, 1.0), 0.02, 0.05, "LineStrip")]}


def _circle(r: float, n: int = 48) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def _pose(m: Any, x: float, y: float, z: float) -> Any:
    return m.Pose(position=m.Vector3(x=float(x), y=float(y), z=float(z)), orientation=m.Quaternion(w=1.0))


def _color(m: Any, rgba: Sequence[float]) -> Any:
    r, g, b, a = rgba
    return m.Color(r=float(r), g=float(g), b=float(b), a=float(a))
