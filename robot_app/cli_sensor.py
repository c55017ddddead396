"""``robot-app`` commands of the visuo-haptic sensor: foam-samples, calibrate-foam,
calibrate-camera, render-foam, foam-track."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from robot_app.calibfile import CalibrationError
from robot_app.config import DEFAULT_CAMERA, DEFAULT_CONFIG_PATH, DEFAULT_FOAM
from robot_app.errors import RobotAppError
from robot_app.log import get_logger
from robot_app.perception.calibration import calibration_chart, fit_foam, read_samples
from robot_app.perception.camera import load_camera, save_camera
from robot_app.perception.foam import load_foam, save_foam
from robot_app.perception.foam_material import PURFoam, plate_press_samples, samples_csv
from robot_app.perception.primitives import best_primitive
from robot_app.perception.snake import FoamTracker, Measurement
from robot_app.render import write_png
from robot_app.render_foam import overlay

CONFIG_DIR = DEFAULT_CONFIG_PATH.parent
IMAGE_SUFFIXES = (".png",)


def cmd_foam_samples(args: argparse.Namespace, cfg) -> int:
    rows = plate_press_samples(PURFoam(), width_m=args.width_m, height_m=args.height_m,
                               contact_length_m=args.length_m, seed=args.seed)
    out = Path(args.out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(samples_csv(rows), encoding="utf-8")
    except OSError as exc:
        raise RobotAppError(f"{out}: cannot write ({exc})") from None
    print(f"wrote {len(rows)} plate-press samples of the three-region PUR model to {out}")
    return 0


def cmd_calibrate_foam(args: argparse.Namespace, cfg) -> int:
    samples = read_samples(args.samples)
    contact = args.contact_length_m or args.length_m
    try:
        res = fit_foam(samples, length_m=args.length_m, width_m=args.width_m,
                       height_m=args.height_m, contact_length_m=contact,
                       max_strain=args.max_strain, material=args.material,
                       mounting_radius_m=args.mounting_radius_m)
    except CalibrationError as exc:
        raise CalibrationError(f"{args.samples}: cannot fit the foam: {exc}") from None
    out = Path(args.out)
    save_foam(res.foam, out, header=f"Foam calibration from {args.samples} "
              f"({int(samples.loading.sum())} loading samples of {len(samples.loading)})\n"
              f"written by robot-app calibrate-foam")
    png = write_png(out.with_suffix(".png"), calibration_chart(
        samples, res, args.width_m, args.height_m, contact))
    c = res.foam.pressure_coeffs_pa
    print(json.dumps({"foam": str(out), "picture": str(png),
                      "pressure_coeffs_pa": [round(v, 3) for v in c],
                      "strain_range": [round(v, 4) for v in res.foam.strain_range],
                      "residual_rms_pa": round(res.residual_rms_pa, 2),
                      "monotone": res.monotone}))
    return 0


def _rod_outline(foam) -> np.ndarray:
    """The idle rod's top outline (foam frame, m): inner edge, then outer edge back."""
    s = np.linspace(-foam.length_m / 2, foam.length_m / 2, 41)
    inner, normal = foam.inner_curve(s)
    return np.vstack([inner, (inner + foam.width_m * normal)[::-1]])


