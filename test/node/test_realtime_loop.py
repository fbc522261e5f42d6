"""The realtime loop's guard on SCHED_FIFO: a loop that runs behind (its ticks outgrow the
period, so it never sleeps) gives up FIFO, so that normal threads get the core, and asks for it
again later. The scheduler calls are recorded, not made (no real-time thread in the tests)."""
import os
import threading
import time

import pytest

from pgbox_sim.node import realtime_loop
from pgbox_sim.node.loop_timing import LoopStats
from pgbox_sim.node.realtime_loop import RealtimeLoop

rclpy_logging = pytest.importorskip("rclpy.logging")


def _run(monkeypatch, work_s, ticks, retry_s=60.0):
    calls = []
    monkeypatch.setattr(realtime_loop.os, "sched_setscheduler",
                        lambda pid, policy, param: calls.append((policy, param.sched_priority)))
    monkeypatch.setattr(realtime_loop, "FIFO_RETRY_S", retry_s)
    done = threading.Event()
    count = [0]

    def tick():
        count[0] += 1
        end = time.perf_counter() + work_s
        while time.perf_counter() < end:
            pass
        if count[0] >= ticks:
            done.set()
        return work_s

    # rclpy's logger, which refuses a call site whose severity changes (info, then warning)
    loop = RealtimeLoop(1e-3, tick, LoopStats(), priority=40,
                        logger=rclpy_logging.get_logger("realtime_loop_test"))
    loop.start()
    assert done.wait(30.0)
    loop.stop()
    return loop, calls


def test_a_loop_that_keeps_up_keeps_fifo(monkeypatch):
    loop, calls = _run(monkeypatch, work_s=50e-6, ticks=300)
    assert calls == [(os.SCHED_FIFO, 40)]
    assert loop.fifo and loop.demotions == 0 and loop.scheduling() == "SCHED_FIFO 40"


def test_a_loop_whose_ticks_outgrow_the_period_drops_fifo_then_asks_again(monkeypatch):
    # 1.5 ms of work per 1 ms period: from the second tick on, none begins on time
    loop, calls = _run(monkeypatch, work_s=1.5e-3, ticks=realtime_loop.FIFO_BUSY_TICKS + 30,
                       retry_s=0.01)
    assert calls[0] == (os.SCHED_FIFO, 40)
    assert (os.SCHED_OTHER, 0) in calls
    assert calls.index((os.SCHED_OTHER, 0)) == 1
    assert calls[2] == (os.SCHED_FIFO, 40)   # asked again after FIFO_RETRY_S
    assert loop.demotions >= 1 and "demotions" in loop.scheduling()


def test_a_refused_priority_leaves_normal_scheduling(monkeypatch):
    def refuse(pid, policy, param):
        raise PermissionError("Operation not permitted")
    monkeypatch.setattr(realtime_loop.os, "sched_setscheduler", refuse)
    done = threading.Event()
    loop = RealtimeLoop(1e-3, lambda: done.set() or 0.0, LoopStats(), priority=40)
    loop.start()
    assert done.wait(10.0)
    loop.stop()
    assert not loop.fifo and loop.scheduling() == "normal"
