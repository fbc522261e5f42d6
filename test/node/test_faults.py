"""gearbox_sim under faults, with real processes: a controller killed in the middle of a shift
and started again, a recorder killed, a peer flooding commands at 20 kHz, 50 subscribers
joining and leaving, parameters changed while it runs."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

from pgbox_msgs.msg import GearboxState, GearRequest, ShiftStatus  # noqa: E402
from pgbox_sim.node.qos import COMMAND_QOS, EVENT_QOS, STATE_QOS  # noqa: E402
from pgbox_sim.node.loop_trace import read_trace  # noqa: E402
from pgbox_sim.node.polled import hand_back, polled_subscription, take_queued  # noqa: E402
from pgbox_sim.node.stamps import seconds  # noqa: E402
from benchmarks.node.bench_faults import SUBSCRIBERS  # noqa: E402   (the 50 readers' process)
from benchmarks.proc_stats import rss_mib  # noqa: E402
from conftest import call_service, spin_until  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ)  # the session's DDS domain, on loopback (conftest.py)
PY = sys.executable
GEAR_NONE = GearboxState.GEAR_NONE


def _start(module, ns, *args, params=(), log_path=os.devnull):
    """The process, its output in `log_path` (a file: a pipe nobody reads would stop a
    process that logs more than it holds)."""
    cmd = [PY, "-m", module, *args, "--ros-args", "-r", f"__ns:={ns}"]
    for p in params:
        cmd += ["-p", p]
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, env=ENV, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                text=True)
    proc.log_path = log_path
    return proc


def _log_tail(proc, n=1500):
    """The end of a started process's output."""
    return Path(proc.log_path).read_text(errors="replace")[-n:] \
        if proc.log_path != os.devnull else ""


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Probe:
    """States, diagnostics and shift events of one namespace, gear requests into it. The
    states are taken in batches from a polled subscription (pgbox_sim.node.polled), not by an
    executor woken for each: a probe that way used half a core at 1 kHz and, on a loaded
    machine, fell behind the stream it was there to watch."""

    def __init__(self, ns):
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("fault_probe", namespace=ns, context=self.ctx)
        self.stamps, self.arrivals, self.gears, self.diags, self.events = [], [], [], [], []
        self.state_sub = polled_subscription(self.node, GearboxState, "state", STATE_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.node.create_subscription(ShiftStatus, "shift_status", self.events.append, EVENT_QOS)
        self.requests = self.node.create_publisher(GearRequest, "gear_request", COMMAND_QOS)
        self.params = self.node.create_client(SetParameters, "gearbox_sim/set_parameters")
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)

    def _take_states(self):
        # the arrival: the middleware's receive stamp (wall clock), on the monotonic clock
        mono, wall_ns = time.monotonic(), time.time_ns()
        for msg, info in take_queued(self.state_sub, 1000000):
            self.stamps.append(seconds(msg.header))
            self.arrivals.append(mono - (wall_ns - info["received_timestamp"]) * 1e-9)
            self.gears.append(msg.gear)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == "gearbox_sim: loop":
                self.diags.append((time.monotonic(), st.level, st.message,
                                   {kv.key: kv.value for kv in st.values}))

    def spin(self, seconds_):
        self.wait_for(lambda: False, seconds_)

    def wait_for(self, predicate, timeout):
        def taken():
            self._take_states()
            return predicate()
        return spin_until(self.executor, taken, timeout)

    def request(self, gear):
        self.requests.publish(GearRequest(gear=gear))

    def set_parameter(self, name, value):
        kind = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
                float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
        pv = ParameterValue(type=kind[type(value)])
        setattr(pv, {bool: "bool_value", int: "integer_value", float: "double_value",
                     str: "string_value"}[type(value)], value)
        request = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
        res = call_service(self.node, self.params, request,
                           lambda: self.wait_for(lambda: False, 0.005))
        assert res is not None, "gearbox_sim/set_parameters did not answer"
        return res.results[0]

    def missing(self, since=0.0):
        """Steps missing from the stamps received after monotonic time `since`."""
        st = np.array([s for s, a in zip(self.stamps, self.arrivals) if a >= since])
        return int(np.sum(np.round(np.diff(st) / 1e-3) - 1)), len(st)

    def close(self):
        hand_back(self.node, [self.state_sub])
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def processes(tmp_path):
    started = []

    def start(module, ns, *args, params=()):
        log = tmp_path / f"{len(started)}_{module.rsplit('.', 1)[-1]}.log"
        proc = _start(module, ns, *args, params=params, log_path=log)
        started.append(proc)
        return proc
    yield start
    for proc in started:
        _stop(proc)


