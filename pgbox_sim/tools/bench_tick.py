"""The cost of one gearbox_sim tick in-process: back to back (hot caches) against after a sleep
of about one period (as in the real-time loop). ``python -m pgbox_sim.tools.bench_tick [--ticks N]``

The node runs in lockstep mode here (no loop thread, no subscriber), so the figures are the
tick's own work: model step, state message, publish. Prints the median and p99 of each part.
"""
import argparse
import os
import sys
import time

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=3000, help="ticks per measurement")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "60")
    import rclpy

    from ..ros.gearbox_node import GearboxSimNode
    rclpy.init(args=["bench_tick", "--ros-args", "-p", "clock_mode:=lockstep"])
    node = GearboxSimNode()
    sim = node.sim
    pressures, in_cmd, load = node._inputs()
    msg = node._messages.fill(sim, sim.t)
    parts = {"model step": lambda: sim.step(pressures, in_cmd, load),
             "state message": lambda: node._messages.fill(sim, sim.t),
             "publish": lambda: node.state_pub.publish(msg),
             "whole tick": node._tick}
    print(f"{'[us]':<14} {'hot p50':>8} {'hot p99':>8} {'after sleep p50':>16} {'p99':>8}")
    for name, fn in parts.items():
        hot = _times_us(fn, args.ticks, 0.0)
        cold = _times_us(fn, args.ticks, 0.9 * PERIOD_S)
        print(f"{name:<14} {np.percentile(hot, 50):8.1f} {np.percentile(hot, 99):8.1f} "
              f"{np.percentile(cold, 50):16.1f} {np.percentile(cold, 99):8.1f}")
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
