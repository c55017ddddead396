"""Benchmark of the recording's cost to the loop (``make bench``): the firmware probes
the office stool in the simulator (every camera frame read, the probe's frames PNG-encoded,
scans at 10 Hz) with the MCAP recording on, then off, as the baseline. Prints the loop's
p99 lateness and its callbacks over budget, the wall time, and the recording's size and
write rate, with ratios against the run without it."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import robot_app.process.run as run_mod  # noqa: E402
from robot_app.config import load_config  # noqa: E402
from robot_app.process.run import replace_section  # noqa: E402
from robot_app.process.sim_probe import sim_probe  # noqa: E402
from robot_app.recording.recorder import recording_files  # noqa: E402

OFFICE = REPO / "config" / "scenes" / "office.toml"


def one(recording: bool) -> dict:
    stats: list[dict] = []
    close = run_mod.Process.close

    def keep(self):
        st = self.reactor.stats
        stats.append(st.percentiles_ms() | {"over": st.over_budget})
        close(self)

    run_mod.Process.close = keep
    try:
        cfg = replace_section(load_config(), "recording", enabled=recording)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            sim_probe(OFFICE, "stool", Path(tmp) / "probe", cfg, state_dir=Path(tmp) / "s")
            wall = time.perf_counter() - t0
            size = sum(p.stat().st_size for p in recording_files(Path(tmp) / "s" / "recordings"))
    finally:
        run_mod.Process.close = close
    return stats[-1] | {"wall": wall, "mb": size / 1e6}


def main() -> None:
    off = one(False)
    on = one(True)
    print("recording (a probe of the office stool, as fast as the simulator goes)")
    print(f"  loop p99 lateness: {on['p99_ms']} ms recording vs {off['p99_ms']} ms without "
          f"({(on['p99_ms'] or 0) / max(off['p99_ms'] or 1e-9, 1e-9):.2f}x); callbacks over "
          f"budget {on['over']} vs {off['over']}")
    print(f"  wall {on['wall']:.1f} s vs {off['wall']:.1f} s ({on['wall'] / off['wall']:.2f}x)")
    print(f"  recorded {on['mb']:.0f} MB ({on['mb'] / on['wall']:.0f} MB/s of wall time)")


if __name__ == "__main__":
    main()
