"""The cost of one gearbox_sim tick in-process: back to back (hot caches) against after a sleep
of about one period (as in the real-time loop).
``python -m benchmarks.node.bench_tick [--ticks N] [--plant zf_8hp70_car_driveline]``

The node runs in lockstep mode here (no loop thread, no subscriber), so the figures are the
tick's own work: command intake, model step, state message, publish. Prints the median and p99
of each part, the message object's path beside the packed bytes the node publishes, then what
a tick allocates (tracemalloc): the memory still held after many ticks, and the peak within
one. The CPU latency request the node holds in realtime mode is held here too
(``--cpu-dma-latency-us``, default 0 as the node's; -1: off), and the intake polls as in
realtime mode.
"""
import argparse
import gc
import os
import sys
import time
import tracemalloc

import numpy as np

PERIOD_S = 1e-3


def _times_us(fn, n, sleep_s):
    out = np.empty(n)
    for k in range(n):
        if sleep_s:
            time.sleep(sleep_s)
        t0 = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t0
    return out * 1e6


def _allocations(tick, n):
    """Print what `n` ticks leave allocated and the peak of one tick (tracemalloc)."""
    for _ in range(100):   # caches (per locked set, per gear) filled before counting
        tick()
    gc.collect()
    own = (tracemalloc.Filter(False, tracemalloc.__file__),)   # not tracemalloc's own
    tracemalloc.start()
    before = tracemalloc.take_snapshot().filter_traces(own)
    for _ in range(n):
        tick()
    gc.collect()
    growth = tracemalloc.take_snapshot().filter_traces(own).compare_to(before, "lineno")
    held = sum(g.size_diff for g in growth)
    tracemalloc.reset_peak()
    start, _ = tracemalloc.get_traced_memory()
    tick()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"allocation: {held} B held after {n} ticks "
          f"({held / n:.2f} B per tick); peak within one tick {peak - start} B "
          "(temporaries freed by the tick's end)")
    for stat in [g for g in growth if g.size_diff > 0][:3]:
        print(f"  held: {stat.size_diff:+d} B at {stat.traceback[0]}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=3000, help="ticks per measurement")
    ap.add_argument("--cpu-dma-latency-us", type=int, default=0,
                    help="the CPU latency request held while measuring (-1: none)")
    ap.add_argument("--plant", default=None, metavar="NAME",
                    help="the node's gearbox_config: a gearbox or a powertrain, bundled name "
                         "or path (default: the node's, the paper's box)")
    args = ap.parse_args(argv)
    from pgbox_sim.node.cpu_latency import CpuLatencyRequest
    with CpuLatencyRequest(args.cpu_dma_latency_us) as request:
        print(f"CPU latency request: {request.status()}")
        return _measure(args)


def _measure(args):
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "60")
    import rclpy

    from pgbox_sim.node.command_intake import REFRESH_S
    from pgbox_sim.node.gearbox_node import GearboxSimNode
    plant = ["-p", f"gearbox_config:={args.plant}"] if args.plant else []
    rclpy.init(args=["bench_tick", "--ros-args", "-p", "clock_mode:=lockstep", *plant])
    node = GearboxSimNode()
    node._intake.refresh_s = REFRESH_S   # polled as in realtime mode
    sim = node.sim
    pressures, in_cmd, load = node._inputs()
    messages = node._messages
    msg = messages.fill(sim, sim.t)
    data = messages.serialized(sim, sim.t)
    print(f"publishing {'packed bytes' if node._serialized else 'message objects'} "
          f"({len(data)} B per state)")
    parts = {"command intake": node._intake.take,
             "model step": lambda: sim.step(pressures, in_cmd, load),
             "message object": lambda: messages.fill(sim, sim.t),
             "publish object": lambda: node.state_pub.publish(msg),
             "packed bytes": lambda: messages.serialized(sim, sim.t),
             "publish bytes": lambda: node.state_pub.publish(data),
             "whole tick": node._tick}
    print(f"{'[us]':<15} {'hot p50':>8} {'hot p99':>8} {'after sleep p50':>16} {'p99':>8}")
    for name, fn in parts.items():
        hot = _times_us(fn, args.ticks, 0.0)
        cold = _times_us(fn, args.ticks, 0.9 * PERIOD_S)
        print(f"{name:<15} {np.percentile(hot, 50):8.1f} {np.percentile(hot, 99):8.1f} "
              f"{np.percentile(cold, 50):16.1f} {np.percentile(cold, 99):8.1f}")
    _allocations(node._tick, args.ticks)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
