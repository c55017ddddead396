"""The reliability campaign, one report of figures (``make reliability``; ``--short`` is
the quick form). Run: python bench/reliability.py [--short] [--soak-min N] [--kills N]

1. Fuzzing: command lines into a running process (one reply each, a valid state, STATUS
   answers, no motion without a DRIVE); bytes through each protocol parser (random,
   bit-flipped frames, frames spliced into garbage: never a raise, every intact frame
   found) with the time per byte for a 10x longer stream as the flatness ratio; every
   kind of input file mutated (a clear error or success, never a traceback or a hang)
   and the store (refused or its row reported, bytes unchanged).
2. Kills: SIGKILL at random moments during exploration, a restart each time: the tags
   acknowledged before each kill are there after it. Faults over the real drivers on
   the emulators' ptys: how soon the wheels stop after the laser is unplugged while
   navigating (s, limit 0.5), how many 20 ms periods the base still moves after the
   frame that carries a closed bumper (limit 1: the driver's answer to that frame), and,
   the Kobuki unplugged while driving, how soon the emulated firmware's command timeout
   stops the wheels, the driver reconnecting after the replug with a stop first.
3. Soak: explore and navigate cycles in the office on the simulator's clock: RSS, open
   file descriptors and loop p99, the first 10 minutes against the last.
Prints figures only; exit 1 if any defect was found.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.log import configure_logging  # noqa: E402
from robot_app.reliability import parsers  # noqa: E402
from robot_app.reliability.commands import fuzz_lines  # noqa: E402
from robot_app.reliability.files import mutate_files, mutate_store, small_probe  # noqa: E402
from robot_app.reliability.kills import kill_campaign  # noqa: E402
from robot_app.reliability.soak import soak  # noqa: E402


def say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


TWO_ROOMS = REPO / "config" / "scenes" / "two_rooms.toml"


def _laser_stop_s(folder: Path) -> float | None:
    """From the laser's pty going away mid-navigation to a zero Base Control on the
    wire (s); None if no stop came within 5 s."""
    from tests.process_helpers import run_until, send, sim_process
    proc, sim = sim_process(folder, TWO_ROOMS, wired=True)
    try:
        send(proc, "GOTO X=3.2 Y=1.2 MODE=visual")
        run_until(proc, lambda: abs(sim.world.vel[0]) > 0.05, 20.0)
        t0 = time.monotonic()
        sim.emulators[1].inject("unplug")
        if run_until(proc, lambda: sim.world.cmd == (0.0, 0.0), 5.0):
            return time.monotonic() - t0
        return None
    finally:
        proc.close()


def _bumper_periods(folder: Path) -> float | None:
    """20 ms feedback periods the base still moved after the first frame with the bumper
    closed, while the operator's DRIVE held it going; None if it never stopped."""
    from drivers.kobuki.protocol import BUMPER_BITS, bits_of
    from tests.process_helpers import after_trip, run_until, send, sim_process, trip_base
    proc, sim = sim_process(folder, TWO_ROOMS, wired=True)
    try:
        base = sim.emulators[0]
        trip = trip_base(base, "bumper", bits_of({"centre"}, BUMPER_BITS))
        send(proc, "DRIVE V=0.2 W=0 T=5")
        run_until(proc, lambda: base.state.speed_mm_s > 0, 5.0)
        run_until(proc, lambda: False, 0.3)
        trip["armed"] = True
        run_until(proc, lambda: False, 0.5)
        speeds = after_trip(trip["trace"])
        return float(speeds.index(0)) if 0 in speeds else None
    finally:
        proc.close()


BASE_TIMEOUT_S = 0.6             # the emulated firmware's command timeout (kobuki_node's)


