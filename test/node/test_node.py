"""gearbox_sim in its own process, driven from this process as a controller would."""
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from pgbox_msgs.msg import ClutchPressures, GearboxState, TorqueCommand  # noqa: E402
from pgbox_msgs.srv import Step  # noqa: E402
from pgbox_sim.node import cpu_latency  # noqa: E402
from pgbox_sim.node.lockstep_inputs import SentInputs  # noqa: E402
from pgbox_sim.node.qos import COMMAND_QOS, STATE_QOS  # noqa: E402
from pgbox_sim.model.run import run_scenario  # noqa: E402
from pgbox_sim.model.scenario import scenario_from_dict  # noqa: E402
from conftest import call_service, spin_until  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ)  # the session's DDS domain, on loopback (conftest.py)
CLUTCHES = ["F1", "F2", "F3", "F4", "F5", "F6"]


class Controller:
    """A test client: publishes commands, records states and diagnostics of one namespace."""

    def __init__(self, ns):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("test_controller", namespace=ns, context=self.ctx)
        self.states, self.diags = [], []
        self.state_sub = self.node.create_subscription(GearboxState, "state", self.states.append,
                                                       STATE_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 10)
        self.pressures = self.node.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
        self.input_torque = self.node.create_publisher(TorqueCommand, "input_torque", COMMAND_QOS)
        self.load_torque = self.node.create_publisher(TorqueCommand, "load_torque", COMMAND_QOS)
        self.clock = self.node.create_publisher(Clock, "/clock", 10)
        self.step = self.node.create_client(Step, "gearbox_sim/step")
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.sent = SentInputs()   # what we published to the node

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def wait_for(self, predicate, timeout=10.0):
        return spin_until(self.executor, predicate, timeout)

    def call(self, client, request, timeout=20.0):
        """The answer of `client`'s service to `request`, or None after `timeout` [s]."""
        return call_service(self.node, client, request,
                            lambda: self.executor.spin_once(timeout_sec=0.005), timeout)

    def wait_matched(self, clock=False, timeout=20.0):
        """Until DDS has matched us with the node: state to us, our commands (and /clock) to
        it. Discovery here can take seconds; messages sent before it are lost."""
        assert self.wait_for(lambda: self.state_sub.get_publisher_count() >= 1 and
                             self.pressures.get_subscription_count() >= 1 and
                             (not clock or self.clock.get_subscription_count() >= 1),
                             timeout), "the node and the test did not discover each other"

    def command(self, names, values):
        msg = ClutchPressures(name=list(names), pressure=[float(v) for v in values])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.send(self.pressures, msg)

    def send(self, publisher, msg):
        """Publish `msg`, counted: a lockstep step (:meth:`step_request`) awaits it."""
        self.sent.publish(publisher, msg)

    def step_request(self, ticks):
        """A ~/step request that has the node take everything this client sent first."""
        return self.sent.step_request(ticks)

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def start_node(ns, *params):
    args = [sys.executable, "-m", "pgbox_sim.node.gearbox_node", "--ros-args", "-r", f"__ns:={ns}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=ENV, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


@pytest.fixture
def node_factory():
    procs, clients = [], []

    def make(ns, *params):
        proc = start_node(ns, *params)
        procs.append(proc)
        client = Controller(ns)
        clients.append(client)
        client.wait_matched()
        return proc, client
    yield make
    for c in clients:
        c.close()
    for p in procs:
        p.send_signal(2)
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()


def ratio(state):
    return state.speed[0] / state.speed[7]


def test_realtime_shift_3_to_4_through_topics(node_factory):
    proc, ctl = node_factory("/rt_shift")
    assert ctl.wait_for(lambda: len(ctl.states) > 200), "no state stream"
    s = ctl.states[-1]
    assert s.gear == 3 and list(s.clutch_locked) == [False, True, False, True, False, False]
    assert ratio(s) == pytest.approx(2.4886, rel=1e-3)
    # clutch-to-clutch: F2 drained, F1 filled, then F1 boosted (like the reference upshift)
    t_start = time.monotonic()
    def schedule(t):
        f2 = np.interp(t, [0.0, 0.03, 0.15], [1.0e6, 0.10e6, 0.0])
        f1 = np.interp(t, [0.0, 0.03, 0.12, 0.25, 0.35, 0.45, 0.65],
                       [0.0, 0.12e6, 0.40e6, 0.40e6, 0.25e6, 0.25e6, 1.0e6])
        return f1, f2
    while time.monotonic() - t_start < 1.2:
        f1, f2 = schedule(time.monotonic() - t_start)
        ctl.command(["F1", "F2"], [f1, f2])
        ctl.spin(0.005)
    ctl.command(["F1", "F2"], schedule(10.0))   # the end of the schedule, whatever the stalls
    assert ctl.wait_for(lambda: ctl.states[-1].gear == 4, timeout=5.0)
    ctl.spin(0.1)
    locked = np.array([m.clutch_locked for m in ctl.states])
    assert locked[:, 1].any() and not locked[-1, 1], "F2 must release"
    assert locked[-1, 0], "F1 must lock"
    s = ctl.states[-1]
    assert s.gear == 4
    assert ratio(s) == pytest.approx(1.8302, rel=1e-3)
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in ctl.states])
    assert np.max(np.abs(np.diff(stamps) - 1e-3)) < 1e-6, "a state is missing from the stream"
    assert proc.poll() is None


