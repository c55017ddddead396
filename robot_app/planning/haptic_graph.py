"""The visuo-haptic graph G_H (SPEC section 9): the visual graph G plus one manipulation
node per movable object, costed by the haptic tag and the push plan.

For each object with a movable tag: 1) its cells are freed in a copy of the map; 2) the
cost map is recomputed; 3) a manipulation node sits at its centre; 4) it takes the cells
that become reachable and belong to no region; 5) it is linked to the nodes of the
regions next to those cells; 6) each link costs the grid search between the two nodes
on the updated cost map plus t_mani / 2; 7) links that shorten no path between two of its
neighbours by at least ``significant`` are dropped. G itself is never changed.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy import ndimage
from scipy.sparse import csgraph

from robot_app.haptic_tag import HapticTag
from robot_app.planning.costmap import cost_map, distance_map
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.navgraph import NavGraph
from robot_app.planning.push import PushPlan, footprint_mask, prepare, push_steps
from robot_app.planning.regions import grid_graph
from robot_app.planning.steps import Steps, run_steps

MANIPULATION = "manipulation"


@dataclass(frozen=True)
class ManipulationParams:
    """The platform's manipulation constants (SI)."""

    setup_s: float = 4.0                 # positioning before and after a push (paper: 4 s)
    push_capability_n: float = 20.0      # the most the platform can push
    top_speed_m_s: float = 0.7           # the base's unloaded top speed (Kobuki)
    drift_limit_m: float = 0.15          # drift x push length beyond this: unmanipulable
    # cost of a failed push, weighted by its chance; None: what the failed attempt itself
    # took (its setup and the push up to the capability), since the detour after it is
    # planned and driven anyway
    failure_penalty_s: float | None = None
    r_mani_m: float = 1.5                # how far an object may be pushed
    significant: float = 0.05            # a link must shorten some path by 5 %


@dataclass(frozen=True)
class Obstacle:
    """An object in the map: id, footprint polygon (world m), tag (None = unknown)."""

    id: str
    polygon: np.ndarray
    tag: HapticTag | None = None


def push_speed(force_n: float, v_max: float, p: ManipulationParams) -> float:
    """The push speed (m/s) for an object that takes ``force_n`` (N) to slide. A drive's
    speed falls linearly with its load, from its top speed (``p.top_speed_m_s``) unloaded
    to nothing at the push capability; the robot never pushes faster than ``v_max``
    (m/s) nor slower than a fifth of it (near the capability)."""
    loaded = p.top_speed_m_s * (1.0 - force_n / p.push_capability_n)
    return min(v_max, max(0.2 * v_max, loaded))


def t_mani(tag: HapticTag | None, push_length_m: float, v_max: float,
           p: ManipulationParams) -> float:
    """Manipulation time (s): setup + push length / push speed + failure penalty; infinite
    when the object is unknown, fixed, falls, too heavy or drifts too much."""
    if tag is None or not tag.movable:
        return math.inf
    force = tag.dynamic_friction_n if tag.dynamic_friction_n is not None \
        else tag.static_friction_n
    if force is None or force >= p.push_capability_n:
        return math.inf
    if tag.drift is not None and abs(tag.drift) * push_length_m > p.drift_limit_m:
        return math.inf
    attempt = p.setup_s + push_length_m / push_speed(force, v_max, p)
    penalty = attempt if p.failure_penalty_s is None else p.failure_penalty_s
    return attempt + (1.0 - tag.success_probability) * penalty