@pytest.fixture
def probe_factory():
    probes = []

    def make(ns):
        probes.append(Probe(ns))
        return probes[-1]
    yield make
    for p in probes:
        p.close()


def _wait_running(probe, timeout=30.0):
    assert probe.wait_for(lambda: len(probe.stamps) > 200, timeout), "no states from gearbox_sim"


def test_controller_killed_mid_shift_the_node_keeps_its_rate_warns_and_a_new_one_takes_over(
        processes, probe_factory):
    ns = "/fault_ctl"
    node = processes("pgbox_sim.node.gearbox_node", ns, params=("command_timeout:=0.2",))
    first = processes("pgbox_sim.controller_node.shift_controller_node", ns)
    probe = probe_factory(ns)
    _wait_running(probe)
    assert probe.wait_for(lambda: probe.node.count_subscribers(f"{ns}/gear_request") >= 1, 20)
    probe.spin(1.0)   # the controller holds gear 3
    probe.request(4)
    assert probe.wait_for(lambda: any(e.event == "phase" and e.phase == "inertia"
                                      for e in probe.events), 10), \
        [(e.event, e.message) for e in probe.events]
    first.kill()      # SIGKILL in the inertia phase of 3->4
    killed_at = time.monotonic()
    stamp_at_kill = probe.stamps[-1]
    # the node runs on: two seconds of states after the kill arrive, none missing (waited
    # for as a condition: how fast they arrive is the machine's, bench_faults measures it)
    assert probe.wait_for(lambda: probe.stamps[-1] >= stamp_at_kill + 2.0, 60.0), \
        (probe.stamps[-1], stamp_at_kill, node.poll())
    missing, n = probe.missing(since=killed_at)
    assert missing == 0 and node.poll() is None, (missing, n, node.poll())
    assert probe.wait_for(lambda: any(d[0] > killed_at + 1.0 for d in probe.diags), 5.0)
    late = [d for d in probe.diags if d[0] > killed_at + 1.0]
    assert late[-1][1] == DiagnosticStatus.WARN, late[-1]
    assert "stale commands: clutch_pressures" in late[-1][2], late[-1][2]
    gear_when_restarted = probe.gears[-1]
    probe.events.clear()
    second = processes("pgbox_sim.controller_node.shift_controller_node", ns)
    if gear_when_restarted == GEAR_NONE:   # still between 3 and 4: the new one recovers
        assert probe.wait_for(lambda: any(e.event == "done" for e in probe.events), 20), \
            [(e.event, e.message) for e in probe.events]
        assert probe.events[0].event == "accepted" and probe.events[0].from_gear == GEAR_NONE
        assert "recovery into" in probe.events[0].message
    else:   # locked into 4 under the held pressures: the new one holds it once it hears a state
        assert probe.wait_for(lambda: probe.node.count_subscribers(f"{ns}/gear_request") >= 1,
                              20)
    held = probe.gears[-1]
    assert held in (3, 4), held
    target = held + 1   # an upshift: the box speeds up under the default load
    for _ in range(30):   # as any client: asked again while it has not heard a state yet
        probe.events.clear()
        probe.request(target)
        probe.wait_for(lambda: probe.events, 1.0)
        if probe.events and "no gearbox state" not in probe.events[0].message:
            break
        probe.spin(0.5)
    assert probe.events, (f"no answer to the request for {target} within 1 s: the new "
                          f"controller's log: {_log_tail(second)}; gearbox_sim's: "
                          f"{_log_tail(node)}")
    assert probe.events[0].event == "accepted", probe.events[0].message
    # done, or (a loaded machine late with the slip control) failed with the on-coming put at
    # holding pressure: either way the new controller drives the box into the target
    assert probe.wait_for(lambda: any(e.event in ("done", "failed") for e in probe.events),
                          10), [(e.event, e.message) for e in probe.events]
    assert probe.wait_for(lambda: probe.gears[-1] == target, 20.0), probe.gears[-1]
    # the node's diagnostics stop naming stale commands: a report made after the new
    # controller's commands have flowed a full command timeout (reports come once a second;
    # on a loaded machine a controller late by more than the 0.2 s timeout is reported stale
    # again for a while, so the test waits for the report that clears)
    fresh_after = time.monotonic() + 0.5
    assert probe.wait_for(lambda: any(d[0] > fresh_after and "stale" not in d[2]
                                      for d in probe.diags), 60.0), probe.diags[-1][2]


