"""The Dynamic Window Approach for the formation centroid (eq. 3.12–3.14), written once as a
per-robot step.

* :mod:`.step` — the one per-robot step every backend calls: centroid estimate, formation term,
  robot push, the decision cadence and the decision, the command u_i = u_i^f + u_push + s·u_i^dwa;
* :mod:`.window` — the dynamic window's samples; :mod:`.rollout` — rollouts, eq. 3.12, the costs
  and the choice; :mod:`.costmap` — the local distance field; :mod:`.memory` — the obstacle memory
  ring; :mod:`.path` — progress, stops and the window along the reference; :mod:`.params` — the
  parameter vector;
* :mod:`.reference` — the reference paths and the global planner around the step (Python);
* :mod:`.batch` — the stepped engine's part (every (episode, robot) in parallel, one plan per
  episode); :mod:`.agent` — one robot's adapter (what the ROS 2 agent runs).
"""
