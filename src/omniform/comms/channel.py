"""The links between robots: loss, delay and the newest message per link, in compiled code.

Every control step each robot broadcasts one message of ``F`` floats (what the law broadcasts:
ζ, the centroid estimate, the DWA velocity). Each directed link (receiver i, its neighbour slot k,
sender ``nbr[i, k]``) delivers or drops that message on its own (eq. numbers: docs/comms.md):

* **loss**: independent (Bernoulli, probability ``loss``), or the Gilbert–Elliott chain per link —
  state bad = lost, P(good→bad) = loss / (burst (1 − loss)), P(bad→good) = 1 / burst — whose
  stationary loss rate is ``loss`` and whose mean run of lost messages is ``burst``;
* **delay**: a message sent at step s is usable from step s + ceil((delay + U·jitter) / dt), U
  uniform in [0, 1); it waits in the link's ring of ``L`` slots (L = ceil((delay + jitter)/dt) + 1,
  so a slot is free again before it is reused);
* **newest wins**: the receiver keeps, per link, the newest message (by send step) that arrived,
  with its send step; the link is *fresh* while that message is at most ``max_age`` old.

Random numbers are a counter-based hash of (episode seed, step, receiver, slot, stream): the same
seed gives the same losses whatever the order the links are stepped in, and no generator state
is shared between episodes run in parallel. Nothing here allocates: the tables are made once per
episode (:func:`new_channel`) and the functions are inlined into the engines' loops.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the parameter vector (``comms.compile.comms_params``)
(C_ON, C_LOSS, C_P_GB, C_P_BG, C_BURSTY, C_DELAY, C_JITTER, C_MAX_AGE, C_DT, C_HOLD, C_RING) = range(11)
C_SIZE = 11
# an episode's counters
(N_SENT, N_LOST, N_RUNS, N_STALE) = range(4)
STATS_SIZE = 4

_GOLD = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TAG = np.uint64(0x636F6D6D73)  # keeps the links' stream apart from the start draws of the same seed
# streams of one (step, link)
_LOSS, _JITTER = 1, 2


@njit(cache=True, inline="always")
def mix64(z: np.uint64) -> np.uint64:
    """splitmix64's finaliser (a bijection of 64-bit words with good avalanche)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def uniform(seed: int, step: int, i: int, k: int, stream: int) -> float:
    """A uniform number in [0, 1) from the counter (seed, step, i, k, stream)."""
    z = mix64(np.uint64(seed) ^ _TAG)
    z = mix64(z + np.uint64(step) * _GOLD)
    z = mix64(z + np.uint64(i) * _GOLD)
    z = mix64(z + np.uint64(k) * _GOLD)
    z = mix64(z + np.uint64(stream) * _GOLD)
    return float(z >> _S11) * (1.0 / 9007199254740992.0)


@njit(cache=True, nogil=True)
def new_channel(n: int, kmax: int, fields: int, cprm: np.ndarray) -> tuple[np.ndarray, ...]:
    """An episode's link tables for N receivers with ``kmax`` slots and messages of ``fields``
    floats: (ring_msg (N, K, L, F), ring_sent (N, K, L), ring_due (N, K, L), held (N, K, F),
    held_sent (N, K), bad (N, K) bool, stats (STATS_SIZE,)); empty slots have send step −1."""
    ring = max(int(cprm[C_RING]), 1)
    return (
        np.zeros((n, kmax, ring, fields)),
        -np.ones((n, kmax, ring), dtype=np.int64),
        np.zeros((n, kmax, ring), dtype=np.int64),
        np.zeros((n, kmax, fields)),
        -np.ones((n, kmax), dtype=np.int64),
        np.zeros((n, kmax), dtype=np.bool_),
        np.zeros(STATS_SIZE),
    )


@njit(cache=True, inline="always")
def _lost(step: int, i: int, k: int, bad: np.ndarray, cprm: np.ndarray, seed: int) -> bool:
    """Whether link (i, k)'s message of ``step`` is lost; ``bad`` (N, K) holds each link's last
    outcome (the Gilbert–Elliott state: lost ⇔ bad)."""
    u = uniform(seed, step, i, k, _LOSS)
    if cprm[C_BURSTY] < 0.5 or step == 0:  # a Gilbert–Elliott chain starts in its stationary state
        bad[i, k] = u < cprm[C_LOSS]
    elif bad[i, k]:
        bad[i, k] = u >= cprm[C_P_BG]
    else:
        bad[i, k] = u < cprm[C_P_GB]
    return bad[i, k]


@njit(cache=True, inline="always")
def transmit(
    step: int,
    i: int,
    k: int,
    j: int,
    msgs: np.ndarray,
    chan: tuple[np.ndarray, ...],
    cprm: np.ndarray,
    seed: int,
) -> None:
    """Sender j's message of ``step`` (row j of ``msgs`` (N, F)) onto link (i, k): dropped, or
    queued with its delay."""
    ring_msg, ring_sent, ring_due, _, _, bad, stats = chan
    was_bad = bad[i, k]
    stats[N_SENT] += 1.0
    if _lost(step, i, k, bad, cprm, seed):
        stats[N_LOST] += 1.0
        if not was_bad or step == 0:
            stats[N_RUNS] += 1.0  # a run of lost messages starts
        return
    d = cprm[C_DELAY]
    if cprm[C_JITTER] > 0.0:
        d += cprm[C_JITTER] * uniform(seed, step, i, k, _JITTER)
    lag = max(math.ceil(d / cprm[C_DT] - 1e-9), 0)
    slot = step % ring_sent.shape[2]
    ring_sent[i, k, slot] = step
    ring_due[i, k, slot] = step + lag
    for f in range(ring_msg.shape[3]):
        ring_msg[i, k, slot, f] = msgs[j, f]


@njit(cache=True, inline="always")
def deliver(step: int, i: int, k: int, chan: tuple[np.ndarray, ...]) -> None:
    """Move the messages of link (i, k) that are due by ``step`` out of its ring; the newest sent
    becomes the held one."""
    ring_msg, ring_sent, ring_due, held, held_sent, _, _ = chan
    for slot in range(ring_sent.shape[2]):
        sent = ring_sent[i, k, slot]
        if sent >= 0 and ring_due[i, k, slot] <= step:
            ring_sent[i, k, slot] = -1
            if sent > held_sent[i, k]:
                held_sent[i, k] = sent
                for f in range(held.shape[2]):
                    held[i, k, f] = ring_msg[i, k, slot, f]


@njit(cache=True, inline="always")
def fresh(step: int, i: int, k: int, chan: tuple[np.ndarray, ...], cprm: np.ndarray) -> bool:
    """Whether link (i, k) holds a message at most ``max_age`` old at ``step``."""
    sent = chan[4][i, k]
    return sent >= 0 and (step - sent) * cprm[C_DT] <= cprm[C_MAX_AGE] + 1e-9


@njit(cache=True, inline="always")
def silent(step: int, i: int, k: int, chan: tuple[np.ndarray, ...], cprm: np.ndarray) -> bool:
    """Whether link (i, k) heard nothing for more than ``max_age`` at ``step``, counting from step
    0 when nothing arrived yet (failure detection; :func:`fresh` decides whether a message is used)."""
    sent = max(chan[4][i, k], 0)
    return (step - sent) * cprm[C_DT] > cprm[C_MAX_AGE] + 1e-9
