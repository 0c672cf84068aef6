"""The communication model's keys (scenario section ``comms``; docs/comms.md).

Every control step each robot broadcasts one message (its ζ, its centroid estimate and, with the
DWA, its last DWA velocity); every directed link between graph neighbours delivers or drops it on
its own, with its own delay. Absent (or every number zero and no failures) the simulators deliver
every message at once, as before. Units: seconds, messages.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from .common import Int, Num, StrictModel, fmt_num, problems

#: ``max_age`` when the scenario does not set it (s)
DEFAULT_MAX_AGE = 0.5


class FailureConfig(StrictModel):
    """One robot that dies (an item of ``comms.failures``)."""

    robot: Int = Field(ge=0, description="The robot's index (from 0). Required.")
    at: Num = Field(
        ge=0,
        description="Time (s) from which it stops: zero command, it stays where it halts as a static "
        "obstacle, and it sends nothing. Required.",
    )


class CommsConfig(StrictModel):
    """Loss, delay and robot failures on the links between graph neighbours (scenario key ``comms``)."""

    loss: Num = Field(
        default=0.0,
        ge=0,
        lt=1,
        description="Stationary probability that a message on a directed link is lost (in [0, 1)); "
        "default 0.",
    )
    burst: Num | None = Field(
        default=None,
        ge=1,
        description="Mean length of a run of lost messages (messages, >= 1): the Gilbert-Elliott "
        "two-state chain per link (good: delivered, bad: lost) with P(bad->good) = 1/burst and "
        "P(good->bad) = loss/(burst (1 - loss)); needs burst >= loss/(1 - loss). Default null = "
        "independent (Bernoulli) losses, whose mean run is 1/(1 - loss).",
    )
    delay: Num = Field(
        default=0.0,
        ge=0,
        description="Transport delay (s): a message sent at t is usable from t + delay + jitter "
        "sample, at the first control step at or after that time; default 0.",
    )
    jitter: Num = Field(
        default=0.0,
        ge=0,
        description="Extra delay per message, uniform in [0, jitter] (s); messages may arrive out of "
        "order, the newest sent wins; default 0.",
    )
    max_age: Num | None = Field(
        default=None,
        gt=0,
        description=f"A link whose newest message is older than this (s) counts as lost: the "
        f"neighbour is treated as unseen (formation weight 0, as a neighbour the lidar misses); must "
        f"exceed delay + jitter; default null = {fmt_num(DEFAULT_MAX_AGE)} s.",
    )
    failures: list[FailureConfig] = Field(
        default_factory=list,
        description="Robots that die during the run ([{robot: i, at: t}, ...]); default none.",
    )
    rewire_hold: Num = Field(
        default=1.0,
        ge=0,
        description="Time (s) the whole team holds still (zero command, controller state frozen) "
        "when it declares a teammate dead and rewires the graph, before it carries on; default 1.",
    )

    @property
    def enabled(self) -> bool:
        """Whether the model changes anything (else every message arrives at once, as before)."""
        return bool(self.loss or self.delay or self.jitter or self.failures or self.burst is not None)

    @property
    def age_limit(self) -> float:
        """``max_age`` with its default (s)."""
        return DEFAULT_MAX_AGE if self.max_age is None else float(self.max_age)

    @model_validator(mode="after")
    def _consistent(self) -> CommsConfig:
        found = []
        if self.burst is not None and self.loss > 0 and self.burst < self.loss / (1 - self.loss):
            found.append(
                (
                    "burst",
                    f"a mean burst of {fmt_num(self.burst)} messages cannot give a loss rate of "
                    f"{fmt_num(self.loss)}: it needs burst >= loss/(1 - loss) = "
                    f"{fmt_num(self.loss / (1 - self.loss))}",
                )
            )
        if self.age_limit <= self.delay + self.jitter:
            found.append(
                (
                    "max_age",
                    f"{fmt_num(self.age_limit)} s is not more than delay + jitter = "
                    f"{fmt_num(self.delay + self.jitter)} s: every message would be too old on arrival",
                )
            )
        seen: dict[int, int] = {}
        for k, f in enumerate(self.failures):
            if f.robot in seen:
                found.append(
                    (f"failures[{k}].robot", f"robot {f.robot} already fails in failures[{seen[f.robot]}]")
                )
            seen[f.robot] = k
        if found:
            raise problems(found)
        return self
