"""The event loop: timers, posted work from other threads, errors, budgets, sim time."""

import threading
import time

from robot_app.process.reactor import NEVER, Reactor, SimTime


def test_timers_run_in_order_and_reschedule_themselves():
    r = Reactor()
    seen = []
    t0 = r.monotonic()

    def every(now):
        seen.append(now)
        if len(seen) == 3:
            r.end()
        return now + 0.01

    r.register_timer(every, t0)
    r.run()
    assert len(seen) == 3 and seen[1] - seen[0] >= 0.009
    assert r.stats.percentiles_ms()["p99_ms"] is not None


def test_posted_work_from_another_thread_runs_on_the_loop_thread():
    r = Reactor()
    ran_on = []
    loop_thread = threading.current_thread()
    r.register_timer(lambda now: r.monotonic() + 5.0, NEVER, "idle")

    def from_worker():
        r.post(lambda now, x: (ran_on.append((threading.current_thread(), x)), r.end()), 7)

    threading.Thread(target=from_worker).start()
    r.run()
    assert ran_on == [(loop_thread, 7)]


def test_a_failing_callback_is_reported_and_the_loop_goes_on():
    errors = []
    r = Reactor(on_error=lambda name, exc: errors.append((name, type(exc).__name__)))
    calls = []

    def bad(now):
        calls.append(now)
        if len(calls) == 1:
            raise ZeroDivisionError("x")
        r.end()
        return NEVER

    r.register_timer(bad, r.monotonic(), "bad timer")
    r.run()
    assert errors == [("bad timer", "ZeroDivisionError")] and len(calls) == 2
    assert r.stats.errors == 1


def test_a_slow_callback_is_counted_over_its_budget():
    r = Reactor(budget_s=0.005)

    def slow(now):
        time.sleep(0.02)
        r.end()
        return NEVER

    r.register_timer(slow, r.monotonic(), "slow planner")
    r.run()
    assert r.stats.over_budget == 1 and r.stats.worst[0] == "slow planner"


def test_sim_time_advances_only_when_idle_and_in_whole_steps():
    t = [0.0]
    r = Reactor(SimTime(lambda: t[0], lambda s: t.__setitem__(0, t[0] + s), step_s=0.005))
    seen = []

    def tick(now):
        seen.append(round(now, 6))
        if len(seen) == 5:
            r.end()
        return now + 0.02

    r.register_timer(tick, 0.0)
    r.run()
    assert seen == [0.0, 0.02, 0.04, 0.06, 0.08]