BAD_PRESSURES = [
    (["F1"], [math.nan]), (["F1"], [math.inf]), (["F2"], [-1.0e5]), (["F9"], [1.0e5]),
    (["F1", "F2"], [1.0e5]), ([], [1.0e5, 2.0e5]),
]


def test_bad_commands_leave_node_publishing_and_state_unchanged(node_factory):
    proc, ctl = node_factory("/rt_bad", "command_timeout:=100.0")
    assert ctl.wait_for(lambda: len(ctl.states) > 100)
    good = [0.0, 1.0e6, 0.0, 1.0e6, 0.0, 0.0]
    ctl.command(CLUTCHES, good)
    assert ctl.wait_for(lambda: list(ctl.states[-1].clutch_pressure) == good)
    before = list(ctl.states[-1].clutch_pressure)
    n0 = len(ctl.states)
    for names, values in BAD_PRESSURES:
        ctl.command(names, values)
        ctl.spin(0.02)
    for pub in (ctl.input_torque, ctl.load_torque):
        pub.publish(TorqueCommand(torque=math.nan))
        pub.publish(TorqueCommand(torque=-math.inf))
    # still publishing (waits rather than timing: this machine's host can stall it)
    assert ctl.wait_for(lambda: len(ctl.states) - n0 > 250, timeout=10.0), "the node stopped"
    assert proc.poll() is None
    last = ctl.states[-1]
    assert list(last.clutch_pressure) == before
    assert last.gear == 3 and math.isfinite(last.input_torque) and last.load_torque == 4000.0
    ctl.diags.clear()
    assert ctl.wait_for(lambda: any(d.status[0].name == "gearbox_sim: loop" for d in ctl.diags))
    values = {kv.key: kv.value for kv in ctl.diags[-1].status[0].values}
    assert int(values["rejected_commands"]) == len(BAD_PRESSURES) + 4
    # the CPU latency request (default 0 us) is held where the OS lets the node open the device
    held = os.access(cpu_latency.PATH, os.W_OK)
    assert values["cpu_latency_request"].startswith("0 us held" if held else "0 us not held")
    assert float(values["achieved_rate_hz"]) > 100.0   # sanity only; rates: bench_node


