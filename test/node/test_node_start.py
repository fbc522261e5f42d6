"""gearbox_sim's start in this process: the realtime loop's first tick may come the moment its
thread starts, so the node must be complete by then; a tick that raises ends the node loudly
(exit status 1, the traceback logged) instead of leaving a node that answers but never
publishes again; the loop trace records what was published."""
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from pgbox_sim.node import gearbox_node  # noqa: E402
from pgbox_sim.node.loop_trace import read_trace  # noqa: E402
from pgbox_sim.node.realtime_loop import RealtimeLoop  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_the_loop_starts_only_when_the_node_is_complete(monkeypatch, context, tmp_path):
    """The worst case of the race: the first tick runs the moment the thread is started (on
    the old code the loop started before the diagnostics were set up, and a tick that came
    first died with AttributeError: the node ran on and published nothing, one start in six
    on this VM)."""
    ticks = []

    def start_and_tick_at_once(loop):
        ticks.append(loop.tick())   # raises if the node is not complete

    monkeypatch.setattr(RealtimeLoop, "start", start_and_tick_at_once)
    trace = tmp_path / "trace.bin"
    node = gearbox_node.GearboxSimNode(context=context, parameter_overrides=[
        rclpy.parameter.Parameter("cpu_dma_latency_us", value=-1),
        rclpy.parameter.Parameter("realtime_priority", value=0),
        rclpy.parameter.Parameter("loop_trace", value=str(trace))])
    try:
        assert len(ticks) == 1 and ticks[0] >= 0.0
        rows = read_trace(trace)
        assert rows["stamp_s"].tolist() == [pytest.approx(1e-3)]
        times = [rows[c][0] for c in ("work_start_s", "taken_s", "stepped_s", "published_s")]
        assert times == sorted(times) and times[-1] <= time.monotonic()
    finally:
        node.destroy_node()


def test_a_tick_that_raises_ends_the_loop_through_on_failure():
    failures, calls = [], []

    def tick():
        calls.append(1)
        raise ZeroDivisionError("a bug in the tick")

    from pgbox_sim.node.loop_timing import LoopStats
    loop = RealtimeLoop(1e-3, tick, LoopStats(), on_failure=failures.append)
    loop.start()
    loop._thread.join(10.0)
    assert not loop._thread.is_alive() and len(calls) == 1
    assert len(failures) == 1 and isinstance(failures[0], ZeroDivisionError)


BROKEN_NODE = """
import sys
from pgbox_sim.node import gearbox_node
def broken(self):
    raise RuntimeError("tick broken on purpose")
gearbox_node.GearboxSimNode._tick = broken
sys.argv = ["gearbox_sim", "--ros-args", "-r", "__ns:=/broken_tick",
            "-p", "cpu_dma_latency_us:=-1", "-p", "realtime_priority:=0"]
gearbox_node.main()
"""


def test_a_node_whose_tick_raises_exits_1_with_the_traceback():
    proc = subprocess.run([sys.executable, "-c", BROKEN_NODE], cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out[-2000:]
    assert "tick 1 raised: RuntimeError('tick broken on purpose')" in out, out[-2000:]
    assert "gearbox_sim stops" in out and "Traceback" in out, out[-2000:]


def test_read_trace_wraps_the_ring_oldest_first(tmp_path):
    from pgbox_sim.node.loop_trace import LoopTrace, longest_gap
    trace = LoopTrace(tmp_path / "t.bin", capacity=4)
    for k in range(1, 7):
        trace.record(k * 1e-3, float(k), k + 0.1, k + 0.2, k + 0.5 + (2.0 if k == 5 else 0.0))
    trace.close()
    rows = read_trace(tmp_path / "t.bin")
    assert np.allclose(rows["stamp_s"], [3e-3, 4e-3, 5e-3, 6e-3])
    assert longest_gap(rows["published_s"]) == (pytest.approx(3.0), pytest.approx(4.5))
    (tmp_path / "bad.bin").write_bytes(b"\0" * 4)
    with pytest.raises(ValueError, match="not a loop trace"):
        read_trace(tmp_path / "bad.bin")


def test_a_publish_the_middleware_holds_does_not_hold_the_loop(monkeypatch, tmp_path):
    """The stall of issue 18: with 50 readers joining, one write of the state was held by the
    middleware for up to 370 ms, with the GIL, and the loop stopped with it. Here the publish
    is held until we let go: the loop ticks on (its trace grows) meanwhile, and every state
    goes out in order afterwards. (On the old code the loop published itself: held here, it
    would not tick at all.)"""
    from test_state_publisher import FakeRcl
    from pgbox_sim.node import state_publisher
    rcl = FakeRcl()
    rcl.gate.clear()
    monkeypatch.setattr(state_publisher, "_librcl", lambda: rcl.fn)
    trace = tmp_path / "trace.bin"
    rclpy.init()   # the default context: the loop runs while rclpy.ok()
    node = gearbox_node.GearboxSimNode(parameter_overrides=[
        rclpy.parameter.Parameter("cpu_dma_latency_us", value=-1),
        rclpy.parameter.Parameter("realtime_priority", value=0),
        rclpy.parameter.Parameter("loop_trace", value=str(trace))])
    try:
        assert rcl.entered.wait(30.0)   # the first publish is held from here on
        end = time.monotonic() + 60.0
        while time.monotonic() < end and len(read_trace(trace)["stamp_s"]) < 300:
            time.sleep(0.05)
        ticked = read_trace(trace)["stamp_s"]
        assert len(ticked) >= 300 and not rcl.sent, (len(ticked), len(rcl.sent))
        rcl.gate.set()
        end = time.monotonic() + 60.0
        while time.monotonic() < end and len(rcl.sent) < 300:
            time.sleep(0.05)
        stamps = [int.from_bytes(b[4:8], "little") + int.from_bytes(b[8:12], "little") * 1e-9
                  for _, b in rcl.sent[:300]]
        np.testing.assert_allclose(np.diff(stamps), 1e-3, atol=1e-9)   # in order, none lost
    finally:
        rcl.gate.set()
        node.destroy_node()
        rclpy.try_shutdown()
