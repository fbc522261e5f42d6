"""A test case run against a ROS 2 controller: gearbox_sim and the controller as processes under
the case's namespace, the bench as the driver (docs/testing.md).

Lockstep (the default) is deterministic: gearbox_sim runs with ``clock_mode: lockstep`` and
``lockstep_reply_timeout`` (:mod:`~pgbox_sim.node.lockstep_replies`), so each tick applies the
controller's reply to the state ``lockstep_delay_ticks`` back, however long the controller
takes. The bench advances it :data:`BENCH_STEP_TICKS` ticks per ``~/step`` call and applies
the script's steps between the calls (the steps' times are multiples of that; where the
script waits on time alone a call spans up to :data:`QUIET_STEP_TICKS`, ending at the state
a 10-tick call would have acted at, and where it waits on a speed or the gear alone a call of
as many names the condition, which gearbox_sim checks every 10 ticks and ends the call at:
``stop_when``); what it sends
(pedal, brake, grade, torques) it publishes before the next call, and a gear request waits
for the controller's answer (``shift_status``; ANSWER_TIMEOUT_S from a controller that sends
none). The ``~/step`` call names how many messages the bench has sent on each of
gearbox_sim's topics (``awaited_topics``), and gearbox_sim takes them before its first tick:
the plant has them in force from there for certain, even a sample the middleware resends a
heartbeat later. The controller gets the driver's inputs on its own subscription, one hop
and a tick before the next state (a lost and resent sample would reach it late; Fast DDS's
``wait_for_all_acked`` would make sure, but waits for the writer's next heartbeat, 2.8 s a
call, measured). Realtime runs the node on its own clock and the bench follows the states as
they come.

The controller is the example node (``example: PARAMS``: ``shift_controller`` with
``config/params/PARAMS/``; in lockstep composed with gearbox_sim in one process unless the
suite says ``compose: false``, :mod:`~pgbox_sim.controller_node.lockstep_container`), a command the
bench starts under the case's namespace
(``command: [...]``: the bench appends ``--ros-args -r __ns:=NS``), or a node already
running (``external: NS``). In lockstep it must answer every state with its
``clutch_pressures``, stamped with that state's stamp.

Every state and shift event goes to the case's rosbag2 (MCAP) as it is taken; the record the
verdicts read is read back from that bag (:func:`~pgbox_sim.recording.bag.read_run`).
"""
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

from ..control.demo_script import ScriptRunner
from ..control.shift_quality import shift_reports
from ..model.config_files import config_path
from ..node import gearbox_params
from ..node.lockstep_inputs import SentInputs
from ..node.service_replies import probe_answered, reply_probe
from ..node.stamps import seconds as stamp_s
from ..node.step_stop import ConditionValues
from . import preloaded_nodes
from .rejections import rejected_from_node
from .suite_offline import CaseRunError, tick_script

BENCH_STEP_TICKS = 10       # ticks per ~/step call (the script's time resolution)
QUIET_STEP_TICKS = 1000     # at most per call where the script waits on time alone (the
                            # states it publishes meanwhile stay well within STATE_QOS's depth)
REPLY_TIMEOUT_S = 10.0      # [s] wall: the node waits this long for a reply (lockstep)
ANSWER_TIMEOUT_S = 5.0      # [s] wall: a gear request's answer, a message's acknowledgement
SETTLE_S = 0.5   # [s] wall: the other side of the matches (a controller's writers, ~/step's replies)
# [s] wall: after the last call, what still comes is taken until nothing has for DRAIN_QUIET_S
# (a sample lost on the way is resent at its writer's next heartbeat, every 0.1 s here:
# config/dds/fastdds_bench.xml), at most DRAIN_MOST_S, before the processes are stopped
DRAIN_QUIET_S = 0.25
DRAIN_MOST_S = 3.0
PROBE_ANSWER_S = 0.25   # [s] wall: the bench's probe of a composed case asked again after this
#: the bench's publishers by what they send -> their topic (relative to the namespace)
SENT_TOPICS = {"driver": "driver_input", "grade": "road_grade", "request": "gear_request",
               "load": "load_torque", "input_torque": "input_torque"}
