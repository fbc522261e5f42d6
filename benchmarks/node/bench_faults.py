"""Timing figures of gearbox_sim under the faults of ``test/node/test_faults.py``, against their
targets: what the tests do not assert, because a loaded machine cannot promise it.

    python -m benchmarks.node.bench_faults [subscribers] [kill] [--repeat N]
        [--node-param NAME:=VALUE ...]

Each run keeps the node's own record of every tick (``loop_trace``) beside what a probe in this
process received, so each gap is told apart: the node stopped publishing (a gap in the trace's
publish times) or the probe stopped receiving (the publish times run on). Printed per run:

* ``subscribers``: 50 reliable readers join and leave the state stream, 3 rounds after 3 of
  warm-up: the node's longest gap between publishes and its longest tick, the probe's longest
  gap between arrivals, states missing, and the node's memory growth per reader [kB];
* ``kill``: a controller killed with SIGKILL while it commands: the states published and
  received in the 2 s after, the longest gaps;
* ``recorder``: ``pgbox-record`` on the node's topics for 20 s: the share of one core it takes
  while recording, and the states its bag lacks between its first and its last.
"""
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pgbox_sim.node.loop_trace import longest_gap, read_trace
from benchmarks.proc_stats import cpu_seconds, rss_mib

TARGET_RECORDER_CPU = 0.3   # share of one core the recorder of a 1 kHz node may take
TARGET_GAP_S = 0.2          # the longest gap between two states, either side
TARGET_KB_PER_READER = 50.0  # memory the node keeps per reader that joined and left
PY = sys.executable

SUBSCRIBERS = """
import sys, time, rclpy
from pgbox_msgs.msg import GearboxState
from pgbox_sim.node.qos import STATE_QOS
rclpy.init()
ns, rounds = sys.argv[1], int(sys.argv[2])
each = int(sys.argv[3]) if len(sys.argv) > 3 else 100   # states each reader waits for
for r in range(rounds):
    nodes = [rclpy.create_node(f"sub_{k}", namespace=ns) for k in range(50)]
    got = [0] * 50
    for k, n in enumerate(nodes):
        n.create_subscription(GearboxState, "state", lambda m, k=k: got.__setitem__(k, got[k] + 1),
                              STATE_QOS)
    ex = rclpy.executors.SingleThreadedExecutor()
    for n in nodes:
        ex.add_node(n)
    end = time.monotonic() + 20.0
    while time.monotonic() < end and min(got) < each:
        ex.spin_once(timeout_sec=0.01)
    for n in nodes:
        ex.remove_node(n)
        n.destroy_node()
    ex.shutdown()
    print(f"round {r}: {sum(1 for g in got if g > 0)} of 50 got states", flush=True)
    time.sleep(1.0)
rclpy.shutdown()
"""


class StateProbe:
    """Stamps and arrival times (monotonic [s]) of the states of one namespace."""

    def __init__(self, ns):
        import rclpy
        from pgbox_msgs.msg import GearboxState

        from pgbox_sim.node.qos import STATE_QOS
        from pgbox_sim.node.stamps import seconds
        self.rclpy = rclpy
        self.ctx = rclpy.context.Context()
        rclpy.init(args=[], context=self.ctx)   # not this process's command line
        self.node = rclpy.create_node("bench_probe", namespace=ns, context=self.ctx)
        self.stamps, self.arrivals = [], []

        def on_state(msg):
            self.stamps.append(seconds(msg.header))
            self.arrivals.append(time.monotonic())
        self.node.create_subscription(GearboxState, "state", on_state, STATE_QOS)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)
            if predicate():
                return True
        return False

    def since(self, t):
        return np.array([s for s, a in zip(self.stamps, self.arrivals) if a >= t])

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def _start(args, log):
    return subprocess.Popen([PY, *args], stdout=log, stderr=subprocess.STDOUT, text=True)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _node(ns, trace, params, log):
    args = ["-m", "pgbox_sim.node.gearbox_node", "--ros-args", "-r", f"__ns:={ns}",
            "-p", f"loop_trace:={trace}"]
    for p in params:
        args += ["-p", p]
    return _start(args, log)


def _gaps(trace, probe, since):
    tr = read_trace(trace)
    sel = tr["work_start_s"] >= since
    tick = tr["published_s"][sel] - tr["work_start_s"][sel]
    return dict(node_gap_s=longest_gap(tr["published_s"], since)[0],
                node_tick_max_s=float(tick.max()) if tick.size else 0.0,
                probe_gap_s=longest_gap(probe.arrivals, since)[0])


def run_subscribers(workdir, params=()):
    """One run of the 50-reader scenario; its figures (dict)."""
    ns, trace = "/bench_subs", workdir / "subs.trace"
    with open(workdir / "subs_node.log", "w") as log:
        node = _node(ns, trace, params, log)
        probe = StateProbe(ns)
        try:
            assert probe.spin_until(lambda: len(probe.stamps) > 200, 60), "no states"
            for warm in (True, False):
                if not warm:
                    rss0, start = rss_mib(node.pid), time.monotonic()
                subs = subprocess.Popen([PY, "-c", SUBSCRIBERS, ns, "3"], stdout=subprocess.PIPE,
                                        text=True)
                probe.spin_until(lambda: subs.poll() is not None, 300)
                subs.stdout.read()
                probe.spin_until(lambda: False, 1.0)
            rss1 = rss_mib(node.pid)
            st = probe.since(start)
            out = _gaps(trace, probe, start)
            out.update(missing=int(np.sum(np.round(np.diff(st) / 1e-3) - 1)),
                       kb_per_reader=(rss1 - rss0) * 1024 / 150)
            return out
        finally:
            probe.close()
            _stop(node)


