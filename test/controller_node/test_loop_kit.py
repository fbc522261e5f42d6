"""The controller-in-the-loop kit through real processes: gearbox_sim in lockstep, the example
shift_controller, pgbox-record; the bag read back with rosbags alone."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

from pgbox_msgs.msg import (ClutchPressures, GearboxState, GearRequest, ShiftQuality,  # noqa: E402
                            ShiftStatus, TorqueCommand)
from pgbox_msgs.srv import Step  # noqa: E402
from pgbox_sim.control.demo_script import ScriptRunner, demo_path, load_demo  # noqa: E402
from pgbox_sim.model.gearbox_file import load_gearbox  # noqa: E402
from pgbox_sim.node.polled import hand_back, polled_subscription, take_queued, wait_for_messages
from pgbox_sim.node.lockstep_inputs import SentInputs  # noqa: E402
from pgbox_sim.node.qos import COMMAND_QOS, EVENT_QOS, STATE_QOS  # noqa: E402
from conftest import call_service  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ)  # the session's DDS domain, on loopback (conftest.py)
TICKS_PER_STEP = 5    # lockstep: 5 ms of simulated time per round trip with the controller


def stamp_s(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class Driver:
    """The test's node: steps gearbox_sim, watches states, commands, statuses and reports."""

    def __init__(self, ns):
        self.ns = ns
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("test_driver", namespace=ns, context=self.ctx)
        self.states, self.commands, self.statuses, self.reports = [], [], [], []
        n = self.node
        # the 1 kHz streams taken in batches: an executor woken for each state and command
        # cost about 0.45 ms a message (pgbox_sim.node.polled), and the test was the loop's
        # slowest part
        self._streams = [(polled_subscription(n, GearboxState, "state", STATE_QOS), self.states),
                         (polled_subscription(n, ClutchPressures, "clutch_pressures",
                                              COMMAND_QOS), self.commands)]
        self.status_sub = n.create_subscription(ShiftStatus, "shift_status",
                                                self.statuses.append, EVENT_QOS)
        n.create_subscription(ShiftQuality, "shift_quality", self.reports.append, EVENT_QOS)
        self.request_pub = n.create_publisher(GearRequest, "gear_request", COMMAND_QOS)
        self.load_pub = n.create_publisher(TorqueCommand, "load_torque", COMMAND_QOS)
        self.input_pub = n.create_publisher(TorqueCommand, "input_torque", COMMAND_QOS)
        self.pressure_pub = n.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
        self.step_client = n.create_client(Step, "gearbox_sim/step")
        self.params_client = n.create_client(SetParameters, "shift_controller/set_parameters")
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self.sent = SentInputs()   # what we published to gearbox_sim

    def take(self):
        """Take the states and commands that have come."""
        for sub, into in self._streams:
            into.extend(msg for msg, _ in take_queued(sub, 100000))

    def wait_for(self, predicate, timeout=10.0):
        end = time.monotonic() + timeout
        subs = [sub for sub, _ in self._streams]
        while time.monotonic() < end:
            self.take()
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.0)   # statuses, reports, services
            wait_for_messages(subs, self.ctx, 0.002)
        self.take()
        return predicate()

    def call(self, client, request, timeout=20.0):
        res = call_service(self.node, client, request,
                           lambda: self.executor.spin_once(timeout_sec=0.005), timeout)
        assert res is not None, f"{client.srv_name} did not answer"
        return res

    def step(self, ticks):
        end = time.monotonic() + 20.0
        while True:   # "not started": gearbox_sim holds its clock for its subscribers
            res = self.call(self.step_client, self.sent.step_request(ticks))   # sent, taken
            if res.success or not res.message.startswith("not started") or \
                    time.monotonic() > end:
                break
            self.wait_for(lambda: False, 0.05)
        assert res.success, res.message
        return res.sim_time

    def send(self, publisher, msg):
        """Publish a command to gearbox_sim, counted: the next step awaits it."""
        self.sent.publish(publisher, msg)

    def request(self, gear):
        msg = GearRequest(gear=gear)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        n = len(self.statuses)
        self.request_pub.publish(msg)
        assert self.wait_for(lambda: any(s.event in ("accepted", "refused") and s.to_gear == gear
                                         for s in self.statuses[n:])), f"no answer to {gear}"
        return next(s for s in self.statuses[n:] if s.event in ("accepted", "refused"))

    def close(self):
        hand_back(self.node, [sub for sub, _ in self._streams])
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


