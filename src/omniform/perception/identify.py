"""Neighbour identification by motion: which scan cluster is teammate j, with no prior guess (compiled).

A teammate that has not been identified yet (never matched, or placed too far from its nominal start
for the start prediction to be trusted) is found by what it *does*: every teammate broadcasts its own
odometry (its displacement since the previous scan, told to every robot hop by hop), and a cluster
that is teammate j moves, scan after scan, exactly by j's broadcast displacement (in the observer's
frame, after the observer's own motion). Per unidentified track t the tracker keeps up to
``HYP_SLOTS`` *hypotheses*, "t is the robot-sized cluster at this point" (:func:`identify`):

1. every hypothesis is dead-reckoned by the observer's own odometry and t's broadcast displacement
   (pure odometry, no measurement blending: a hypothesis on a cluster that moves otherwise drifts
   away from it);
2. gating (global nearest neighbour, ``identify_gate``): it stays alive if a free candidate (a
   robot-sized cluster not matched to an identified track) lies within the gate of its
   dead-reckoned point, and then gains the length of t's displacement as *evidence*; otherwise it
   misses, and after more than ``lost_after`` misses in a row it is dropped (short occlusions are
   bridged). Two hypotheses on one candidate: the one with more evidence stays;
3. every free candidate no hypothesis of t sits on starts a new one (evidence 0);
4. decision: t is identified with the candidate of its best hypothesis (matched this scan) when that
   one has at least ``identify_distance`` of evidence and every other live hypothesis of t at least
   ``identify_distance`` less. A cluster that is static, or another robot moving differently, falls
   out of the gate once the relative motion exceeds it; a robot moving exactly like t keeps its
   hypothesis alive with the same evidence: the identity is *ambiguous* (:func:`ambiguous`), and
   the fallback is to hold that neighbour — it stays LOST (not valid: the controller does not act
   on a guess, and its cluster is avoided as an obstacle) until the two motions differ, which the
   formation's own navigation and avoidance bring about. Tracks are decided in order of their
   evidence margin, a candidate goes to one track only (greedy, gated).

Arrays of one robot: hyp (T, HYP_SLOTS, 4) rows [x, y, evidence, misses] in its current frame
(evidence < 0: empty slot), updated in place.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from omniform.perception.params import TP_ID_DIST, TP_ID_GATE, TP_LOST_AFTER, NeighbourState

__all__ = ["ANCHOR_GAIN", "HYP_SLOTS", "ambiguous", "clear_hypotheses", "identify", "verify"]

#: Hypotheses kept per unidentified track (robot-sized clusters in view rarely exceed it).
HYP_SLOTS = 16
HX, HY, HEV, HMISS = range(4)
LOST = int(NeighbourState.LOST)


@njit(cache=True, inline="always", error_model="numpy")
def own_motion(motion: np.ndarray, has_motion: bool) -> tuple[float, float, float, float]:
    """(cos, sin, dx, dy) of the robot's own motion (dx, dy, dyaw) since the previous scan; the
    identity (1, 0, 0, 0) without one."""
    if not has_motion:
        return 1.0, 0.0, 0.0, 0.0
    return math.cos(motion[2]), math.sin(motion[2]), motion[0], motion[1]


@njit(cache=True, nogil=True, error_model="numpy")
def clear_hypotheses(hyp: np.ndarray) -> None:
    """Empty every hypothesis slot of ``hyp`` (..., 4) (in place)."""
    hyp[..., HEV] = -1.0
    hyp[..., HMISS] = 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def _advance(
    tp: np.ndarray, hyp: np.ndarray, t: int, c: float, s: float, ox: float, oy: float, mx: float,
    my: float, centres: np.ndarray, taken: np.ndarray, at: np.ndarray,
) -> None:
    """Stages 1–3 for track t: dead-reckon, gate, merge, seed; ``at`` (HYP_SLOTS,) gets each slot's
    candidate this scan (−1 none)."""
    gate = tp[TP_ID_GATE]
    step = math.hypot(mx, my)
    nc = centres.shape[0]
    for p in range(HYP_SLOTS):
        at[p] = -1
        if hyp[t, p, HEV] < 0.0:
            continue
        ex = hyp[t, p, HX] - ox + mx
        ey = hyp[t, p, HY] - oy + my
        hx = ex * c + ey * s
        hy = -ex * s + ey * c
        hyp[t, p, HX] = hx
        hyp[t, p, HY] = hy
        best = gate
        for q in range(nc):
            if not taken[q]:
                d = math.hypot(centres[q, 0] - hx, centres[q, 1] - hy)
                if d <= best:
                    best = d
                    at[p] = q
        if at[p] >= 0:
            hyp[t, p, HEV] += step
            hyp[t, p, HMISS] = 0.0
        else:
            hyp[t, p, HMISS] += 1.0
            if hyp[t, p, HMISS] > tp[TP_LOST_AFTER]:
                hyp[t, p, HEV] = -1.0
    # two hypotheses on one candidate: the one with more evidence stays
    for p in range(HYP_SLOTS):
        if at[p] < 0:
            continue
        for r in range(p + 1, HYP_SLOTS):
            if at[r] == at[p]:
                lose = r if hyp[t, r, HEV] <= hyp[t, p, HEV] else p
                hyp[t, lose, HEV] = -1.0
                at[lose] = -1
                if lose == p:
                    break
    # a new hypothesis on every free candidate none of t's sits on
    for q in range(nc):
        if taken[q]:
            continue
        covered = False
        for p in range(HYP_SLOTS):
            if at[p] == q:
                covered = True
                break
        if covered:
            continue
        for p in range(HYP_SLOTS):
            if hyp[t, p, HEV] < 0.0:
                hyp[t, p, HX] = centres[q, 0]
                hyp[t, p, HY] = centres[q, 1]
                hyp[t, p, HEV] = 0.0
                hyp[t, p, HMISS] = 0.0
                at[p] = q
                break


@njit(cache=True, nogil=True, error_model="numpy")
def _margin(hyp: np.ndarray, t: int, at: np.ndarray) -> tuple[int, float]:
    """(slot, margin): t's best hypothesis matched this scan and its evidence lead over every other
    live one (−1, −inf if none is matched)."""
    best = -1
    for p in range(HYP_SLOTS):
        if at[p] >= 0 and (best < 0 or hyp[t, p, HEV] > hyp[t, best, HEV]):
            best = p
    if best < 0:
        return -1, -np.inf
    second = 0.0
    for p in range(HYP_SLOTS):
        if p != best and hyp[t, p, HEV] >= 0.0:
            second = max(second, hyp[t, p, HEV])
    return best, hyp[t, best, HEV] - second


@njit(cache=True, nogil=True, error_model="numpy")
def identify(
    tp: np.ndarray, rows: np.ndarray, hyp: np.ndarray, motion: np.ndarray, has_motion: bool,
    nbr_motion: np.ndarray, centres: np.ndarray, taken: np.ndarray, matched: np.ndarray,
) -> None:
    """One scan of identification by motion for the unidentified tracks ``rows`` (module docstring).

    Args:
        tp: tracking parameters (``TP_ID_GATE``, ``TP_ID_DIST``, ``TP_LOST_AFTER``).
        rows: (R,) track indices to identify (each told its displacement this scan).
        hyp: (T, HYP_SLOTS, 4) the hypotheses, updated in place (identified tracks' slots emptied).
        motion: (3,) own dx, dy, dyaw since the previous scan, previous robot frame (if has_motion).
        nbr_motion: (T, 2) the tracked robots' broadcast displacements, previous robot frame.
        centres: (C, 2) this scan's robot-candidate centres (robot frame); taken: (C,) bool, those
            already matched (updated); matched: (T,) the candidate of each track (updated).
    """
    c, s, ox, oy = own_motion(motion, has_motion)
    R = rows.shape[0]
    at = np.empty((R, HYP_SLOTS), dtype=np.int64)
    for a in range(R):
        t = rows[a]
        _advance(tp, hyp, t, c, s, ox, oy, nbr_motion[t, 0], nbr_motion[t, 1], centres, taken, at[a])
    best = np.empty(R, dtype=np.int64)
    lead = np.empty(R)
    for a in range(R):
        best[a], lead[a] = _margin(hyp, rows[a], at[a])
    done = np.zeros(R, dtype=np.bool_)
    for _ in range(R):  # greedy: the largest evidence lead first
        pick = -1
        for a in range(R):
            ok = not done[a] and lead[a] >= tp[TP_ID_DIST] and hyp[rows[a], best[a], HEV] >= tp[TP_ID_DIST]
            if ok and (pick < 0 or lead[a] > lead[pick]):
                pick = a
        if pick < 0:
            break
        done[pick] = True
        q = at[pick, best[pick]]
        if taken[q]:
            continue
        t = rows[pick]
        matched[t] = q
        taken[q] = True
        clear_hypotheses(hyp[t])


@njit(cache=True, nogil=True, error_model="numpy")
def ambiguous(hyp: np.ndarray, distance: float) -> bool:
    """Whether one track's hypotheses (HYP_SLOTS, 4) hold two or more clusters that each moved like
    it for at least ``distance`` (m): identity ambiguous, the neighbour is held (not identified)."""
    n = 0
    for p in range(hyp.shape[0]):
        if hyp[p, HEV] >= distance:
            n += 1
    return n >= 2


#: Share of each fresh fit an identified track's anchor moves toward (absorbs fit noise and
#: odometry drift; a cluster moving otherwise than the teammate leaves it behind by ~1/ANCHOR_GAIN
#: times the relative displacement per scan).
ANCHOR_GAIN = 0.05


@njit(cache=True, nogil=True, error_model="numpy")
def verify(
    tp: np.ndarray, hyp: np.ndarray, states: np.ndarray, seen: np.ndarray, misses: np.ndarray,
    told: np.ndarray, motion: np.ndarray, has_motion: bool, nbr_motion: np.ndarray, centres: np.ndarray,
    matched: np.ndarray,
) -> None:
    """Identity check of the identified tracks against their teammates' broadcast odometry (in place).

    An identified track keeps an *anchor* in ``hyp[t, 0]`` ([x, y, strikes, 0]): set on the scan it
    is (re)acquired (or first matched after a scan without its odometry), dead-reckoned by the own
    and the teammate's odometry, moved toward each fit by ``ANCHOR_GAIN``. A matched cluster farther
    than ``identify_gate`` from the anchor is a strike;
    ``lost_after`` strikes in a row mean the cluster is not that teammate (a wrong acquisition, or
    identities swapped when two robots passed close): the track is unmatched and becomes
    unidentified (LOST, never seen), to be identified by motion again.
    """
    if tp[TP_ID_GATE] <= 0.0:
        return
    c, s, ox, oy = own_motion(motion, has_motion)
    for t in range(states.shape[0]):
        q = matched[t]
        # (re)acquired this scan, or matched with no anchor yet: the anchor starts at the fit
        if q >= 0 and (states[t] == LOST or not seen[t] or hyp[t, 0, HEV] < 0.0):
            clear_hypotheses(hyp[t])
            hyp[t, 0, HX] = centres[q, 0]
            hyp[t, 0, HY] = centres[q, 1]
            hyp[t, 0, HEV] = 0.0
            continue
        if not seen[t] or hyp[t, 0, HEV] < 0.0:
            continue
        if not told[t]:  # no odometry this scan: the anchor cannot follow, it starts again
            hyp[t, 0, HEV] = -1.0
            continue
        ex = hyp[t, 0, HX] - ox + nbr_motion[t, 0]
        ey = hyp[t, 0, HY] - oy + nbr_motion[t, 1]
        hx = ex * c + ey * s
        hy = -ex * s + ey * c
        if q >= 0:
            if math.hypot(centres[q, 0] - hx, centres[q, 1] - hy) > tp[TP_ID_GATE]:
                hyp[t, 0, HEV] += 1.0
            else:
                hyp[t, 0, HEV] = 0.0
            hx += ANCHOR_GAIN * (centres[q, 0] - hx)
            hy += ANCHOR_GAIN * (centres[q, 1] - hy)
        hyp[t, 0, HX] = hx
        hyp[t, 0, HY] = hy
        if hyp[t, 0, HEV] >= tp[TP_LOST_AFTER]:
            matched[t] = -1
            states[t] = LOST
            seen[t] = False
            misses[t] = int(tp[TP_LOST_AFTER])
            clear_hypotheses(hyp[t])