PHASE_WORD = re.compile(r"(\w+) phase$")
FASTDDS_PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"   # Fast DDS's default profiles file


def _ros_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def namespace_of(suite, case):
    """The case's namespace: ``/pgbox_test/<case>`` (its name in the characters ROS allows),
    or the external controller's."""
    kind, value = suite.controller
    if kind == "external":
        return "/" + value.strip("/")
    return "/pgbox_test/" + (re.sub(r"[^A-Za-z0-9_]", "_", case.name) or "case")


class _Procs:
    """The case's processes, their logs in `log_dir`."""

    def __init__(self, log_dir, env):
        self.log_dir, self.env, self.procs = Path(log_dir), env, {}

    def start(self, name, args):
        path = self.log_dir / f"{name}.log"
        if preloaded_nodes.runs(args):   # one of ours: forked with its imports done
            try:
                self.procs[name] = (preloaded_nodes.start(args, path, self.env), None)
            except OSError as exc:
                raise CaseRunError(f"{args[2]} could not be started: {exc}") from None
            return
        log = open(path, "w")
        try:
            self.procs[name] = (subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                                 env=self.env, text=True,
                                                 start_new_session=True), log)
        except OSError as exc:
            log.close()
            raise CaseRunError(f"the controller could not be started: {args[0]}: "
                               f"{exc.strerror}") from None

    def dead(self):
        """``(name, exit status)`` of a process that has ended, or None."""
        for name, (p, _) in self.procs.items():
            if p.poll() is not None:
                return name, p.returncode
        return None

    def tail(self, name, n=600):
        path = self.log_dir / f"{name}.log"
        return path.read_text(errors="replace")[-n:].strip() if path.is_file() else ""

    def stop(self):
        for p, log in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except OSError:
                    pass
        for p, log in self.procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
            if log is not None:
                log.close()


def _python_module(module):
    return [sys.executable, "-m", module]


def _node_command(suite, case, ns, realtime):
    return _python_module("pgbox_sim.node.gearbox_node") + _node_args(suite, case, ns, realtime)


def _node_args(suite, case, ns, realtime):
    """gearbox_sim's ROS arguments for `case`."""
    args = ["--ros-args", "-r",
            f"__ns:={ns}", "-p", f"gearbox_config:={suite.plant}",
            "-p", f"clock_mode:={'realtime' if realtime else 'lockstep'}",
            "-p", "start_after_subscribers:=2", "-p", "command_timeout:=1.0"]
    if not realtime:
        args += ["-p", f"lockstep_reply_timeout:={REPLY_TIMEOUT_S!r}",
                 "-p", f"lockstep_delay_ticks:={suite.lockstep_delay_ticks}"]
    values = dict(suite.node)
    values.update({f"initial_{k}": v for k, v in case.initial.items()})
    for k, v in values.items():
        args += ["-p", f"{k}:={_ros_value(v)}"]
    return args


def composed(suite, realtime):
    """Whether the case runs the example controller composed with gearbox_sim in one
    process (:mod:`~pgbox_sim.controller_node.lockstep_container`): in lockstep, unless the suite says
    ``compose: false`` (``--no-compose``)."""
    return suite.controller[0] == "example" and suite.compose and not realtime


def _container_command(suite, case, ns):
    """The container's command line: gearbox_sim's arguments, then the controller's."""
    return (_python_module("pgbox_sim.controller_node.lockstep_container")
            + _node_args(suite, case, ns, realtime=False)
            + ["--controller"] + _example_args(suite, ns)
            # the clock held until its writers have matched the bench's readers
            + ["-p", "start_after_subscribers:=1"])


def _example_args(suite, ns):
    """The example controller's ROS arguments: its parameter set, the suite's
    ``controller_params``, an answer to every state."""
    return ["--ros-args", "-r", f"__ns:={ns}",
            "--params-file", str(config_path("params", "shift_controller.yaml")),
            "--params-file", str(config_path("params", suite.controller[1],
                                             "shift_controller.yaml")),
            "-p", "reply_every_state:=true",
            *(a for k, v in suite.controller_params.items()
              for a in ("-p", f"{k}:={_ros_value(v)}"))]