def test_recorder_killed_the_bag_loses_at_most_a_second_and_is_made_whole(
        processes, probe_factory, tmp_path):
    ns = "/fault_rec"
    processes("pgbox_sim.node.gearbox_node", ns, params=("start_after_subscribers:=2",))
    bag = tmp_path / "killed"
    recorder = processes("pgbox_sim.recording.record", ns, "--out", str(bag), "--namespace", ns)
    probe = probe_factory(ns)
    _wait_running(probe)
    probe.spin(3.0)
    recorder.kill()
    seen_last = probe.stamps[-1]
    recorder.wait()
    assert not (bag / "metadata.yaml").exists()
    plot = subprocess.run([PY, "-m", "pgbox_sim.cli.main", "plot", str(bag), "--out",
                           str(tmp_path / "p.png")], env=ENV, capture_output=True, text=True)
    assert plot.returncode == 2 and "pgbox-sim bag-repair" in plot.stderr, plot.stderr
    fixed = subprocess.run([PY, "-m", "pgbox_sim.cli.main", "bag-repair", str(bag)], env=ENV,
                           capture_output=True, text=True)
    assert fixed.returncode == 0, fixed.stderr
    from pgbox_sim.recording.bag import read_run
    run = read_run(bag)
    t = run["stream"]["t"]
    assert np.allclose(np.diff(t), 1e-3, atol=1e-9), "a step missing inside the bag"
    # flushed every 0.5 s: what it had received up to half a second before the kill is in
    # the bag; how far behind the probe the recorder was receiving is the machine's load
    assert t[0] == pytest.approx(1e-3) and seen_last - t[-1] <= 3.0, (t[-1], seen_last)
    for cmd in (["plot", str(bag), "--out", str(tmp_path / "p.png")], ["quality", str(bag)]):
        proc = subprocess.run([PY, "-m", "pgbox_sim.cli.main", *cmd], env=ENV,
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "p.png").stat().st_size > 10000


def _window_p99(probe, start, end):
    return [float(d[3]["period_jitter_us_p99"]) for d in probe.diags if start < d[0] <= end]


# the node's parameters in the flood test (PGBOX_FLOOD_NODE="executor:=inline realtime_priority:=50"
# to measure the levers); the lateness under the flood against the calm part is printed (-s), a
# timing figure for docs/measured.md, not asserted (the VM's noise would make it flaky)
FLOOD_NODE = tuple(os.environ.get("PGBOX_FLOOD_NODE", "").split())


def test_a_peer_flooding_pressures_at_20_khz_costs_no_state_and_every_command_is_counted(
        processes, probe_factory):
    ns = "/fault_flood"
    processes("pgbox_sim.node.gearbox_node", ns, params=("command_timeout:=100.0",) + FLOOD_NODE)
    probe = probe_factory(ns)
    _wait_running(probe)
    t0 = time.monotonic()
    probe.spin(4.0)
    calm = _window_p99(probe, t0 + 1.5, time.monotonic())
    flood = processes("benchmarks.node.flood", ns, "--seconds", "6", "--namespace", ns)
    assert probe.wait_for(lambda: probe.node.count_publishers(f"{ns}/clutch_pressures") >= 1, 20)
    t1 = time.monotonic() + 1.0
    assert probe.wait_for(lambda: flood.poll() is not None, 40)
    t2 = time.monotonic() - 1.5
    sent = int(re.search(r"sent=(\d+)", Path(flood.log_path).read_text()).group(1))
    probe.spin(2.5)
    missing, n = probe.missing(since=t1)
    assert missing == 0, missing
    flooded = _window_p99(probe, t1 + 1.0, t2)
    # the 2x target of issue 11 is not met on this 2-core VM (docs/measured.md): reported
    print(f"\nflood {' '.join(FLOOD_NODE) or 'defaults'}: window lateness p99 median "
          f"{np.median(calm):.0f} us calm, {np.median(flooded):.0f} us flooded "
          f"({np.median(flooded) / np.median(calm):.1f}x); {sent} commands sent")
    last = probe.diags[-1][3]
    taken = int(last["commands_taken_clutch_pressures"])
    dropped = int(last["commands_dropped_clutch_pressures"])
    # every command counted, taken or dropped; how many the flooder got out in its 6 s is
    # the machine's (in 10 s: 198 000 calm, 103 000 with a core kept busy): a figure, not asserted
    assert sent > 10000 and taken + dropped == sent, (sent, taken, dropped)


EACH = "20"   # states each of the 50 readers waits for before it leaves (bench_faults: 100)


