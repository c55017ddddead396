"""Skeleton of the reachable area and its raw graph (SPEC section 8 steps 4 and 5).

The skeleton pixels are linked with m-adjacency (a diagonal link only where no
4-neighbour joins the two pixels), which keeps 8-connectivity without the small
triangles plain 8-adjacency makes at every bend. Pixels whose degree is not 2 are graph
nodes (touching ones merge into one junction node); the chains of degree-2 pixels between
them are edges that keep their polyline and cost ``sum(step length * mean mc)`` (s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from skimage.morphology import skeletonize

SQRT2 = float(np.sqrt(2.0))


@dataclass
class Edge:
    """An edge of the navigation graph.

    ``cells`` (k, 2) are the (row, col) cells of its polyline, ordered from node ``u``
    to node ``v`` and including both node cells; ``cost_s`` integrates ``mc`` along it
    (s) and ``length_m`` is its length (m).
    """

    u: int
    v: int
    cells: np.ndarray
    cost_s: float
    length_m: float


def skeleton_of(reachable: np.ndarray) -> np.ndarray:
    """Morphological thinning (Zhang-Suen, scikit-image) of the reachable mask."""
    return skeletonize(reachable.astype(bool))


def polyline_steps(cells: np.ndarray, mc: np.ndarray, resolution: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per-step length (m) and cost (s) along a cell polyline."""
    d = np.diff(cells, axis=0)
    step_len = np.hypot(d[:, 0], d[:, 1]) * resolution
    c = mc[cells[:, 0], cells[:, 1]]
    return step_len, step_len * 0.5 * (c[:-1] + c[1:])


def make_edge(u: int, v: int, cells: np.ndarray, mc: np.ndarray, resolution: float) -> Edge:
    """An :class:`Edge` with its length and cost computed from ``cells``."""
    step_len, step_cost = polyline_steps(cells, mc, resolution)
    return Edge(u, v, cells, float(step_cost.sum()), float(step_len.sum()))


def _pixel_links(sk: np.ndarray, pidx: np.ndarray, lut: np.ndarray, wp: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """m-adjacency links (a, b) between skeleton pixel ids, each link once."""
    flat = sk.ravel()
    links_a, links_b = [], []
    # (offset of the neighbour, offsets of the two 4-neighbours it shares, or none)
    for off, shared in ((1, None), (wp, None), (wp + 1, (1, wp)), (wp - 1, (-1, wp))):
        q = pidx + off
        ok = flat[q]
        if shared is not None:
            ok &= ~flat[pidx + shared[0]] & ~flat[pidx + shared[1]]
        links_a.append(np.flatnonzero(ok))
        links_b.append(lut[q[ok]])
    return np.concatenate(links_a), np.concatenate(links_b)


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    g = sparse.coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n)).tocsr()
    return csgraph.connected_components(g, directed=False)[1]


