"""The foam sensor's robustness matrix on two renderers that share no drawing code:
condition x force RMS, worst error, spurious and missed contacts, contacts on idle
frames (:mod:`sim.sensor_matrix` says what each condition renders and the targets).

Run: python bench/robustness.py [--quick] [--only TEXT] [--renderer project|mesh|both]
[--rig NAME=VALUE ...] [--png PATH]. ``--rig`` changes the mesh renderer's rig (another
robot: camera height, pitch, resolution, rod width, bevel; the fields of
``sim.mesh_camera.Rig``). Prints figures, never asserts; the PNG (default
robustness.png in the current directory) shows the matrix green where every target is
met.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import cv2  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from sim.sensor_matrix import (  # noqa: E402
    FORCES_N,
    RENDERERS,
    RMS_TARGET_N,
    WORST_TARGET,
    conditions,
    figure,
    measure,
    on_rig,
    rig_overrides,
)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="three forces instead of six")
    ap.add_argument("--only", help="conditions whose name contains this")
    ap.add_argument("--renderer", choices=[*RENDERERS, "both"], default="both")
    ap.add_argument("--png", default="robustness.png", help="the matrix as a picture")
    ap.add_argument("--rig", nargs="+", default=[], metavar="NAME=VALUE",
                    help="the mesh renderer's rig changed (fields of sim.mesh_camera.Rig)")
    a = ap.parse_args()
    try:
        rig = rig_overrides(a.rig)
    except ValueError as exc:
        ap.error(str(exc))
    cv2.setNumThreads(1)
    forces = (0.5, 2.0, 7.0) if a.quick else FORCES_N
    rends = RENDERERS if a.renderer == "both" else (a.renderer,)
    print(f"foam sensor robustness; forces {forces} N; targets: idle no contact, RMS <= "
          f"{RMS_TARGET_N} N, worst (>= 1 N) <= {WORST_TARGET:.0%}, no spurious contact")
    rows = []
    t0 = time.perf_counter()
    for rd in rends:
        conds = conditions(rd)
        if rd == "mesh" and rig:
            conds = on_rig(conds, rig)
        conds = {k: v for k, v in conds.items() if not a.only or a.only in k}
        print(f"\n  {rd} renderer" + (f", rig {rig}" if rd == "mesh" and rig else ""))
        print(f"  {'condition':32s} {'RMS N':>7s} {'worst':>7s} {'spur.':>5s} "
              f"{'missed':>6s} {'idle':>4s}  verdict")
        passed = 0
        for i, (name, cond) in enumerate(conds.items(), 1):
            r = measure(name, cond, rd, forces)
            rows.append(r)
            passed += r.ok
            if r.error:
                print(f"  {name:32s} refused: {r.error[:90]}")
            else:
                print(f"  {name:32s} {r.rms_n:7.3f} {r.worst:7.1%} {r.spurious:5d} "
                      f"{r.missed:6d} {r.idle_contacts:4d}  {'ok' if r.ok else 'MISSED'}",
                      flush=True)
            print(f"    ({rd} {i}/{len(conds)}, {time.perf_counter() - t0:.0f} s)",
                  file=sys.stderr)
        print(f"  {rd} renderer: conditions meeting every target: {passed} of {len(conds)}")
    figure(rows, a.png)
    print(f"\nmatrix picture: {a.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
