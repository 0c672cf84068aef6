"""The teammates' broadcast odometry as the lidar sensing hears it, through the ``comms`` model.

With ``perception.broadcast_motion`` every robot tells the others its odometry; the lidar sensing
uses each teammate's displacement since the last scan to move its track between scans and to
identify it in the next scan (:mod:`~omniform.simulation.sensors.lidar_sensing`). Without a
``comms`` section the message arrives at once, every step. With one it is a message like the
others (docs/comms.md): each directed link (receiver i, teammate j) loses it (Bernoulli or
Gilbert–Elliott) and delays it by ``delay`` + U·``jitter`` on its own (``comms.channel``, a
separate stream from the control messages' links), the receiver keeps the newest that arrived, and
uses it while it is at most ``max_age`` old.

What the receiver can compute is a displacement between two of the teammate's messages: the one
it held at the last scan (the *anchor*) and the one it holds now. That is the teammate's true
displacement over a window shifted by the messages' ages (the delay); when either end is missing
or stale the displacement is taken as zero, which is what the sensing does with
``broadcast_motion`` off (the teammate is looked for where the scan saw it). A dead robot
(``comms.failures``) sends nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from omniform.comms import channel as C  # noqa: N812

__all__ = ["OdometryRelay"]

#: keeps the odometry links' loss and jitter draws apart from the control links' of the same seed
_TAG = 0x6F646F6D


@njit(cache=True, nogil=True)
def _relay_step(
    step: int, pos: np.ndarray, act: np.ndarray, fail_step: np.ndarray, others: np.ndarray,
    seeds: np.ndarray, cprm: np.ndarray, chan: tuple[np.ndarray, ...], anchor: np.ndarray,
    anchor_ok: np.ndarray, told: np.ndarray, at_scan: bool,
) -> None:
    """One step of every odometry link of the active episodes, then ``told`` (B, N, T, 2): held
    minus anchor where both are fresh, else 0; at a scan the held message becomes the anchor
    (after ``told`` was written: it is the displacement since the previous scan)."""
    ring_msg, ring_sent, ring_due, held, held_sent, bad, stats = chan
    B, N, T = pos.shape[0], pos.shape[1], others.shape[1]
    for b in range(B):
        if not act[b]:
            continue
        ch = (ring_msg[b], ring_sent[b], ring_due[b], held[b], held_sent[b], bad[b], stats[b])
        seed = int(seeds[b])
        for i in range(N):
            for r in range(T):
                j = others[i, r]
                if step < fail_step[j]:
                    C.transmit(step, i, r, j, pos[b], ch, cprm, seed)
                C.deliver(step, i, r, ch)
                ok = C.fresh(step, i, r, ch, cprm)
                if ok and anchor_ok[b, i, r]:
                    told[b, i, r, 0] = held[b, i, r, 0] - anchor[b, i, r, 0]
                    told[b, i, r, 1] = held[b, i, r, 1] - anchor[b, i, r, 1]
                else:
                    told[b, i, r, 0] = 0.0
                    told[b, i, r, 1] = 0.0
                if at_scan:
                    anchor[b, i, r, 0] = held[b, i, r, 0]
                    anchor[b, i, r, 1] = held[b, i, r, 1]
                    anchor_ok[b, i, r] = ok


class OdometryRelay:
    """The odometry links of B episodes of N robots (module docstring).

    Args:
        episodes, others: B and the (N, T) table of every other robot (T = N − 1, the tracks'
            order); cprm: the channel parameters (``comms.plan.comms_params``, comms on);
            fail_step: (N,) the step from which each robot is dead; seeds: (B,) the episodes' seeds.

    Attributes:
        told: (B, N, T, 2) world displacement of teammate ``others[i, r]`` as robot i last
            computed it (:meth:`step`).
    """

    def __init__(
        self, episodes: int, others: np.ndarray, cprm: np.ndarray, fail_step: np.ndarray, seeds: np.ndarray
    ):
        n, t = others.shape
        one = C.new_channel(n, t, 2, cprm)
        self.chan = tuple(np.ascontiguousarray(np.repeat(a[None], episodes, axis=0)) for a in one)
        self.others = np.ascontiguousarray(others, dtype=np.int64)
        self.cprm = cprm
        self.fail_step = np.ascontiguousarray(fail_step, dtype=np.int64)
        self.seeds = np.array([(int(s) ^ _TAG) & 0x7FFFFFFFFFFFFFFF for s in seeds], dtype=np.int64)
        self.anchor = np.zeros((episodes, n, t, 2))
        self.anchor_ok = np.zeros((episodes, n, t), dtype=np.bool_)
        self.told = np.zeros((episodes, n, t, 2))

    def step(self, step: int, pos: np.ndarray, act: np.ndarray, at_scan: bool) -> np.ndarray:
        """Send every live robot's position ``pos`` (B, N, 2) of control step ``step`` on its links,
        deliver what is due, and return :attr:`told`; ``at_scan``: a scan is taken this step."""
        _relay_step(
            int(step), np.ascontiguousarray(pos, dtype=np.float64), np.ascontiguousarray(act, dtype=np.bool_),
            self.fail_step, self.others, self.seeds, self.cprm, self.chan, self.anchor, self.anchor_ok,
            self.told, bool(at_scan),
        )
        return self.told

    def episode_extras(self, b: int) -> dict[str, object]:
        """Episode b's odometry-link counters for the run summary."""
        sent, lost = (float(x) for x in self.chan[6][b][: C.N_LOST + 1])
        return {
            "odometry_messages_sent": int(sent),
            "odometry_messages_lost": int(lost),
        }