def skeleton_graph(skel: np.ndarray, mc: np.ndarray, resolution: float
                   ) -> tuple[np.ndarray, list[Edge]]:
    """Raw graph of a skeleton: node cells (n, 2) and edges with polylines.

    Every connected component of the skeleton becomes one connected component of the
    graph; a component that is a pure cycle gets one node on it (and a self-loop).
    """
    h, w = skel.shape
    sk = np.pad(skel.astype(bool), 1)
    wp = w + 2
    pidx = np.flatnonzero(sk)
    n = len(pidx)
    if n == 0:
        return np.zeros((0, 2), dtype=np.int64), []
    lut = np.full(sk.size, -1, dtype=np.int64)
    lut[pidx] = np.arange(n)
    rows, cols = pidx // wp - 1, pidx % wp - 1
    a, b = _pixel_links(sk, pidx, lut, wp)
    deg = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    is_node = deg != 2

    for _attempt in range(2):
        both_chain = ~is_node[a] & ~is_node[b]
        chain_lab = _components(n, a[both_chain], b[both_chain])
        chain_lab = np.where(is_node, -1, chain_lab)
        touched = np.zeros(n, dtype=bool)
        mixed = is_node[a] != is_node[b]
        touched[np.where(is_node[a[mixed]], b[mixed], a[mixed])] = True
        lab_touched = np.zeros(n, dtype=bool)
        lab_touched[chain_lab[touched]] = True
        pure_cycle = (~is_node) & ~lab_touched[np.maximum(chain_lab, 0)]
        if not pure_cycle.any():
            break
        # promote the first pixel of each pure cycle to a node and classify again
        labs, first = np.unique(chain_lab[pure_cycle], return_index=True)
        is_node[np.flatnonzero(pure_cycle)[first]] = True

    # junction clusters: touching node pixels form one node
    both_node = is_node[a] & is_node[b]
    clus = _components(n, a[both_node], b[both_node])
    node_pix = np.flatnonzero(is_node)
    _, node_of = np.unique(clus[node_pix], return_inverse=True)
    nid = np.full(n, -1, dtype=np.int64)
    nid[node_pix] = node_of
    n_nodes = int(node_of.max()) + 1
    # representative pixel: the member nearest its cluster's centroid
    cnt = np.bincount(node_of, minlength=n_nodes)
    cr = np.bincount(node_of, weights=rows[node_pix], minlength=n_nodes) / cnt
    cc = np.bincount(node_of, weights=cols[node_pix], minlength=n_nodes) / cnt
    dist = (rows[node_pix] - cr[node_of]) ** 2 + (cols[node_pix] - cc[node_of]) ** 2
    order = np.lexsort((dist, node_of))
    rep_pix = node_pix[order[np.r_[0, np.flatnonzero(np.diff(node_of[order])) + 1]]]
    node_cells = np.stack([rows[rep_pix], cols[rep_pix]], axis=1)

    def cell(p: int) -> tuple[int, int]:
        return int(rows[p]), int(cols[p])

    edges: list[Edge] = []
    # direct links between different node clusters
    seen: set[tuple[int, int]] = set()
    for pa, pb in zip(a[both_node], b[both_node], strict=True):
        u, v = int(nid[pa]), int(nid[pb])
        if u == v or (min(u, v), max(u, v)) in seen:
            continue
        seen.add((min(u, v), max(u, v)))
        pts = [cell(rep_pix[u]), cell(pa), cell(pb), cell(rep_pix[v])]
        edges.append(make_edge(u, v, _dedupe(pts), mc, resolution))

    # chains: order their pixels by hop distance from one end
    chain_pix = np.flatnonzero(~is_node)
    if len(chain_pix):
        cid = np.full(n, -1, dtype=np.int64)
        cid[chain_pix] = np.arange(len(chain_pix))
        both_chain = ~is_node[a] & ~is_node[b]
        ia, ib = cid[a[both_chain]], cid[b[both_chain]]
        m = len(chain_pix)
        g = sparse.coo_matrix((np.ones(len(ia)), (ia, ib)), shape=(m, m)).tocsr()
        internal_deg = np.bincount(ia, minlength=m) + np.bincount(ib, minlength=m)
        lab = chain_lab[chain_pix]
        _, lab = np.unique(lab, return_inverse=True)
        n_chains = int(lab.max()) + 1
        # start of each chain: its lowest-index pixel with internal degree <= 1
        cand = np.flatnonzero(internal_deg <= 1)
        cand = cand[np.lexsort((cand, lab[cand]))]
        first = np.r_[0, np.flatnonzero(np.diff(lab[cand])) + 1]
        starts = cand[first]
        hop = csgraph.dijkstra(g, directed=False, indices=starts, unweighted=True,
                               min_only=True)
        order = np.lexsort((hop, lab))
        bounds = np.r_[0, np.flatnonzero(np.diff(lab[order])) + 1, m]
        start_of = np.empty(n_chains, dtype=np.int64)
        start_of[lab[starts]] = starts
        # the two links from each chain to its end nodes, the start end first
        mixed = is_node[a] != is_node[b]
        lc = np.where(is_node[a[mixed]], b[mixed], a[mixed])   # chain pixel
        ln = np.where(is_node[a[mixed]], a[mixed], b[mixed])   # node pixel
        llab = lab[cid[lc]]
        not_start = cid[lc] != start_of[llab]
        lorder = np.lexsort((not_start, llab))
        lc, ln, llab = lc[lorder], ln[lorder], llab[lorder]
        if len(llab) != 2 * n_chains or np.any(llab[0::2] != llab[1::2]):
            raise AssertionError("skeleton_graph: a chain without exactly two ends")
        # assemble all polylines at once: [rep u, attach u, body..., attach v, rep v]
        body = chain_pix[order]
        sizes = np.diff(bounds) + 4
        offs = np.r_[0, np.cumsum(sizes)[:-1]]
        seq = np.empty(int(sizes.sum()), dtype=np.int64)
        owner = np.repeat(np.arange(n_chains), sizes)
        pos_in = np.arange(len(seq)) - offs[owner]
        body_slot = (pos_in >= 2) & (pos_in < sizes[owner] - 2)
        seq[body_slot] = body
        seq[offs] = rep_pix[nid[ln[0::2]]]
        seq[offs + 1] = ln[0::2]
        seq[offs + sizes - 2] = ln[1::2]
        seq[offs + sizes - 1] = rep_pix[nid[ln[1::2]]]
        keep = np.r_[True, (seq[1:] != seq[:-1]) | (owner[1:] != owner[:-1])]
        seq, owner = seq[keep], owner[keep]
        pr, pc = rows[seq], cols[seq]
        same = owner[1:] == owner[:-1]
        step_len = np.hypot(np.diff(pr), np.diff(pc)) * resolution
        cvals = mc[pr, pc]
        step_cost = step_len * 0.5 * (cvals[1:] + cvals[:-1])
        cost = np.bincount(owner[:-1][same], weights=step_cost[same], minlength=n_chains)
        length = np.bincount(owner[:-1][same], weights=step_len[same], minlength=n_chains)
        cells_all = np.stack([pr, pc], axis=1)
        splits = np.flatnonzero(~same) + 1
        us, vs = nid[ln[0::2]], nid[ln[1::2]]
        for k, pts in enumerate(np.split(cells_all, splits)):
            edges.append(Edge(int(us[k]), int(vs[k]), pts, float(cost[k]), float(length[k])))
    return node_cells.astype(np.int64), edges


def _dedupe(pts: list | np.ndarray) -> np.ndarray:
    arr = np.asarray(pts, dtype=np.int64).reshape(-1, 2)
    keep = np.r_[True, np.any(np.diff(arr, axis=0) != 0, axis=1)]
    return arr[keep]