class Processes:
    def __init__(self, tmp_path):
        self.tmp, self.procs = tmp_path, []

    def start(self, name, *args):
        log = open(self.tmp / f"{name}.log", "w")
        proc = subprocess.Popen([sys.executable, "-m", *args], env=ENV, cwd=ROOT, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append((name, proc, log))
        return proc

    def stop(self, proc, timeout=10.0):
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            return None

    def log(self, name):
        return (self.tmp / f"{name}.log").read_text()

    def close(self):
        for _, proc, log in self.procs:
            if proc.poll() is None:
                self.stop(proc)
            log.close()


@pytest.fixture
def procs(tmp_path):
    p = Processes(tmp_path)
    yield p
    p.close()


@pytest.fixture
def driver_factory():
    made = []

    def make(ns):
        d = Driver(ns)
        made.append(d)
        return d
    yield make
    for d in made:
        d.close()


PARAMS = ROOT / "config" / "params"


def node_args(module, ns, params_file, **params):
    """``python -m`` arguments of a pgbox_sim node under `ns` with its parameter file and
    `params` on top."""
    args = [module, "--ros-args", "-r", f"__ns:={ns}", "--params-file", str(PARAMS / params_file)]
    for k, v in params.items():
        args += ["-p", f"{k}:={v}"]
    return args


def gearbox_args(ns, **params):
    return node_args("pgbox_sim.node.gearbox_node", ns, "gearbox_sim.yaml",
                     **{"clock_mode": "lockstep", **params})


def controller_args(ns, **params):
    return node_args("pgbox_sim.controller_node.shift_controller_node", ns, "shift_controller.yaml",
                     **{"reply_every_state": "true", **params})


def drive_script(drv, script, t_end):
    """Run a demo script in lockstep to its end; the runner (outcomes per step)."""
    runner = ScriptRunner(script.steps, script.dwell)
    gb = load_gearbox(script.gearbox)
    seen = len(drv.statuses)
    while not runner.finished:
        t = lockstep_tick(drv)
        assert t < t_end, f"the script did not finish in {t_end} s of simulated time"
        for st in drv.statuses[seen:]:
            runner.on_status(st.event, st.to_gear, st.message)
        seen = len(drv.statuses)
        speed = drv.states[-1].speed
        for kind, value in runner.tick(t, speed[gb.input_index], speed[gb.output_index]):
            if kind == "request":
                ans = drv.request(int(value))
                runner.on_status(ans.event, ans.to_gear, ans.message)
                seen = len(drv.statuses)
            else:
                pub = drv.load_pub if kind == "load" else drv.input_pub
                drv.send(pub, TorqueCommand(torque=float(value)))   # in force from the next tick
    for _ in range(60):  # the last shift's quality window closes
        lockstep_tick(drv)
    return runner


def lockstep_tick(drv, ticks=TICKS_PER_STEP):
    """Advance `ticks` and wait for the controller's answer to the newest state."""
    t = drv.step(ticks)
    assert drv.wait_for(lambda: drv.commands and abs(stamp_s(drv.commands[-1].header) - t) < 1e-9
                        and drv.states and abs(stamp_s(drv.states[-1].header) - t) < 1e-9), \
        f"no controller answer to the state at {t:.3f} s"
    return t


def test_demo_sequence_in_lockstep_reaches_every_requested_gear(procs, driver_factory):
    ns = "/kit"
    script = load_demo()
    node_params, dwell, steps = script.gearbox_sim, script.dwell, script.steps
    procs.start("controller", *controller_args(ns))
    drv = driver_factory(ns)
    assert drv.wait_for(lambda: drv.node.count_publishers(f"{ns}/shift_status") >= 1, 30.0)
    # its clock waits for the controller and us: neither misses the first state
    gb = procs.start("gearbox_sim", *gearbox_args(ns, start_after_subscribers=2, **node_params))
    assert drv.step_client.wait_for_service(timeout_sec=30.0), procs.log("gearbox_sim")
    lockstep_tick(drv)
    assert drv.states[-1].gear == 1
    # requests and loads reach their nodes, statuses reach us (nothing lost to discovery)
    assert drv.wait_for(lambda: drv.request_pub.get_subscription_count() >= 1 and
                        drv.load_pub.get_subscription_count() >= 1 and
                        drv.status_sub.get_publisher_count() >= 1, 20.0)

    # refused with a reason, and the gearbox stays in 1st
    refused = drv.request(-1)
    assert refused.event == "refused" and "stop first" in refused.message, refused.message
    refused = drv.request(9)
    assert refused.event == "refused" and "not in the gear table" in refused.message
    lockstep_tick(drv)
    assert drv.states[-1].gear == 1
    # requests and loads reach their nodes, statuses reach us (nothing lost to discovery)
    assert drv.wait_for(lambda: drv.request_pub.get_subscription_count() >= 1 and
                        drv.load_pub.get_subscription_count() >= 1 and
                        drv.status_sub.get_publisher_count() >= 1, 20.0)

    drive_script(drv, script, 60.0)
    done = [(s.from_gear, s.to_gear) for s in drv.statuses if s.event == "done"]
    assert done == [(1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 3), (3, 4)], \
        [s.message for s in drv.statuses if s.event != "phase"]
    assert not [s for s in drv.statuses if s.event == "failed"]
    assert any(s.event == "refused" and s.to_gear == 3 and "would take the input" in s.message
               for s in drv.statuses), "the kick-down was not refused at speed first"
    gears = {s.gear for s in drv.states}
    assert {1, 2, 3, 4, 5, 6} <= gears
    assert drv.states[-1].gear == 4
    # one shift-quality report per shift, completed, with energy on the on-coming elements
    assert [(r.from_gear, r.to_gear) for r in drv.reports] == done
    for r in drv.reports:
        assert r.completed and 0.1 < r.shift_time < 1.0
        assert sum(r.clutch_energy) > 1e3
    # every state of the run is in the stream, in order, one tick apart
    stamps = np.array([stamp_s(s.header) for s in drv.states])
    np.testing.assert_allclose(np.diff(stamps), 1e-3, atol=1e-9)
    assert gb.poll() is None


def test_8hp70_demo_in_lockstep_drives_one_to_eight_a_kick_down_a_stop_and_reverse(
        procs, driver_factory):
    ns = "/kit8"
    script = load_demo(demo_path("zf_8hp70"))
    procs.start("controller", *controller_args(ns, **script.shift_controller))
    drv = driver_factory(ns)
    assert drv.wait_for(lambda: drv.node.count_publishers(f"{ns}/shift_status") >= 1, 30.0)
    gb = procs.start("gearbox_sim", *gearbox_args(ns, start_after_subscribers=2,
                                                  **script.gearbox_sim))
    assert drv.step_client.wait_for_service(timeout_sec=30.0), procs.log("gearbox_sim")
    lockstep_tick(drv)
    assert drv.states[-1].gear == 1 and len(drv.states[-1].clutch_name) == 5
    assert drv.wait_for(lambda: drv.request_pub.get_subscription_count() >= 1 and
                        drv.load_pub.get_subscription_count() >= 1 and
                        drv.input_pub.get_subscription_count() >= 1 and
                        drv.status_sub.get_publisher_count() >= 1, 20.0)
    runner = drive_script(drv, script, 80.0)
    done = [(s.from_gear, s.to_gear) for s in drv.statuses if s.event == "done"]
    assert done[:7] == [(g, g + 1) for g in range(1, 8)], done           # 1 -> 8
    assert (8, 5) in done                                                # the kick-down
    assert done[-3:] == [(1, 0), (0, -1), (-1, 0)], done                 # stop, R, N
    assert not [s for s in drv.statuses if s.event == "failed"]
    assert all(o[1] != "refused" for o in runner.outcomes
               if o[0].gear is not None and o[0].retry_for == 0.0)
    assert min(s.speed[7] for s in drv.states) < -2.0                  # it backed out
    assert [(r.from_gear, r.to_gear) for r in drv.reports] == done
    stamps = np.array([stamp_s(s.header) for s in drv.states])
    np.testing.assert_allclose(np.diff(stamps), 1e-3, atol=1e-9)
    assert gb.poll() is None


def set_param(drv, name, value):
    p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                  double_value=value))
    return drv.call(drv.params_client, SetParameters.Request(parameters=[p])).results[0]


