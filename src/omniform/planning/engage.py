"""Whether the global planner engages (``planning.enabled``: true | false | auto): the one place that decides.

Every engine and controller asks :func:`planning_engaged`; :func:`resolve_planning` writes the answer
into the scenario once (``run_batch`` does, before compiling), so what runs and what the run summary
reports (:func:`decide` → ``planning`` key) cannot disagree.

``auto`` (the default) decides once, at scenario compile time, on the world's static obstacles (the
map the planner of ``enabled: true`` plans on):

1. the straight reference — the start centroid, then the goal points in order — is **free** when its
   least distance to every static obstacle exceeds the formation footprint (the C-space of the
   planner, Fig. 4.4, measured exactly along the polyline rather than on its grid): the reactive
   controller runs alone, exactly as with ``enabled: false`` (same arrays, same trajectories);
2. the line is **blocked** and the planner (the footprint C-space) finds a path: planning engages;
   where a path that also keeps ``controller.safe_distance`` more clearance is at most
   :data:`DETOUR` times as long, it is planned with that margin (added to ``planning.margin``), so
   the reactive avoidance term is not pushing the formation all along a path that grazes the
   obstacles; else the footprint's path (through a doorway rather than around its wall);
   — unless the formation can **squeeze** through an opening on a path at most 1/:data:`DETOUR`
   as long as the footprint's (or when the footprint has none): rotating and scaling down along
   the way (``planning.squeeze``); planning engages with that schedule (reason ``squeeze``);
3. blocked and no path for the footprint disc, but one for a single robot body: the formation can
   only pass by deforming (a field of posts between the robots, a gap it squeezes through), which
   the reactive controller does and a disc planner cannot; it runs alone, with a warning;
4. no path even for one body: planning engages, so the episode ends as ``unreachable`` with the
   planner's warning, as with ``enabled: true``.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass

import numpy as np

from omniform.config import Scenario
from omniform.config.limits import MAX_PLAN_CELLS
from omniform.world.geometry import signed_distances
from omniform.world.world import World

log = logging.getLogger("omniform.planning")

#: the longest path, as a multiple of the footprint's own, that auto accepts to keep the avoidance
#: radius clear as well
DETOUR = 1.25

#: why the planner engaged or not (the run summary's ``planning.reason``)
REASONS = (
    "enabled", "disabled", "line free", "line blocked", "squeeze", "deform", "unreachable", "grid too large"
)


@dataclass(frozen=True)
class PlanningDecision:
    """What ``planning.enabled`` came to for one scenario.

    Attributes:
        engaged: the global planner supplies the reference (reactive) / the path (DWA).
        reason: one of :data:`REASONS`.
        line_clearance: least distance (m) of the straight reference to a static obstacle, inf
            without one; None when not measured (``enabled`` true or false).
        footprint: the C-space inflation the line was measured against (m); None when not measured.
        margin: what auto adds to ``planning.margin`` for the path (m): ``controller.safe_distance``
            when a path keeps that much more clearance, else 0.
        squeeze: the planned squeeze (``planning.squeeze.Squeeze.summary``) when the formation
            rotates and scales down through an opening (reason ``squeeze``), else None.
    """

    engaged: bool
    reason: str
    line_clearance: float | None = None
    footprint: float | None = None
    margin: float = 0.0
    squeeze: dict[str, object] | None = None

    def summary(self, setting: bool | str) -> dict[str, object]:
        """The run summary's ``planning`` object."""
        clear = self.line_clearance
        return {
            "enabled": setting,
            "engaged": self.engaged,
            "reason": self.reason,
            "line_clearance": None if clear is None or math.isinf(clear) else round(clear, 4),
            "footprint": None if self.footprint is None else round(self.footprint, 4),
            "margin": round(self.margin, 4),
            "squeeze": self.squeeze,
        }


def straight_clearance(world: World, points: np.ndarray, step: float) -> float:
    """Least distance (m) from the polyline ``points`` (P, 2) to the static obstacles of ``world``.

    Sampled every ``step`` m along each leg (ends included); inf when there is no static obstacle.
    """
    keep = ~world.moving
    if world.n_obstacles == 0 or not keep.any():
        return math.inf
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    samples = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        k = max(1, math.ceil(float(np.hypot(*(b - a))) / step))
        samples.append(a + np.linspace(0.0, 1.0, k + 1)[1:, None] * (b - a))
    sd = signed_distances(world, np.concatenate(samples))[..., keep]
    return float(sd.min())