def _controller_command(suite, ns):
    kind, value = suite.controller
    if kind == "example":
        return _python_module("pgbox_sim.controller_node.shift_controller_node") + _example_args(suite, ns)
    if kind == "command":
        return _command_line(value, suite.path) + ["--ros-args", "-r", f"__ns:={ns}"]
    return None   # external: already running


def _command_line(words, suite_path):
    """A ``command:`` controller's words as started: ``python`` (``python3``) first is the
    bench's own interpreter, whose packages (rclpy, pgbox_msgs, pgbox_sim) the node imports
    whether or not a venv is active; a word naming a file beside the suite file (a script of
    the user's, ``my_tcu_node.py``) is that file, from whatever directory the bench runs; any
    other word is left as it is (a program on ``PATH``, a path from the working directory)."""
    here = Path(suite_path).resolve().parent if suite_path else None
    out = [sys.executable if k == 0 and w in ("python", "python3") else w
           for k, w in enumerate(words)]
    if here is not None:
        out = [str(here / w) if not Path(w).is_absolute() and (here / w).is_file() else w
               for w in out]
    return out


class _Bench:
    """The bench's node under the case's namespace: the driver, the state and status takes,
    the bag; `gearbox` and `has_vehicle` (whether the plant has a vehicle) say what the
    script's step conditions read of a state (:meth:`seen`)."""

    def __init__(self, context, ns, bag_dir, gearbox, has_vehicle):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from pgbox_msgs.msg import GearboxState, ShiftStatus
        from pgbox_msgs.srv import ClearFaults, InjectFault, Step
        from rosbags.rosbag2 import StoragePlugin, Writer

        from ..recording.bag_types import typestore
        from ..node.polled import polled_subscription
        from rclpy.qos import QoSProfile

        from ..node.qos import COMMAND_QOS, EVENT_QOS, STATE_QOS
        from ..recording.record import GEARBOX_TOPICS, message_class
        # no parameter services: nothing sets the bench's parameters, and each spin's wait
        # set is a third of the cost without them (237 -> 80 us of CPU: docs/measured.md)
        self.node = rclpy.create_node("pgbox_test_bench", namespace=ns, context=context,
                                      start_parameter_services=False)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        node = self.node
        self.GearboxState = GearboxState
        self._state_sub_args = (node, GearboxState, "state", STATE_QOS)
        self.state_sub = None   # subscribe_state(): in realtime its match starts the clock
        self.status_sub = polled_subscription(node, ShiftStatus, "shift_status", EVENT_QOS)
        # the controller's fault codes (the example one's: controller_node/shift_controller_node.py)
        self.diag_sub = polled_subscription(node, DiagnosticArray, "/diagnostics",
                                            QoSProfile(depth=100))
        self.diagnostics = []   # (t [s] of the state, level, code, message)
        self.rejected = (0, "")   # commands gearbox_sim refused, and the first of them
        # what the bench sends: the recorder's topics and types (ros.record.GEARBOX_TOPICS)
        self.pubs = {key: node.create_publisher(message_class(GEARBOX_TOPICS[topic][0]), topic,
                                                COMMAND_QOS)
                     for key, topic in SENT_TOPICS.items()}
        self.step_client = node.create_client(Step, "gearbox_sim/step")
        self.inject_client = node.create_client(InjectFault, "gearbox_sim/inject_fault")
        self.clear_client = node.create_client(ClearFaults, "gearbox_sim/clear_faults")
        self.InjectFault, self.ClearFaults = InjectFault, ClearFaults
        # made after the other clients: its answer shows that gearbox_sim's process has
        # matched the readers of the bench announced before it (node/service_replies.py)
        self.probe_client = reply_probe(node, "gearbox_sim")
        store = typestore()
        self.writer = Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conn_state = self.writer.add_connection(f"{ns}/state", "pgbox_msgs/msg/GearboxState",
                                                     typestore=store)
        self.conn_status = self.writer.add_connection(f"{ns}/shift_status",
                                                      "pgbox_msgs/msg/ShiftStatus",
                                                      typestore=store)
        # what the bench sends goes to the bag too: a case's bag replays (``replay: BAG``)
        self.conn_sent = {key: self.writer.add_connection(self.pubs[key].topic_name,
                                                          GEARBOX_TOPICS[topic][0],
                                                          typestore=store)
                          for key, topic in SENT_TOPICS.items()}
        self.gearbox, self.has_vehicle = gearbox, has_vehicle   # what stop conditions read
        self.last_raw, self.states, self.events = None, 0, []
        self.answers_lost = 0   # ~/step answers that did not come for calls that ran
        self.received = 0       # messages taken (states, statuses, reports)
        self.pedal, self.brake = 0.0, 0.0   # what the driver holds (the case's initial brake)
        self.sent = SentInputs()   # what it published (a ~/step call awaits it)

    def subscribe_state(self):
        """Subscribe to the state (gearbox_sim's clock waits for this and the controller's)."""
        from ..node.polled import polled_subscription
        if self.state_sub is None:
            self.state_sub = polled_subscription(*self._state_sub_args, raw=True)

    def spin(self, seconds):
        self.executor.spin_once(timeout_sec=seconds)

    def take(self):
        """Take the states and statuses that have come: into the bag, the events; returns
        the number of states."""
        from rclpy.serialization import serialize_message

        from ..node.polled import take_queued
        n, received = 0, self.received
        for raw, _ in take_queued(self.state_sub, 100000) if self.state_sub else ():
            self.writer.write(self.conn_state, self._stamp_ns(raw), raw)
            self.last_raw = raw
            n += 1
        self.states += n
        received += n
        for msg, _ in take_queued(self.status_sub, 10000):
            received += 1
            t = stamp_s(msg.header)
            self.writer.write(self.conn_status, int(round(t * 1e9)),
                              serialize_message(msg))
            gear = lambda g: None if g == self.GearboxState.GEAR_NONE else int(g)  # noqa: E731
            self.events.append((t, msg.event, gear(msg.from_gear), int(msg.to_gear),
                                msg.message, msg.phase))
        for msg, _ in take_queued(self.diag_sub, 10000):
            received += 1
            for st in msg.status:
                values = {kv.key: kv.value for kv in st.values}
                if int(values.get("commands_rejected", "0") or 0) > self.rejected[0]:
                    self.rejected = (int(values["commands_rejected"]),   # (realtime)
                                     values.get("first_rejected_command", ""))
                if "code" in values and "t_s" in values:   # a fault code, at a state's time
                    level = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}.get(
                        int.from_bytes(st.level, "little") if isinstance(st.level, bytes)
                        else int(st.level), str(st.level))
                    self.diagnostics.append((float(values["t_s"]), level, values["code"],
                                             st.message))
        self.received = received
        return n

    def drain(self, quiet_s, most_s):
        """Take what still comes after the last call: the controller's last events and
        reports, which may come after the states (another writer; a sample lost on the way
        comes again at its writer's next heartbeat), until nothing has come for `quiet_s`
        [s], at most `most_s` [s]. Stopping the processes first lost them now and then, and
        with them a shift's request (a case's last shift missing from its reports)."""
        now = time.monotonic()
        end, heard = now + most_s, now
        while now < end and now - heard < quiet_s:
            self.spin(0.01)
            before = self.received
            self.take()
            now = time.monotonic()
            if self.received != before:
                heard = now

    @staticmethod
    def _stamp_ns(raw):
        # the header's stamp, read from the CDR bytes (4 bytes of encapsulation, then
        # builtin_interfaces/Time: int32 sec, uint32 nanosec)
        sec = int.from_bytes(raw[4:8], "little", signed=True)
        nsec = int.from_bytes(raw[8:12], "little")
        return sec * 1_000_000_000 + nsec

    def newest(self):
        """The newest state (a message), or None."""
        if self.last_raw is None:
            return None
        from rclpy.serialization import deserialize_message
        return deserialize_message(self.last_raw, self.GearboxState)

    def step(self, ticks, timeout, dead=None, silence_s=math.inf, stop=None):
        """Advance `ticks` in lockstep; the response: None if the call timed out, if neither
        a state nor the answer came for `silence_s` [s] (a live call publishes a state each
        tick, or answers once its waits time out), or at once when `dead()`, polled every
        0.1 s, says a process it waits on has ended. With `stop`, a script step whose
        conditions end the call early (at the first state of every BENCH_STEP_TICKS-th that
        meets them: ``stop_when``), the answer's ``ticks`` says how many ran.

        An answer lost on the way (rmw_fastrtps drops one to a client whose reply reader the
        server has not matched yet: "client will not receive response" in the node's log) is
        not waited for: when every state of the call has come (or, with `stop`, the states
        end at one that meets its conditions) and no answer for ANSWER_TIMEOUT_S more, the
        call ran, and a success is returned (:attr:`answers_lost` counts them)."""
        request = self.sent.step_request(ticks)
        if stop is not None:
            request.stop_every = BENCH_STEP_TICKS
            request.stop_when = list(stop.conditions)
            request.stop_values = [float(v) for v in stop.conditions.values()]
        future = self.step_client.call_async(request)
        end = time.monotonic() + timeout
        polled = heard = time.monotonic()
        first = self.states   # the count before the call's states
        while not future.done() and time.monotonic() < end:
            self.spin(0.01)
            # the states as they come: Fast DDS inserts each sample into the reader's queue
            # in order, at a cost that grows with the samples queued (bench_state_queue)
            now = time.monotonic()
            if self.take():
                heard = now
            elif now - heard > ANSWER_TIMEOUT_S and self._ran(first, ticks, stop):
                self.answers_lost += 1
                return SimpleNamespace(success=True, message="", ticks=self.states - first,
                                       sim_time=stamp_s(self.newest().header))
            elif now - heard > silence_s:
                return None
            if dead is not None and now - polled > 0.1:
                polled = now
                if dead() is not None:
                    return None
        if not future.done():
            return None
        answer = future.result()
        if answer.rejected_commands:   # gearbox_sim's count of the commands it refused
            self.rejected = (int(answer.rejected_commands), answer.first_rejected_command)
        return answer

    def _ran(self, first, ticks, stop):
        """Whether the states since the count `first` are those of a whole call of `ticks`
        (with `stop`, one that ended early at a state meeting its conditions)."""
        ran = self.states - first
        if ran >= ticks:
            return True
        if stop is None or ran == 0 or ran % BENCH_STEP_TICKS:
            return False
        return stop.ready(*self.seen(self.newest()))

    def seen(self, state):
        """What a script's step conditions read of `state` (a message): ``(input speed,
        output speed [rad/s], vehicle speed [m/s] or None, gear or None)``, as gearbox_sim
        reads them for ``stop_when`` (:class:`~pgbox_sim.node.step_stop.ConditionValues`)."""
        return ConditionValues(self.gearbox.input_index, self.gearbox.output_index,
                               self.has_vehicle, self.GearboxState.GEAR_NONE).of_message(state)

    def send(self, kind, value):
        """Publish a script action (a pedal or a brake goes with the other's value held)."""
        if kind in ("pedal", "brake"):
            setattr(self, kind, float(value))
            self._publish("driver", self._message("driver", pedal=self.pedal, brake=self.brake))
        elif kind == "grade":
            self._publish("grade", self._message("grade", grade=float(value)))
        else:
            self._publish(kind, self._message(kind, torque=float(value)))

    def _message(self, key, **fields):
        return self.pubs[key].msg_type(**fields)

    def _publish(self, key, msg):
        """Publish on the bench's `key` topic, and write it to the bag at the newest state's
        stamp (after it: a replay applies it from there)."""
        from rclpy.serialization import serialize_message
        self.sent.publish(self.pubs[key], msg, awaited=key != "request")   # the controller's
        stamp = self._stamp_ns(self.last_raw) + 1 if self.last_raw is not None else 0
        self.writer.write(self.conn_sent[key], stamp, serialize_message(msg))

    def request(self, gear):
        """Send a gear request; the controller's answer ``(event, to_gear, message)``, or
        None from a controller that answers none within ANSWER_TIMEOUT_S."""
        seen = len(self.events)
        self._publish("request", self._message("request", gear=int(gear)))
        end = time.monotonic() + ANSWER_TIMEOUT_S
        while time.monotonic() < end:
            self.take()
            for ev in self.events[seen:]:
                if ev[1] in ("accepted", "refused") and ev[3] == int(gear):
                    return ev[1], ev[3], ev[4]
            self.spin(0.002)
        return None

    def fault(self, fault):
        """Inject `fault` (a :class:`~pgbox_sim.model.faults.Fault`) into the node's plant,
        or clear every fault (None); None when done, else why it was refused."""
        if fault is None:
            client, request = self.clear_client, self.ClearFaults.Request()
        else:
            target = fault.target
            client, request = self.inject_client, self.InjectFault.Request(
                kind=fault.kind, target=",".join(target) if isinstance(target, tuple)
                else (target or ""), value=math.nan if fault.value is None else fault.value,
                at=math.nan if fault.at is None else fault.at,
                duration=math.nan if fault.duration is None else fault.duration,
                seed=fault.seed)
        if not client.wait_for_service(timeout_sec=ANSWER_TIMEOUT_S):
            return f"no {client.srv_name} service"
        future = self._call(client, request, ANSWER_TIMEOUT_S, 0.002)
        if not future.done():
            return f"{client.srv_name} did not answer in {ANSWER_TIMEOUT_S:g} s"
        result = future.result()
        return None if result.success else result.message

    def _call(self, client, request, timeout_s, spin_s):
        """Call the service of `client` and spin (`spin_s` [s] at a time) until it has
        answered or `timeout_s` [s] of wall time have passed; the call's future."""
        future = client.call_async(request)
        end = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < end:
            self.spin(spin_s)
        return future

    def close(self):
        self.writer.close()
        self.node.destroy_node()


