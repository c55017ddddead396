"""Background work (encoding frames for recordings) that must not take the control
loop's core when the machine is busy."""

from __future__ import annotations

import os
import threading

#: how much lower (nice levels) a background thread runs than the process
BACKGROUND_NICE = 10


def lower_this_thread() -> bool:
    """Run the calling thread ``BACKGROUND_NICE`` levels below the process (Linux keeps a
    nice value per thread): on a contended core the scheduler gives the control loop its
    ticks first and the encoder the rest. False where the system has no such thing."""
    tid = getattr(threading, "get_native_id", None)
    if tid is None or not hasattr(os, "setpriority"):
        return False
    try:
        now = os.getpriority(os.PRIO_PROCESS, tid())
        os.setpriority(os.PRIO_PROCESS, tid(), min(19, now + BACKGROUND_NICE))
        return True
    except OSError:
        return False
