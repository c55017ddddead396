"""Background threads (the recordings' encoders) run below the control loop's priority."""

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


def test_the_probe_writer_and_the_jpeg_worker_lower_themselves(monkeypatch, tmp_path):
    import numpy as np

    import robot_app.perception.probe as probe_mod
    import robot_app.recording.encoder as encoder_mod
    from tests.sensor_helpers import camera, foam

    called = []
    monkeypatch.setattr(probe_mod, "lower_this_thread",
                        lambda: called.append(threading.current_thread().name))
    monkeypatch.setattr(encoder_mod, "lower_this_thread",
                        lambda: called.append(threading.current_thread().name))
    w = probe_mod.ProbeWriter(tmp_path / "p", camera(), foam(), 5.0, 0.03)
    w.frame(0.0, np.zeros((4, 4, 3), np.uint8))
    w.close(timeout_s=30.0)
    j = encoder_mod.JpegWorker(80)
    j.close()
    assert sorted(called) == ["jpeg-encoder", "probe-writer"]
