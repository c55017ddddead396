"""Benchmark of the navigation graph (SPEC section 8). Run: make bench.

On willow_full and nav2_warehouse with r_rob = 0.18 m, pinned to one core:
- the time of each build stage and the total (median of --builds runs);
- route queries over --pairs random reachable start/goal pairs (same free area);
- in the same run the baseline, an optimal 8-connected grid search over the same cost map
  (scipy.sparse.csgraph.dijkstra), its query time, the speed-up and the ratio of the
  graph route's time estimate to the grid optimum.
Prints figures only; no assertion, since the machines are shared and noisy.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy import ndimage  # noqa: E402
from scipy.sparse import csgraph  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.planning.mapio import load_map  # noqa: E402
from robot_app.planning.navgraph import STAGES, GraphParams, build_nav_graph  # noqa: E402
from robot_app.planning.regions import grid_graph  # noqa: E402
from robot_app.planning.route import route  # noqa: E402

SHARED = Path(os.environ.get("ROBOT_APP_SHARED", REPO.parent / "shared"))
MAPS = {"willow_full": "maps/willow_full/willow-full-0.05.yaml",
        "nav2_warehouse": "maps/nav2_warehouse/warehouse.yaml"}
TARGET_BUILD_S = 1.0          # willow_full, one core
TARGET_QUERY_MS = 5.0
TARGET_SPEEDUP = 50.0
TARGET_COST_RATIO = 1.25


def pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def verdict(ok: bool) -> str:
    return "ok" if ok else "MISSED"


def bench_map(name: str, path: Path, builds: int, pairs: int, seed: int) -> dict:
    grid = load_map(path)
    params = GraphParams(radius_m=0.18)
    runs = []
    for i in range(builds):
        nav = build_nav_graph(grid, params)
        runs.append(nav.timings)
        print(f"  build {i + 1}/{builds}: {nav.timings['total']:.3f} s", flush=True)
    stage_s = {s: float(np.median([r[s] for r in runs])) for s in STAGES + ("total",)}
    g = nav.graph
    print(f"{name}: {grid.width}x{grid.height} cells, {int(nav.reachable.sum())} reachable, "
          f"{g.number_of_nodes()} nodes, {g.number_of_edges()} edges")
    print(f"  stage times (median of {builds} builds):")
    for s in STAGES:
        print(f"    {s:15s} {stage_s[s] * 1000:8.1f} ms")
    print(f"    {'total':15s} {stage_s['total'] * 1000:8.1f} ms (first, cold build: "
          f"{runs[0]['total'] * 1000:.1f} ms)")

    # random reachable pairs in the same free area, so that both planners find a route
    lab, _ = ndimage.label(nav.reachable, structure=np.ones((3, 3)))
    cells = np.argwhere(nav.reachable)
    rng = np.random.default_rng(seed)
    chosen = []
    while len(chosen) < pairs:
        a, b = cells[rng.integers(len(cells), size=2)]
        if lab[tuple(a)] == lab[tuple(b)] and tuple(a) != tuple(b):
            chosen.append((a, b))
    gg = grid_graph(nav.mc, grid.resolution)
    # each planner is timed in its own loop over the same pairs, so that neither runs
    # with caches the other has just flushed
    q_graph, q_grid, ratios, estimates = [], [], [], []
    for a, b in chosen:
        s = tuple(float(v) for v in grid.cell_to_world(*a))
        t = tuple(float(v) for v in grid.cell_to_world(*b))
        t0 = time.perf_counter()
        r = route(nav, s, t)
        q_graph.append(time.perf_counter() - t0)
        estimates.append(r.time_s)
    for k, (a, b) in enumerate(chosen):
        va = int(gg.vertex[a[0] * grid.width + a[1]])
        vb = int(gg.vertex[b[0] * grid.width + b[1]])
        t0 = time.perf_counter()
        best = float(csgraph.dijkstra(gg.matrix, directed=True, indices=va)[vb])
        q_grid.append(time.perf_counter() - t0)
        if best > 0:
            ratios.append(estimates[k] / best)
        if (k + 1) % 20 == 0:
            print(f"  grid queries {k + 1}/{pairs}", flush=True)
    q_graph_ms = np.array(q_graph) * 1000
    q_grid_ms = np.array(q_grid) * 1000
    med_graph, med_grid = float(np.median(q_graph_ms)), float(np.median(q_grid_ms))
    res = {"build_s": stage_s["total"], "query_ms": med_graph, "grid_ms": med_grid,
           "speedup": med_grid / med_graph, "ratio": float(np.median(ratios))}
    print(f"  route query: median {med_graph:.2f} ms, p95 {np.percentile(q_graph_ms, 95):.2f} ms"
          f" (target <= {TARGET_QUERY_MS} ms: {verdict(med_graph <= TARGET_QUERY_MS)})")
    print(f"  grid baseline (csgraph.dijkstra, 8-connected, same cost map): median "
          f"{med_grid:.1f} ms, p95 {np.percentile(q_grid_ms, 95):.1f} ms")
    print(f"  speed-up graph vs grid: {res['speedup']:.0f}x (target >= {TARGET_SPEEDUP:.0f}x: "
          f"{verdict(res['speedup'] >= TARGET_SPEEDUP)})")
    print(f"  time estimate / grid optimum: median {res['ratio']:.3f}, p95 "
          f"{np.percentile(ratios, 95):.3f}, max {max(ratios):.3f} (target median <= "
          f"{TARGET_COST_RATIO}: {verdict(res['ratio'] <= TARGET_COST_RATIO)})")
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=100)
    ap.add_argument("--builds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    if not SHARED.exists():
        print(f"graph_bench: skipped, shared maps not found at {SHARED}")
        return 0
    pin_one_core()
    results = {}
    for name, rel in MAPS.items():
        results[name] = bench_map(name, SHARED / rel, args.builds, args.pairs, args.seed)
        print()
    w = results["willow_full"]
    print(f"summary: willow_full build {w['build_s']:.3f} s (target <= {TARGET_BUILD_S} s on one "
          f"core: {verdict(w['build_s'] <= TARGET_BUILD_S)})")
    for name, r in results.items():
        print(f"summary: {name}: query {r['query_ms']:.2f} ms, {r['speedup']:.0f}x faster than "
              f"the grid baseline, cost ratio {r['ratio']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
