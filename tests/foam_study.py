"""The foam sensor's accuracy study (like the paper's Fig. 7), shared by the tests
and the benchmark: objects pressed at forces from 0.5 N to 7 N, repeated frames."""

from __future__ import annotations

import functools
from dataclasses import dataclass

from robot_app.cli_sensor import fit_contacts
from tests.sensor_helpers import EXPECTED_KIND, MAKERS, frame, idle_frame, tracker

FORCES = (0.5, 1.5, 3.0, 5.0, 7.0)
#: a 90-degree box corner densifies the rod before 7 N: up to 3 N
CORNER_FORCES = (0.5, 1.0, 2.0, 3.0)
REPEATS = 3


@dataclass(frozen=True)
class Trial:
    kind: str
    force_n: float
    seed: int
    measured_n: float | None
    saturated: bool
    primitive: object | None
    truth_n: float


@functools.cache
def study() -> tuple[Trial, ...]:
    tr = tracker()
    for seed in range(2, 12):        # the rod is idle while the robot approaches
        tr.track(idle_frame(seed))
    out = []
    for kind in MAKERS:
        for f in (CORNER_FORCES if kind == "box_corner" else FORCES):
            for r in range(REPEATS):
                seed = 1000 + 17 * r + int(f * 10)
                img, truth = frame(kind, f, seed)
                m = tr.track(img, detail=True)
                main = max(m.contacts, key=lambda c: c.force_n) if m.contacts else None
                prims = fit_contacts(tr, m)
                prim = prims[m.contacts.index(main)] if main else None
                out.append(Trial(kind, f, seed, main.force_n if main else None,
                                 bool(main and main.saturated), prim,
                                 sum(x["force_n"] for x in truth.regions)))
    return tuple(out)


def kind_ok(t: Trial) -> bool:
    return t.primitive is not None and t.primitive.kind == EXPECTED_KIND[t.kind]
