"""The test bench's lockstep against the machine's floor, measured in one run.

    python -m benchmarks.testbench.bench_lockstep [--round-trips N] [--case NAME ...] [--jobs N]

The floor: a message and its answer between two Python rclpy processes (a ``std_msgs/UInt64``
each way, each side waiting on a wait set of its one subscription, as gearbox_sim and the
example node wait), and the same between two nodes of one process taking in turn. Then the
bundled suite's cases (default: ``hill_start_15_pct``) in lockstep against the example
controller, composed with gearbox_sim in one process and as a process of its own. Prints the
wall time per tick of each against the floor's round trip, and simulated time / wall time.
A lockstep tick between processes cannot take less than the round trip plus the plant's and
the controller's work; on 2 cores with ``--jobs 2`` both processes' CPU counts too.
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from pgbox_sim.model.config_files import config_path

ECHO = "--echo"   # this module run as the far side of the floor's round trips
TOPICS = ("bench_lockstep_ping", "bench_lockstep_pong")


def _endpoint(node, out_topic, in_topic):
    from rclpy.qos import QoSProfile
    from std_msgs.msg import UInt64

    from pgbox_sim.node.polled import polled_subscription
    qos = QoSProfile(depth=10)
    return (node.create_publisher(UInt64, out_topic, qos),
            polled_subscription(node, UInt64, in_topic, qos), UInt64)


def _receive(node, sub, timeout_s=10.0):
    from pgbox_sim.node.polled import take_queued, wait_for_messages
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for msg, _ in take_queued(sub, 1):
            return msg
        wait_for_messages([sub], node.context, 0.1)
    raise SystemExit(f"bench_lockstep: no answer on {sub.topic_name} in {timeout_s:g} s")


def _matched(node, pub, topic, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while pub.get_subscription_count() < 1 or node.count_publishers(topic) < 1:
        if time.monotonic() > end:
            raise SystemExit(f"bench_lockstep: {topic}: no match in {timeout_s:g} s")
        time.sleep(0.02)
    time.sleep(0.3)   # the other side's match too


def echo(n):
    """The far side: answer `n` messages, then end."""
    import rclpy
    rclpy.init()
    node = rclpy.create_node("bench_lockstep_echo")
    pub, sub, _ = _endpoint(node, TOPICS[1], TOPICS[0])
    _matched(node, pub, TOPICS[0])
    for _ in range(n):
        pub.publish(_receive(node, sub))
    time.sleep(0.5)   # the last answer delivered before the node goes
    node.destroy_node()
    rclpy.try_shutdown()


def floor_between_processes(n):
    """[s] per round trip of an empty message to another Python process and back."""
    import rclpy
    proc = subprocess.Popen([sys.executable, "-m", "benchmarks.testbench.bench_lockstep", ECHO, str(n)])
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_lockstep_ping", context=context)
    try:
        pub, sub, UInt64 = _endpoint(node, TOPICS[0], TOPICS[1])
        _matched(node, pub, TOPICS[1])
        t0 = time.perf_counter()
        for k in range(n):
            pub.publish(UInt64(data=k))
            _receive(node, sub)
        return (time.perf_counter() - t0) / n
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.wait(30)


def floor_in_process(n):
    """[s] per round trip between two nodes of one process, each taking in turn."""
    import rclpy
    from pgbox_sim.node.polled import take_queued
    context = rclpy.Context()
    rclpy.init(context=context)
    a = rclpy.create_node("bench_lockstep_a", context=context)
    b = rclpy.create_node("bench_lockstep_b", context=context)
    try:
        pub_a, sub_a, UInt64 = _endpoint(a, "bench_lockstep_in_ping", "bench_lockstep_in_pong")
        pub_b, sub_b, _ = _endpoint(b, "bench_lockstep_in_pong", "bench_lockstep_in_ping")
        _matched(a, pub_a, "bench_lockstep_in_pong")

        def take(node, sub):
            got = next(take_queued(sub, 1), None)
            return got[0] if got is not None else _receive(node, sub)
        t0 = time.perf_counter()
        for k in range(n):
            pub_a.publish(UInt64(data=k))
            pub_b.publish(take(b, sub_b))
            take(a, sub_a)
        return (time.perf_counter() - t0) / n
    finally:
        b.destroy_node()
        a.destroy_node()
        rclpy.try_shutdown(context=context)


def suite_run(names, jobs, compose):
    """(simulated [s], wall [s] of the cases' runs, wall [s] of the whole suite run) of the
    bundled suite's cases `names` in lockstep."""
    import tempfile

    from pgbox_sim.testbench.suite_file import load_suite
    from pgbox_sim.testbench.suite_run import run_suite
    suite = load_suite(config_path("tests", "zf_8hp70_car.yaml"))
    suite.compose = compose
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        results = run_suite(suite, names, jobs=jobs, bags=Path(tmp), keep="none")
        whole = time.perf_counter() - t0
    bad = [r.case.name for r in results if r.status != "passed"]
    if bad:
        print(f"bench_lockstep: not passed: {', '.join(bad)}", file=sys.stderr)
    return sum(r.sim_s for r in results), sum(r.wall_s for r in results), whole


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.testbench.bench_lockstep",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--round-trips", type=int, default=5000)
    ap.add_argument("--case", action="append", metavar="NAME",
                    help="a case of config/tests/zf_8hp70_car.yaml (repeat; default "
                         "hill_start_15_pct)")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    n = args.round_trips
    between, within = floor_between_processes(n), floor_in_process(n)
    print(f"floor: a round trip between two Python processes {between * 1e6:.0f} us, "
          f"in one process {within * 1e6:.0f} us ({n} round trips each)")
    names = args.case or ["hill_start_15_pct"]
    for compose in (True, False):
        sim, wall, whole = suite_run(names, args.jobs, compose)
        ticks = sim * 1000.0   # the bench's node runs at 1 kHz
        print(f"{'composed' if compose else 'separate processes'}: {sim:.1f} s simulated in "
              f"{whole:.1f} s ({sim / whole:.2f}x real time, --jobs {args.jobs}); per tick "
              f"{wall / ticks * 1e6:.0f} us of a case's wall time (its start-up included) "
              f"= {wall / ticks / between:.1f}x the round trip between processes")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == ECHO:
        echo(int(sys.argv[2]))
    else:
        main()
