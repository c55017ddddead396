"""Shortcutting a route's cell path by line of sight on the cost map.

The graph route follows the medial axis, which zig-zags in open space. A straight
segment between two of its waypoints replaces the stretch between them when every cell
it crosses is clear (finite in ``clear_cost``: ``mc`` where ``md >= r_rob + cell / 2``,
a margin for the corners a straight line cuts between cell centres) and its integrated
cost (s) is no higher than the stretch's. Greedy, farthest waypoint in sight first
(doubling then bisection), so the result never costs more than the input.
"""

from __future__ import annotations

import numpy as np
from skimage.draw import line

#: candidate waypoints along the path (m)
WAYPOINT_SPACING_M = 0.5


def _segment_cost(a: np.ndarray, b: np.ndarray, clear_cost: np.ndarray,
                  resolution: float) -> float:
    """Cost (s) of the straight segment between two cells, ``inf`` if it is not clear."""
    rr, cc = line(int(a[0]), int(a[1]), int(b[0]), int(b[1]))
    vals = clear_cost[rr, cc]
    length = float(np.hypot(b[0] - a[0], b[1] - a[1])) * resolution
    return length * float(vals.sum()) / len(vals)


def shortcut(cells: np.ndarray, mc: np.ndarray, clear_cost: np.ndarray, resolution: float
             ) -> tuple[np.ndarray, float]:
    """Shortcut a dense cell path (k, 2); returns the new cell path and its cost (s).

    ``mc`` costs the kept stretches (cell by cell); shortcuts are single straight
    segments costed on ``clear_cost``.
    """
    k = len(cells)
    steps = np.hypot(*np.diff(cells, axis=0).T) * resolution
    c = mc[cells[:, 0], cells[:, 1]]
    cum = np.r_[0.0, np.cumsum(steps * 0.5 * (c[1:] + c[:-1]))]
    if k < 3:
        return cells, float(cum[-1])
    every = max(1, int(round(WAYPOINT_SPACING_M / resolution)))
    cand = np.r_[np.arange(0, k - 1, every), k - 1]
    out = [cells[:1]]
    total = 0.0
    i, n = 0, len(cand)
    while i < n - 1:
        base = cum[cand[i]]

        def clear(j: int, i: int = i, base: float = base) -> float:
            cost = _segment_cost(cells[cand[i]], cells[cand[j]], clear_cost, resolution)
            return cost if cost <= cum[cand[j]] - base + 1e-9 else np.inf

        best_j, best_cost = i + 1, clear(i + 1)
        lo, hi, step = i + 1, n, 1
        while lo < n - 1:                 # doubling: how far is still in sight
            j = min(i + 1 + 2 * step, n - 1)
            cost = clear(j)
            if not np.isfinite(cost):
                hi = j
                break
            best_j, best_cost, lo = j, cost, j
            step *= 2
        while hi - lo > 1 and hi < n:     # bisection between in sight and not
            mid = (lo + hi) // 2
            cost = clear(mid)
            if np.isfinite(cost):
                best_j, best_cost, lo = mid, cost, mid
            else:
                hi = mid
        if np.isfinite(best_cost):
            out.append(cells[cand[best_j]][None])
            total += best_cost
        else:                             # no line of sight: keep the stretch as it is
            out.append(cells[cand[i] + 1:cand[best_j] + 1])
            total += float(cum[cand[best_j]] - base)
        i = best_j
    return np.concatenate(out), total