def cmd_calibrate_camera(args: argparse.Namespace, cfg) -> int:
    from robot_app.perception import camera_calibration as cc
    board = cc.Board.parse(args.board)
    foam = load_foam(args.foam or DEFAULT_FOAM)
    if args.plate is None and args.camera is None:
        raise cc.CameraCalibrationError("calibrate-camera: without --plate, R and P0 must "
                                        "come from an existing camera file: give --camera")
    if args.plate is not None and args.camera is not None:
        raise cc.CameraCalibrationError("calibrate-camera: --plate measures R and P0, "
                                        "--camera would give them: give one of the two")
    log = get_logger(cmd="calibrate-camera")
    views, size = [], None
    files = cc.image_files(args.images)
    for k, f in enumerate(files):
        img = cc.read_image(f)
        if size is None:
            size = (img.shape[1], img.shape[0])
        elif (img.shape[1], img.shape[0]) != size:
            raise cc.CameraCalibrationError(
                f"{f}: {img.shape[1]}x{img.shape[0]} px, the first image ({files[0].name}) "
                f"is {size[0]}x{size[1]}: all views must come from one camera mode")
        v = cc.find_board(board, img, f.name)
        views.append(v)
        log.info("view", image=f.name, corners=len(v.ids), problem=v.problem,
                 done=f"{k + 1}/{len(files)}")
    intr = cc.calibrate_intrinsics(board, views, size, f"--images {args.images}")
    outline = _rod_outline(foam)
    report = {"views_used": len(intr.views), "views_skipped": [
        {"image": n, "problem": p} for n, p in intr.skipped],
        "reprojection_rms_px": round(intr.rms_px, 4),
        "K": intr.K.round(3).tolist(), "dist": intr.dist.round(6).tolist()}
    out = Path(args.out)
    plate_img = plate_view = None
    if args.plate is not None:
        plate_img = cc.read_image(args.plate)
        if (plate_img.shape[1], plate_img.shape[0]) != size:
            raise cc.CameraCalibrationError(
                f"--plate {args.plate}: {plate_img.shape[1]}x{plate_img.shape[0]} px, the "
                f"views are {size[0]}x{size[1]}: the same camera mode is needed")
        plate_view = cc.find_board(board, plate_img, Path(args.plate).name)
        pose = cc.plate_pose(plate_view, intr.K, intr.dist, np.array(args.plate_offset_m),
                             f"--plate {args.plate}")
        R, P0 = pose.R, pose.P0
        report |= {"plate_corners": pose.corners, "plate_rms_px": round(pose.rms_px, 4)}
        where = f"--plate {args.plate}"
    else:
        old = load_camera(args.camera)
        R, P0, where = old.R, old.P0, f"--camera {args.camera}"
    cam = cc.camera_from(intr, R, P0, outline, where)
    save_camera(cam, out, header=(
        f"Camera calibration: {len(intr.views)} views of a {board.cols}x{board.rows} "
        f"ChArUco board ({board.dictionary}) in {args.images}, RMS {intr.rms_px:.3f} px; "
        + (f"foam frame from {args.plate}, board origin at {list(args.plate_offset_m)} m "
           f"in the foam frame" if args.plate else f"foam frame from {args.camera}")
        + "\nwritten by robot-app calibrate-camera"))
    report = {"camera": str(out)} | report | {"foam_origin_m": cam.P0.round(5).tolist()}
    if plate_img is not None:
        report["picture"] = str(write_png(out.with_suffix(".png"),
                                          cc.picture(plate_img, plate_view, cam, outline)))
    print(json.dumps(report))
    return 0


def cmd_render_foam(args: argparse.Namespace, cfg) -> int:
    from sim.foam_camera import render
    from sim.scene_file import load_scene

    spec = load_scene(args.scene)
    cam = load_camera(args.camera or spec.camera or DEFAULT_CAMERA)
    foam = load_foam(args.foam or spec.foam or DEFAULT_FOAM)
    out = Path(args.out)
    log = get_logger(cmd="render-foam")
    names = []
    for k, scene in enumerate(spec.frames):
        img, truth = render(cam, foam, scene)
        name = f"frame_{k:04d}"
        write_png(out / f"{name}.png", img)
        (out / f"{name}.json").write_text(json.dumps(
            {"frame": f"{name}.png", **truth.to_json(),
             "objects": [o.to_json() for o in spec.objects_at(k)]}) + "\n")
        names.append(name)
        log.info("rendered", frame=name, contacts=len(truth.regions))
    print(f"rendered {len(names)} frames ({cam.width}x{cam.height}) with truth into {out}")
    return 0


def contacts_json(m: Measurement, prims: list) -> list[dict]:
    return [{"s1_m": round(c.s1_m, 5), "s2_m": round(c.s2_m, 5),
             "force_n": round(c.force_n, 4), "saturated": c.saturated,
             "primitive": None if p is None else p.to_json()}
            for c, p in zip(m.contacts, prims, strict=True)]


def fit_contacts(tracker: FoamTracker, m: Measurement) -> list:
    """The best primitive of each contact region (or None)."""
    out = []
    for k, c in enumerate(m.contacts):
        sl = slice(c.i0, c.i1 + 1)
        out.append(best_primitive(m.contour_m[sl], m.delta_m[sl], tracker.normals[sl],
                                  detail=m.detail[k] if k < len(m.detail) else None))
    return out