def _base_unplug_s(folder: Path) -> float | None:
    """The Kobuki's pty goes away while an operator's DRIVE holds it going: from the last
    Base Control the firmware received to its timeout stop (s of emulated time), if the
    process also faulted on the base, its driver reconnected after the replug and its
    first command there was a stop; None otherwise."""
    from tests.process_helpers import run_until, send, sim_process
    proc, sim = sim_process(folder, TWO_ROOMS, wired=True, base_timeout_s=BASE_TIMEOUT_S)
    try:
        base = sim.emulators[0]
        send(proc, "DRIVE V=0.2 W=0 T=5")
        run_until(proc, lambda: base.state.speed_mm_s > 0, 5.0)
        reconnects = proc.base.counters["reconnects"]
        base.inject("unplug")
        if not run_until(proc, lambda: base.state.timeout_stops and proc.robot.state
                         == "fault", 5.0):
            return None
        stopped_s = (base.state.timeout_stops[0] - base.state.last_command_ms) / 1000.0
        mark = len(base.state.commands)
        base.inject("replug")
        if not run_until(proc, lambda: proc.base.counters["reconnects"] > reconnects and
                         len(base.state.commands) > mark, 10.0):
            return None
        return stopped_s if base.state.speed_mm_s == 0 else None
    finally:
        proc.close()