def _world(scenario: Scenario) -> World:
    return World.from_obstacles([o.model_dump(by_alias=True) for o in scenario.world.obstacles])


def decide(scenario: Scenario, world: World | None = None) -> PlanningDecision:
    """The decision for ``scenario`` (module docstring); ``world`` defaults to the scenario's own."""
    setting = scenario.planning.enabled
    if setting is True:
        return PlanningDecision(True, "enabled")
    if setting is False:
        return PlanningDecision(False, "disabled")
    from omniform.planning.scenario import goal_points, inflation_radius, plan_reference, planning_frame

    w = _world(scenario) if world is None else world
    start = np.asarray(scenario.robots.start, dtype=float).mean(axis=0)
    line = np.vstack([start[None, :], goal_points(scenario)])
    foot = inflation_radius(scenario)
    res = float(scenario.planning.resolution)
    clear = straight_clearance(w, line, 0.5 * res)
    if clear > foot:
        return PlanningDecision(False, "line free", clear, foot)
    h, wd = planning_frame(scenario, w, start[None, :]).shape
    if h * wd > MAX_PLAN_CELLS:
        log.warning(
            "%s: the straight line to the goal is blocked for the formation, but the planning grid "
            "would have %d cells (at most %d): planning not engaged; set planning.resolution",
            scenario.name, h * wd, MAX_PLAN_CELLS,
        )  # fmt: skip
        return PlanningDecision(False, "grid too large", clear, foot)
    # the path keeps the robots out of the avoidance zone where that costs little (a path that
    # grazes the footprint lets the avoidance term push the formation all along it); else the
    # footprint's path (through a door rather than around the wall)
    tight = plan_reference(scenario, w, start)
    from omniform.planning.squeeze import prefer, squeeze_path

    sq = squeeze_path(scenario, w, start)
    if prefer(sq, None if tight is None else tight.length):
        assert sq is not None
        return PlanningDecision(True, "squeeze", clear, foot, squeeze=sq.summary())
    if tight is not None:
        avoid = float(scenario.controller.safe_distance)
        roomy = plan_reference(scenario, w, start, inflation=foot + avoid) if avoid > 0 else None
        if roomy is not None and roomy.length <= DETOUR * tight.length:
            return PlanningDecision(True, "line blocked", clear, foot, avoid)
        return PlanningDecision(True, "line blocked", clear, foot)
    body = max(float(scenario.robots.radius), 0.5 * res)
    if plan_reference(scenario, w, start, inflation=body) is not None:
        # the reactive law deforms; the DWA moves every robot to its slot of the footprint's plan
        what = (
            "the reactive controller runs without the planner" if scenario.controller.type != "dwa"
            else "the DWA keeps the formation's shape and will not pass (controller.type: reactive deforms)"
        )
        log.warning(
            "%s: no path for the formation footprint (%.2f m) from (%.2f, %.2f), but one for a single "
            "robot: the formation must deform to pass; %s",
            scenario.name, foot, float(start[0]), float(start[1]), what,
        )  # fmt: skip
        return PlanningDecision(False, "deform", clear, foot)
    return PlanningDecision(True, "unreachable", clear, foot)


def planning_engaged(scenario: Scenario, world: World | None = None) -> bool:
    """Whether the global planner runs for ``scenario`` (true/false as set; auto by :func:`decide`)."""
    setting = scenario.planning.enabled
    if isinstance(setting, bool):
        return setting
    return decide(scenario, world).engaged


def resolve_planning(scenario: Scenario, world: World | None = None) -> tuple[Scenario, PlanningDecision]:
    """``scenario`` with ``planning.enabled`` replaced by the decision (a bool) and the decision's
    margin added to ``planning.margin``, and the decision. A resolved scenario resolves to itself."""
    d = decide(scenario, world)
    if scenario.planning.enabled is d.engaged and d.margin == 0.0:
        return scenario, d
    p = scenario.planning
    p = p.model_copy(update={"enabled": d.engaged, "margin": float(p.margin) + d.margin})
    return scenario.model_copy(update={"planning": p}), d
