"""The ``robot-app`` command line: the robot's process (``run``, ``send``, ``diagram``),
graph, route, demo, and the sensor's commands (:mod:`robot_app.cli_sensor`).

Results go to stdout (JSON or one summary line), logs and errors to stderr. Bad input
exits with status 2 and one line saying what is wrong and where.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import networkx as nx

from robot_app.config import Config, load_config
from robot_app.errors import ConfigError, RobotAppError
from robot_app.log import configure_logging, get_logger
from robot_app.planning.mapio import load_any
from robot_app.planning.navgraph import NAVIGATION, GraphParams, NavGraph, build_nav_graph
from robot_app.planning.route import Route, route
from robot_app.render import graph_picture, regions_picture, route_picture, write_png

EXIT_BAD_INPUT = 2
EXIT_CONFIG = 78                 # sysexits EX_CONFIG, as the service documents


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be above 0")
    return value


def _build(args: argparse.Namespace, cfg: Config, map_path: str) -> NavGraph:
    log = get_logger(cmd=args.cmd, map=map_path)
    grid = load_any(map_path, cfg.map.bare_resolution_m, cfg.map.bare_free_min_gray)
    params = GraphParams.from_config(cfg, radius_m=getattr(args, "radius", None))
    log.info("building navigation graph", cells=grid.data.size, radius_m=params.radius_m)
    return build_nav_graph(grid, params, progress=lambda stage, s: log.info(
        "stage done", stage=stage, seconds=round(s, 3)))


def graph_json(nav: NavGraph) -> dict:
    """The documented graph.json form: nodes (id, x, y, kind) and edges (u, v, cost_s,
    length_m, polyline in world m)."""
    g = nav.grid
    nodes = [{"id": int(n), "x": round(d["x"], 4), "y": round(d["y"], 4), "kind": d["kind"]}
             for n, d in nav.graph.nodes(data=True)]
    edges = []
    for u, v in nav.graph.edges:
        cells = nav.edge_cells(u, v)
        xs, ys = g.cell_to_world(cells[:, 0], cells[:, 1])
        edges.append({"u": int(u), "v": int(v),
                      "cost_s": round(nav.graph.edges[u, v]["cost_s"], 4),
                      "length_m": round(nav.graph.edges[u, v]["length_m"], 4),
                      "polyline": [[round(float(x), 4), round(float(y), 4)]
                                   for x, y in zip(xs, ys, strict=True)]})
    return {"map": g.source, "resolution_m": g.resolution, "origin": list(g.origin),
            "radius_m": nav.params.radius_m, "nodes": nodes, "edges": edges}


def _write_json(path: Path, doc: dict) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc) + "\n", encoding="utf-8")
    except OSError as exc:
        raise RobotAppError(f"{path}: cannot write ({exc})") from None


def write_graph_outputs(nav: NavGraph, out: Path) -> list[Path]:
    """graph.json, graph.png and regions.png in ``out``."""
    _write_json(out / "graph.json", graph_json(nav))
    return [out / "graph.json", write_png(out / "graph.png", graph_picture(nav)),
            write_png(out / "regions.png", regions_picture(nav))]


def graph_summary(nav: NavGraph, seconds: float) -> str:
    g = nav.graph
    n_nav = sum(1 for _, k in g.nodes(data="kind") if k == NAVIGATION)
    return (f"{g.number_of_nodes()} nodes ({n_nav} navigation, {g.number_of_nodes() - n_nav} "
            f"connection), {g.number_of_edges()} edges, {nx.number_connected_components(g)} "
            f"components, {seconds:.3f} s")


def cmd_graph(args: argparse.Namespace, cfg: Config) -> int:
    t0 = time.perf_counter()
    nav = _build(args, cfg, args.map)
    seconds = time.perf_counter() - t0
    files = write_graph_outputs(nav, Path(args.out))
    print(f"graph: {graph_summary(nav, seconds)}; wrote {', '.join(map(str, files))}")
    return 0


def write_route_outputs(nav: NavGraph, r: Route, out: Path) -> Path:
    label = f"{r.length_m:.2f} m, {r.time_s:.1f} s"
    return write_png(out / "route.png", route_picture(nav, r.polyline, label))


def cmd_route(args: argparse.Namespace, cfg: Config) -> int:
    nav = _build(args, cfg, args.map)
    r = route(nav, tuple(args.start), tuple(args.goal))
    png = write_route_outputs(nav, r, Path(args.out))
    print(json.dumps(r.to_json()))
    get_logger(cmd="route").info("wrote picture", path=str(png))
    return 0


def cmd_demo(args: argparse.Namespace, cfg: Config) -> int:
    from robot_app.planning.demo_map import DEMO_GOAL, DEMO_MAP, DEMO_START

    out = Path(args.out)
    t0 = time.perf_counter()
    nav = _build(args, cfg, str(DEMO_MAP))
    seconds = time.perf_counter() - t0
    files = write_graph_outputs(nav, out)
    r = route(nav, DEMO_START, DEMO_GOAL)
    files.append(write_route_outputs(nav, r, out))
    _write_json(out / "route.json", r.to_json())
    files.append(out / "route.json")
    print(f"demo map {DEMO_MAP}")
    print(f"graph: {graph_summary(nav, seconds)}")
    print(f"route {DEMO_START} -> {DEMO_GOAL}: {r.length_m:.2f} m, {r.time_s:.1f} s, "
          f"{len(r.nodes)} graph nodes")
    print("pictures and data:")
    for f in files:
        print(f"  {f.resolve()}")
    return 0


def cmd_plan(args: argparse.Namespace, cfg: Config) -> int:
    from robot_app.planning import haptic_plan as hp
    from robot_app.render_plan import plan_picture, push_picture

    obstacles = hp.load_objects(args.objects)
    grid = load_any(args.map, cfg.map.bare_resolution_m, cfg.map.bare_free_min_gray)
    params = GraphParams.from_config(cfg, radius_m=args.radius)
    try:
        planner = hp.Planner(grid, obstacles, params)
    except RobotAppError as exc:        # an object the map cannot hold: the file's fault
        raise RobotAppError(f"{args.objects}: {exc}") from None
    start, goal = tuple(args.start), tuple(args.goal)
    # typed plans (None: no path joins the points); a bad start or goal is an error
    visual = hp.plan_or_none(planner, start, goal, "visual")
    haptic = hp.plan_or_none(planner, start, goal, "haptic")
    nav, gh = planner.nav, planner.haptic_graph
    out = Path(args.out)
    write_png(out / "plan.png", plan_picture(nav, gh, haptic))
    for oid in sorted({st.object_id for st in (haptic.push_steps if haptic else ())}):
        write_png(out / f"push_{oid}.png", push_picture(nav, gh, oid))
    print(json.dumps(hp.plan_doc(visual, haptic, planner.benefits())))
    return 0


def cmd_emulate(args: argparse.Namespace, cfg: Config) -> int:
    import tempfile

    link = args.link or str(Path(tempfile.mkdtemp(prefix="robot-app-")) / args.device)
    if args.device == "kobuki":
        from drivers.kobuki.emulator import KobukiEmulator
        emu = KobukiEmulator(link, command_timeout_s=args.command_timeout)
    else:
        from drivers.hokuyo.emulator import HokuyoEmulator
        emu = HokuyoEmulator(link)
    emu.start()
    print(f"{args.device} emulator on {emu.link.slave_name}, linked at {link}", flush=True)
    try:
        time.sleep(args.seconds) if args.seconds else _wait_forever()
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
    return 0


def _wait_forever() -> None:
    while True:
        time.sleep(3600)


#: the largest capture ``decode scip`` reads (bytes)
MAX_CAPTURE_BYTES = 64 * 1024 * 1024


def cmd_decode(args: argparse.Namespace, cfg: Config) -> int:
    from drivers import decode

    if args.protocol == "kobuki":
        text = "".join(args.data).replace(" ", "").replace(":", "")
        try:
            data = bytes.fromhex(text)
        except ValueError:
            raise RobotAppError(f"decode kobuki: {text[:40]!r} is not hex bytes") from None
        print(json.dumps(decode.kobuki(data)))
    else:
        path = Path(args.data[0])
        try:
            # read at most the limit and one byte more: a device such as /dev/zero never
            # ends, and a capture this size is not one
            with open(path, "rb") as fh:
                data = fh.read(MAX_CAPTURE_BYTES + 1)
        except OSError as exc:
            raise RobotAppError(f"{path}: cannot read ({exc})") from None
        if len(data) > MAX_CAPTURE_BYTES:
            raise RobotAppError(f"{path}: more than {MAX_CAPTURE_BYTES:,} bytes: a SCIP "
                                f"capture is smaller (an hour of scans at 10 Hz is about 50 MB)")
        print(json.dumps(decode.scip(data)))
    return 0


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="robot-app", description=__doc__.splitlines()[0])
    p.add_argument("--config", help="robot configuration TOML (default: config/robot.toml "
                   "or $ROBOT_APP_CONFIG)")
    p.add_argument("--log-level", default="info",
                   choices=["debug", "info", "warning", "error"])
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    g = sub.add_parser("graph", help="build the navigation graph of a map and draw it")
    g.add_argument("map", metavar="MAP", help="map_server YAML, or a bare image (ipa maps)")
    g.add_argument("--radius", type=_positive, help="robot radius r_rob (m); default: config")
    g.add_argument("--out", default="out", help="output folder (default: out)")
    g.set_defaults(func=cmd_graph)

    r = sub.add_parser("route", help="plan a route on a map's navigation graph")
    r.add_argument("map", metavar="MAP", help="map_server YAML, or a bare image (ipa maps)")
    r.add_argument("--from", dest="start", nargs=2, type=float, required=True,
                   metavar=("X", "Y"), help="start in world coordinates (m)")
    r.add_argument("--to", dest="goal", nargs=2, type=float, required=True,
                   metavar=("X", "Y"), help="goal in world coordinates (m)")
    r.add_argument("--radius", type=_positive, help="robot radius r_rob (m); default: config")
    r.add_argument("--out", default="out", help="output folder for route.png (default: out)")
    r.set_defaults(func=cmd_route)

    from robot_app.cli_sensor import add_commands
    add_commands(sub)
    from robot_app.cli_map import add_commands as add_map_commands
    add_map_commands(sub)
    from robot_app.cli_probe import add_commands as add_probe_commands
    add_probe_commands(sub)
    from robot_app.cli_sim import add_commands as add_sim_commands
    add_sim_commands(sub)
    from robot_app.cli_run import add_commands as add_run_commands
    add_run_commands(sub)
    from robot_app.cli_experiment import add_commands as add_experiment_commands
    add_experiment_commands(sub)
    from robot_app.cli_recording import add_commands as add_recording_commands
    add_recording_commands(sub)

    pl = sub.add_parser("plan", help="plan on the visuo-haptic graph: push or detour")
    pl.add_argument("map", metavar="MAP", help="map_server YAML, or a bare image (ipa maps)")
    pl.add_argument("--objects", required=True, help="OBJECTS.json: ids, footprints, tags")
    pl.add_argument("--from", dest="start", nargs=2, type=float, required=True,
                    metavar=("X", "Y"))
    pl.add_argument("--to", dest="goal", nargs=2, type=float, required=True, metavar=("X", "Y"))
    pl.add_argument("--radius", type=_positive, help="robot radius r_rob (m); default: config")
    pl.add_argument("--out", default="out", help="output folder for plan.png, push_<id>.png")
    pl.set_defaults(func=cmd_plan)

    em = sub.add_parser("emulate", help="run a Kobuki or Hokuyo emulator on a pty and print "
                        "the tty path to connect to")
    em.add_argument("device", choices=["kobuki", "hokuyo"])
    em.add_argument("--link", help="symlink to publish the pty at (default: a temp folder)")
    em.add_argument("--seconds", type=float, help="stop after this long (default: Ctrl-C)")
    em.add_argument("--command-timeout", type=_positive, metavar="S",
                    help="kobuki: stop the wheels after S s without a Base Control command "
                    "(a firmware timeout; default: keep the last command, as no source says "
                    "the real firmware stops)")
    em.set_defaults(func=cmd_emulate)

    dc = sub.add_parser("decode", help="what captured Kobuki or SCIP bytes contain (JSON)")
    dc.add_argument("protocol", choices=["kobuki", "scip"])
    dc.add_argument("data", nargs="+", metavar="HEX|FILE",
                    help="kobuki: hex bytes (spaces allowed); scip: a capture file")
    dc.set_defaults(func=cmd_decode)

    d = sub.add_parser("demo", help="graph and route on the built-in office map")
    d.add_argument("--out", default="demo-out", help="output folder (default: demo-out)")
    d.set_defaults(func=cmd_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    configure_logging(args.log_level)
    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        print(f"robot-app: error: {exc}", file=sys.stderr)
        # the service's config error: systemd must not restart it in a loop
        return EXIT_CONFIG if args.cmd == "run" else EXIT_BAD_INPUT
    try:
        return args.func(args, cfg)
    except RobotAppError as exc:
        print(f"robot-app: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