def fault_stops(work: Path, repeats: int) -> dict[str, list[float]]:
    """The real drivers over the emulators' ptys, in real time, ``repeats`` times each:
    :func:`_laser_stop_s` as ``laser_s``, :func:`_bumper_periods` as ``bumper_periods``,
    :func:`_base_unplug_s` as ``base_s`` (the runs that never stopped left out)."""
    laser = [_laser_stop_s(work / f"laser{i}") for i in range(repeats)]
    bumper = [_bumper_periods(work / f"bumper{i}") for i in range(repeats)]
    base = [_base_unplug_s(work / f"base{i}") for i in range(repeats)]
    return {"laser_s": [v for v in laser if v is not None],
            "bumper_periods": [v for v in bumper if v is not None],
            "base_s": [v for v in base if v is not None]}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--short", action="store_true", help="the quick form (about a minute)")
    ap.add_argument("--lines", type=int, help="command lines to fuzz (default 1e5; short 2e3)")
    ap.add_argument("--bytes", type=int, help="bytes per parser (default 1e6; short 1e5)")
    ap.add_argument("--files", type=int, help="mutants per file kind (default 50; short 6)")
    ap.add_argument("--kills", type=int, help="SIGKILLs during exploration (default 20; "
                    "short 2)")
    ap.add_argument("--soak-min", type=float, help="simulated minutes of soak (default 120; "
                    "short 0)")
    a = ap.parse_args()
    short = a.short
    lines = a.lines or (2000 if short else 100_000)
    nbytes = a.bytes or (100_000 if short else 1_000_000)
    per_kind = a.files or (6 if short else 50)
    kills = a.kills if a.kills is not None else (2 if short else 20)
    soak_min = a.soak_min if a.soak_min is not None else (0 if short else 120)
    configure_logging("error")
    defects = 0
    print("reliability campaign" + (" (short form)" if short else ""))
    with tempfile.TemporaryDirectory(prefix="robot-app-reliability-") as tmp:
        work = Path(tmp)
        # 1a. the command port
        from tests.process_helpers import fake_process, run_for, run_until
        proc = fake_process(work / "lines")
        run_until(proc, lambda: proc.robot.state == "idle")
        t0 = time.perf_counter()
        lf = fuzz_lines(proc, lines, seed=1, run_for=run_for)
        proc.close()
        print(f"  command lines fuzzed: {lf.lines} in {time.perf_counter() - t0:.0f} s, "
              f"each one reply ({lf.replies_ok} ok, {lf.refused} refused); motion without "
              f"a drive: {lf.moved_without_drive}; STATUS failures after: {lf.status_failures}")
        defects += lf.moved_without_drive + lf.status_failures
        # 1b. the parsers
        for name, fn in (("kobuki", parsers.fuzz_kobuki), ("scip", parsers.fuzz_scip)):
            # the rates are each the best of a few runs of the same stream: one run of a
            # shared machine's timing is mostly its neighbours'
            smalls = [fn(nbytes // 10, seed=2) for _ in range(5)]
            bigs = [fn(nbytes, seed=3) for _ in range(3)]
            small, big = smalls[0], bigs[0]
            rate_small = min(r.us_per_byte for r in smalls)
            rate_big = min(r.us_per_byte for r in bigs)
            print(f"  {name}: {big.bytes_fed} bytes fuzzed, {big.frames_planted} intact frames "
                  f"planted, {big.lost} lost; {rate_big:.3f} us/byte "
                  f"({rate_big / max(rate_small, 1e-9):.2f}x the rate of a "
                  f"stream 10x shorter, best of 3 and of 5 runs)")
            defects += big.lost + small.lost
        n = parsers.random_bytes_never_raise(nbytes, seed=4)
        print(f"  random bytes through every parser: {n}, no exception")
        # 1c. files
        probe = small_probe(work / "probe")
        camp = mutate_files(work / "files", per_kind, seed=5, probe_folder=probe, progress=say)
        st = mutate_store(work / "store", per_kind * 6, seed=6)
        kinds = camp.per_kind() | {"store": len(st.outcomes)}
        print(f"  files mutated: {sum(kinds.values())} ("
              + ", ".join(f"{k} {v}" for k, v in kinds.items()) + ")")
        problems = camp.problems + st.problems
        print(f"    clear errors {sum(o.code == 2 for o in camp.outcomes + st.outcomes)}, "
              f"still valid {sum(o.code == 0 for o in camp.outcomes + st.outcomes)}, "
              f"defects {len(problems)}")
        for o in problems[:10]:
            print(f"    DEFECT {o.kind}: {o.mutation}: {o.problem} ({o.error[:120]})")
        defects += len(problems)
        # 2. kills
        if kills:
            kr = kill_campaign(work / "kills", kills, seed=7, progress=say)
            print(f"  kills survived: {kr.kills}, restarts {kr.restarts_ok}; tags acknowledged "
                  f"before a kill {kr.tags_acknowledged}, kept {kr.tags_kept}, lost "
                  f"{len(kr.lost)}")
            defects += len(kr.lost) + (kr.restarts_ok != kr.kills + 1)
        # 2b. sensors unplugged and tripped, over the real drivers
        runs = 2 if short else 10
        fs = fault_stops(work / "faults", runs)
        for key, what, limit in (("laser_s", "laser unplugged mid-navigation: stopped in",
                                  0.5),
                                 ("bumper_periods", "bumper closed while driving: 20 ms "
                                  "periods moved from its frame on (1: stopped by the "
                                  "answer to that frame)", 1.0),
                                 ("base_s", "Kobuki unplugged while driving: the firmware's "
                                  f"{BASE_TIMEOUT_S:g} s command timeout stopped the wheels "
                                  "(then reconnected, first command a stop) in",
                                  BASE_TIMEOUT_S + 0.02)):
            v = fs[key]
            print(f"  {what} median {np.median(v):.3f}, max {max(v):.3f} over {len(v)} "
                  f"runs (limit {limit:g})" if v else f"  {what}: NO STOP SEEN")
            defects += (runs - len(v)) + sum(x > limit for x in v)   # no stop: a defect
        # 3. soak
        if soak_min > 0:
            rep = soak(soak_min * 60.0, progress=say).summary()
            print(f"  soak: {rep['simulated_s'] / 60:.0f} min simulated, {rep['cycles']} "
                  f"cycles; RSS (medians of the first and last 10 min) {rep['rss_mb_start']}"
                  f" -> {rep['rss_mb_end']} MB (growth {rep['rss_growth_mb']} MB, fitted "
                  f"slope {rep['rss_slope_mb_per_h']} MB/h); settled at each cycle's end "
                  f"(collected and trimmed), growth over the cycles after the warm-up by a "
                  f"fitted line: {rep['settled_rss_growth_mb']} MB (standard error "
                  f"{rep['settled_rss_growth_se_mb']} MB); fds "
                  f"{rep['fds_start']} -> "
                  f"{rep['fds_end']}; "
                  f"loop p99 {rep['loop_p99_ms_first_10min']} ms first 10 min, "
                  f"{rep['loop_p99_ms_last_10min']} ms last 10 min; faults "
                  f"{len(rep['faults'])}")
            for f in rep["faults"][:10]:
                print(f"    FAULT {f}")
            defects += len(rep["faults"]) + ((rep["rss_growth_mb"] or 0) > 10) + \
                ((rep["fds_end"] or 0) > (rep["fds_start"] or 0))
    print(f"  defects: {defects}")
    return 1 if defects else 0


if __name__ == "__main__":
    raise SystemExit(main())
