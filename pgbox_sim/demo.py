"""``make demo``: the whole loop, live. ``python -m pgbox_sim.demo [--out DIR] [--script YAML]``

Starts gearbox_sim in real time, the example shift_controller and pgbox-record as separate
processes (logs in OUT/logs), drives the scripted sequence of config/demo.yaml through the
``gear_request`` and ``load_torque`` topics while printing a live status line, then stops the
recorder and the nodes, prints the shift-quality table, reads the bag back and plots it.
Exit status 0 when every step reached its gear, 1 otherwise, 2 on a set-up error.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

NAMESPACE = "/pgbox"
STEP_TIMEOUT_S = 8.0   # [s] wall time a step may take before the demo gives up on it
START_TIMEOUT_S = 30.0


class Processes:
    """Child processes in their own sessions; stopped with SIGINT, killed if they hang."""

    def __init__(self, log_dir):
        self.log_dir = log_dir
        self.procs = []

    def start(self, name, args):
        log = open(self.log_dir / f"{name}.log", "w")
        proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        self.procs.append((name, proc, log))
        return proc

    def stop(self, name=None, timeout=10.0):
        """Stop one child (or all, newest first); returns {name: exit code}."""
        codes = {}
        for entry in [e for e in reversed(self.procs) if name in (None, e[0])]:
            n, proc, log = entry
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=timeout)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            log.close()
            codes[n] = proc.returncode
            self.procs.remove(entry)
        return codes

    def dead(self):
        return [(n, p.returncode) for n, p, _ in self.procs if p.poll() is not None]


def _spin_some(executor, timeout):
    """Wait up to `timeout` [s] for work, then do all that is ready."""
    executor.spin_once(timeout_sec=timeout)
    for _ in range(100):
        executor.spin_once(timeout_sec=0.0)


def _status_line(msg, phase):
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    gear = {-128: "-", -1: "R", 0: "N"}.get(msg.gear, str(msg.gear))
    locked = " ".join(c for c, v in zip(msg.clutch_name, msg.clutch_locked) if v)
    return (f"t {t:6.2f} s  gear {gear:>1}  w_in {msg.speed[0]:6.1f}  w_out {msg.speed[-1]:6.1f}"
            f" rad/s  locked {locked:<6}  {phase:<8}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/demo", help="output directory (replaced)")
    ap.add_argument("--script", default=None, help="demo script YAML (default config/demo.yaml)")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "57")

    from .demo_script import ScriptRunner, load_demo
    from .validate import ConfigError
    try:
        node_params, dwell, steps = load_demo(args.script)
    except ConfigError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    (out / "logs").mkdir(parents=True)
    bag_dir, png = out / "bag", out / "demo.png"

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from pgbox_msgs.msg import (ClutchPressures, GearboxState, GearRequest, ShiftQuality,
                                ShiftStatus, TorqueCommand)

    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from .gearbox_node import COMMAND_QOS
    from .shift_controller_node import EVENT_QOS

    procs = Processes(out / "logs")
    py = sys.executable
    ros = ["--ros-args", "-r", f"__ns:={NAMESPACE}"]
    params = [a for k, v in node_params.items() for a in ("-p", f"{k}:={v}")]
    rclpy.init()
    node = rclpy.create_node("pgbox_demo", namespace=NAMESPACE)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    latest, statuses, reports = [None], [], []
    # only the newest state matters here (display and pacing): keep one, never a backlog
    node.create_subscription(GearboxState, "state", lambda m: latest.__setitem__(0, m),
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(ShiftStatus, "shift_status", statuses.append, EVENT_QOS)
    node.create_subscription(ShiftQuality, "shift_quality", reports.append, EVENT_QOS)
    commands = []   # the controller's first command: it has seen the gearbox and holds gear 1
    node.create_subscription(ClutchPressures, "clutch_pressures", commands.append, COMMAND_QOS)
    req_pub = node.create_publisher(GearRequest, "gear_request", COMMAND_QOS)
    load_pub = node.create_publisher(TorqueCommand, "load_torque", COMMAND_QOS)
    tty = sys.stdout.isatty()
    ok = False
    try:
        procs.start("recorder", [py, "-m", "pgbox_sim.record", "--namespace", NAMESPACE,
                                 "--out", str(bag_dir)])
        procs.start("shift_controller", [py, "-m", "pgbox_sim.shift_controller_node", *ros])
        # the simulator last, once recorder and controller listen: the bag holds its first state
        deadline = time.monotonic() + START_TIMEOUT_S
        while node.count_publishers(f"{NAMESPACE}/clutch_pressures") < 1 or \
                node.count_subscribers(f"{NAMESPACE}/state") < 3:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or procs.dead():
                raise RuntimeError(f"recorder/controller did not start: {procs.dead()} "
                                   f"(see {out / 'logs'})")
        procs.start("gearbox_sim", [py, "-m", "pgbox_sim.gearbox_node", *ros, *params])
        while latest[0] is None or not commands:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline or procs.dead():
                what = "gearbox_sim did not start" if latest[0] is None else \
                    "shift_controller does not command the gearbox"
                raise RuntimeError(f"{what}: {procs.dead()} (see {out / 'logs'})")
        print(f"demo: gearbox_sim, shift_controller and pgbox-record running under {NAMESPACE}; "
              f"{len(steps)} steps", flush=True)
        runner = ScriptRunner(steps, dwell)
        seen, last_print, step_started, step_index = 0, 0.0, time.monotonic(), -1
        while not runner.finished:
            _spin_some(ex, 0.01)
            if procs.dead():
                raise RuntimeError(f"a process ended: {procs.dead()} (see {out / 'logs'})")
            msg = latest[0]
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            for st in statuses[seen:]:
                if st.event in ("accepted", "refused", "done", "failed"):
                    line = f"{st.header.stamp.sec + st.header.stamp.nanosec * 1e-9:6.2f} s  " \
                           f"{st.event:<8} {st.message}"
                    print(("\r" if tty else "") + line + " " * 20, flush=True)
                runner.on_status(st.event, st.to_gear, st.message)
            seen = len(statuses)
            for kind, value in runner.tick(t, msg.speed[0]):
                if kind == "request":
                    req = GearRequest(gear=int(value))
                    req.header.stamp = msg.header.stamp
                    req_pub.publish(req)
                else:
                    load_pub.publish(TorqueCommand(torque=float(value), header=msg.header))
                    print(("\r" if tty else "") + f"{t:6.2f} s  load     {value:g} N*m "
                          f"({runner.outcomes[-1][0].note or 'load change'})" + " " * 20,
                          flush=True)
            if runner.index != step_index:
                step_index, step_started = runner.index, time.monotonic()
            elif time.monotonic() - step_started > STEP_TIMEOUT_S:
                raise RuntimeError(f"step {runner.step} took more than {STEP_TIMEOUT_S:g} s")
            now = time.monotonic()
            if now - last_print >= (0.1 if tty else 1.0):
                last_print = now
                phase = next((s.phase for s in reversed(statuses)), "idle")
                line = _status_line(msg, phase)
                print("\r" + line if tty else line, end="" if tty else "\n", flush=True)
        # let the last shift's quality window close (settle time) and the recorder catch up
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        print(("\r" if tty else "") + _status_line(latest[0], "end"), flush=True)
        ok = all(any(o[0] is s and o[1] == ("load" if s.gear is None else "done")
                     for o in runner.outcomes) for s in steps)
    except RuntimeError as exc:
        print(f"\ndemo: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("\ndemo: interrupted", file=sys.stderr)
    finally:
        codes = procs.stop("recorder")   # first: it closes the bag
        codes.update(procs.stop())
        node.destroy_node()
        rclpy.try_shutdown()
    return _report(out, bag_dir, png, reports, codes, ok)


def _report(out, bag_dir, png, reports, codes, ok):
    """Print the quality table, read the bag back, plot; the exit status."""
    from .bag import quality_from_msg, read_run
    from .gearbox import default_gearbox_path, gear_label, load_gearbox
    from .plotting import plot_run
    from .shift_quality import format_table
    print(f"processes stopped: " + ", ".join(f"{k} exit {v}" for k, v in codes.items()))
    gb = load_gearbox(default_gearbox_path())
    live = [quality_from_msg(r) for r in reports]
    print("\nshift quality (live, from /pgbox/shift_quality):")
    print("\n".join(format_table(live, list(gb.clutch_names))))
    if not (bag_dir / "metadata.yaml").is_file():
        print(f"demo: the recorder wrote no bag (see {out / 'logs' / 'recorder.log'})",
              file=sys.stderr)
        return 1
    run = read_run(bag_dir)
    stream = run["stream"]
    t = stream["t"]
    marks = [(t_r, ("?" if a is None else gear_label(a)) + "->" + gear_label(b))
             for t_r, a, b in run["requests"]]
    plot_run(stream, png, title=f"make demo: {len(live)} shifts, {t[-1] - t[0]:.1f} s",
             shifts=marks)
    print(f"\nbag: {bag_dir} ({run['states']} states, {t[0]:.3f}..{t[-1]:.3f} s)")
    print(f"plot: {png}")
    print(f"logs: {out / 'logs'}")
    if not ok:
        print("demo: not every step reached its gear", file=sys.stderr)
    return 0 if ok and all(c == 0 for c in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
