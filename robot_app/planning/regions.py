"""Cell <-> node mapping by one multi-source wavefront (SPEC section 8).

Dijkstra over the 8-connected grid of finite-cost cells from all node cells at once; a
step between two cells costs its length times the mean of their ``mc`` (so a diagonal
step costs about sqrt(2) * cell * mc). Gives the potential ``MP`` (s to the nearest
node), the region map ``MR`` (owning node id, -1 where unreachable) and each cell's
predecessor towards its node: following predecessors from any reached cell strictly
lowers ``MP`` and ends at its own node without crossing an infinite-cost cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

#: the 8 neighbour offsets in increasing flat-index order, with their step lengths (cells)
_NEIGHBOURS = ((-1, -1, np.sqrt(2.0)), (-1, 0, 1.0), (-1, 1, np.sqrt(2.0)), (0, -1, 1.0),
               (0, 1, 1.0), (1, -1, np.sqrt(2.0)), (1, 0, 1.0), (1, 1, np.sqrt(2.0)))


@dataclass(frozen=True)
class GridGraph:
    """The 8-connected graph of the finite-cost cells as a CSR matrix (s per step).

    Vertex ``k`` is the cell with flat index ``cells[k]``; ``vertex[flat]`` maps back
    (-1 for infinite-cost cells).
    """

    matrix: sparse.csr_matrix
    cells: np.ndarray
    vertex: np.ndarray
    shape: tuple[int, int]


def grid_graph(mc: np.ndarray, resolution: float) -> GridGraph:
    """Build the 8-connected grid graph of ``mc`` (s/m) with cell size ``resolution`` (m)."""
    h, w = mc.shape
    finite = np.isfinite(mc)
    cells = np.flatnonzero(finite)
    m = len(cells)
    vertex = np.full(h * w, -1, dtype=np.int64)
    vertex[cells] = np.arange(m)
    # neighbour k of each vertex, computed on padded flat indices so no bounds checks
    padded = np.pad(finite, 1).ravel()
    wp = w + 2
    pflat = (cells // w + 1) * wp + (cells % w + 1)
    pvertex = np.full(padded.size, -1, dtype=np.int64)
    pvertex[pflat] = np.arange(m)
    mc_cells = mc.ravel()[cells]
    nbr = np.empty((8, m), dtype=np.int64)
    wts = np.empty((8, m))
    for k, (dr, dc, step) in enumerate(_NEIGHBOURS):
        q = pvertex[pflat + dr * wp + dc]
        nbr[k] = q
        np.add(mc_cells, mc_cells[q], out=wts[k])
        wts[k] *= step * resolution * 0.5
    # CSR rows are vertices; the offsets are in increasing flat order, so the column
    # indices of each row come out sorted
    mask = nbr.T >= 0
    indptr = np.r_[0, np.cumsum(mask.sum(axis=1))]
    matrix = sparse.csr_matrix((wts.T[mask], nbr.T[mask], indptr), shape=(m, m))
    return GridGraph(matrix=matrix, cells=cells, vertex=vertex, shape=(h, w))


@dataclass(frozen=True)
class Regions:
    """Wavefront result; arrays have the grid's shape except ``predecessor`` (flat)."""

    potential: np.ndarray     # MP (s), inf where no node is reachable
    region: np.ndarray        # MR node id, -1 where no node is reachable
    predecessor: np.ndarray   # flat index of the next cell towards the node, -1 if none

    def descend(self, row: int, col: int) -> np.ndarray:
        """Cells (k, 2) from (row, col) down ``MP`` to its node, both ends included."""
        w = self.region.shape[1]
        flat = int(row) * w + int(col)
        pred = self.predecessor
        if pred[flat] < 0:
            raise ValueError(f"cell ({row}, {col}) is not in any node's region")
        path = [flat]
        nxt = int(pred[flat])
        while nxt != path[-1]:
            path.append(nxt)
            nxt = int(pred[nxt])
        arr = np.asarray(path, dtype=np.int64)
        return np.stack([arr // w, arr % w], axis=1)


def wavefront(gg: GridGraph, node_cells: np.ndarray, node_ids: np.ndarray) -> Regions:
    """Multi-source wavefront from ``node_cells`` (n, 2) labelled ``node_ids`` (n,)."""
    h, w = gg.shape
    n = h * w
    potential = np.full(n, np.inf)
    region = np.full(n, -1, dtype=np.int32)
    pred = np.full(n, -1, dtype=np.int64)
    if len(node_cells):
        start_flat = node_cells[:, 0].astype(np.int64) * w + node_cells[:, 1]
        src = gg.vertex[start_flat]
        if np.any(src < 0):
            raise ValueError("wavefront: a node cell has infinite cost")
        dist, p, owner = csgraph.dijkstra(gg.matrix, directed=True, indices=src,
                                          min_only=True, return_predecessors=True)
        reached = np.isfinite(dist)
        lut = np.full(len(gg.cells), -1, dtype=np.int64)
        lut[src] = node_ids
        cells = gg.cells[reached]
        potential[cells] = dist[reached]
        region[cells] = lut[owner[reached]]
        pv = p[reached]
        pred[cells] = np.where(pv >= 0, gg.cells[np.maximum(pv, 0)], cells)
    return Regions(potential=potential.reshape(h, w), region=region.reshape(h, w),
                   predecessor=pred)