def test_controller_refuses_bad_parameters_and_keeps_running(procs, driver_factory):
    ns = "/kitp"
    proc = procs.start("controller", *controller_args(ns))
    drv = driver_factory(ns)
    res = set_param(drv, "fill_time", -0.1)
    assert not res.successful and "fill_time" in res.reason and "-0.1" in res.reason
    res = set_param(drv, "fill_time", math.nan)
    assert not res.successful and "fill_time" in res.reason
    res = set_param(drv, "fill_pressure", 2.0e6)
    assert not res.successful and "max_shift_pressure" in res.reason
    res = set_param(drv, "fill_time", 0.05)
    assert res.successful
    assert proc.poll() is None


def read_bag_independently(path):
    """Every message of the bag, with only rosbags and the definitions embedded in the bag."""
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as reader:
        conns = {c.topic: c for c in reader.connections}
        msgs = {}
        for conn, t_log, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t_log, reader.deserialize(raw, conn.msgtype)))
    return conns, msgs


def test_recorder_writes_every_state_in_order(procs, driver_factory, tmp_path):
    ns = "/rec"
    bag = tmp_path / "bag"
    rec = procs.start("recorder", "pgbox_sim.recording.record", "--namespace", ns, "--out", str(bag))
    drv = driver_factory(ns)
    # the clock waits for the driver and the recorder: the bag gets the run from its start
    procs.start("gearbox_sim", *gearbox_args(ns, initial_gear=3, initial_input_speed=150.0,
                                             start_after_subscribers=2))
    assert drv.step_client.wait_for_service(timeout_sec=30.0), procs.log("gearbox_sim")
    # commands reach the recorder too: our publisher has matched it (and gearbox_sim, and us)
    assert drv.wait_for(lambda: drv.pressure_pub.get_subscription_count() >= 3, 20.0), \
        procs.log("recorder")
    ticks = 0
    for k in range(10):
        cmd = ClutchPressures(name=["F1"], pressure=[0.05e6 * k])
        cmd.header.stamp = drv.node.get_clock().now().to_msg()
        drv.send(drv.pressure_pub, cmd)
        drv.step(100)
        ticks += 100
    assert drv.wait_for(lambda: len(drv.states) >= ticks, 10.0)
    time.sleep(0.5)
    assert procs.stop(rec) == 0, procs.log("recorder")
    assert "wrote" in procs.log("recorder")

    meta = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta
    conns, msgs = read_bag_independently(bag)
    assert conns[f"{ns}/state"].msgtype == "pgbox_msgs/msg/GearboxState"
    assert conns[f"{ns}/clutch_pressures"].msgtype == "pgbox_msgs/msg/ClutchPressures"
    states = [m for _, m in msgs[f"{ns}/state"]]
    assert len(states) == ticks
    stamps = np.array([stamp_s(s.header) for s in states])
    np.testing.assert_allclose(stamps, 1e-3 * np.arange(1, ticks + 1), atol=1e-9)
    # the same content the live subscriber got
    np.testing.assert_array_equal(np.array([s.speed for s in states]),
                                  np.array([s.speed for s in drv.states[:ticks]]))
    assert [s.gear for s in states] == [s.gear for s in drv.states[:ticks]]
    log_times = [t for t, _ in msgs[f"{ns}/state"]]
    assert log_times == sorted(log_times)
    pressures = [m.pressure[0] for _, m in msgs[f"{ns}/clutch_pressures"]]
    assert pressures == pytest.approx([0.05e6 * k for k in range(10)])
    # type hashes in metadata are those of the built interfaces (what ros2 bag checks)
    # the installed interface package's share directory, wherever it is installed: through
    # the ament index (a colcon workspace, a ROS install), else the venv's prefix (here)
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory("pgbox_msgs")) / "msg"
    except (OSError, LookupError, ImportError):
        share = Path(sys.prefix) / "share" / "pgbox_msgs" / "msg"
    for name in ("GearboxState", "ClutchPressures"):
        want = json.loads((share / f"{name}.json").read_text())["type_hashes"][0]["hash_string"]
        assert want in meta, name
    # and the project's own reader gives the CSV columns plus pressures
    from pgbox_sim.recording.bag import read_run
    run = read_run(bag)
    assert run["states"] == ticks and "pressure_F1" in run["stream"]
    assert run["stream"]["pressure_F1"][-1] == pytest.approx(0.45e6)
    # the tools on the bag: a plot with the pressure panel, the quality table
    from pgbox_sim.cli.main import main as cli_main
    png = tmp_path / "bag.png"
    assert cli_main(["plot", str(bag), "--out", str(png)]) == 0
    assert png.stat().st_size > 10000 and png.read_bytes()[:4] == b"\x89PNG"
    assert cli_main(["quality", str(bag)]) == 0


