"""Benchmark of the visuo-haptic graph (SPEC section 9). Run: make bench.

On willow_full (r_rob 0.18 m): building G_H with 20 manipulation nodes (object-sized
candidates of the map with movable tags), and plan queries through G_H, with the
visual-only query (G) in the same run; and the Planner a running robot keeps: its first
plan (which builds G and G_H) against a second one on the cached graphs. Prints figures
only.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.haptic_tag import HapticTag  # noqa: E402
from robot_app.planning.candidates import find_candidates  # noqa: E402
from robot_app.planning.haptic_graph import Obstacle, build_haptic_graph, node_path  # noqa: E402
from robot_app.planning.haptic_plan import with_objects  # noqa: E402
from robot_app.planning.mapio import load_map  # noqa: E402
from robot_app.planning.navgraph import GraphParams, build_nav_graph  # noqa: E402
from robot_app.planning.planner import Planner  # noqa: E402
from robot_app.planning.route import Unreachable  # noqa: E402

SHARED = Path(os.environ.get("ROBOT_APP_SHARED", REPO.parent / "shared"))
TAG = HapticTag(static_friction_n=5.0, dynamic_friction_n=4.5, drift=0.03, fixed=False,
                fall=False, explorations=3)


def main() -> int:
    path = SHARED / "maps/willow_full/willow-full-0.05.yaml"
    if not path.exists():
        print(f"haptic_bench: skipped, {path} not found")
        return 0
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    grid = load_map(path)
    nav0 = build_nav_graph(grid, GraphParams(radius_m=0.18))
    # stools in narrow passages: skeleton cells 0.3-0.45 m from the walls, 3 m apart
    rows, cols = np.nonzero(nav0.skeleton & (nav0.md > 0.3) & (nav0.md < 0.45))
    rng = np.random.default_rng(5)
    order = rng.permutation(len(rows))
    spots: list[tuple[float, float]] = []
    for k in order:
        x, y = (float(v) for v in grid.cell_to_world(rows[k], cols[k]))
        if all(np.hypot(x - a, y - b) > 3.0 for a, b in spots):
            spots.append((x, y))
    h = 0.15
    stools = [Obstacle(f"stool{k}", np.array([[x - h, y - h], [x + h, y - h], [x + h, y + h],
                                              [x - h, y + h]]), TAG)
              for k, (x, y) in enumerate(spots)]
    nav_all = build_nav_graph(with_objects(grid, stools), GraphParams(radius_m=0.18))
    useful = build_haptic_graph(nav_all, stools).manipulation
    chosen = [ob for ob in stools if ob.id in useful][:20]
    nav = build_nav_graph(with_objects(grid, chosen), GraphParams(radius_m=0.18))
    cands = find_candidates(nav0.grid)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        gh = build_haptic_graph(nav, chosen)
        times.append(time.perf_counter() - t0)
    ext = float(np.median(times))
    print(f"willow_full: {len(cands)} object-sized candidates in the map; {len(stools)} stools "
          f"placed in narrow passages, {len(chosen)} of them worth a manipulation node")
    print(f"willow_full: G_H with {len(gh.manipulation)} "
          f"manipulation nodes built in {ext * 1000:.0f} ms (median of 3; target <= 500 ms: "
          f"{'ok' if ext <= 0.5 else 'MISSED'})")
    rng = np.random.default_rng(2)
    nodes = list(nav.graph.nodes)
    pairs = [tuple(rng.choice(nodes, 2, replace=False)) for _ in range(100)]
    tv, th, better, pushing = [], [], 0, []
    for a, b in pairs:
        t0 = time.perf_counter()
        v = node_path(nav.graph, int(a), int(b))
        tv.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        h = node_path(gh.graph, int(a), int(b))
        th.append(time.perf_counter() - t0)
        if h and (v is None or h[1] < v[1] - 1e-9):
            better += 1
            pushing.append((int(a), int(b)))
    mh, mv = np.median(th) * 1000, np.median(tv) * 1000
    print(f"plan query through G_H: median {mh:.2f} ms, p95 {np.percentile(th, 95) * 1000:.2f}"
          f" ms (target <= 10 ms: {'ok' if mh <= 10 else 'MISSED'}); visual-only query on G: "
          f"median {mv:.2f} ms; {better} of {len(pairs)} routes cheaper with a push")
    planner_figure(grid, chosen, nav, pushing + [(int(a), int(b)) for a, b in pairs])
    return 0


def planner_figure(grid, chosen: list[Obstacle], nav, pairs: list[tuple[int, int]]) -> None:
    """The Planner a behaviour keeps: the first plan builds G and G_H, a second one (the
    same query, one that pushes if any does) runs on the cached graphs; then the median
    of 20 further queries."""
    xy = {n: (nav.graph.nodes[n]["x"], nav.graph.nodes[n]["y"]) for pr in pairs for n in pr}
    planner = Planner(grid, chosen, GraphParams(radius_m=0.18))
    s, g = xy[pairs[0][0]], xy[pairs[0][1]]
    t0 = time.perf_counter()
    first = planner.plan(s, g)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    planner.plan(s, g)
    t_second = time.perf_counter() - t0
    more = []
    for a, b in pairs[1:21]:
        t0 = time.perf_counter()
        try:
            planner.plan(xy[a], xy[b])
        except Unreachable:
            pass
        more.append(time.perf_counter() - t0)
    print(f"Planner (willow_full, {len(chosen)} objects): first plan {t_first * 1000:.0f} ms "
          f"(builds G {planner.build_s['nav'] * 1000:.0f} ms and G_H "
          f"{planner.build_s['haptic'] * 1000:.0f} ms), second plan on the cached graphs "
          f"{t_second * 1000:.2f} ms: {t_first / t_second:.0f}x faster; {first.pushes} "
          f"push(es) in the plan; median of {len(more)} more queries "
          f"{np.median(more) * 1000:.2f} ms; builds {planner.builds}")


if __name__ == "__main__":
    raise SystemExit(main())