def _wait_started(bench, procs, ns, needs_vehicle, realtime, timeout, probe=False):
    """Until gearbox_sim's step service (lockstep) is there, the controller has subscribed
    to the state and every topic is matched on the bench's side (`timeout` [s] of wall
    time), then the other side's matches, which are seen only in the other process: the
    controller's writers to the bench's readers, and ~/step's reply writer to the bench's
    client, without which the first answer is dropped: SETTLE_S for the controller's writers
    unless `probe` (a lockstep container, which holds its clock until the controller's
    writers have matched), then until gearbox_sim answers the bench's probe
    (:func:`~pgbox_sim.node.service_replies.probe_answered`, asked again every
    PROBE_ANSWER_S)."""
    end = time.monotonic() + timeout
    node = bench.node

    # realtime: the bench subscribes to the state last, when all else is there, so that the
    # node's clock (start_after_subscribers: 2) starts as the bench begins to drive
    if not realtime:
        bench.subscribe_state()

    def missing():
        if not realtime and not bench.step_client.service_is_ready():
            return "gearbox_sim's ~/step service"
        if node.count_subscribers(f"{ns}/state") < (1 if realtime else 2):
            return "the controller's subscription of state"
        if node.count_publishers(f"{ns}/clutch_pressures") < 1:
            return "the controller's clutch_pressures"
        if needs_vehicle and bench.pubs["driver"].get_subscription_count() < 1:
            return "gearbox_sim's subscription of driver_input"
        for pub in bench.pubs.values():   # every subscriber in the graph matched
            if pub.get_subscription_count() < node.count_subscribers(pub.topic_name):
                return f"a match of {pub.topic_name}"
        return None
    while time.monotonic() < end:
        dead = procs.dead()
        if dead is not None:
            name, code = dead
            raise CaseRunError(f"{name} ended with exit status {code} before the case started: "
                               f"{procs.tail(name)}")
        what = missing()
        if what is None:
            if not probe:
                bench.spin(SETTLE_S)   # the last matches seen from the other side as well
            # and gearbox_sim's replies to the bench's clients (~/step, the fault services)
            # will come: it has answered the probe, made after them
            if not probe_answered(bench.probe_client, lambda: bench.spin(0.005),
                                  max(end - time.monotonic(), PROBE_ANSWER_S), PROBE_ANSWER_S):
                raise CaseRunError(f"the controller did not start: gearbox_sim did not "
                                   f"answer the bench's parameter request in "
                                   f"{timeout:g} s (start_timeout)")
            bench.subscribe_state()
            return
        bench.spin(0.05)
    raise CaseRunError(f"the controller did not start: no {missing()} after {timeout:g} s "
                       f"(start_timeout)")


