"""omniform: distributed formation control of omni-wheeled robots with dynamic obstacle avoidance.

Folders follow the architecture of SPEC §1: ``config`` (scenario files), ``world`` (obstacle
geometry), ``formation`` (graph and Laplacian), ``models`` (actuator profile, mecanum kinematics),
``control`` (the control laws, local information only), ``simulation`` (the batch engine),
``metrics`` (success and failure causes), ``experiments`` (run summaries), ``viz`` (figures) and
``cli`` (the ``omniform`` command).
"""

__version__ = "0.1.0"
