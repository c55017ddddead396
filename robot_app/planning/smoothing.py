"""Shortcutting a route's cell path by line of sight on the cost map.

The graph route follows the medial axis, which zig-zags in open space. Straight segments
between waypoints along it replace the stretches between them where every cell a segment
crosses is clear (finite in ``clear_cost``: ``mc`` where ``md >= r_rob + cell / 2``, a
margin for the corners a straight line cuts between cell centres). Of all such
replacements the cheapest by integrated cost (s) is taken: a shortest path over the
waypoints, each hop either a clear straight segment or the stretch itself, so the result
never costs more than the input. (Taking the farthest waypoint in sight first cuts close
past the corner of a doorway, where the cost map is slow, when a slightly longer way
through its middle is quicker.)
"""
from __future__ import annotations

import numpy as np

#: candidate waypoints along the path (m)
WAYPOINT_SPACING_M = 0.5
#: the longest straight segment tried (m): a longer straight is a chain of them, at the
#: same cost where the waypoints lie on it
SEGMENT_MAX_M = 4.0


def _segment_costs(starts: np.ndarray, ends: np.ndarray, clear_cost: np.ndarray,
                   resolution: float) -> np.ndarray:
    """Cost (s) of the straight segments from each cell of ``starts`` (k, 2) to the
    matching one of ``ends`` (k, 2), ``inf`` where one is not clear: length times the
    mean of ``clear_cost`` over the cells the line passes (one per step along its major
    axis, as Bresenham's)."""
    d = ends - starts
    steps = np.abs(d).max(axis=1)
    m = int(steps.max(initial=0)) + 1
    t = np.arange(m)[None, :] / np.maximum(steps, 1)[:, None]          # (k, m)
    valid = t <= 1.0 + 1e-12
    t = np.minimum(t, 1.0)
    rr = np.rint(starts[:, :1] + t * d[:, :1]).astype(np.int64)
    cc = np.rint(starts[:, 1:] + t * d[:, 1:]).astype(np.int64)
    vals = np.where(valid, clear_cost[rr, cc], 0.0)
    mean = vals.sum(axis=1) / valid.sum(axis=1)
    return np.hypot(d[:, 0], d[:, 1]) * resolution * mean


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
    n = len(cand)
    reach = max(2, int(SEGMENT_MAX_M / (every * resolution)))
    # every segment the search may take, at once: to waypoint j from the ``reach`` before
    jj = np.repeat(np.arange(1, n), reach)
    ii = jj - np.tile(np.arange(reach, 0, -1), n - 1)
    ok = ii >= 0
    ii, jj = ii[ok], jj[ok]
    seg = _segment_costs(cells[cand[ii]], cells[cand[jj]], clear_cost, resolution)
    first = np.searchsorted(jj, np.arange(1, n))            # each j's block in ii, seg
    last = np.r_[first[1:], len(jj)]
    best = np.full(n, np.inf)
    best[0] = 0.0
    prev = np.full(n, -1)
    straight = np.zeros(n, dtype=bool)
    for j in range(1, n):
        best[j] = best[j - 1] + cum[cand[j]] - cum[cand[j - 1]]     # the stretch itself
        prev[j] = j - 1
        a, b = first[j - 1], last[j - 1]
        via = best[ii[a:b]] + seg[a:b]
        q = int(np.argmin(via))
        if via[q] < best[j] - 1e-12:
            best[j], prev[j], straight[j] = via[q], ii[a + q], True
    pieces = []
    j = n - 1
    while j > 0:
        i = int(prev[j])
        pieces.append(cells[cand[j]][None] if straight[j] else cells[cand[i] + 1:cand[j] + 1])
        j = i
    pieces.append(cells[:1])
    return np.concatenate(pieces[::-1]), float(best[-1])