def _phases(record, events):
    """The controller's shift phase at each state, from its phase events."""
    t = record["t"]
    out, k, phase = [], 0, "idle"
    changes = [(e[0], e[5] or (PHASE_WORD.search(e[4]).group(1)
                               if PHASE_WORD.search(e[4] or "") else "")) for e in events
               if e[1] in ("phase", "done", "failed")]
    for tk in t:
        while k < len(changes) and changes[k][0] <= tk + 1e-9:
            phase = changes[k][1] if changes[k][1] else "idle"
            k += 1
        out.append(phase)
    return out


def run_case_ros(suite, case, bag_dir, realtime=False):
    """Run `case` of `suite` against its ROS 2 controller; its record (as
    :func:`~pgbox_sim.testbench.suite_offline.run_case`'s), its bag in `bag_dir`.

    Raises
    ------
    CaseRunError
        The case could not run: a process did not start or ended, a reply did not come.
    """
    import rclpy
    from ..recording.bag import read_run
    bag_dir = Path(bag_dir)
    log_dir = bag_dir.parent / f"{bag_dir.name}_logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    ns = namespace_of(suite, case)
    # the bench's participants announce themselves every 0.25 s and its writers' heartbeat
    # comes every 0.1 s (config/dds/fastdds_bench.xml)
    # unless the user has a Fast DDS profile of their own; set here too for the bench's own
    # participant (read once per process, when its first participant is made)
    os.environ.setdefault(FASTDDS_PROFILE_ENV, str(config_path("dds", "fastdds_bench.xml")))
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    procs = _Procs(log_dir, env)
    gb = suite.powertrain.gearbox
    needs_vehicle = suite.powertrain.vehicle is not None
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env.get("ROS_DOMAIN_ID", "0")))
    bench = None
    try:
        bench = _Bench(context, ns, bag_dir, gb, needs_vehicle)
        bench.brake = float(case.initial.get("brake", suite.node.get("initial_brake", 0.0)))
        if composed(suite, realtime):
            procs.start("gearbox_sim_and_controller", _container_command(suite, case, ns))
        else:
            ctl = _controller_command(suite, ns)
            if ctl is not None:
                procs.start("controller", ctl)
            procs.start("gearbox_sim", _node_command(suite, case, ns, realtime))
        # composed: the container holds its clock until the controller's writers have
        # matched, and an answer to the bench's probe shows that ~/step's reply will come
        _wait_started(bench, procs, ns, needs_vehicle, realtime, suite.start_timeout,
                      probe=composed(suite, realtime))
        record_steps = _drive(bench, procs, suite, case, realtime)
        bench.drain(DRAIN_QUIET_S, DRAIN_MOST_S)
    finally:
        procs.stop()
        if bench is not None:
            bench.take()
            bench.close()
        rclpy.try_shutdown(context=context)
    run = read_run(bag_dir)
    record = dict(run["stream"])
    events = bench.events
    record["phase"] = _phases(record, events)
    record["events"] = [e[:5] for e in events if e[1] != "phase"]
    record["step_times"] = record_steps
    record["gearbox"] = gb
    record["faults"] = run["faults"]
    record["diagnostics"] = sorted(bench.diagnostics)
    record["rejected_commands"] = rejected_from_node(*bench.rejected)
    requests = run["requests"]
    record["shifts"] = shift_reports(record, gb, requests) if requests else []
    return record


