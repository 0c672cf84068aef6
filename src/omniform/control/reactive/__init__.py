"""The reactive law (eqs. 3.2–3.11): its terms (:mod:`.terms`), its one per-robot step
(:mod:`.step`), the stepped engine's batch part (:mod:`.batch`) and one robot's adapter
(:mod:`.agent`, what the ROS 2 agent runs). The fused kernel inlines the same step."""
