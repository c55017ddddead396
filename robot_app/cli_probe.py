"""``robot-app tag PROBE_DIR`` or ``robot-app tag RECORDING.mcap --object ID``: replay a
probe (a probe folder, or a probe out of a run's MCAP recording) into a haptic tag,
printed as one JSON object (the tag keys, undefined ones null, and the events), and draw
timeline.png: force, deformation, platform and object travel against time, phases shaded,
events marked."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from robot_app.errors import RobotAppError
from robot_app.haptic_tag import EVENTS, NUMERIC
from robot_app.perception.probe import Acquired, acquire_probe, read_probe
from robot_app.perception.scene_tracking import scene_params
from robot_app.plot import Chart
from robot_app.render import write_png

PHASES = (("contact", "motion", (225, 240, 255)), ("motion", "stopped", (225, 255, 225)),
          ("stopped", None, (245, 230, 230)))
EVENT_BGR = {"contact": (0, 0, 200), "motion": (0, 150, 0), "stopped": (150, 0, 0),
             "fall": (0, 120, 255), "textureless": (120, 120, 120)}


def tag_json(acq: Acquired) -> dict:
    """The tag keys (undefined ones null) and the events, as the CLI prints them."""
    t = acq.tag
    out = {k: getattr(t, k) for k in NUMERIC + ("primitive",) + EVENTS}
    out["frames"], out["travel_m"] = t.frames, round(t.travel_m, 5)
    out["odometry_travel_m"] = round(t.odometry_travel_m, 5)
    if acq.refused is not None:
        out["refused"] = acq.refused
    if acq.travel_note is not None:
        out["travel_note"] = acq.travel_note
    out["events"] = [{"name": e.name, "t_s": e.t_s} for e in acq.events]
    return out


def timeline_picture(acq: Acquired) -> np.ndarray:
    """Four stacked charts over time (s); phases shaded, events as vertical lines."""
    tl = acq.timeline
    t = np.asarray(tl.t_s)
    span = (float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    at = {e.name: e.t_s for e in acq.events}
    rows = [("force (N)", np.asarray(tl.force_n)),
            ("foam deformation (mm)", 1000 * np.asarray(tl.delta_m)),
            ("platform travel (mm)", 1000 * np.asarray(tl.platform_m)),
            ("object travel (mm)", 1000 * np.asarray(tl.object_m))]
    panels = []
    for label, y in rows:
        top = float(y.max()) if len(y) and y.max() > 0 else 1.0
        c = Chart(span, (0.0, 1.1 * top), "t (s)", label, size=(900, 200))
        for a, b, colour in PHASES:
            if a in at:
                c.band(at[a], at.get(b, span[1]) if b else span[1], colour)
        c.line(t, y, (40, 40, 40), 2)
        for name, ts in at.items():
            c.vline(ts, EVENT_BGR.get(name, (0, 0, 255)), 2)
        panels.append(c.render())
    return np.vstack(panels)


def cmd_tag(args: argparse.Namespace, cfg) -> int:
    src = Path(args.probe)
    if src.suffix == ".mcap":
        if not args.object:
            raise RobotAppError(f"{src}: a recording holds many probes: name one with "
                                f"--object ID")
        from robot_app.recording.probes import extract_probe
        folder = Path(args.out) if args.out else src.with_name(f"{src.stem}-{args.object}")
        src = extract_probe(args.probe, args.object, folder, args.index)
    elif args.object:
        raise RobotAppError(f"{src}: --object picks a probe out of a recording (.mcap); a "
                            f"probe folder holds one")
    probe = read_probe(src)
    acq = acquire_probe(probe, scene_params(cfg.scene))
    print(json.dumps(tag_json(acq)))
    out = Path(args.out) if args.out else src
    out.mkdir(parents=True, exist_ok=True)
    write_png(out / "timeline.png", timeline_picture(acq))
    return 0


def add_commands(sub) -> None:
    t = sub.add_parser("tag", help="replay a probe recording into a haptic tag")
    t.add_argument("probe", metavar="PROBE_DIR|RECORDING.mcap",
                   help="a probe folder, or a run's MCAP recording (with --object)")
    t.add_argument("--object", help="with a recording: the probed object's id")
    t.add_argument("--index", type=int, default=-1,
                   help="with a recording: which of the object's probes (0 the first; "
                        "default -1, the last)")
    t.add_argument("--out", help="where timeline.png goes (default: the probe folder; from a "
                   "recording, the rebuilt probe folder, default <recording>-<ID>/ beside it)")
    t.set_defaults(func=cmd_tag)
