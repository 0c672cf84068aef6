"""omniform.control.safety: the safety filter on every command (docs/safety.md).

Each robot, from its local information only, replaces its law's command by the closest command
that keeps a braking-distance barrier to every obstacle point and teammate it senses and stays
within the actuator's speed and acceleration limits: :func:`.filter.safe_command`, one compiled
per-robot function with the table conventions of the laws' per-robot steps. :mod:`.barrier` holds
the barrier functions, :mod:`.tracking` the velocity estimates of what the robot senses (its state
row), :mod:`.qp` the exact 2-D QP, :mod:`.params` the parameter vector from
``controller.safety``.
"""
