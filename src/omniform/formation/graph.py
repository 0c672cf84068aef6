"""Formation graphs: neighbour lists, the weighted Laplacian and its algebraic connectivity."""

from __future__ import annotations

import numpy as np


def laplacian(n: int, edges: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(N, N) weighted Laplacian L = D − A of an undirected graph.

    Args:
        n: number of robots.
        edges: (E, 2) int robot indices.
        weights: (E,) positive edge weights w_ij.
    """
    lap = np.zeros((n, n))
    for (i, j), w in zip(np.asarray(edges, dtype=int), np.asarray(weights, dtype=float), strict=True):
        lap[i, j] -= w
        lap[j, i] -= w
        lap[i, i] += w
        lap[j, j] += w
    return lap


def algebraic_connectivity(lap: np.ndarray) -> float:
    """λ₂(L), the second-smallest Laplacian eigenvalue; > 0 iff the graph is connected."""
    return float(np.sort(np.linalg.eigvalsh(lap))[1])


def neighbour_table(
    n: int, edges: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Padded neighbour lists for the kernels.

    Returns:
        ``(index, weight, count)``: (N, Kmax) int neighbour indices (−1 padding), (N, Kmax) weights
        (0 padding) and (N,) neighbour counts.
    """
    lists: list[list[tuple[int, float]]] = [[] for _ in range(n)]
    for (i, j), w in zip(np.asarray(edges, dtype=int), np.asarray(weights, dtype=float), strict=True):
        lists[i].append((int(j), float(w)))
        lists[j].append((int(i), float(w)))
    kmax = max(1, max(len(nb) for nb in lists))
    idx = -np.ones((n, kmax), dtype=np.int64)
    wts = np.zeros((n, kmax))
    cnt = np.zeros(n, dtype=np.int64)
    for i, nb in enumerate(lists):
        cnt[i] = len(nb)
        for k, (j, w) in enumerate(nb):
            idx[i, k] = j
            wts[i, k] = w
    return idx, wts, cnt
