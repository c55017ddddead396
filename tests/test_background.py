"""Background threads (the live view's and recording's JPEG encoder) run below the
control loop's priority."""

import os
import sys
import threading

import pytest

from robot_app.background import BACKGROUND_NICE, lower_this_thread


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_a_background_thread_runs_niced_and_the_caller_does_not():
    before = os.getpriority(os.PRIO_PROCESS, 0)
    seen = {}

    def work():
        tid = threading.get_native_id()
        seen["ok"] = lower_this_thread()
        seen["nice"] = os.getpriority(os.PRIO_PROCESS, tid)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen["ok"] is True
    assert seen["nice"] == min(19, before + BACKGROUND_NICE)
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == before


def test_the_jpeg_worker_lowers_itself(monkeypatch):
    """The live view's and recording's JPEGs may drop frames (they are for people);
    a probe recording may not (it replays to the tag), so its writer keeps its priority."""
    import robot_app.recording.encoder as encoder_mod

    called = []
    monkeypatch.setattr(encoder_mod, "lower_this_thread",
                        lambda: called.append(threading.current_thread().name))
    j = encoder_mod.JpegWorker(80)
    j.close()
    assert called == ["jpeg-encoder"]