def _quiet_ticks(runner, t, period):
    """Ticks for the next ~/step call from the state at `t` [s]: BENCH_STEP_TICKS, or a
    multiple of it up to QUIET_STEP_TICKS that skips only states at which the script surely
    acts on nothing (before its :meth:`~pgbox_sim.control.demo_script.ScriptRunner.quiet_until`),
    so its steps are applied at the states of 10-tick calls."""
    block = BENCH_STEP_TICKS * period
    ahead = runner.quiet_until() - 1e-6 - t   # [s] a margin for the stamps' rounding
    blocks = math.ceil(min(ahead, QUIET_STEP_TICKS * period) / block)
    return min(max(1, blocks) * BENCH_STEP_TICKS, QUIET_STEP_TICKS)


def _drive(bench, procs, suite, case, realtime):
    """The script against the running node; the times its steps were applied."""
    runner = ScriptRunner(case.steps, 0.0)
    step_times = [None] * len(case.steps)
    seen = 0
    t = 0.0
    period = 1.0 / float(suite.node.get("rate_hz", 1000.0))
    n_total = int(round(case.duration / period))
    # [s] wall: a live call publishes a state each tick, or answers once the node's wait for
    # a reply or for the inputs it awaits has timed out
    silence = max(REPLY_TIMEOUT_S, float(suite.node.get(
        "lockstep_input_timeout", gearbox_params.default("lockstep_input_timeout")))) + 5.0
    done = 0
    while done < n_total:
        if realtime:
            bench.spin(0.005)
            got = bench.take()
            if not got:
                if procs.dead() is not None:
                    name, code = procs.dead()
                    raise CaseRunError(f"{name} ended with exit status {code}: "
                                       f"{procs.tail(name)}")
                continue
            done = bench.states
        else:
            # a step that waits on a speed or the gear alone: one call that the node ends at
            # the first state of a 10-tick call's at which the conditions hold (stop_when)
            awaited = runner.awaited_step()
            n = min(QUIET_STEP_TICKS if awaited is not None else
                    _quiet_ticks(runner, t, period), n_total - done)
            resp = bench.step(n, REPLY_TIMEOUT_S * n + 30.0, procs.dead, silence,
                              stop=awaited)
            start_end = time.monotonic() + suite.start_timeout
            while done == 0 and resp is not None and not resp.success and \
                    resp.message.startswith("not started") and time.monotonic() < start_end:
                bench.spin(0.01)   # the node's side of the matches is still under way
                resp = bench.step(n, REPLY_TIMEOUT_S * n + 30.0, procs.dead, silence,
                                  stop=awaited)
            if resp is None or not resp.success:
                dead = procs.dead()
                why = (f"{dead[0]} ended with exit status {dead[1]}: {procs.tail(dead[0])}"
                       if dead else (resp.message if resp is not None else
                                     f"gearbox_sim did not answer ~/step and sent no state "
                                     f"for {silence:g} s (its answer lost? its log: "
                                     f"{procs.log_dir})"))
                raise CaseRunError(f"at t = {done * period:.3f} s: {why}")
            done += resp.ticks
            # every state of the call has come (the node published them before it answered)
            end = time.monotonic() + ANSWER_TIMEOUT_S
            while bench.take() or bench.states < done:
                if time.monotonic() > end:
                    raise CaseRunError(f"at t = {done * period:.3f} s: {done - bench.states} "
                                       f"states of gearbox_sim did not reach the bench")
                bench.spin(0.001)
        state = bench.newest()
        t = stamp_s(state.header)
        for ev in bench.events[seen:]:
            if ev[1] != "phase":
                runner.on_status(ev[1], ev[3], ev[4])
        seen = len(bench.events)
        actions = tick_script(runner, step_times, t, *bench.seen(state))
        for kind, value in actions:
            if kind == "request":
                answer = bench.request(int(value))
                if answer is not None:
                    runner.on_status(*answer)
                seen = len(bench.events)
            elif kind in ("fault", "clear_faults"):
                why = bench.fault(value if kind == "fault" else None)
                if why is not None:
                    raise CaseRunError(f"at t = {t:.3f} s: gearbox_sim refused the step's "
                                       f"{kind.replace('_', ' ')}: {why}")
            else:
                bench.send(kind, value)
    return step_times
