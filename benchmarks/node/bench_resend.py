"""Benchmark of the middleware's resend to a reader that fell behind a burst: how long after
it goes on does it have every message?

A reader process is stopped (SIGSTOP) while a writer publishes a burst of `--messages`
GearboxStates (a lockstep call publishes up to 1000 at once); Fast DDS's shared-memory port
holds 512, the rest is lost for that reader and resent when the writer's heartbeat asks it
what it has. The reader is let go on (SIGCONT) and the time to its last message is printed,
with the Fast DDS profile in ``FASTRTPS_DEFAULT_PROFILES_FILE`` (none: Fast DDS's defaults,
a heartbeat every 3 s; ``config/dds/fastdds_bench.xml``: every 0.1 s).

``python -m benchmarks.node.bench_resend [--messages N]``; run it with and without
``FASTRTPS_DEFAULT_PROFILES_FILE=config/dds/fastdds_bench.xml``.
"""
import argparse
import os
import signal
import subprocess
import sys
import time

TOPIC = "/pgbox_bench_resend/state"


def _reader(n, timeout_s):
    import rclpy
    from pgbox_msgs.msg import GearboxState

    from pgbox_sim.node.polled import polled_subscription, take_queued
    from pgbox_sim.node.qos import STATE_QOS
    rclpy.init()
    node = rclpy.create_node("bench_resend_reader")
    sub = polled_subscription(node, GearboxState, TOPIC, STATE_QOS, raw=True)
    print("ready", flush=True)
    got, last, end = 0, time.monotonic(), time.monotonic() + timeout_s
    while got < n and time.monotonic() < end:
        k = sum(1 for _ in take_queued(sub, 100000))
        if k:
            got, last = got + k, time.monotonic()
        time.sleep(0.001)
    print(f"{got} {last}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_resend", description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=1000)
    ap.add_argument("--reader", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.reader:
        return _reader(args.messages, 20.0)
    import rclpy
    from pgbox_msgs.msg import GearboxState

    from pgbox_sim.node.qos import STATE_QOS
    reader = subprocess.Popen([sys.executable, "-m", "benchmarks.node.bench_resend", "--reader",
                               "--messages", str(args.messages)], stdout=subprocess.PIPE,
                              text=True)
    try:
        if reader.stdout.readline().strip() != "ready":
            print("bench_resend: the reader did not start", file=sys.stderr)
            return 1
        rclpy.init()
        node = rclpy.create_node("bench_resend_writer")
        pub = node.create_publisher(GearboxState, TOPIC, STATE_QOS)
        end = time.monotonic() + 30.0
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.5)   # the reader's side of the match too
        msg = GearboxState(speed=[1.0] * 9, clutch_name=list("ABCDEFG"), clutch_slip=[0.0] * 7)
        os.kill(reader.pid, signal.SIGSTOP)
        for _ in range(args.messages):
            pub.publish(msg)
        time.sleep(0.3)
        went_on = time.monotonic()
        os.kill(reader.pid, signal.SIGCONT)
        got, last = reader.stdout.readline().split()
        profile = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE") or "Fast DDS's defaults"
        print(f"{profile}: {got} of {args.messages} messages, the last "
              f"{float(last) - went_on:.2f} s after the reader went on")
        node.destroy_node()
        rclpy.try_shutdown()
        return 0 if int(got) == args.messages else 1
    finally:
        if reader.poll() is None:
            os.kill(reader.pid, signal.SIGCONT)
            reader.wait(30)


if __name__ == "__main__":
    raise SystemExit(main())