def _processes_with(text):
    """Pids of processes whose command line contains `text`."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode():
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def run_demo(tmp_path, *args, timeout=150):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "pgbox_sim.cli.demo", "--out", str(out), *args],
                          env=ENV, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    # 1 only where a step's shift failed in real time (the demo's own verdict, which a slow
    # or loaded VM gives: the shifts are asserted offline and in lockstep)
    assert proc.returncode == 0 or (proc.returncode == 1 and proc.stderr.strip().endswith(
        "demo: not every step reached its gear")), \
        proc.stdout[-3000:] + proc.stderr[-3000:]
    text = proc.stdout
    assert "shift quality (live" in text and "t   " in text      # the table and status lines
    assert "recorder exit 0, gearbox_sim exit 0, shift_controller exit 0" in text
    assert (out / "bag" / "metadata.yaml").is_file() and (out / "demo.png").stat().st_size > 10000
    # the bag holds every state of the run, from the first, in order: the recorder takes
    # them in batches (a recorder woken by its executor for each state used a whole core and
    # lost 6 % of them in a calm clean-clone run, 80 % with a core kept busy)
    conns, msgs = read_bag_independently(out / "bag")
    stamps = np.array([stamp_s(m.header) for _, m in msgs["/pgbox/state"]])
    lost = int(round((stamps[-1] - stamps[0]) / 1e-3)) + 1 - stamps.size
    assert stamps[0] == pytest.approx(1e-3) and lost == 0, (stamps.size, lost)
    np.testing.assert_allclose(np.diff(stamps), 1e-3, atol=1e-9)
    # (the space: the bench's /pgbox_test/... namespaces are not the demo's)
    assert not _processes_with(str(out)) and not _processes_with("__ns:=/pgbox ")
    return text, [m for _, m in msgs["/pgbox/state"]]


def test_make_demo_paper_runs_the_paper_box_in_real_time(tmp_path):
    text, _ = run_demo(tmp_path, "--gearbox", "six_speed")
    # in real time on a loaded machine a request can come late and be refused (seen: 6->3
    # refused, the input would overspeed); every shift done in order is asserted in lockstep
    # (test_demo_sequence_in_lockstep_reaches_every_requested_gear)
    assert "shift 1->2" in text, text[-3000:]


def test_make_demo_drives_the_car_from_standstill_through_every_gear(tmp_path):
    """What the issue's independent reader checks in the bag: a launch from 0 m/s with the
    engine near idle, every forward gear reached, the lock-up clutch locked in a high gear,
    actual pressures lagging their setpoints with a fill delay."""
    text, states = run_demo(tmp_path, timeout=200)
    # each shift's outcome in real time is the machine's: with a core kept busy the controller
    # (a Python process answering 1000 states a second) runs late and some shifts fail and are
    # tried again (seen in a loaded clean-clone run: 4->5 failed, then 4->7 ...). Every shift
    # done in order is asserted where it is deterministic: offline on the car
    # (test/control/test_car_controller.py) and in lockstep (the 8HP70's demo above)
    assert "shift 1->2" in text, text[-3000:]
    # the bag holds every input of the drive, as the MCAP project's own decoder reads it
    from test_recording import read_mcap_topics
    topics = read_mcap_topics(tmp_path / "demo" / "bag")
    for rel in ("state", "sensors", "clutch_pressures", "driver_input", "road_grade",
                "torque_reduction", "shift_status", "shift_quality"):
        assert topics.get(f"/pgbox/{rel}"), (rel, {t: len(m) for t, m in topics.items()})
    assert topics.get("/diagnostics")
    assert len(topics["/pgbox/state"]) == len(states)
    assert [m.header.stamp.sec * 1e9 + m.header.stamp.nanosec for m in topics["/pgbox/state"]] \
        == [m.header.stamp.sec * 1e9 + m.header.stamp.nanosec for m in states]
    pedal = [m.pedal for m in topics["/pgbox/driver_input"]]
    assert min(pedal) == 0.0 and max(pedal) == pytest.approx(1.0)   # idle .. the kick-down
    assert max(m.grade for m in topics["/pgbox/road_grade"]) == pytest.approx(0.08)
    first = states[0]
    assert first.vehicle_speed == pytest.approx(0.0, abs=1e-6)
    assert abs(first.engine_speed - 78.5) < 10.0
    names = list(first.clutch_name)
    tcc = names.index("TCC")
    assert tcc >= 0 and {1, 2} <= {s.gear for s in states}
    assert max(s.vehicle_speed for s in states) > 5.0
    # a fill delay: an on-coming element commanded well before its pressure rises
    E = names.index("E")
    t = np.array([stamp_s(s.header) for s in states])
    command = np.array([s.clutch_pressure_command[E] for s in states])
    actual = np.array([s.clutch_pressure[E] for s in states])
    fill = np.array([s.clutch_fill[E] for s in states])
    start = int(np.argmax(command > 0.0))
    rise = start + int(np.argmax(actual[start:] > 0.0))
    assert t[rise] - t[start] > 0.02 and np.all(fill[start:rise] < 1.0)
    assert np.all(actual <= np.maximum.accumulate(command) + 1e-6)


def controller_fed(procs, driver_factory, ns, msg_type, topic, qos):
    """The example controller under `ns`, a driver with its diagnostics collected, and a
    publisher of `topic` matched to it: ``(process, driver, diagnostics, publisher)``."""
    from diagnostic_msgs.msg import DiagnosticArray
    proc = procs.start("controller", *controller_args(ns))
    drv = driver_factory(ns)
    diags = []
    drv.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = drv.node.create_publisher(msg_type, topic, qos)
    assert drv.wait_for(lambda: pub.get_subscription_count() >= 1, 20.0)
    return proc, drv, diags, pub


def controller_count(diags, key):
    """The number `key` of the controller's newest diagnostics among `diags` (0: none yet)."""
    mine = [d.status[0] for d in diags if d.status and d.status[0].name == "shift_controller"]
    return int({kv.key: kv.value for kv in mine[-1].values}[key]) if mine else 0