def run_kill(workdir, params=()):
    """One run of the controller-kill scenario; its figures (dict)."""
    ns, trace = "/bench_kill", workdir / "kill.trace"
    with open(workdir / "kill_node.log", "w") as log, open(workdir / "kill_ctl.log", "w") as clog:
        node = _node(ns, trace, ("command_timeout:=0.2",) + tuple(params), log)
        ctl = _start(["-m", "pgbox_sim.controller_node.shift_controller_node", "--ros-args", "-r",
                      f"__ns:={ns}"], clog)
        probe = StateProbe(ns)
        try:
            assert probe.spin_until(lambda: len(probe.stamps) > 200, 60), "no states"
            probe.spin_until(lambda: False, 1.0)
            ctl.kill()
            killed = time.monotonic()
            probe.spin_until(lambda: False, 2.0)
            received = probe.since(killed).size
            tr = read_trace(trace)
            published = int(np.sum((tr["published_s"] >= killed) &
                                   (tr["published_s"] < killed + 2.0)))
            out = _gaps(trace, probe, killed)
            out.update(published_2s=published, received_2s=received)
            return out
        finally:
            probe.close()
            _stop(ctl)
            _stop(node)


def run_recorder(workdir, params=(), seconds=20.0):
    """One run of the recorder scenario; its figures (dict)."""
    from pgbox_sim.recording.bag import read_run
    ns, trace, bag = "/bench_rec", workdir / "rec.trace", workdir / f"rec_{time.time_ns()}"
    with open(workdir / "rec_node.log", "w") as log, open(workdir / "rec.log", "w") as rlog:
        node = _node(ns, trace, params, log)
        rec = _start(["-m", "pgbox_sim.recording.record", "--namespace", ns, "--out", str(bag)], rlog)
        probe = StateProbe(ns)
        try:
            assert probe.spin_until(lambda: len(probe.stamps) > 200, 60), "no states"
            probe.spin_until(lambda: False, 2.0)   # the recorder's imports and match are done
            cpu0, t0 = cpu_seconds(rec.pid), time.monotonic()
            probe.spin_until(lambda: False, seconds)
            share = (cpu_seconds(rec.pid) - cpu0) / (time.monotonic() - t0)
        finally:
            probe.close()
            _stop(rec)
            _stop(node)
    t = read_run(bag)["stream"]["t"]
    return dict(recorder_cpu=share, states=t.size,
                lost=int(round((t[-1] - t[0]) / 1e-3)) + 1 - t.size)


def _met(ok):
    return "met" if ok else "missed"


def _gaps_text(r):
    ok = r["node_gap_s"] <= TARGET_GAP_S and r["probe_gap_s"] <= TARGET_GAP_S
    return (f"node publish gap {r['node_gap_s'] * 1e3:.1f} ms, longest tick "
            f"{r['node_tick_max_s'] * 1e3:.1f} ms, probe arrival gap "
            f"{r['probe_gap_s'] * 1e3:.1f} ms (target <= {TARGET_GAP_S * 1e3:.0f}: {_met(ok)})")


def report_subscribers(r):
    """One line of a subscribers run's figures against their targets."""
    return (f"{_gaps_text(r)}, missing {r['missing']}, memory {r['kb_per_reader']:.1f} kB per "
            f"reader (target <= {TARGET_KB_PER_READER:.0f}: "
            f"{_met(r['kb_per_reader'] <= TARGET_KB_PER_READER)})")


def report_kill(r):
    """One line of a kill run's figures."""
    return (f"{_gaps_text(r)}, states in the 2 s after the kill: {r['published_2s']} "
            f"published, {r['received_2s']} received")


def report_recorder(r):
    """One line of a recorder run's figures against their targets."""
    return (f"{r['recorder_cpu'] * 100:.0f} % of a core (target <= "
            f"{TARGET_RECORDER_CPU * 100:.0f} %: {_met(r['recorder_cpu'] <= TARGET_RECORDER_CPU)}), "
            f"{r['states']} states in the bag, {r['lost']} lost (target 0: {_met(r['lost'] == 0)})")


#: scenario -> (its run, its report)
SCENARIOS = {"subscribers": (run_subscribers, report_subscribers),
             "kill": (run_kill, report_kill),
             "recorder": (run_recorder, report_recorder)}


def main(argv=None):
    """Entry point: run the scenarios, print each run's figures against the targets."""
    ap = argparse.ArgumentParser(prog="bench_faults", description=__doc__.split("\n")[0])
    ap.add_argument("scenarios", nargs="*", metavar="|".join(SCENARIOS),
                    help="the scenarios to run (default: all)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--node-param", action="append", default=[], metavar="NAME:=VALUE")
    args = ap.parse_args(argv)
    unknown = [s for s in args.scenarios if s not in SCENARIOS]
    if unknown:
        ap.error(f"scenario {unknown[0]!r}: expected one of {', '.join(SCENARIOS)}")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(20 + os.getpid() % 80))
    with tempfile.TemporaryDirectory(prefix="bench_faults_") as tmp:
        for name in args.scenarios or list(SCENARIOS):
            run, report = SCENARIOS[name]
            for k in range(args.repeat):
                print(f"{name} run {k + 1}: {report(run(Path(tmp), args.node_param))}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