@dataclass(frozen=True, eq=False)
class LocalReach:
    """The grid search from a manipulation node over its window of the map with the
    object removed: cost (s) and path from the object's centre to any cell nearby. It
    joins a start or goal near the object straight to the node, rather than by way of
    the graph nodes of their regions (medial-axis detours that hide what a push saves)."""

    r0: int
    c0: int
    shape: tuple[int, int]
    vertex: np.ndarray          # window flat index -> search vertex, -1 where impassable
    cells: np.ndarray           # search vertex -> window flat index
    cost_s: np.ndarray          # search vertex -> cost from the centre (s)
    pred: np.ndarray            # search vertex -> previous vertex towards the centre
    window: OccupancyGrid | None = None     # the window's map, the object removed
    rim: np.ndarray | None = None           # window cells whose distances are unreliable
    mc: np.ndarray | None = None            # the window's cost map (s/m), the object removed

    def cost_with_object_at(self, polygon: np.ndarray, frm: tuple[float, float],
                            to: tuple[float, float], r_rob: float, v_min: float,
                            v_max: float) -> float:
        """Cost (s) of the way from ``frm`` to ``to`` (world m) in the window with the
        object standing at ``polygon`` (world m): what a push to there leaves for the
        drive on. inf when either end is outside the window or no way joins them in it."""
        if self.window is None:
            return math.inf
        win = self.window
        state = win.state.copy()
        state[footprint_mask(win, np.asarray(polygon, float))] = CellState.OCCUPIED
        mc = cost_map(distance_map(state, win.resolution), state, r_rob, v_min, v_max)
        mc[self.rim] = np.inf
        ends = []
        for x, y in (frm, to):
            r, c = (int(v) for v in win.world_to_cell(x, y))
            if not win.contains(r, c):
                return math.inf
            ends.append(r * mc.shape[1] + c)
        gg = grid_graph(mc, win.resolution)
        a, b = (int(gg.vertex[e]) for e in ends)
        if a < 0 or b < 0:
            return math.inf
        return float(csgraph.dijkstra(gg.matrix, directed=True, indices=a)[b])

    def _v(self, row: int, col: int) -> int:
        r, c = row - self.r0, col - self.c0
        if not (0 <= r < self.shape[0] and 0 <= c < self.shape[1]):
            return -1
        return int(self.vertex[r * self.shape[1] + c])

    def cost_to(self, row: int, col: int) -> float:
        """Cost (s) from the object's centre to map cell (row, col); inf when the cell
        is outside the window or not reachable in it."""
        v = self._v(row, col)
        return float(self.cost_s[v]) if v >= 0 else math.inf

    def path_to(self, row: int, col: int) -> np.ndarray:
        """Map cells (k, 2) from the object's centre to (row, col), both included
        (empty when :meth:`cost_to` is inf)."""
        v = self._v(row, col)
        if v < 0 or not math.isfinite(self.cost_s[v]):
            return np.zeros((0, 2), dtype=np.int64)
        out = [v]
        while self.pred[out[-1]] >= 0:
            out.append(int(self.pred[out[-1]]))
        flat = self.cells[np.asarray(out[::-1])]
        w = self.shape[1]
        return np.stack([flat // w + self.r0, flat % w + self.c0], axis=1)


@dataclass
class ManipulationNode:
    id: int
    obstacle: Obstacle
    push: PushPlan
    t_mani_s: float
    neighbours: dict[int, float] = field(default_factory=dict)   # node -> cost incl. t/2
    benefit_s: float = 0.0
    reach: LocalReach | None = None
    #: every valid push, best first (``push`` is the first): one from another side may
    #: suit a robot coming from there
    pushes: tuple[PushPlan, ...] = ()


@dataclass
class HapticGraph:
    """G_H as a networkx graph (G's nodes and edges plus manipulation nodes) and the
    manipulation nodes by object id; ``nav`` is the visual graph, untouched."""

    nav: NavGraph
    graph: nx.Graph
    manipulation: dict[str, ManipulationNode]
    skipped: dict[str, str]             # object id -> why it has no manipulation node
    moved: dict[str, Obstacle] = field(default_factory=dict)   # pushed, at their new place
    #: the nodes of pushed objects, now navigation nodes (their local searches still
    #: join a start or goal near where they stood)
    pushed: dict[str, ManipulationNode] = field(default_factory=dict)


def _reachable(nav: NavGraph, x: float, y: float) -> bool:
    """A contact point the robot can drive to: in some node's region (to a cell)."""
    r, c = (int(v) for v in nav.grid.world_to_cell(x, y))
    reg = nav.regions.region[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2]
    return bool((reg >= 0).any())


def _node_costs(nav: NavGraph, sources: list[int]) -> np.ndarray:
    return csgraph.dijkstra(nav.cost_matrix(), directed=True, indices=sources)


class PushCache:
    """The push plans of objects by what they depend on (the object's footprint, the map
    and the reachable cells in its window, the robot's radius and r_mani), the
    ``maxsize`` most recent kept. A push plan is most of what an object costs in G_H and
    depends on nothing else (not on its tag), so a new tag or a change of the map
    elsewhere rebuilds G_H without planning the pushes again."""

    def __init__(self, maxsize: int = 128) -> None:
        self.maxsize = maxsize
        self._plans: OrderedDict[bytes, list[PushPlan] | str] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(polygon: np.ndarray, window: OccupancyGrid, reach: np.ndarray,
            r_rob: float, r_mani: float) -> bytes:
        h = hashlib.blake2b(digest_size=20)
        for a in (np.asarray(polygon, float), window.state,
                  np.asarray(window.origin, float), np.asarray(reach, bool),
                  np.array([window.resolution, r_rob, r_mani], float)):
            a = np.ascontiguousarray(a)
            h.update(repr((a.shape, a.dtype.str)).encode())
            h.update(a.tobytes())
        return h.digest()

    def get(self, key: bytes) -> list[PushPlan] | str | None:
        found = self._plans.get(key)
        if found is None:
            self.misses += 1
        else:
            self.hits += 1
            self._plans.move_to_end(key)
        return found

    def put(self, key: bytes, plans: list[PushPlan] | str) -> None:
        self._plans[key] = plans
        self._plans.move_to_end(key)
        while len(self._plans) > self.maxsize:
            self._plans.popitem(last=False)

    def __len__(self) -> int:
        return len(self._plans)


#: nominal costs (work units, see :mod:`robot_app.planning.steps`) of an object's window
#: set-up, of its search from its node, and of one neighbour's detour search
WINDOW_UNITS = 1.5
SEARCH_UNITS = 3.0
DETOUR_UNITS = 2.5


def build_haptic_graph(nav: NavGraph, obstacles: list[Obstacle],
                       p: ManipulationParams | None = None,
                       push_cache: PushCache | None = None) -> HapticGraph:
    """G_H for the objects of ``nav``'s map (their footprints must be occupied in it);
    push plans are taken from and kept in ``push_cache`` when one is given."""
    return run_steps(haptic_graph_steps(nav, obstacles, p, push_cache))


def haptic_graph_steps(nav: NavGraph, obstacles: list[Obstacle],
                       p: ManipulationParams | None = None,
                       push_cache: PushCache | None = None) -> Steps[HapticGraph]:
    """:func:`build_haptic_graph` a slice at a time: per object its window
    (:data:`WINDOW_UNITS`), its push plan's slices (:func:`push_steps`; nothing when
    cached), its search (:data:`SEARCH_UNITS`) and its neighbours' detours
    (:data:`DETOUR_UNITS` each); returns G_H."""
    p = p or ManipulationParams()
    gh = nav.graph.copy()
    mnodes: dict[str, ManipulationNode] = {}
    skipped: dict[str, str] = {}
    grid = nav.grid
    r = nav.params.radius_m
    next_id = max(gh.nodes, default=-1) + 1
    for ob in obstacles:
        if ob.tag is None or not ob.tag.movable:
            skipped[ob.id] = "no movable tag (unknown, fixed or falls)"
            continue
        # work in a window around the object: the push, the changed cost map and the
        # local searches never reach further (SPEC: "recompute mc near o_i")
        centre = ob.polygon.mean(axis=0)
        r_obj = float(np.max(np.hypot(*(ob.polygon - centre).T)))
        pad = int(math.ceil(3 * r / grid.resolution)) + 2
        half = int(math.ceil((p.r_mani_m + r_obj + 2 * r) / grid.resolution)) + pad
        ccr, ccc = (int(v) for v in grid.world_to_cell(*centre))
        r0, r1 = max(ccr - half, 0), min(ccr + half + 1, grid.height)
        c0, c1 = max(ccc - half, 0), min(ccc + half + 1, grid.width)
        win = grid.crop(r0, r1, c0, c1)
        pp = prepare(win, ob.polygon, r)                               # step 1
        mc = cost_map(pp.md, pp.grid.state, r, nav.params.v_min_m_s,   # step 2
                      nav.params.v_max_m_s)
        # the rim's distances miss obstacles outside the window: never use it
        rim = np.ones(mc.shape, dtype=bool)
        rim[pad if r0 else 0:mc.shape[0] - (pad if r1 < grid.height else 0),
            pad if c0 else 0:mc.shape[1] - (pad if c1 < grid.width else 0)] = False
        mc[rim] = np.inf
        yield WINDOW_UNITS
        reach_mask = nav.regions.region[max(r0 - 1, 0):r1 + 1, max(c0 - 1, 0):c1 + 1] >= 0
        key = PushCache.key(ob.polygon, win, reach_mask, r, p.r_mani_m)
        pushes = push_cache.get(key) if push_cache is not None else None
        if pushes is None:
            pushes = yield from push_steps(
                pp, p.r_mani_m, reachable=lambda x, y: _reachable(nav, x, y), further=True)
            if push_cache is not None:
                push_cache.put(key, pushes)
        if isinstance(pushes, str):
            skipped[ob.id] = pushes
            continue
        push = pushes[0]
        tm = t_mani(ob.tag, push.push_length_m, nav.params.v_max_m_s, p)
        if not math.isfinite(tm):
            skipped[ob.id] = "not manipulable by this platform (force or drift)"
            continue
        cr, cc = (int(v) for v in win.world_to_cell(*pp.centre))       # step 3
        if not np.isfinite(mc[cr, cc]):
            skipped[ob.id] = "the robot cannot stand where the object is, even without it"
            continue
        # step 4: newly reachable cells that no region owns, connected to the node
        region = nav.regions.region[r0:r1, c0:c1]
        potential = nav.regions.potential[r0:r1, c0:c1]
        free_new = np.isfinite(mc) & (region < 0)
        lab, _ = ndimage.label(free_new, structure=np.ones((3, 3)))
        own = lab == lab[cr, cc] if lab[cr, cc] else np.zeros_like(free_new)
        own[cr, cc] = True
        # step 5: the regions next to it
        ring = ndimage.binary_dilation(own, structure=np.ones((3, 3))) & ~own & np.isfinite(mc)
        neigh = sorted({int(v) for v in region[ring] if v >= 0})
        if not neigh:
            skipped[ob.id] = "touches no region of the navigation graph"
            continue
        # step 6: search from the node through the window to the rim of each neighbour's
        # region, then down its potential MP to the neighbour node
        gg = grid_graph(mc, grid.resolution)
        w = mc.shape[1]
        dist, pred = csgraph.dijkstra(gg.matrix, directed=True,
                                      indices=int(gg.vertex[cr * w + cc]),
                                      return_predecessors=True)
        yield SEARCH_UNITS
        cost = {}
        rr, rc = np.nonzero(ring & (region >= 0))
        vv = gg.vertex[rr * w + rc]
        ok = vv >= 0
        total = np.full(len(rr), np.inf)
        total[ok] = dist[vv[ok]] + potential[rr[ok], rc[ok]]
        for n in neigh:
            sel = region[rr, rc] == n
            best = float(total[sel].min()) if sel.any() else math.inf
            if math.isfinite(best):
                cost[n] = best + 0.5 * tm
        # step 7: keep links that shorten some path between two neighbours: between
        # their nodes, or between their cells beside the object (the medial-axis detour
        # through far nodes can hide a push that saves much to whoever stands there)
        ids = sorted(cost)
        base = _node_costs(nav, ids) if ids else np.zeros((0, 0))
        local = yield from _local_detours(nav, mc, rim, (r0, r1, c0, c1), rr, rc,
                                          np.where(ok, dist[np.maximum(vv, 0)], np.inf),
                                          ids)
        keep: set[int] = set()
        best_gain = 0.0
        for a_i, a in enumerate(ids):
            for b_i, b in enumerate(ids[a_i + 1:], start=a_i + 1):
                via, before = cost[a] + cost[b], base[a_i, b]
                if via < (1.0 - p.significant) * before:
                    keep.update((a, b))
                    best_gain = max(best_gain, before - via if math.isfinite(before)
                                    else math.inf)
                # the way round beside the object, when the window holds it (else the
                # nodes' costs above say what the push gains)
                via, before = local[a_i, b_i, 0] + tm, local[a_i, b_i, 1]
                if math.isfinite(before) and via < (1.0 - p.significant) * before:
                    keep.update((a, b))
                    best_gain = max(best_gain, before - via)
        if not keep:
            skipped[ob.id] = "pushing it shortens no path"
            continue
        nid = next_id
        next_id += 1
        x, y = pp.centre
        cr, cc = cr + r0, cc + c0
        gh.add_node(nid, cell=(cr, cc), x=x, y=y, kind=MANIPULATION, object=ob.id)
        reach = LocalReach(r0, c0, mc.shape, gg.vertex, gg.cells, dist,
                           np.where(pred < 0, -1, pred), pp.grid, rim, mc)
        mn = ManipulationNode(nid, ob, push, tm, {k: cost[k] for k in sorted(keep)},
                              benefit_s=best_gain, reach=reach, pushes=tuple(pushes))
        for k, c in mn.neighbours.items():
            gh.add_edge(nid, k, cost_s=c, length_m=float(np.hypot(
                x - nav.graph.nodes[k]["x"], y - nav.graph.nodes[k]["y"])), manipulation=ob.id)
        mnodes[ob.id] = mn
    return HapticGraph(nav=nav, graph=gh, manipulation=mnodes, skipped=skipped)


def _local_detours(nav: NavGraph, mc_free: np.ndarray, rim: np.ndarray, box, rr: np.ndarray,
                   rc: np.ndarray, from_centre: np.ndarray, ids: list[int]
                   ) -> Steps[np.ndarray]:
    """For each pair of neighbour regions (a, b), beside the object: [0] the cheapest
    way from a's cells next to it to b's through where it stood (s, the cell-to-centre
    costs ``from_centre`` on both sides, no t_mani), [1] the cheapest way between those
    cells round the object, searched in the window (inf when the way round leaves it).
    The way round is costed at the speeds without the object (``mc_free``), only its
    cells impassable: the crawl beside an object is not a saving that pushing it buys,
    since the way through starts and ends beside it too."""
    r0, r1, c0, c1 = box
    region = nav.regions.region[r0:r1, c0:c1]
    n = len(ids)
    out = np.full((n, n, 2), np.inf)
    if n < 2:
        return out
    mc = np.where(np.isfinite(nav.mc[r0:r1, c0:c1]), mc_free, np.inf)
    mc[rim] = np.inf
    gg = grid_graph(mc, nav.grid.resolution)
    w = mc.shape[1]
    vv = gg.vertex[rr * w + rc]
    of = region[rr, rc]
    for i, a in enumerate(ids):
        src = vv[(of == a) & (vv >= 0)]
        near_a = from_centre[of == a]
        d = csgraph.dijkstra(gg.matrix, directed=True, indices=np.unique(src),
                             min_only=True) if len(src) else None
        for j in range(i + 1, n):
            sel = of == ids[j]
            via = float(near_a.min(initial=np.inf) + from_centre[sel].min(initial=np.inf))
            tgt = vv[sel & (vv >= 0)]
            before = float(d[tgt].min()) if d is not None and len(tgt) else math.inf
            out[i, j] = out[j, i] = (via, before)
        yield DETOUR_UNITS
    return out


def node_path(graph: nx.Graph, a: int, b: int) -> tuple[list[int], float] | None:
    """Cheapest node path by cost_s in G or G_H, or None."""
    try:
        cost, path = nx.single_source_dijkstra(graph, a, b, weight="cost_s")
    except nx.NetworkXNoPath:
        return None
    return path, float(cost)


OBJECTIVES = ("time", "fewest_pushes", "most_reliable")
#: per push, in seconds of route time: large enough to order by pushes first
PUSH_PENALTY_S = 1e5


def weighted(gh: HapticGraph, objective: str = "time") -> nx.Graph:
    """G_H with edge weights for a side condition: plain time; fewest pushes (each push
    outweighs any drive); most reliable (each push also costs its failure chance times a
    large penalty)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective {objective!r}: one of {', '.join(OBJECTIVES)}")
    g = gh.graph.copy()
    if objective == "time":
        return g
    by_obj = gh.manipulation
    for *_, d in g.edges(data=True):
        oid = d.get("manipulation")
        if oid is None:
            continue
        d["cost_s"] = d["cost_s"] + objective_extra_s(by_obj[oid], objective)
    return g


def objective_extra_s(mn: ManipulationNode, objective: str) -> float:
    """What one edge of ``mn`` costs on top of its time under ``objective`` (s)."""
    if objective == "fewest_pushes":
        return 0.5 * PUSH_PENALTY_S
    if objective == "most_reliable":
        return 0.5 * PUSH_PENALTY_S * (1.0 - mn.obstacle.tag.success_probability)
    return 0.0


def after_push(gh: HapticGraph, object_id: str) -> HapticGraph:
    """G_H after the object was pushed to its target: its node becomes a navigation node
    (no t_mani on its edges any more) and the object stands at its new place."""
    mn = gh.manipulation[object_id]
    g = gh.graph.copy()
    g.nodes[mn.id]["kind"] = "navigation"
    for k in list(g.neighbors(mn.id)):
        g.edges[mn.id, k]["cost_s"] -= 0.5 * mn.t_mani_s
        g.edges[mn.id, k].pop("manipulation", None)
    shift = np.subtract(mn.push.target, mn.obstacle.polygon.mean(axis=0))
    moved = Obstacle(mn.obstacle.id, mn.obstacle.polygon + shift, mn.obstacle.tag)
    rest = {k: v for k, v in gh.manipulation.items() if k != object_id}
    return HapticGraph(nav=gh.nav, graph=g, manipulation=rest, skipped=dict(gh.skipped),
                       moved={**gh.moved, object_id: moved},
                       pushed={**gh.pushed, object_id: mn})


def after_failed_push(gh: HapticGraph, object_id: str) -> HapticGraph:
    """G_H after pushing the object failed: its edges are impassable, so replanning finds
    the next best plan."""
    mn = gh.manipulation[object_id]
    g = gh.graph.copy()
    for k in list(g.neighbors(mn.id)):
        g.edges[mn.id, k]["cost_s"] = math.inf
    rest = {k: v for k, v in gh.manipulation.items() if k != object_id}
    return HapticGraph(nav=gh.nav, graph=g, manipulation=rest,
                       skipped={**gh.skipped, object_id: "the push failed"},
                       moved=dict(gh.moved), pushed=dict(gh.pushed))


def exploration_order(nav: NavGraph, robot_xy: tuple[float, float],
                      candidates: list[Obstacle], benefit_s: dict[str, float]) -> list[str]:
    """Which candidates to probe first (SPEC section 11): greedily the one whose benefit
    (Eqn. 6, s) most exceeds the drive there (straight-line time at v_max), from where the
    robot is, then from that candidate, and so on. Candidates without a benefit come last,
    nearest first."""
    here = np.asarray(robot_xy, dtype=float)
    left = {c.id: c.polygon.mean(axis=0) for c in candidates}
    order: list[str] = []
    v = nav.params.v_max_m_s
    def score(cid: str, here: np.ndarray) -> tuple[bool, float]:
        drive = float(np.hypot(*(left[cid] - here))) / v
        b = benefit_s.get(cid)
        if b is None:
            return True, drive
        return False, drive - b if math.isfinite(b) else -1e9

    while left:
        nxt = min(left, key=lambda cid: score(cid, here))
        order.append(nxt)
        here = left.pop(nxt)
    return order
