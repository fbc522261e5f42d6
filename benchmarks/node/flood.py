"""A peer that floods gearbox_sim with pressure commands: a stress test of the node.

    python -m benchmarks.node.flood [--namespace /] [--rate-hz 20000] [--seconds 10]

Publishes ``clutch_pressures`` (a tiny pressure on the last element, each message a new value)
at the rate on absolute deadlines (busy-waiting: sleeps cannot keep 20 kHz), then prints
``sent=N`` and the rate it achieved. The node counts each command taken and each dropped by
the middleware before it took it (diagnostics ``commands_taken_*``, ``commands_dropped_*``);
their sum is N.
"""
import argparse
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--namespace", default="/")
    ap.add_argument("--rate-hz", type=float, default=20000.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clutch", default="F6", help="the element commanded (keep it open: the "
                                                   "values are a few Pa)")
    args, ros_args = ap.parse_known_args(argv)
    import rclpy

    from pgbox_msgs.msg import ClutchPressures
    from pgbox_sim.node.qos import COMMAND_QOS
    rclpy.init(args=["flood", *ros_args])
    node = rclpy.create_node("flood", namespace=args.namespace)
    pub = node.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
    end = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)   # the match seen from the other side as well
    msg = ClutchPressures(name=[args.clutch], pressure=[0.0])
    period, sent = 1.0 / args.rate_hz, 0
    start = time.perf_counter()
    stop = start + args.seconds
    while True:
        now = time.perf_counter()
        if now >= stop:
            break
        sent += 1
        msg.pressure = [float(sent % 1000)]   # [Pa]
        pub.publish(msg)
        deadline = start + sent * period
        while time.perf_counter() < deadline:
            pass
    took = time.perf_counter() - start
    print(f"sent={sent} rate_hz={sent / took:.0f}", flush=True)
    time.sleep(1.0)   # the last messages delivered (reliable) before the writer goes away
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