def test_a_command_publisher_with_incompatible_qos_turns_diagnostics_warn_naming_it(
        node_factory):
    """The command subscriptions carry no QoS event handlers (the tick polls them): a
    best-effort publisher, which a reliable subscription does not match, is found from the
    graph and reported, and the node keeps publishing."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    proc, ctl = node_factory("/rt_qos")
    assert ctl.wait_for(lambda: len(ctl.states) > 100)
    ctl.node.create_publisher(TorqueCommand, "load_torque",
                              QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def warned():
        return any(st.name == "gearbox_sim: loop" and st.level == DiagnosticStatus.WARN
                   and "command publishers not matched" in st.message
                   and "/rt_qos/load_torque (1)" in st.message
                   for st in (d.status[0] for d in ctl.diags))
    assert ctl.wait_for(warned, timeout=10.0), [d.status[0].message for d in ctl.diags]
    n = len(ctl.states)
    assert ctl.wait_for(lambda: len(ctl.states) > n + 100) and proc.poll() is None


def lockstep_drive(ctl, changes, ticks, proc=None):
    """Command pressures before given ticks and step the node; returns the states. A step
    without an answer fails naming whether the node (`proc`) is still running, with its
    output if it is not."""
    assert ctl.step.wait_for_service(timeout_sec=10.0)
    ctl.wait_matched()
    k = 0
    for tick, values in sorted(changes.items()) + [(ticks, None)]:
        if tick > k:
            res = ctl.call(ctl.step, ctl.step_request(tick - k))
            if res is None:
                code = proc.poll() if proc is not None else None
                raise AssertionError(
                    f"~/step ({tick - k} ticks from tick {k}) had no answer in 20 s; "
                    + ("gearbox_sim is still running" if code is None else
                       f"gearbox_sim exited {code}: {proc.stdout.read()[-3000:]}"))
            assert res.success
            k = tick
        if values is not None:
            ctl.command(CLUTCHES, values)   # taken before the next step's first tick
    ctl.wait_for(lambda: len(ctl.states) >= ticks, timeout=10.0)
    return ctl.states


def offline_equivalent(changes, ticks, start):
    """The same inputs as a scenario: each command ramps over the tick after it."""
    tables = {c: [[0.0, start[i]]] for i, c in enumerate(CLUTCHES)}
    for tick, values in sorted(changes.items()):
        for i, c in enumerate(CLUTCHES):
            tables[c].append([tick * 1e-3 + 1e-3, values[i]])
            tables[c].insert(len(tables[c]) - 1, [tick * 1e-3, tables[c][-2][1]])
    for c in CLUTCHES:  # drop repeated times (two points at the same instant)
        pts, seen = [], set()
        for t, p in tables[c]:
            if round(t, 9) not in seen:
                seen.add(round(t, 9))
                pts.append([t, p])
        tables[c] = pts
    data = dict(duration=ticks * 1e-3, dt=1e-3, initial=dict(gear=3, input_speed=150.0),
                input_torque=dict(type="characteristic"), load_torque=4000.0, pressures=tables)
    return run_scenario(scenario_from_dict(data))


def test_lockstep_equals_offline_cli(node_factory):
    proc, ctl = node_factory("/ls", "clock_mode:=lockstep")
    start = [0.0, 1.0e6, 0.0, 1.0e6, 0.0, 0.0]
    changes = {50: [0.15e6, 0.2e6, 0.0, 1.0e6, 0.0, 0.0], 120: [0.4e6, 0.0, 0.0, 1.0e6, 0.0, 0.0],
               400: [1.0e6, 0.0, 0.0, 1.0e6, 0.0, 0.0]}
    ticks = 600
    states = lockstep_drive(ctl, changes, ticks, proc)
    assert len(states) == ticks
    offline = offline_equivalent(changes, ticks, start)
    w_node = np.array([s.speed for s in states])
    w_off = np.column_stack([offline.column(f"omega_{i}") for i in range(1, 9)])[1:]
    np.testing.assert_allclose(w_node, w_off, rtol=1e-9, atol=1e-9)
    stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
    np.testing.assert_allclose(stamps, offline.column("t")[1:], atol=1e-9)
    assert states[-1].gear == 4


def test_sim_time_follows_clock(node_factory):
    proc, ctl = node_factory("/st", "clock_mode:=sim_time")
    t0 = 100.0
    ctl.wait_matched(clock=True)
    ctl.spin(0.5)   # matched on our side; give the node's side its match of us too
    for k in range(0, 31):
        msg = Clock()
        t = t0 + 0.01 * k
        msg.clock.sec, msg.clock.nanosec = int(t), int(round((t - int(t)) * 1e9))
        ctl.clock.publish(msg)
        ctl.spin(0.03)
    ctl.wait_for(lambda: len(ctl.states) >= 300, timeout=5.0)
    stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in ctl.states])
    assert len(stamps) == 300  # 0.3 s of /clock at 1 ms ticks, exactly
    np.testing.assert_allclose(stamps, t0 + 1e-3 * np.arange(1, 301), atol=1e-6)
    offline = offline_equivalent({}, 300, [0.0, 1.0e6, 0.0, 1.0e6, 0.0, 0.0])
    np.testing.assert_allclose(ctl.states[-1].speed, offline.data[-1, 1:9], rtol=1e-9)


def test_broken_config_gives_one_clear_error(tmp_path):
    bad = tmp_path / "box.yaml"
    bad.write_text("inertias: [\n")
    proc = subprocess.run([sys.executable, "-m", "pgbox_sim.node.gearbox_node", "--ros-args", "-p",
                           f"gearbox_config:={bad}"], env=ENV, cwd=ROOT, capture_output=True,
                          text=True, timeout=30)
    assert proc.returncode == 2
    assert "box.yaml" in proc.stdout + proc.stderr and "Traceback" not in proc.stdout + proc.stderr


def test_spin_wait_keeps_the_rate_and_takes_commands(node_factory):
    proc, ctl = node_factory("/rt_spin", "spin_wait_us:=300")
    assert ctl.wait_for(lambda: len(ctl.states) > 200), "no state stream"
    ctl.command(["F6"], [1234.0])
    n0 = len(ctl.states)
    assert ctl.wait_for(lambda: len(ctl.states) - n0 > 800, timeout=10.0)
    new = ctl.states[n0:]
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in new])
    assert np.max(np.abs(np.diff(stamps) - 1e-3)) < 1e-6, "a state is missing from the stream"
    assert new[-1].clutch_pressure[5] == 1234.0


def _set_string_param(ctl, name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    client = ctl.node.create_client(SetParameters, "gearbox_sim/set_parameters")
    assert client.wait_for_service(timeout_sec=10.0)
    p = Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                  string_value=value))
    return ctl.call(client, SetParameters.Request(parameters=[p])).results[0]


def test_stale_commands_released_when_the_policy_is_switched_at_run_time(node_factory):
    proc, ctl = node_factory("/rt_stale", "command_timeout:=0.2")
    assert ctl.wait_for(lambda: len(ctl.states) > 100)
    ctl.command(CLUTCHES, [0.0, 1.0e6, 0.0, 1.0e6, 0.0, 5.0e4])
    assert ctl.wait_for(lambda: ctl.states[-1].clutch_pressure[5] == 5.0e4)
    res = _set_string_param(ctl, "stale_command_policy", "drop")
    assert not res.successful and "stale_command_policy" in res.reason and "'drop'" in res.reason
    ctl.spin(0.3)
    assert ctl.states[-1].clutch_pressure[5] == 5.0e4   # hold: stale but kept
    assert _set_string_param(ctl, "stale_command_policy", "release").successful
    assert ctl.wait_for(lambda: not any(ctl.states[-1].clutch_pressure), timeout=2.0), \
        list(ctl.states[-1].clutch_pressure)
    ctl.diags.clear()
    assert ctl.wait_for(lambda: any(d.status[0].name == "gearbox_sim: loop" for d in ctl.diags))
    st = [d.status[0] for d in ctl.diags if d.status[0].name == "gearbox_sim: loop"][-1]
    assert "stale commands: clutch_pressures" in st.message
    assert proc.poll() is None


def test_clock_held_until_enough_subscribers_match(node_factory):
    proc, ctl = node_factory("/rt_hold", "start_after_subscribers:=2")
    ctl.spin(1.5)
    assert not ctl.states, "the clock ran with one subscriber of two"
    second = []
    ctl.node.create_subscription(GearboxState, "state", second.append, STATE_QOS)
    assert ctl.wait_for(lambda: len(second) > 100 and len(ctl.states) > 100)
    for states in (ctl.states, second):   # both get the run from its first state
        stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
        assert stamps[0] == pytest.approx(1e-3)
        assert np.max(np.abs(np.diff(stamps) - 1e-3)) < 1e-6


def test_lockstep_step_refused_until_enough_subscribers_match(node_factory):
    proc, ctl = node_factory("/ls_hold", "clock_mode:=lockstep", "start_after_subscribers:=2")
    assert ctl.step.wait_for_service(timeout_sec=10.0)
    res = ctl.call(ctl.step, Step.Request(ticks=5))
    assert not res.success and res.message.startswith("not started") and "of the 2" in res.message
    assert res.sim_time == 0.0
    second = []
    ctl.node.create_subscription(GearboxState, "state", second.append, STATE_QOS)
    end = time.monotonic() + 10.0
    while time.monotonic() < end:
        res = ctl.call(ctl.step, Step.Request(ticks=5))
        if res.success:
            break
        ctl.spin(0.05)
    assert res.success and res.sim_time == pytest.approx(5e-3)
    assert ctl.wait_for(lambda: len(second) == 5 and len(ctl.states) == 5)


def test_lockstep_step_awaits_the_inputs_it_names(node_factory):
    """A ~/step call that names inputs runs its first tick only once the node has taken them:
    a command published 0.3 s after the call (as a sample resent by the middleware arrives
    late) is in force from the call's first state; a malformed or unmet request is refused,
    naming the field, and the node steps on after it."""
    import threading
    proc, ctl = node_factory("/ls_await", "clock_mode:=lockstep", "lockstep_input_timeout:=1.0")
    assert ctl.step.wait_for_service(timeout_sec=10.0)

    def call(request):
        return ctl.call(ctl.step, request)
    assert call(Step.Request(ticks=2)).success
    late = [0.0, 1.0e6, 0.0, 1.0e6, 0.0, 4.0e4]
    request = Step.Request(ticks=3, awaited_topics=["clutch_pressures"], awaited_counts=[1])
    timer = threading.Timer(0.3, ctl.command, (CLUTCHES, late))
    timer.start()
    res = call(request)
    timer.join()
    assert res.success, res.message
    assert ctl.wait_for(lambda: len(ctl.states) >= 5)
    assert list(ctl.states[2].clutch_pressure) == late       # the call's first state
    assert list(ctl.states[1].clutch_pressure)[5] == 0.0     # the state before it
    for bad, words in (
            (Step.Request(ticks=1, awaited_topics=["gear_request"], awaited_counts=[1]),
             ["awaited_topics", "'gear_request'", "driver_input"]),
            (Step.Request(ticks=1, awaited_topics=["driver_input"], awaited_counts=[]),
             ["awaited_topics", "1 names for 0"]),
            (Step.Request(ticks=1, awaited_topics=["clutch_pressures"], awaited_counts=[2]),
             ["awaited_counts", "2 messages on clutch_pressures", "1 taken",
              "lockstep_input_timeout"])):
        res = call(bad)
        assert not res.success and all(w in res.message for w in words), res.message
        assert res.sim_time == pytest.approx(5e-3)    # no tick ran
    assert call(ctl.step_request(1)).success and proc.poll() is None
    assert ctl.wait_for(lambda: any(_loop_values(d).get("rejected_step") == "2"
                                    for d in ctl.diags), timeout=10.0)


def _loop_values(diag):
    return {kv.key: kv.value for st in diag.status if st.name == "gearbox_sim: loop"
            for kv in st.values}


def test_tick_benchmark_reports_every_part_and_a_tick_that_keeps_nothing():
    """bench_tick times each part, and tracemalloc finds what 1000 ticks leave allocated: a
    list growing by one float a tick would hold 32 kB; the tick's own state (the model's last
    lists, replaced each step) is a few hundred bytes whatever the count."""
    proc = subprocess.run([sys.executable, "-m", "benchmarks.node.bench_tick", "--ticks", "1000"],
                          env=ENV, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("CPU latency request: 0 us")   # held as the realtime node does
    assert lines[1].startswith("publishing packed bytes")
    table = lines[3:lines.index(next(x for x in lines if x.startswith("allocation:")))]
    rows = {line[:15].strip(): line.split()[-4:] for line in table}
    assert set(rows) == {"command intake", "model step", "message object", "publish object",
                         "packed bytes", "publish bytes", "whole tick"}
    assert all(float(v) > 0 for values in rows.values() for v in values)
    held = int(re.search(r"allocation: (-?\d+) B held after 1000 ticks", proc.stdout).group(1))
    assert held < 8000, proc.stdout


def test_lockstep_8hp70_through_one_to_eight_equals_the_offline_closed_loop(node_factory):
    """The node on another box (gearbox_config by name, initial gear 1): a controller in this
    process answers every 10th state (a 100 Hz control task) through the topics, the node is
    stepped 10 ticks at a time, and the run equals the same closed loop offline."""
    from pgbox_sim.control.shift_control import ShiftController, answer_state
    from pgbox_sim.node.stamps import split
    from pgbox_sim.control.shift_plan import ShiftParams
    from pgbox_sim.model.gearbox_file import load_gearbox
    from pgbox_sim.model.simulator import GearboxSimulator

    gb = load_gearbox("zf_8hp70")
    every, duration = 10, 6.2
    requests = [(0.05 + 0.8 * k, k + 2) for k in range(7)]
    params = ShiftParams(max_input_speed=650.0)
    proc, ctl = node_factory("/ls8", "clock_mode:=lockstep", "gearbox_config:=zf_8hp70",
                             "initial_gear:=1", "initial_input_speed:=500.0",
                             "load_torque:=500.0")
    assert ctl.step.wait_for_service(timeout_sec=10.0)
    names = list(gb.clutch_names)
    controller, pending = ShiftController(gb, params), sorted(requests)
    i_in, i_out = gb.input_index, gb.output_index
    hold = [1e6 if i in gb.gears[1] else 0.0 for i in range(gb.n_clutches)]

    def reset():
        sim = GearboxSimulator(gb, 1e-3)
        sim.reset(1, 500.0, pressures=hold, load_torque=500.0)
        return sim
    commanded = []
    ticks = int(round(duration / 1e-3))
    for k in range(0, ticks, every):
        if k == 0:   # the node publishes from the first tick on; t = 0 is the reset state
            sim0 = reset()
            view = (0.0, sim0.gear, sim0.speeds, sim0.slips, sim0.locked)
        else:
            assert ctl.wait_for(lambda: len(ctl.states) >= k, timeout=10.0)
            s = ctl.states[k - 1]
            view = (seconds_of(s), None if s.gear == GearboxState.GEAR_NONE else s.gear,
                    list(s.speed), list(s.clutch_slip), list(s.clutch_locked))
        t, gear, w, slips, locked = view
        p, _ = answer_state(controller, pending, t, gear, w[i_in], w[i_out], slips, locked)
        if p is not None:
            ctl.command(names, p)   # the step awaits it: in force from its first tick
            commanded.append((k, list(p)))
        assert ctl.call(ctl.step, ctl.step_request(every)).success
    assert ctl.wait_for(lambda: len(ctl.states) >= ticks, timeout=10.0)
    states = ctl.states[:ticks]
    # every command was in force from the tick after it: the pressures each state shows
    for k, p in commanded:
        assert list(states[k].clutch_pressure) == p, f"command at tick {k} late"

    # offline: the same loop on the model directly, the controller fed the states' stamps
    # (time to the nanosecond, as the node publishes it)
    sim, offline_ctl, pending = reset(), ShiftController(gb, params), sorted(requests)
    pressures, w_off = sim.pressures, []
    for k in range(ticks):
        if k % every == 0:
            sec, nsec = split(sim.t)
            w = sim.speeds
            p, _ = answer_state(offline_ctl, pending, sec + nsec * 1e-9, sim.gear, w[i_in],
                                w[i_out], sim.slips, sim.locked)
            pressures = p if p is not None else pressures
        sim.step(pressures, None, 500.0)
        w_off.append(sim.speeds)
    w_off = np.array(w_off)
    w_node = np.array([s.speed for s in states])
    np.testing.assert_allclose(w_node, w_off, rtol=1e-9, atol=1e-9)
    assert [s.gear for s in states[-1:]] == [8]
    assert [e.kind for e in controller.events] == [e.kind for e in offline_ctl.events]
    assert [e.to_gear for e in controller.events if e.kind == "done"] == list(range(2, 9))
    assert list(states[-1].clutch_name) == names and len(states[-1].speed) == 8


def seconds_of(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_a_pressure_for_a_one_way_clutch_is_refused_with_the_reason(node_factory):
    """On the 3HP22 (in 1st on its freewheel): a command naming the one-way clutch is refused
    and counted, the node keeps publishing with the last valid command."""
    proc, ctl = node_factory("/rt_owc", "gearbox_config:=zf_3hp22", "initial_gear:=1",
                             "initial_input_speed:=100.0", "load_torque:=200.0",
                             "command_timeout:=100.0")
    assert ctl.wait_for(lambda: len(ctl.states) > 50)
    s = ctl.states[-1]
    assert list(s.clutch_name) == ["FWD", "DIR", "B2", "LR", "OWC"] and s.gear == 1
    assert list(s.clutch_locked) == [True, False, False, False, True]
    ctl.command(["FWD", "OWC"], [1.0e6, 1.0e6])
    ctl.command([], [1.0e6, 0.0, 0.0, 0.0, 0.0])        # 5 values: one per friction element is 4
    ctl.command([], [1.0e6, 0.0, 2.0e5, 0.0])            # valid: the friction elements in order
    assert ctl.wait_for(lambda: list(ctl.states[-1].clutch_pressure) == [1e6, 0, 2e5, 0, 0])
    ctl.diags.clear()
    assert ctl.wait_for(lambda: any(d.status[0].name == "gearbox_sim: loop" for d in ctl.diags))
    values = {kv.key: kv.value for kv in ctl.diags[-1].status[0].values}
    assert values["rejected_one_way_clutch"] == "1" and values["rejected_length"] == "1"
    assert proc.poll() is None
    out = proc.stdout  # the warning names the element and why
    proc.send_signal(2)
    text = out.read()
    assert "'OWC' is a one-way clutch" in text


def test_the_node_drives_a_car_powertrain(node_factory):
    """gearbox_sim on the 8HP70 car (engine, converter, hydraulics, vehicle, sensors), in
    lockstep: held by the brake at idle, then pedal: the car launches on the converter; the
    state carries the powertrain's fields, the sensors their own topic; bad inputs refused."""
    from pgbox_msgs.msg import DriverInput, RoadGrade, SpeedSensors
    from pgbox_sim.node.qos import COMMAND_QOS
    proc, ctl = node_factory("/car", "clock_mode:=lockstep", "gearbox_config:=zf_8hp70_car",
                             "initial_gear:=1", "initial_input_speed:=0.0",
                             "initial_engine_speed:=78.5", "initial_brake:=1.0",
                             "holding_pressure:=1.6e6", "start_after_subscribers:=1")
    driver = ctl.node.create_publisher(DriverInput, "driver_input", COMMAND_QOS)
    grade = ctl.node.create_publisher(RoadGrade, "road_grade", COMMAND_QOS)
    readings = []
    ctl.node.create_subscription(SpeedSensors, "sensors", readings.append, STATE_QOS)
    assert ctl.wait_for(lambda: driver.get_subscription_count() >= 1 and
                        grade.get_subscription_count() >= 1)
    assert ctl.step.wait_for_service(timeout_sec=10.0)

    def step(n):   # in rounds of 100 ticks: the state queue never overflows
        for _ in range(n // 100):
            end = time.monotonic() + 20.0   # refused until the node's writer has matched us
            while True:
                res = ctl.call(ctl.step, ctl.step_request(100))
                if res.success or not res.message.startswith("not started") \
                        or time.monotonic() > end:
                    break
                ctl.spin(0.05)
            assert res.success, res.message
            ctl.spin(0.01)
    step(500)
    assert ctl.wait_for(lambda: len(ctl.states) >= 500)
    s = ctl.states[-1]
    assert list(s.clutch_name) == ["A", "B", "C", "D", "E", "TCC", "BRAKE"] and len(s.speed) == 9
    assert s.vehicle_speed == pytest.approx(0.0, abs=1e-9) and s.clutch_locked[6]
    assert s.engine_speed == pytest.approx(78.5, abs=3.0) and abs(s.turbine_speed) < 1e-9
    assert list(s.clutch_fill)[:3] == [1.0, 1.0, 1.0] and s.clutch_fill[4] == 0.0
    for bad in (DriverInput(pedal=1.5, brake=0.0), DriverInput(pedal=math.nan, brake=0.0)):
        ctl.send(driver, bad)
    ctl.send(grade, RoadGrade(grade=3.0))
    ctl.command(["BRAKE"], [0.0])
    ctl.send(driver, DriverInput(pedal=0.3, brake=0.0))
    ctl.spin(0.2)
    step(3000)
    assert ctl.wait_for(lambda: len(ctl.states) >= 3500)
    s = ctl.states[-1]
    assert s.vehicle_speed > 3.0 and s.vehicle_acceleration > 0.0 and not s.clutch_locked[6]
    assert s.engine_speed > s.turbine_speed > 0.0            # slipping converter
    assert s.engine_torque > 100.0
    assert ctl.wait_for(lambda: len(readings) >= 340)        # 100 Hz of 3.5 s
    r = readings[-1]
    # a toothed wheel counted over its window: within one tooth's quantum (30 teeth, 10 ms:
    # 2 pi / 30 / 0.01 = 20.9 rad/s) and the noise (0.05 rad/s sigma) of the window's mean
    t_r = r.header.stamp.sec + 1e-9 * r.header.stamp.nanosec
    window = [x.speed[7] for x in ctl.states
              if t_r - 0.01 < x.header.stamp.sec + 1e-9 * x.header.stamp.nanosec <= t_r + 1e-9]
    assert len(window) == 10
    assert abs(r.output_speed - sum(window) / 10) <= 2 * math.pi / 30 / 0.01 + 0.25
    assert r.engine_speed == pytest.approx(s.engine_speed, rel=0.05)
    # temperatures: the sump warmed by the converter's launch, each plate's, none for the brake;
    # the ATF sensor's reading a whole degree (its resolution) near the sump's
    assert 80.0 < s.atf_temperature < 100.0 and len(s.clutch_temperature) == 7
    assert all(t >= 79.0 for t in s.clutch_temperature[:6]) and math.isnan(s.clutch_temperature[6])
    assert r.atf_temperature == round(r.atf_temperature)
    assert abs(r.atf_temperature - s.atf_temperature) <= 1.5
    ctl.diags.clear()
    assert ctl.wait_for(lambda: any(d.status[0].name == "gearbox_sim: loop" for d in ctl.diags),
                        timeout=15.0)
    values = {kv.key: kv.value for kv in ctl.diags[-1].status[0].values}
    assert values["rejected_out_of_range"] == "3" and values["rejected_not_commanded"] == "1"
    assert proc.poll() is None
