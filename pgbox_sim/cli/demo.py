"""``make demo``: the whole loop, live.
``python -m pgbox_sim.cli.demo [--out DIR] [--gearbox BOX | --script YAML]``

Starts gearbox_sim in real time, the example shift_controller and pgbox-record as separate
processes (logs in OUT/logs), drives the scripted sequence of ``config/demos/<BOX>.yaml``
(default: the 8HP70 car; ``--gearbox six_speed`` the paper's box) through the
``driver_input``, ``road_grade``, ``gear_request``, ``load_torque`` and ``input_torque``
topics while printing a live status line, then stops the recorder and the nodes, prints the
shift-quality table, reads the bag back and plots it.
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

from ..node.stamps import seconds

NAMESPACE = "/pgbox"
DEFAULT_DEMO = "zf_8hp70_car"   # make demo: the car; the paper's box: make demo-paper
GEAR_NONE = -128       # GearboxState.GEAR_NONE
STEP_TIMEOUT_S = 40.0  # [s] wall time a step may take before the demo gives up on it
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


def _status_line(msg, phase, gearbox):
    gear = "-" if msg.gear == GEAR_NONE else gearbox.label(msg.gear)
    locked = " ".join(c for c, v in zip(msg.clutch_name, msg.clutch_locked) if v)
    width = 3 * max(len(c) for c in gearbox.clutch_names) + 2
    car = ""
    if msg.vehicle_speed == msg.vehicle_speed:   # a vehicle: speed, engine
        car = f"{msg.vehicle_speed * 3.6:5.1f} km/h  engine {msg.engine_speed:5.0f}  "
    return (f"t {seconds(msg.header):6.2f} s  gear {gear:>2}  {car}"
            f"w_in {msg.speed[gearbox.input_index]:6.1f}  "
            f"w_out {msg.speed[gearbox.output_index]:6.1f} rad/s  locked {locked:<{width}}  "
            f"{phase:<8}")


class DemoClient:
    """The demo's own node: sends the script's requests and loads, watches state and events."""

    def __init__(self, procs, log_dir, gearbox):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from pgbox_msgs.msg import (ClutchPressures, DriverInput, GearboxState, GearRequest,
                                    RoadGrade, ShiftQuality, ShiftStatus, TorqueCommand)

        from ..node.qos import COMMAND_QOS, EVENT_QOS
        self.procs, self.log_dir, self.gearbox = procs, log_dir, gearbox
        self._GearRequest, self._TorqueCommand = GearRequest, TorqueCommand
        rclpy.init()
        self.node = rclpy.create_node("pgbox_demo", namespace=NAMESPACE)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.latest, self.statuses, self.reports = None, [], []
        # only the newest state matters here (display and pacing): keep one, never a backlog
        newest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(GearboxState, "state", self._on_state, newest)
        self._status_sub = self.node.create_subscription(ShiftStatus, "shift_status",
                                                         self.statuses.append, EVENT_QOS)
        self.node.create_subscription(ShiftQuality, "shift_quality", self.reports.append, EVENT_QOS)
        self.commanded = False   # the controller has seen the gearbox and commands it
        self._command_sub = self.node.create_subscription(
            ClutchPressures, "clutch_pressures", self._on_command, COMMAND_QOS)
        self.request_pub = self.node.create_publisher(GearRequest, "gear_request", COMMAND_QOS)
        self.load_pub = self.node.create_publisher(TorqueCommand, "load_torque", COMMAND_QOS)
        self.input_pub = self.node.create_publisher(TorqueCommand, "input_torque", COMMAND_QOS)
        self.driver_pub = self.node.create_publisher(DriverInput, "driver_input", COMMAND_QOS)
        self.grade_pub = self.node.create_publisher(RoadGrade, "road_grade", COMMAND_QOS)
        self._DriverInput, self._RoadGrade = DriverInput, RoadGrade
        self.driver = dict(pedal=0.0, brake=0.0)   # the pedals as last sent
        self.tty = sys.stdout.isatty()

    def _on_state(self, msg):
        self.latest = msg

    def matched(self):
        """DDS has matched what the script sends with its receivers (and the recorder), and
        the controller's events with us: nothing the script does is lost to discovery."""
        return (self.request_pub.get_subscription_count() >= 2 and
                self.load_pub.get_subscription_count() >= 2 and
                self.input_pub.get_subscription_count() >= 2 and
                self.driver_pub.get_subscription_count() >= 2 and
                self._status_sub.get_publisher_count() >= 1)

    def _on_command(self, _msg):
        self.commanded = True

    def spin(self, timeout):
        """Wait up to `timeout` [s] for work, then do all that is ready."""
        self.executor.spin_once(timeout_sec=timeout)
        for _ in range(100):
            self.executor.spin_once(timeout_sec=0.0)

    def wait(self, done, what, deadline):
        """Spin until `done()`; RuntimeError naming `what` at `deadline` or if a child died."""
        while not done():
            self.spin(0.05)
            if time.monotonic() > deadline or self.procs.dead():
                raise RuntimeError(f"{what}: {self.procs.dead() or 'timeout'} "
                                   f"(see {self.log_dir})")

    def say(self, line):
        print(("\r" if self.tty else "") + line + " " * 20, flush=True)

    def drive(self, runner):
        """Run the script to its end, printing events and a status line."""
        seen, last_print, step_started, step_index = 0, 0.0, time.monotonic(), -1
        while not runner.finished:
            self.spin(0.01)
            if self.procs.dead():
                raise RuntimeError(f"a process ended: {self.procs.dead()} (see {self.log_dir})")
            msg = self.latest
            t = seconds(msg.header)
            for st in self.statuses[seen:]:
                if st.event in ("accepted", "refused", "done", "failed"):
                    self.say(f"{seconds(st.header):6.2f} s  {st.event:<8} {st.message}")
                runner.on_status(st.event, st.to_gear, st.message)
            seen = len(self.statuses)
            gb = self.gearbox
            done_before = len(runner.outcomes)
            gear = None if msg.gear == GEAR_NONE else int(msg.gear)
            vehicle = msg.vehicle_speed if msg.vehicle_speed == msg.vehicle_speed else None
            actions = runner.tick(t, msg.speed[gb.input_index], msg.speed[gb.output_index],
                                  vehicle, gear)
            notes = iter(o[0].note for o in runner.outcomes[done_before:]
                         if o[1] not in ("done", "failed", "refused"))
            for kind, value in actions:
                if kind == "request":
                    req = self._GearRequest(gear=int(value))
                    req.header.stamp = msg.header.stamp
                    self.request_pub.publish(req)
                elif kind in ("pedal", "brake", "grade"):
                    if kind == "grade":
                        self.grade_pub.publish(self._RoadGrade(header=msg.header, grade=value))
                    else:
                        self.driver[kind] = value
                        self.driver_pub.publish(self._DriverInput(header=msg.header,
                                                                  **self.driver))
                    self.say(f"{t:6.2f} s  {kind:<8} {value:g} ({next(notes, '')})")
                else:
                    pub, what = ((self.load_pub, "load    ") if kind == "load"
                                 else (self.input_pub, "input   "))
                    pub.publish(self._TorqueCommand(torque=float(value), header=msg.header))
                    self.say(f"{t:6.2f} s  {what} {value:g} N*m "
                             f"({next(notes, '') or kind.replace('_', ' ')})")
            if runner.index != step_index:
                step_index, step_started = runner.index, time.monotonic()
            elif time.monotonic() - step_started > STEP_TIMEOUT_S:
                raise RuntimeError(f"step {runner.step} took more than {STEP_TIMEOUT_S:g} s")
            if time.monotonic() - last_print >= (0.1 if self.tty else 1.0):
                last_print = time.monotonic()
                phase = next((s.phase for s in reversed(self.statuses)), "idle")
                line = _status_line(msg, phase, gb)
                print("\r" + line if self.tty else line, end="" if self.tty else "\n", flush=True)

    def close(self):
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out/demo", help="output directory (replaced)")
    pick = ap.add_mutually_exclusive_group()
    pick.add_argument("--gearbox", default=None,
                      help="drive the bundled demo of this box (config/demos/BOX.yaml)")
    pick.add_argument("--script", default=None, help="a demo script YAML of your own")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", "57")

    from ..control.demo_script import ScriptRunner, demo_boxes, demo_path, load_demo
    from ..model.powertrain import load_powertrain
    from ..model.validate import ConfigError
    if args.gearbox and args.gearbox not in demo_boxes():
        print(f"demo: --gearbox: no demo script for {args.gearbox!r} (there are: "
              f"{', '.join(demo_boxes())}); give --script", file=sys.stderr)
        return 2
    try:
        script = load_demo(args.script or demo_path(args.gearbox or DEFAULT_DEMO))
        gearbox = load_powertrain(script.gearbox).gearbox
    except ConfigError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 2
    steps = script.steps
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    log_dir = out / "logs"
    log_dir.mkdir(parents=True)
    bag_dir, png = out / "bag", out / "demo.png"

    procs = Processes(log_dir)
    py = sys.executable
    ros = ["--ros-args", "-r", f"__ns:={NAMESPACE}"]
    params = [a for k, v in script.gearbox_sim.items() for a in ("-p", f"{k}:={v}")]
    ctl_params = [a for k, v in script.shift_controller.items() for a in ("-p", f"{k}:={v}")]
    if script.shift_controller_params:
        from ..model.config_files import config_path
        ctl_params = ["--params-file", str(config_path("params", script.shift_controller_params,
                                                       "shift_controller.yaml")), *ctl_params]
    client = DemoClient(procs, log_dir, gearbox)
    node = client.node
    ok = False
    try:
        procs.start("recorder", [py, "-m", "pgbox_sim.recording.record", "--namespace", NAMESPACE,
                                 "--out", str(bag_dir)])
        procs.start("shift_controller", [py, "-m", "pgbox_sim.controller_node.shift_controller_node", *ros,
                                         *ctl_params])
        # the simulator last, once recorder and controller listen
        deadline = time.monotonic() + START_TIMEOUT_S
        client.wait(lambda: node.count_publishers(f"{NAMESPACE}/clutch_pressures") >= 1 and
                    node.count_subscribers(f"{NAMESPACE}/state") >= 3,
                    "recorder/controller did not start", deadline)
        # its clock starts when recorder, controller and this client are matched to `state`
        procs.start("gearbox_sim", [py, "-m", "pgbox_sim.node.gearbox_node", *ros, *params,
                                    "-p", "start_after_subscribers:=3"])
        client.wait(lambda: client.latest is not None, "gearbox_sim did not start", deadline)
        client.wait(lambda: client.commanded, "shift_controller does not command the gearbox",
                    deadline)
        node.destroy_subscription(client._command_sub)
        client.wait(client.matched, "requests or loads not matched to their nodes", deadline)
        print(f"demo: {gearbox.name}: gearbox_sim, shift_controller and pgbox-record running "
              f"under {NAMESPACE}; {len(steps)} steps", flush=True)
        runner = ScriptRunner(steps, script.dwell)
        client.drive(runner)
        # let the last shift's quality window close (settle time) and the recorder catch up
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            client.spin(0.01)
        client.say(_status_line(client.latest, "end", gearbox))
        ok = all(any(o[0] is s and o[1] == _expected_outcome(s) for o in runner.outcomes)
                 for s in steps)
    except RuntimeError as exc:
        print(f"\ndemo: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("\ndemo: interrupted", file=sys.stderr)
    finally:
        codes = procs.stop("recorder")   # first: it closes the bag
        codes.update(procs.stop())
        client.close()
    return _report(out, bag_dir, png, client.reports, codes, ok, gearbox)


def _expected_outcome(step):
    """What a step must have ended with for the demo to pass."""
    kind, _ = step.action
    return {"gear": "done", "load_torque": "load"}.get(kind, kind)


def _report(out, bag_dir, png, reports, codes, ok, gb):
    """Print the quality table, read the bag back, plot; the exit status."""
    from ..recording.bag import quality_from_msg, read_run
    from ..analysis.plotting import plot_run
    from ..control.shift_quality import format_table
    print(f"processes stopped: " + ", ".join(f"{k} exit {v}" for k, v in codes.items()))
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
    plot_run(stream, png, title=f"make demo, {gb.name}: {len(live)} shifts, "
                                f"{t[-1] - t[0]:.1f} s",
             shifts=run["requests"], gearbox=gb)
    print(f"\nbag: {bag_dir} ({run['states']} states, {t[0]:.3f}..{t[-1]:.3f} s)")
    print(f"plot: {png}")
    print(f"logs: {out / 'logs'}")
    if not ok:
        print("demo: not every step reached its gear", file=sys.stderr)
    return 0 if ok and all(c == 0 for c in codes.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
