"""Benchmark of gearbox_sim at its rate with a subscriber in another process.

    python -m pgbox_sim.tools.bench_node [--seconds 60] [--realtime-priority 0]

The node runs in its own process; this process subscribes to the state stream (period seen by
the subscriber, steps missing from the stamps), commands a tiny F6 pressure every 50 ms with a
unique value (command-to-state latency: from the command's stamp to the first state carrying
it), reads the node's diagnostics (achieved rate, in-node publish lateness, overruns) and its
CPU and memory from /proc.

Before the node starts, the same loop shape runs with no ROS and no model
(:func:`pgbox_sim.ros.loop_timing.machine_floor`): the lateness this machine gives any 1 kHz
user-space loop. On a VM whose host preempts the vCPUs, that floor is far above the targets,
and the node cannot be better than it.
"""
import argparse
import os
import subprocess
import sys
import time

import numpy as np


def _proc_cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rss_mib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--realtime-priority", type=int, default=0)
    ap.add_argument("--spin-wait-us", type=int, default=0,
                    help="the node's spin_wait_us (spin before each deadline instead of sleeping)")
    ap.add_argument("--executor", default="single_threaded",
                    choices=("single_threaded", "events", "inline"),
                    help="the node's executor parameter")
    ap.add_argument("--floor-seconds", type=float, default=None,
                    help="duration of the machine-floor loop (default: a quarter of --seconds)")
    args = ap.parse_args(argv)
    from pgbox_sim.ros.loop_timing import machine_floor
    floor_s = args.floor_seconds if args.floor_seconds is not None else args.seconds / 4.0
    floor = machine_floor(floor_s) if floor_s > 0 else None
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "59")
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from pgbox_msgs.msg import ClutchPressures, GearboxState
    from pgbox_sim.ros.qos import COMMAND_QOS, STATE_QOS
    from pgbox_sim.ros.stamps import seconds, set_stamp

    node_proc = subprocess.Popen(
        [sys.executable, "-m", "pgbox_sim.ros.gearbox_node", "--ros-args", "-r", "__ns:=/bench",
         "-p", f"realtime_priority:={args.realtime_priority}", "-p", "command_timeout:=100.0",
         "-p", f"spin_wait_us:={args.spin_wait_us}", "-p", f"executor:={args.executor}"])
    rclpy.init()
    node = rclpy.create_node("bench_client", namespace="/bench")
    arrivals, stamps, latency, diags = [], [], [], []
    received, latency_rx = [], []   # the same at the subscriber's DDS receive, before Python
    pending = {}

    def on_state(msg, info):
        now = time.time()
        arrivals.append(time.perf_counter())
        received.append(info["received_timestamp"] * 1e-9)  # [s] DDS receive, system clock
        stamps.append(seconds(msg.header))
        p6 = msg.clutch_pressure[5]
        if p6 in pending:
            sent = pending.pop(p6)
            latency.append(now - sent)
            latency_rx.append(received[-1] - sent)

    node.create_subscription(GearboxState, "state", on_state, STATE_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: diags.append({kv.key: kv.value for kv in m.status[0].values})
                             if m.status and m.status[0].name == "gearbox_sim: loop" else None, 10)
    pub = node.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
    end = time.monotonic() + 30.0
    while not arrivals and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    warm = time.monotonic() + 0.5  # keep spinning: states queued now must not count later
    while time.monotonic() < warm:
        rclpy.spin_once(node, timeout_sec=0.002)
    arrivals.clear(), stamps.clear(), diags.clear(), received.clear()
    cpu0, rss0, t0 = _proc_cpu_s(node_proc.pid), _rss_mib(node_proc.pid), time.monotonic()
    k, next_cmd = 0, time.monotonic()
    while time.monotonic() - t0 < args.seconds:
        if time.monotonic() >= next_cmd:
            k += 1
            value = float(k)  # [Pa]: negligible friction on the open brake F6
            msg = ClutchPressures(name=["F6"], pressure=[value])
            now = time.time()
            set_stamp(msg.header, now)
            pending[value] = seconds(msg.header)
            pub.publish(msg)
            next_cmd += 0.05
        rclpy.spin_once(node, timeout_sec=0.002)
    wall = time.monotonic() - t0
    cpu = 100.0 * (_proc_cpu_s(node_proc.pid) - cpu0) / wall
    rss1 = _rss_mib(node_proc.pid)
    node_proc.send_signal(2)
    try:
        node_proc.wait(timeout=10)
    except subprocess.TimeoutExpired:   # the EventsExecutor of the 7.1.6 wheels ignores SIGINT
        print("node did not stop on SIGINT within 10 s: killed", file=sys.stderr)
        node_proc.kill()
        node_proc.wait()
    node.destroy_node()
    rclpy.try_shutdown()

    period = np.diff(arrivals) * 1e3
    period_rx = np.diff(received) * 1e3
    lat_rx = np.array(latency_rx) * 1e3
    st = np.array(stamps)
    missing = int(np.sum(np.round(np.diff(st) / 1e-3) - 1))
    last = diags[-1] if diags else {}
    run_late = {q: float(last.get(f"publish_lateness_us_{q}_run", "nan"))
                for q in ("p50", "p99", "max")}
    overruns = int(last.get("deadline_overruns", -1))
    lat = np.array(latency) * 1e3
    print(f"{len(st)} states in {wall:.1f} s: {len(st) / wall:.1f} Hz received; "
          f"{missing} steps missing from the stream")
    print(f"in-node publish lateness [us] (whole run): p50 {run_late['p50']:.0f}  "
          f"p99 {run_late['p99']:.0f}  max {run_late['max']:.0f}; overruns {overruns}")
    print(f"  of which: wake-up behind the deadline p99 {last.get('wake_lateness_us_p99_run')}, "
          f"tick work (step + message + publish) p50 {last.get('tick_compute_us_p50_run')} "
          f"p99 {last.get('tick_compute_us_p99_run')}")
    if floor is not None:
        print(f"machine floor, same loop without ROS or model ({floor_s:.0f} s) [us]: "
              f"p50 {floor['p50'] * 1e6:.0f}  p99 {floor['p99'] * 1e6:.0f}  "
              f"max {floor['max'] * 1e6:.0f}; overruns {floor['overruns']}; "
              f"longest gap of a busy loop {floor['longest_gap'] * 1e3:.1f} ms")
    print(f"subscriber period [ms]: p50 {np.percentile(period, 50):.3f}  p99 "
          f"{np.percentile(period, 99):.3f}  max {period.max():.3f}")
    print(f"command-to-state latency [ms]: p50 {np.percentile(lat, 50):.3f}  "
          f"p99 {np.percentile(lat, 99):.3f}  ({lat.size} commands)")
    print(f"  at the subscriber's DDS receive (before its Python callback): period p50 "
          f"{np.percentile(period_rx, 50):.3f} p99 {np.percentile(period_rx, 99):.3f} ms; "
          f"latency p50 {np.percentile(lat_rx, 50):.3f} p99 {np.percentile(lat_rx, 99):.3f} ms")
    print(f"node CPU {cpu:.0f} %, RSS {rss0:.1f} -> {rss1:.1f} MiB")
    print(f"rate_pct={100.0 * len(st) / wall / 1000.0:.2f} missing={missing} "
          f"late_us_p99={run_late['p99']:.0f} "
          f"floor_late_us_p99={floor['p99'] * 1e6 if floor else float('nan'):.0f} "
          f"sub_period_ms_p99={np.percentile(period, 99):.3f} latency_ms_p99={np.percentile(lat, 99):.3f} "
          f"cpu_pct={cpu:.0f} rss_growth_mib={rss1 - rss0:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