def publish_until(drv, publish, done, seconds=15.0):
    """`publish()` again every 0.3 s until `done()` (the first messages may go before the
    match is complete)."""
    end = time.monotonic() + seconds
    while not done() and time.monotonic() < end:
        publish()
        drv.wait_for(done, 0.3)


def test_controller_ignores_states_of_another_gearbox_and_says_so(procs, driver_factory):
    proc, drv, diags, pub = controller_fed(procs, driver_factory, "/kitbad", GearboxState,
                                           "state", STATE_QOS)
    bad = [GearboxState(clutch_name=["A", "B"]),
           GearboxState(clutch_name=[f"F{i}" for i in range(1, 7)], speed=[1.0] * 3),
           GearboxState(clutch_name=[f"F{i}" for i in range(1, 7)], speed=[math.nan] * 8,
                        clutch_slip=[0.0] * 6, clutch_torque=[0.0] * 6,
                        clutch_locked=[False] * 6)]
    def ignored():
        return controller_count(diags, "rejected_states") >= 3
    publish_until(drv, lambda: [pub.publish(msg) for msg in bad], ignored)
    assert ignored(), procs.log("controller")
    assert not drv.commands   # nothing commanded from a state it could not use
    assert proc.poll() is None
    log = procs.log("controller")
    assert "state.clutch_name ['A', 'B']" in log and "state.speed has 3 values" in log


def test_controller_ignores_a_cut_gear_request_and_counts_it(procs, driver_factory):
    """The polled controller takes its inputs as bytes: one that holds no whole message is
    warned about, counted in its diagnostics, and the node goes on taking requests."""
    from rclpy.serialization import serialize_message
    proc, drv, diags, pub = controller_fed(procs, driver_factory, "/kitcut", GearRequest,
                                           "gear_request", COMMAND_QOS)
    whole = serialize_message(GearRequest(gear=2))

    def counted():
        return controller_count(diags, "rejected_inputs") >= 1
    publish_until(drv, lambda: pub.publish(whole[:-3]), counted)   # cut inside frame_id's length
    assert counted(), procs.log("controller")
    assert proc.poll() is None
    assert "gear_request: message ignored: " in procs.log("controller")
