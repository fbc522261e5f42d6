"""Benchmark of gearbox_sim at its rate with a subscriber in another process.

    python -m pgbox_sim.bench_node [--seconds 60] [--realtime-priority 0]

The node runs in its own process; this process subscribes to the state stream (period seen by
the subscriber, steps missing from the stamps), commands a tiny F6 pressure every 50 ms with a
unique value (command-to-state latency: from the command's stamp to the first state carrying
it), reads the node's diagnostics (achieved rate, in-node publish lateness, overruns) and its
CPU and memory from /proc.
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
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "59")
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from pgbox_msgs.msg import ClutchPressures, GearboxState
    from pgbox_sim.gearbox_node import COMMAND_QOS, STATE_QOS

    node_proc = subprocess.Popen(
        [sys.executable, "-m", "pgbox_sim.gearbox_node", "--ros-args", "-r", "__ns:=/bench",
         "-p", f"realtime_priority:={args.realtime_priority}", "-p", "command_timeout:=100.0"])
    rclpy.init()
    node = rclpy.create_node("bench_client", namespace="/bench")
    arrivals, stamps, latency, diags = [], [], [], []
    pending = {}

    def on_state(msg):
        now = time.time()
        arrivals.append(time.perf_counter())
        stamps.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        p6 = msg.clutch_pressure[5]
        if p6 in pending:
            latency.append(now - pending.pop(p6))

    node.create_subscription(GearboxState, "state", on_state, STATE_QOS)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: diags.append({kv.key: kv.value for kv in m.status[0].values})
                             if m.status and m.status[0].name == "gearbox_sim: loop" else None, 10)
    pub = node.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
    end = time.monotonic() + 30.0
    while not arrivals and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    time.sleep(0.5)
    arrivals.clear(), stamps.clear(), diags.clear()
    cpu0, rss0, t0 = _proc_cpu_s(node_proc.pid), _rss_mib(node_proc.pid), time.monotonic()
    k, next_cmd = 0, time.monotonic()
    while time.monotonic() - t0 < args.seconds:
        if time.monotonic() >= next_cmd:
            k += 1
            value = float(k)  # [Pa]: negligible friction on the open brake F6
            msg = ClutchPressures(name=["F6"], pressure=[value])
            now = time.time()
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(now), int((now % 1) * 1e9)
            pending[value] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            pub.publish(msg)
            next_cmd += 0.05
        rclpy.spin_once(node, timeout_sec=0.002)
    wall = time.monotonic() - t0
    cpu = 100.0 * (_proc_cpu_s(node_proc.pid) - cpu0) / wall
    rss1 = _rss_mib(node_proc.pid)
    node_proc.send_signal(2)
    node_proc.wait(timeout=10)
    node.destroy_node()
    rclpy.try_shutdown()

    period = np.diff(arrivals) * 1e3
    st = np.array(stamps)
    missing = int(np.sum(np.round(np.diff(st) / 1e-3) - 1))
    late = {key: [float(d[key]) for d in diags if key in d]
            for key in ("period_jitter_us_p50", "period_jitter_us_p99", "wake_late_us_max")}
    overruns = int(diags[-1]["deadline_overruns"]) if diags else -1
    lat = np.array(latency) * 1e3
    print(f"{len(st)} states in {wall:.1f} s: {len(st) / wall:.1f} Hz received; "
          f"{missing} steps missing from the stream")
    print(f"in-node publish lateness [us] (per 1 s window): p50 {np.median(late['period_jitter_us_p50']):.0f} "
          f" p99 worst {max(late['period_jitter_us_p99'], default=float('nan')):.0f}  "
          f"max {max(late['wake_late_us_max'], default=float('nan')):.0f}; overruns {overruns}")
    print(f"subscriber period [ms]: p50 {np.percentile(period, 50):.3f}  p99 "
          f"{np.percentile(period, 99):.3f}  max {period.max():.3f}")
    print(f"command-to-state latency [ms]: p50 {np.percentile(lat, 50):.3f}  "
          f"p99 {np.percentile(lat, 99):.3f}  ({lat.size} commands)")
    print(f"node CPU {cpu:.0f} %, RSS {rss0:.1f} -> {rss1:.1f} MiB")
    print(f"rate_pct={100.0 * len(st) / wall / 1000.0:.2f} missing={missing} "
          f"late_us_p99={max(late['period_jitter_us_p99'], default=float('nan')):.0f} "
          f"sub_period_ms_p99={np.percentile(period, 99):.3f} latency_ms_p99={np.percentile(lat, 99):.3f} "
          f"cpu_pct={cpu:.0f} rss_growth_mib={rss1 - rss0:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
