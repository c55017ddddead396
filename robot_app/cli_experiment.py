"""``robot-app experiment SCENE --from X Y --to X Y``: the paper's experiment (visual
run, exploration, haptic run) by the firmware process in the simulator. Progress and a
table against the paper's figures go to stderr, the documented JSON to stdout."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile

#: the paper's office (Sec. IV-C): the visual and the haptic run, planned = executed
PAPER = {"visual": (6.0, 26.0), "haptic": (1.8, 14.0)}


def _row(name: str, run: dict | None) -> str:
    paper_m, paper_s = PAPER[name]
    if run is None:
        return f"{name:<8} {'(no plan)':>22} {'':>24}   {paper_m:>5.1f} m {paper_s:>5.0f} s"
    p, e = run["planned"], run["executed"]
    reached = "" if e["reached"] else "  NOT REACHED"
    return (f"{name:<8} {p['length_m']:>7.2f} m {p['time_s']:>7.1f} s    "
            f"{e['length_m']:>7.2f} m {e['time_s']:>7.1f} s   {paper_m:>5.1f} m "
            f"{paper_s:>5.0f} s{reached}")


def table(doc: dict) -> str:
    """The visual and the haptic run side by side with the paper's figures."""
    lines = [f"{'run':<8} {'planned':>22}    {'executed':>22}   {'paper':>13}",
             _row("visual", doc["visual"]), _row("haptic", doc["haptic"])]
    h = doc["haptic"]
    pushes = h["pushes"] if h else []
    lines.append("pushes in the haptic run: " + (", ".join(
        f"{p['object']} ({'ok' if p['ok'] else 'failed'}, peak {p['peak_force_n']:.1f} N)"
        for p in pushes) or "none") + " (paper: one, the stool)")
    if doc["visual"] and h and doc["visual"]["executed"]["time_s"]:
        ratio = h["executed"]["time_s"] / doc["visual"]["executed"]["time_s"]
        lines.append(f"haptic / visual executed time: {ratio:.2f} (paper: {14 / 26:.2f})")
    loc = doc["localisation"]
    lines.append(f"localisation RMS: {loc['rms_m']} m, {loc['rms_rad']} rad; collisions: "
                 f"{doc['collisions']}; faults: {len(doc['faults'])}")
    ex = doc["exploration"]
    lines.append(f"explored {len(ex['probed'])} objects in {ex['time_s']:.0f} s")
    return "\n".join(lines)


def cmd_experiment(args: argparse.Namespace, cfg) -> int:
    from robot_app.experiment import run_experiment
    from robot_app.process.run import replace_section
    from robot_app.render_experiment import write_pictures

    def progress(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    state = args.state_dir
    if state is None:
        # nothing of a throw-away state dir outlives the run, so neither the run nor its
        # probes (a few GB of frames, most of a core to encode) are recorded: --state-dir
        # keeps both
        state = tempfile.mkdtemp(prefix="robot-app-experiment-")
        cfg = replace_section(cfg, "recording", enabled=False)
        cfg = replace_section(cfg, "process", record_probes=False)
    try:
        e = run_experiment(args.scene, tuple(args.start), tuple(args.goal), state,
                           map_path=args.map, real_time=args.real_time, cfg=cfg,
                           progress=progress)
    finally:
        if args.state_dir is None:
            shutil.rmtree(state, ignore_errors=True)
    print(table(e.doc), file=sys.stderr)
    if args.out:
        for p in write_pictures(e, args.out):
            print(f"experiment: wrote {p}", file=sys.stderr)
    print(json.dumps(e.doc))
    return 0


def add_commands(sub) -> None:
    x = sub.add_parser("experiment", help="the paper's experiment in the simulator: a "
                       "visual run, exploration, a haptic run (JSON on stdout)")
    x.add_argument("scene", metavar="SCENE", help="a scene file (config/scenes/*.toml)")
    x.add_argument("--from", dest="start", nargs=2, type=float, required=True,
                   metavar=("X", "Y"), help="the start (map m)")
    x.add_argument("--to", dest="goal", nargs=2, type=float, required=True,
                   metavar=("X", "Y"), help="the goal (map m)")
    x.add_argument("--out", help="write the pictures here")
    x.add_argument("--map", help="plan on this map (map_server YAML) instead of the "
                   "scene's own or its walls and objects rasterised")
    x.add_argument("--real-time", action="store_true", help="pace the simulation to the "
                   "wall clock (default: as fast as it can)")
    x.add_argument("--state-dir", help="the process's state directory (default: a new "
                   "temporary one)")
    x.set_defaults(func=cmd_experiment)
