"""How well any estimator can know a circle's radius from one frame of the foam contour
(the accuracy target: every circle's radius within 10 %). Not a timing: a study, run
by hand.

The renderer's true contour of each test cylinder, with only the per-frame edge noise the
accuracy tests prescribe (the foam's fuzzy edge: 0.1 mm at knots 1 mm apart, which gives
the about 70 um static point noise), is fitted by Pratt on the true contact core (points
deformed by at least half the peak: an oracle no tracker has). Prints, per object and
force, the share of frames whose radius lands within 10 % and the 90th percentile error.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.perception.primitives import pratt_circle  # noqa: E402
from tests.sensor_helpers import NOISE, RADIUS, foam, frame  # noqa: E402


def main(trials: int = 300) -> int:
    f = foam()
    rng = np.random.default_rng(0)
    for kind in sorted(RADIUS):
        for force in (0.5, 1.5, 3.0):
            _, truth = frame(kind, force, 1000 + int(force * 10), edge_jitter_m=0.0)
            s, d = truth.s_m, truth.delta_m
            inner, n = f.inner_curve(s)
            core = d >= 0.5 * d.max()
            knots = np.linspace(s[0], s[-1], int(f.length_m / 0.001) + 1)
            err = []
            for _ in range(trials):
                jit = np.interp(s, knots, rng.normal(0, NOISE["edge_jitter_m"], len(knots)))
                pts = inner + (f.width_m - d - jit)[:, None] * n
                err.append(abs(pratt_circle(pts[core])[2] / RADIUS[kind] - 1))
            err = np.array(err)
            print(f"{kind} at {force} N: {np.mean(err <= 0.10):.0%} of frames within 10 %, "
                  f"90th percentile error {np.percentile(err, 90):.1%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
