"""Reference identification of teammates by their broadcast motion, and the identity check of
identified tracks (numpy; the readable counterpart of :mod:`omniform.perception.identify`).

Per unidentified track a fixed table of hypotheses ``(slots, 4)`` [x, y, evidence, misses] (evidence
< 0: empty): each is dead-reckoned with the own and the teammate's odometry, kept while a free
robot-sized cluster lies within ``identify_gate`` (gaining the teammate's displacement as
evidence), and the track is identified with the cluster whose hypothesis leads every other by
``identify_distance``. An identified track keeps an anchor (slot 0: [x, y, strikes, 0]); fits
farther than the gate from it for ``lost_after`` scans in a row undo the identification.
"""

from __future__ import annotations

import numpy as np

from omniform.perception.params import NeighbourState, TrackerParams

__all__ = ["ANCHOR_GAIN", "SLOTS", "empty_table", "identify", "verify"]

SLOTS = 16
ANCHOR_GAIN = 0.05
LOST = int(NeighbourState.LOST)


def empty_table(tracks: int) -> np.ndarray:
    """(tracks, SLOTS, 4) hypothesis tables with every slot empty."""
    h = np.zeros((tracks, SLOTS, 4))
    h[..., 2] = -1.0
    return h


def _clear(table: np.ndarray) -> None:
    table[:, 2] = -1.0
    table[:, 3] = 0.0


def _dead_reckon(points: np.ndarray, own: np.ndarray | None, teammate: np.ndarray) -> np.ndarray:
    """(n, 2) points moved by the teammate's displacement and into the new own frame."""
    moved = points + teammate
    if own is None:
        return moved
    c, s = np.cos(own[2]), np.sin(own[2])
    return (moved - own[:2]) @ np.array([[c, -s], [s, c]])


def _advance(p: TrackerParams, table: np.ndarray, own: np.ndarray | None, m: np.ndarray,
             centres: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Dead-reckon, gate, merge and seed one track's hypotheses; (SLOTS,) candidate per slot or −1."""
    at = np.full(SLOTS, -1)
    live = table[:, 2] >= 0.0
    table[live, :2] = _dead_reckon(table[live, :2], own, m)
    free_idx = np.flatnonzero(free)
    for s in np.flatnonzero(live):
        if free_idx.size:
            d = np.hypot(*(centres[free_idx] - table[s, :2]).T)
            ok = np.flatnonzero(d <= p.identify_gate)
            if ok.size:
                # the nearest; on equal distances the last one (as the compiled loop's ``<=``)
                best = ok[d[ok] == d[ok].min()][-1]
                at[s] = free_idx[best]
        if at[s] >= 0:
            table[s, 2] += float(np.hypot(*m))
            table[s, 3] = 0.0
        else:
            table[s, 3] += 1.0
            if table[s, 3] > p.lost_after:
                table[s, 2] = -1.0
    for s in range(SLOTS):  # two on one candidate: the one with more evidence stays
        if at[s] < 0:
            continue
        for r in range(s + 1, SLOTS):
            if at[r] == at[s]:
                lose = r if table[r, 2] <= table[s, 2] else s
                table[lose, 2] = -1.0
                at[lose] = -1
                if lose == s:
                    break
    for q in free_idx:  # a new hypothesis on every free candidate not covered
        if q in at:
            continue
        empty = np.flatnonzero(table[:, 2] < 0.0)
        if empty.size:
            table[empty[0]] = [centres[q, 0], centres[q, 1], 0.0, 0.0]
            at[empty[0]] = q
    return at


def identify(p: TrackerParams, rows: np.ndarray, hyp: np.ndarray, own: np.ndarray | None,
             nbr_motion: np.ndarray, centres: np.ndarray, taken: np.ndarray, matched: np.ndarray) -> None:
    """Identification by motion of the tracks ``rows`` (in place on hyp, taken, matched)."""
    free = ~taken
    ats = [_advance(p, hyp[t], own, nbr_motion[t], centres, free) for t in rows]
    lead = np.full(len(rows), -np.inf)
    best = np.full(len(rows), -1)
    for a, (t, at) in enumerate(zip(rows, ats, strict=True)):
        cand = np.flatnonzero(at >= 0)
        if cand.size == 0:
            continue
        ev = hyp[t, :, 2]
        best[a] = cand[np.argmax(ev[cand])]
        others = np.delete(ev, best[a])
        lead[a] = ev[best[a]] - max(0.0, others[others >= 0.0].max(initial=0.0))
    order = sorted(range(len(rows)), key=lambda a: -lead[a])  # stable: the first of equal leads
    for a in order:
        t = rows[a]
        if lead[a] < p.identify_distance or hyp[t, best[a], 2] < p.identify_distance:
            continue
        q = ats[a][best[a]]
        if taken[q]:
            continue
        matched[t] = q
        taken[q] = True
        _clear(hyp[t])


def verify(p: TrackerParams, hyp: np.ndarray, states: np.ndarray, seen: np.ndarray, misses: np.ndarray,
           told: np.ndarray, own: np.ndarray | None, nbr_motion: np.ndarray, centres: np.ndarray,
           matched: np.ndarray) -> None:
    """Identity check of the identified tracks against their anchors (in place)."""
    if p.identify_gate <= 0.0:
        return
    for t in range(states.shape[0]):
        q = matched[t]
        if q >= 0 and (states[t] == LOST or not seen[t] or hyp[t, 0, 2] < 0.0):
            _clear(hyp[t])
            hyp[t, 0, :3] = [centres[q, 0], centres[q, 1], 0.0]
            continue
        if not seen[t] or hyp[t, 0, 2] < 0.0:
            continue
        if not told[t]:
            hyp[t, 0, 2] = -1.0
            continue
        a = _dead_reckon(hyp[t, 0:1, :2], own, nbr_motion[t])[0]
        if q >= 0:
            far = float(np.hypot(*(centres[q] - a))) > p.identify_gate
            hyp[t, 0, 2] = hyp[t, 0, 2] + 1.0 if far else 0.0
            a = a + ANCHOR_GAIN * (centres[q] - a)
        hyp[t, 0, :2] = a
        if hyp[t, 0, 2] >= p.lost_after:
            matched[t] = -1
            states[t] = LOST
            seen[t] = False
            misses[t] = p.lost_after
            _clear(hyp[t])