def cmd_foam_track(args: argparse.Namespace, cfg) -> int:
    cam = load_camera(args.camera)
    foam = load_foam(args.foam)
    folder = Path(args.frames)
    if not folder.is_dir():
        raise RobotAppError(f"{folder}: no such folder of frames")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise RobotAppError(f"{folder}: no PNG frames")
    out = Path(args.out) if args.out else None
    tracker = FoamTracker(cam, foam)
    log = get_logger(cmd="foam-track")
    for path in files:
        frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if frame is None:
            print(f"robot-app: {path.name}: unreadable frame, skipped", file=sys.stderr)
            continue
        if (frame.shape[1], frame.shape[0]) != (cam.width, cam.height):
            print(f"robot-app: {path.name}: frame is {frame.shape[1]}x{frame.shape[0]}, the "
                  f"camera file says {cam.width}x{cam.height}; skipped", file=sys.stderr)
            continue
        if tracker.t_idle is None:
            tracker.initialise(frame)
            log.info("initialised on the idle rod", frame=path.name)
        m = tracker.track(frame, detail=True)
        prims = fit_contacts(tracker, m)
        print(json.dumps({"frame": path.name, "contacts": contacts_json(m, prims),
                          "unseen": [[round(a, 4), round(b, 4)] for a, b in m.unseen],
                          "hidden": [[round(a, 4), round(b, 4)] for a, b in m.hidden]}),
              flush=True)
        if out is not None:
            write_png(out / f"overlay_{path.stem}.png", overlay(frame, cam, m, prims,
                                                                path.name))
    if tracker.t_idle is None:
        raise RobotAppError(f"{folder}: no readable frame of the camera's size")
    return 0


def add_commands(sub) -> None:
    """Register the sensor commands on the main parser's subparsers."""
    geo = argparse.ArgumentParser(add_help=False)
    geo.add_argument("--length-m", type=float, default=0.25, help="rod length L (m)")
    geo.add_argument("--width-m", type=float, default=0.02, help="rod width w (m)")
    geo.add_argument("--height-m", type=float, default=0.01, help="rod height h (m)")

    s = sub.add_parser("foam-samples", parents=[geo],
                       help="plate-press samples from the documented PUR foam model")
    s.add_argument("--out", required=True, help="samples CSV to write")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=cmd_foam_samples)

    c = sub.add_parser("calibrate-foam", parents=[geo],
                       help="fit f(strain) to plate-press samples; write the foam file")
    c.add_argument("samples", metavar="SAMPLES.csv",
                   help="header displacement_m,force_n,phase (loading|unloading)")
    c.add_argument("--out", required=True, help="foam file (TOML) to write; a PNG beside it")
    c.add_argument("--contact-length-m", type=float, help="plate contact length (m); "
                   "default: the rod length")
    c.add_argument("--max-strain", type=float, default=0.68,
                   help="largest strain fitted; densification lies beyond")
    c.add_argument("--material", default="PUR foam")
    c.add_argument("--mounting-radius-m", type=float, default=0.0,
                   help="radius of a curved mounting plate (m); 0 = straight")
    c.set_defaults(func=cmd_calibrate_foam)

    cal = sub.add_parser("calibrate-camera", help="K and dist from views of a ChArUco board; "
                        "the foam frame (R, P0) from the board lying on the mounting plate; "
                        "write the camera file and a picture to check it")
    cal.add_argument("--images", required=True, metavar="DIR",
                    help="folder of views of the board, tilted and placed differently "
                    "(at least 5 with the board found)")
    cal.add_argument("--board", required=True, metavar="charuco:COLSxROWS:SQUARE_M:MARKER_M"
                    "[:DICT]", help="the board: squares (as cv2.aruco.CharucoBoard counts "
                    "them), square and marker side (m), the ArUco dictionary (default "
                    "DICT_5X5_100)")
    cal.add_argument("--plate", metavar="IMAGE", help="an image of the board lying flat, face "
                    "up, on the mounting plate, its top edge away from the robot; without "
                    "it only K and dist are measured")
    cal.add_argument("--plate-offset-m", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                    metavar=("DX", "DY", "DZ"), help="where the board's top-left outer "
                    "corner lies in the foam frame (m; z below the foam's top is negative)")
    cal.add_argument("--camera", help="without --plate: the camera file whose R and P0 are "
                    "kept")
    cal.add_argument("--foam", help="the foam file, for the rod drawn on the picture and the "
                    "geometry check (default: config/foam_pur.toml)")
    cal.add_argument("--out", required=True, help="camera file (TOML) to write; a PNG beside "
                    "it")
    cal.set_defaults(func=cmd_calibrate_camera)

    r = sub.add_parser("render-foam", help="render camera frames of a scene with truth")
    r.add_argument("--scene", required=True, help="scene JSON (sim/scene_file.py)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--camera", help="camera file (default: config/camera.toml)")
    r.add_argument("--foam", help="foam file (default: config/foam_pur.toml)")
    r.set_defaults(func=cmd_render_foam)

    t = sub.add_parser("foam-track", help="track the foam over a folder of frames")
    t.add_argument("--camera", required=True, help="camera file (TOML or JSON)")
    t.add_argument("--foam", required=True, help="foam file (TOML or JSON)")
    t.add_argument("--frames", required=True, help="folder of PNG frames, the first idle")
    t.add_argument("--out", help="folder for overlay pictures")
    t.set_defaults(func=cmd_foam_track)