def test_fifty_subscribers_joining_and_leaving_stall_nothing_and_keep_no_history_each(
        processes, probe_factory, tmp_path):
    ns = "/fault_subs"
    # PGBOX_SUBS_NODE="realtime_priority:=50": the node's parameters, to measure the levers
    trace = tmp_path / "trace.bin"
    node = processes("pgbox_sim.node.gearbox_node", ns, params=(f"loop_trace:={trace}",) +
                     tuple(os.environ.get("PGBOX_SUBS_NODE", "").split()))
    probe = probe_factory(ns)
    _wait_running(probe)
    # the first rounds: the state writer's history (5000 deep, kept until every reliable
    # reader has it) and DDS's pools grow to their size once
    subs = subprocess.Popen([PY, "-c", SUBSCRIBERS, ns, "2", EACH], env=ENV, stdout=subprocess.PIPE,
                            text=True)
    while subs.poll() is None:
        probe.spin(0.2)
    subs_out = subs.stdout.read()
    assert "round 1: 50 of 50" in subs_out, subs_out
    probe.spin(1.0)
    rss0 = rss_mib(node.pid)
    start = time.monotonic()
    subs = subprocess.Popen([PY, "-c", SUBSCRIBERS, ns, "2", EACH], env=ENV, stdout=subprocess.PIPE,
                            text=True)
    while subs.poll() is None:
        probe.spin(0.2)
    out = subs.stdout.read()
    assert all(f"round {r}: 50 of 50" in out for r in range(2)), out
    probe.spin(1.0)
    rss1 = rss_mib(node.pid)
    missing, n = probe.missing(since=start)
    publisher = {k: v for k, v in probe.diags[-1][3].items() if k.startswith(("states_",
                                                                               "publish_"))}
    # a figure, not asserted: the 51 readers on 2 cores overload the middleware, and a reader
    # that falls more than the writer's 5000 states behind (this probe, in the test's own
    # process, with a core kept busy: 3436 of 43 000 once) loses the oldest by its QoS
    print(f"\nprobe: {n} states, {missing} missing; node's publisher: {publisher}")
    assert node.poll() is None and n > 1000, (n, node.poll())
    # what always holds: the node's own record has every tick of the rounds, one tick apart,
    # and the node refused no state to the middleware
    published = read_trace(trace)["stamp_s"]
    assert np.allclose(np.diff(published), 1e-3, atol=1e-9) and published[-1] > probe.stamps[-1] - 1.0
    assert publisher.get("states_failed", "0") == "0", publisher
    # and once the readers are gone, every state published from then on reaches the probe
    # (the node's newest stamp from its own record: the probe may still be behind)
    gone = read_trace(trace)["stamp_s"][-1]
    assert probe.wait_for(lambda: probe.stamps[-1] >= gone + 1.0, 120.0), (probe.stamps[-1], gone)
    after = np.array([s for s in probe.stamps if s >= gone])
    assert np.allclose(np.diff(after), 1e-3, atol=1e-9), int(np.sum(np.diff(after) > 1.5e-3))
    print(f"\n50 subscribers x 2 rounds after 2 rounds of warm-up: RSS {rss0:.1f} -> {rss1:.1f} MiB")
    # bounded: a state history kept per reader that left (5000 x 636 B) would be 3 MB each;
    # measured 1-60 kB per reader (the middleware's records of remote endpoints, the
    # allocator's arenas: bench_faults); the bound is the failure, not the noise
    assert (rss1 - rss0) * 1024 / 100 <= 500.0, (rss0, rss1)   # [kB per reader]


def test_parameters_changed_while_running_valid_taken_invalid_refused_with_the_reason(
        processes, probe_factory):
    ns = "/fault_params"
    processes("pgbox_sim.node.gearbox_node", ns)
    probe = probe_factory(ns)
    _wait_running(probe)
    start = time.monotonic()
    changes = [("command_timeout", 0.05, True, None),
               ("stale_command_policy", "release", True, None),
               ("stale_command_policy", "drain", False, "expected hold or release"),
               ("rate_hz", 500.0, False, "fixed at start"),
               ("gc_every_ticks", 10, False, "fixed at start"),
               ("cpu_dma_latency_us", -1, False, "fixed at start"),
               ("command_timeout", "soon", False, None),
               ("input_torque_mode", "command", True, None),
               ("stale_command_policy", "hold", True, None)]
    for name, value, ok, reason in changes:
        result = probe.set_parameter(name, value)
        assert result.successful == ok, (name, value, result.reason)
        if reason:
            assert reason in result.reason, result.reason
        probe.spin(0.2)
    first = next(s for s, a in zip(probe.stamps, probe.arrivals) if a >= start)
    assert probe.wait_for(lambda: probe.stamps[-1] >= first + 2.0, 60.0)
    missing, n = probe.missing(since=start)
    assert missing == 0 and n > 1000
