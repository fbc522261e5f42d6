"""``gearbox_sim``: the gearbox model as a ROS 2 node.

Clock modes (parameter ``clock_mode``):

* ``realtime`` (default): a loop thread on absolute wall-clock deadlines, one tick per
  1/rate_hz; each tick advances the model by exactly 1/rate_hz in ``substeps`` fixed steps and
  publishes the state. A late tick is counted as an overrun and run at once; model time is
  never stretched.
* ``sim_time``: follow /clock (a vehicle simulation owns time); on each clock message the model
  advances by the elapsed sim time in whole ticks, publishing after each.
* ``lockstep``: the model advances only when the ``~/step`` service asks (deterministic
  co-simulation); the answer comes after the ticks are published.

Topics (relative to the node's namespace): subscribes ``clutch_pressures``, ``input_torque``,
``load_torque`` (and the powertrain's ``driver_input``, ``road_grade``, ``torque_reduction``),
each command taken by the next tick itself (:mod:`~pgbox_sim.node.command_intake`), not by the
executor; publishes ``state`` every tick and ``/diagnostics`` at about 1 Hz.
"""
import math
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from pgbox_msgs.msg import (ClutchPressures, DriverInput, GearboxState, RoadGrade, SpeedSensors,
                            TorqueCommand)
from pgbox_msgs.srv import SetGear, Step

from . import commands, gearbox_params
from .command_intake import REFRESH_S, CommandIntake
from .cpu_latency import CpuLatencyRequest
from .fault_services import FaultServices
from ..model.fault_injection import Deliveries
from ..model.gearbox_file import default_gearbox_path
from ..model.powertrain import load_powertrain
from ..model.powertrain_sim import PowertrainSimulator
from ..model.validate import ABSOLUTE_ZERO, ConfigError
from .loop_timing import LoopStats
from .lockstep_replies import ReplyGate
from .loop_trace import LoopTrace
from .node_main import exit_if_help, run_node
from .qos import CLOCK_QOS, COMMAND_QOS, STATE_QOS
from .realtime_loop import RealtimeLoop
from .stamps import seconds
from .state_message import StateMessages
from .state_publisher import state_publisher
from .step_stop import ConditionValues, step_stop

WARN_THROTTLE_S = 1.0  # at most one warning per kind of rejection per second
REPLY_WAIT_S = 0.05    # [s] lockstep: the longest wait on the commands between checks
COMPANION_WAIT_S = 0.0005   # [s] the same with companions (nodes polled in this thread)
GIL_SWITCH_INTERVAL_S = 1e-4  # the loop thread gets the GIL back soon after it wakes


class GearboxSimNode(Node):
    """The node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("gearbox_sim", **kwargs)
        self._loop = None   # the realtime clock's thread (clock_mode realtime)
        self.failure = None   # set when the realtime loop failed (the process then ends, status 1)
        gearbox_params.declare(self)
        # parameters read on every tick, kept here (get_parameter costs microseconds)
        self._live = {n: self.get_parameter(n).value for n in gearbox_params.LIVE}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        config = self.get_parameter("gearbox_config").value or str(default_gearbox_path())
        try:
            self.powertrain = load_powertrain(config)
            self.gearbox = self.powertrain.gearbox
        except ConfigError as exc:
            raise SystemExit(f"gearbox_sim: {exc}") from None
        self.rate_hz = self.get_parameter("rate_hz").value
        self.substeps = self.get_parameter("substeps").value
        self.period = 1.0 / self.rate_hz
        self.sim = PowertrainSimulator(self.powertrain, self.period / self.substeps)
        self._lock = threading.Lock()
        self._rejected = {}
        self._commands_rejected, self._first_rejected = 0, ""   # of the topics' commands
        self._last_warn = {}
        self._cmd_time = {"clutch_pressures": None, "input_torque": None, "load_torque": None,
                          "driver_input": None, "road_grade": None, "torque_reduction": None}
        self._driver = {}   # powertrain inputs received, applied from the next tick
        self._replies = None   # lockstep: the controller's replies, applied a fixed delay on
        # lockstep: nodes of this process (a controller composed with it,
        # controller_node/lockstep_container.py) that handle in this thread each state as it has been
        # published, handed to them (``state(msg)``: the bytes or the message published),
        # and take what has come to them while a tick waits (``poll()``); ``taken``: their
        # messages taken by topic, for the inputs a ~/step call awaits; ``not_ready()``:
        # what holds the clock, or None. Their commands may come back the same way
        # (hand_over)
        self.lockstep_companions = []
        self._stats = LoopStats()
        trace = self.get_parameter("loop_trace").value
        self._trace = LoopTrace(trace) if trace else None
        self.clock_mode = self.get_parameter("clock_mode").value
        self._reset_model(self.get_parameter("initial_gear").value,
                          self.get_parameter("initial_input_speed").value,
                          self.get_parameter("initial_output_speed").value)

        self.state_pub = self.create_publisher(GearboxState, "state", STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._tallies = {}   # topic -> CommandTally (taken, dropped by the middleware)
        self._unmatched = {}   # command topics with unmatched publishers at the last report
        # commands are taken by each tick, not by an executor (command_intake)
        # at most the queue's depth per topic and tick: what is queued when the tick begins
        self._intake = CommandIntake(self, COMMAND_QOS.depth,
                                     REFRESH_S if self.clock_mode == "realtime" else 0.0)
        self._subscribe(ClutchPressures, "clutch_pressures", self._on_pressures)
        self._subscribe(TorqueCommand, "input_torque", self._on_input_torque)
        self._subscribe(TorqueCommand, "load_torque", self._on_load_torque)
        self._subscribe(DriverInput, "driver_input", self._on_driver_input)
        self._subscribe(RoadGrade, "road_grade", self._on_road_grade)
        self._subscribe(TorqueCommand, "torque_reduction", self._on_torque_reduction)
        self.sensor_pub = (self.create_publisher(SpeedSensors, "sensors", STATE_QOS)
                           if self.powertrain.sensors else None)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetGear, "~/set_gear", self._on_set_gear)
        self._faults = FaultServices(self, self.powertrain,
                                     lambda: (self.sim, self._time_offset or 0.0),
                                     self._lock, self._reject)
        self._messages = StateMessages(self.gearbox)
        # the hot path publishes the state's bytes, packed in place of building a message,
        # where they are exactly what rclpy makes of the message (publish_serialized: false,
        # or another middleware's encoding: message objects)
        wanted = self.get_parameter("publish_serialized").value
        self._serialized = wanted and self._messages.wire_matches(self.sim)
        if wanted and not self._serialized:
            self.get_logger().warning("the state's packed bytes differ from rclpy's "
                                      "serialization here: publishing message objects")
        self._state_of = self._messages.serialized if self._serialized else self._messages.fill
        self._last_state = None   # the state the last tick published (bytes or message)
        # what a ~/step call's stop_when reads of it (step_stop)
        self._condition_values = ConditionValues(
            self.gearbox.input_index, self.gearbox.output_index,
            self.powertrain.vehicle is not None, GearboxState.GEAR_NONE,
        ).reader(self._messages.layout)
        self._state_handle = self.state_pub.handle
        self._publish_handle = (self._state_handle.publish_raw if self._serialized
                                else self._state_handle.publish)
        self._publish_state = self._publish_inline
        self._pending_states = []   # states kept for a block (publish_states_in_blocks)
        # realtime mode: the bytes go to the middleware from a thread of their own, outside
        # the GIL (state_publisher: a write held up by the middleware held up the loop)
        self._state_thread = None
        if self.clock_mode == "realtime" and self._serialized and \
                self.get_parameter("publish_thread").value:
            try:
                size = len(self._state_of(self.sim, self.sim.t))
                self._state_thread = state_publisher(self.state_pub, size,
                                                     logger=self.get_logger())
                self._publish_state = self._state_thread.publish
            except OSError as exc:
                self.get_logger().warning(f"publish_thread: {exc}; the loop publishes itself")
        self._pressure_commands = commands.PressureCommands.for_gearbox(self.gearbox)
        mode = self.clock_mode
        held = self.get_parameter("start_after_subscribers").value
        self._held = held if held > 0 else None   # subscriptions to wait for, None: none
        if self._held:
            self.get_logger().info(f"clock held until {held} subscriptions of state match")
        self.executor_kind = self.get_parameter("executor").value
        if self.executor_kind not in gearbox_params.CHOICES["executor"]:
            raise SystemExit(f"gearbox_sim: executor: expected single_threaded, events or inline, "
                             f"got {self.executor_kind!r}")
        # realtime mode: the CPUs kept out of deep idle states while the node runs
        self._cpu_latency = CpuLatencyRequest(
            self.get_parameter("cpu_dma_latency_us").value if mode == "realtime" else -1)
        if self._cpu_latency.hold():
            self.get_logger().info(f"CPU latency request {self._cpu_latency.status()}: idle "
                                   f"CPUs poll while the node runs")
        elif self._cpu_latency.max_us >= 0:
            self.get_logger().warning(f"cpu_dma_latency_us: {self._cpu_latency.status()}; the "
                                      f"loop wakes from the CPUs' idle states (-1: do not ask)")
        if mode == "realtime":
            self._loop = RealtimeLoop(
                self.period, self._tick, self._stats, ready=self._subscribers_ready,
                alive=rclpy.ok, logger=self.get_logger(),
                priority=self.get_parameter("realtime_priority").value,
                spin_wait_s=self.get_parameter("spin_wait_us").value * 1e-6,
                gc_every=self.get_parameter("gc_every_ticks").value,
                on_failure=self._on_loop_failure)
        elif mode == "sim_time":
            self.create_subscription(Clock, "/clock", self._on_clock, CLOCK_QOS)
        elif mode == "lockstep":
            self.create_service(Step, "~/step", self._on_step)
            timeout = self.get_parameter("lockstep_reply_timeout").value
            if timeout > 0.0:
                self._replies = ReplyGate(self.get_parameter("lockstep_delay_ticks").value)
                self._reply_timeout = timeout
        else:
            raise SystemExit(f"gearbox_sim: clock_mode: expected realtime, sim_time or "
                             f"lockstep, got {mode!r}")
        # diagnostics at 1 Hz: a timer, except under the EventsExecutor, whose timers do not
        # fire in the rclpy 7.1.6 wheels (measured): there, every rate_hz-th tick publishes
        self._diag_every = None
        if self.executor_kind == "events":
            self._diag_every = max(1, int(round(self.rate_hz)))
        else:
            self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"{self.gearbox.name}: {self.rate_hz:g} Hz x {self.substeps} substeps, "
            f"clock {mode}, gear {self.sim.gear}, config {config}")
        # last: the loop thread's first tick may come at once, and finds the node complete
        # (started earlier, a first tick before the diagnostics' set-up killed the thread)
        if self._loop is not None and self.executor_kind != "inline":
            self._loop.start()   # inline: run_node calls run_inline from its own thread

    # ---- parameters ------------------------------------------------------------------------
    def _on_set_parameters(self, params):
        for prm in params:
            reason = gearbox_params.refusal(prm.name, prm.value, hasattr(self, "sim"))
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        for prm in params:   # all accepted: the loop sees the new values from its next tick
            if prm.name in gearbox_params.LIVE:
                self._live[prm.name] = prm.value
        return SetParametersResult(successful=True)

    # ---- model state -----------------------------------------------------------------------
    def _reset_model(self, gear, input_speed, output_speed):
        """(Re)start the model in `gear`; raises ConfigError if it does not fit."""
        hold = self.get_parameter("holding_pressure").value
        closed = self.gearbox.gears.get(gear)
        if closed is None:
            raise ConfigError(f"gear {gear} is not in the gear table")
        free = self.gearbox.free_direction
        pressures = [hold if i in closed and not free[i] else 0.0
                     for i in range(self.gearbox.n_clutches)]
        free_output = self.gearbox.rigid_speed_basis(closed).shape[1] > 1
        sim = PowertrainSimulator(self.powertrain, self.sim.dt, modes=self.sim.modes)
        engine = self.get_parameter("initial_engine_speed").value
        pt = self.powertrain
        sim.set_inputs(brake=self.get_parameter("initial_brake").value if pt.vehicle else None)
        atf = self.get_parameter("initial_atf_temperature").value
        sim.reset(gear, input_speed, output_speed=output_speed if free_output else None,
                  engine_speed=engine if engine >= 0.0 and pt.converter else None,
                  setpoints=pressures, load_torque=self.get_parameter("load_torque").value,
                  atf_temperature=atf if atf > ABSOLUTE_ZERO and pt.thermal else None)
        with self._lock:
            self.sim = sim   # a new run: a healthy plant, no command waiting on a fault
            self._deliveries = Deliveries(sim.faults)
            self._time_offset = None if self.clock_mode == "sim_time" else 0.0
            self._pressures = pressures
            self._input_cmd = None
            self._load = self.get_parameter("load_torque").value
            self._ticks = 0
            if self._replies is not None:
                self._replies.reset()

    def _on_reset(self, request, response):
        try:
            self._reset_model(self.get_parameter("initial_gear").value,
                              self.get_parameter("initial_input_speed").value,
                              self.get_parameter("initial_output_speed").value)
            response.success, response.message = True, f"reset to gear {self.sim.gear}"
        except ConfigError as exc:
            response.success, response.message = False, str(exc)
        return response

    def _on_set_gear(self, request, response):
        try:
            if not all(map(math.isfinite, (request.input_speed, request.output_speed))):
                raise ConfigError(f"input_speed {request.input_speed!r} / output_speed "
                                  f"{request.output_speed!r}: must be finite")
            self._reset_model(int(request.gear), request.input_speed, request.output_speed)
            response.success, response.message = True, f"gear {request.gear}"
        except ConfigError as exc:
            self._reject("set_gear", str(exc))
            response.success, response.message = False, str(exc)
        return response

    # ---- commands --------------------------------------------------------------------------
    def _subscribe(self, msg_type, topic, handler):
        """A command subscription, taken at the start of each tick, whose messages are counted
        (and the middleware's drops seen from the sequence numbers) before `handler` checks
        and stores them."""
        tally = self._tallies[topic] = commands.CommandTally()

        def take(msg, info):
            tally.take(info.get("publication_sequence_number"))
            handler(msg)

        def malformed(exc, info):
            tally.take(info.get("publication_sequence_number"))
            self._reject(exc.kind, str(exc))

        self._intake.subscribe(msg_type, topic, take, COMMAND_QOS, malformed)

    def hand_over(self, topic, data):
        """A command on `topic` (relative: ``clutch_pressures``, ...) from a node of this
        process, handed over rather than published (its bytes or a message): taken as one
        from the middleware would be, now."""
        self._intake.hand(topic, data)

    def _reject(self, kind, message):
        """Count a rejected command of `kind` and warn (throttled per kind). A command of a
        topic (not a service request) is counted apart too, and the first one kept with the
        state's time, for the test bench's verdict (``~/step``'s answer, the diagnostics)."""
        self._rejected[kind] = self._rejected.get(kind, 0) + 1
        if kind not in SERVICE_REJECTIONS:
            self._commands_rejected += 1
            if not self._first_rejected:
                t = self.sim.t + (self._time_offset or 0.0)
                self._first_rejected = f"t = {t:.3f} s: {message}"
        self._warn(kind, f"rejected command ({kind}, {self._rejected[kind]} so far): "
                         f"{message}; keeping the last valid command")

    def _warn(self, kind, text):
        """A warning, at most one per `kind` every WARN_THROTTLE_S."""
        now = time.monotonic()
        if now - self._last_warn.get(kind, -math.inf) >= WARN_THROTTLE_S:
            self._last_warn[kind] = now
            self.get_logger().warning(text)

    def _deliver(self, topic, apply, *args, **kwargs):
        """A command put in force now, or later or never where a communication fault of the
        plant says so (:class:`~pgbox_sim.model.fault_injection.Deliveries`)."""
        self._deliveries.send(topic, self.sim.t, apply, *args, **kwargs)

    def _on_pressures(self, msg):
        if self._replies is not None:   # lockstep with the controller's replies awaited
            self._replies.offer(seconds(msg.header), lambda: self._deliver(
                "clutch_pressures", self._apply_pressures, msg))
        else:
            self._deliver("clutch_pressures", self._apply_pressures, msg)

    def _apply_pressures(self, msg):
        try:
            with self._lock:
                self._pressures = self._pressure_commands.apply(msg.name, msg.pressure,
                                                                self._pressures)
                self._cmd_time["clutch_pressures"] = (time.monotonic(), seconds(msg.header))
        except commands.CommandError as exc:
            self._reject(exc.kind, str(exc))

    def _on_input_torque(self, msg):
        self._checked_torque("input_torque", msg)

    def _on_load_torque(self, msg):
        self._checked_torque("load_torque", msg)

    def _checked_torque(self, topic, msg):
        """Check a torque command and apply it (input or load); None if rejected."""
        try:
            value = commands.torque(topic, msg.torque)
        except commands.CommandError as exc:
            self._reject(exc.kind, str(exc))
            return None
        if topic == "input_torque" and \
                self.get_parameter("input_torque_mode").value == "characteristic":
            return value  # checked, but the characteristic is selected
        self._deliver(topic, self._apply_torque, topic, value, msg)
        return value

    def _apply_torque(self, topic, value, msg):
        with self._lock:
            if topic == "input_torque":
                self._input_cmd = value
            else:
                self._load = value
            self._cmd_time[topic] = (time.monotonic(), seconds(msg.header))

    def _on_driver_input(self, msg):
        try:
            pedal = commands.fraction("driver_input.pedal", msg.pedal)
            brake = commands.fraction("driver_input.brake", msg.brake)
            if pedal and self.powertrain.engine is None:
                raise commands.CommandError("no_engine", f"driver_input.pedal: {pedal:g} for a "
                                            f"configuration without an engine ({self.powertrain.name})")
            if brake and self.powertrain.vehicle is None:
                raise commands.CommandError("no_vehicle", f"driver_input.brake: {brake:g} for a "
                                            f"configuration without a vehicle ({self.powertrain.name})")
        except commands.CommandError as exc:
            self._reject(exc.kind, str(exc))
            return
        self._store("driver_input", msg, pedal=pedal, brake=brake)

    def _on_road_grade(self, msg):
        try:
            grade = commands.grade(msg.grade)
            if self.powertrain.vehicle is None:
                raise commands.CommandError("no_vehicle", f"road_grade.grade: {grade:g} for a "
                                            f"configuration without a vehicle ({self.powertrain.name})")
        except commands.CommandError as exc:
            self._reject(exc.kind, str(exc))
            return
        self._store("road_grade", msg, grade=grade)

    def _on_torque_reduction(self, msg):
        try:
            value = commands.torque_reduction(msg.torque)
            if self.powertrain.engine is None:
                raise commands.CommandError("no_engine", f"torque_reduction.torque: {value:g} N*m "
                                            f"for a configuration without an engine "
                                            f"({self.powertrain.name})")
        except commands.CommandError as exc:
            self._reject(exc.kind, str(exc))
            return
        if self._replies is not None:   # a reply too: applied with the pressures it came with
            self._replies.offer(seconds(msg.header), lambda: self._store(
                "torque_reduction", msg, torque_reduction=value), answers=False)
        else:
            self._store("torque_reduction", msg, torque_reduction=value)

    def _store(self, topic, msg, **inputs):
        self._deliver(topic, self._store_now, topic, msg, **inputs)

    def _store_now(self, topic, msg, **inputs):
        with self._lock:
            self._driver.update(inputs)
            self._cmd_time[topic] = (time.monotonic(), seconds(msg.header))

    def _inputs(self):
        """Pressures, input and load torque for the next tick, after the stale-command policy."""
        pressures = self._pressures
        stamp = self._cmd_time["clutch_pressures"]
        live = self._live
        if stamp is not None and live["stale_command_policy"] == "release":
            if time.monotonic() - stamp[0] > live["command_timeout"]:
                pressures = [0.0] * len(pressures)
        in_cmd = self._input_cmd
        if live["input_torque_mode"] == "command" and in_cmd is None:
            in_cmd = 0.0
        return pressures, in_cmd, self._load

    # ---- ticking ---------------------------------------------------------------------------
    def _tick(self, take=True):
        """Take the commands queued since the last tick (`take` false: the caller has just
        taken them, as the lockstep wait for a reply does), advance one period in fixed steps
        and publish; returns the compute time [s]."""
        t0 = time.perf_counter()
        if take:
            self._intake.take()
        if self._deliveries.pending:   # commands a communication fault held back
            self._deliveries.due(self.sim.t)
        t_taken = time.perf_counter()
        with self._lock:
            pressures, in_cmd, load = self._inputs()
            sim = self.sim
            if self._driver:
                sim.set_inputs(**self._driver)
                self._driver = {}
            for _ in range(self.substeps):
                sim.step(pressures, in_cmd, load)
            self._ticks += 1
            stamp = sim.t + (self._time_offset or 0.0)
            msg = self._last_state = self._state_of(sim, stamp)
            readings = self._messages.sensors(sim, stamp) if self.sensor_pub else None
        t_stepped = time.perf_counter()
        self._publish_state(msg)   # chosen once: the publisher thread's queue, or inline
        if self._replies is not None:
            self._replies.published(stamp)
        trace = self._trace
        if trace is not None:
            trace.record(stamp, t0, t_taken, t_stepped, time.perf_counter())
        if readings is not None:
            self.sensor_pub.publish(readings)
        for c in self.lockstep_companions:   # the tick's state handled before the next
            c.state(msg)
        compute = time.perf_counter() - t0
        if self._diag_every is not None and self._ticks % self._diag_every == 0:
            self._publish_diagnostics()   # after the tick's work: not counted in it
        return compute

    def _on_loop_failure(self, exc):
        """The loop thread's tick raised: a bug, not bad input (bad input is refused before it
        reaches the tick). The node must not go on answering services while it publishes
        nothing: it logs the traceback and ends, exit status 1 (:func:`run_node`)."""
        import traceback
        text = "".join(traceback.format_exception(exc)).rstrip()
        self.failure = f"the realtime loop's tick {self._ticks + 1} raised: {exc!r}"
        self.get_logger().error(f"{self.failure}; gearbox_sim stops\n{text}")
        rclpy.try_shutdown(context=self.context)

    def _publish_inline(self, msg):
        """The loop publishes the state itself (lockstep, sim_time, publish_thread false)."""
        with self._state_handle:   # the publisher's own call: rclpy's wrapper checks types
            self._publish_handle(msg)

    def publish_states_in_blocks(self, ticks):
        """Lockstep whose controller is handed each state in this process (a companion):
        give the states to the middleware `ticks` at a time, and the rest of a ``~/step``
        call's before its answer, instead of each as its tick ends. Each state is still
        published, in order, with the same bytes; only their subscribers in other processes
        (the bench, a recorder) get them in bursts.

        Why: a state published on its own woke the subscriber's receiving thread for each
        one, and the publish cost about 34 us of wall time a state at the suite's pace against
        8 us in blocks of 10 or more (a paced publisher and a reader in another process, on
        this project's VM); a controller in another process needs each state before the next
        tick, so this is for companions only."""
        if self.clock_mode != "lockstep" or not self.lockstep_companions:
            raise ValueError("publish_states_in_blocks: for lockstep with a composed "
                             "controller only (a controller in another process needs each "
                             "state as its tick ends)")
        if int(ticks) < 1:
            raise ValueError(f"publish_states_in_blocks: ticks: {ticks} must be >= 1")
        self._block_ticks = int(ticks)
        self._publish_state = self._publish_later

    def _publish_later(self, msg):
        """Keep the state for the next block (:meth:`publish_states_in_blocks`)."""
        pending = self._pending_states
        pending.append(msg)
        if len(pending) >= self._block_ticks:
            self._flush_states()

    def _flush_states(self):
        """Publish the states kept for a block, oldest first."""
        pending = self._pending_states
        if pending:
            with self._state_handle:
                for msg in pending:
                    self._publish_handle(msg)
            pending.clear()

    def _subscribers_ready(self):
        """Whether the clock may run: `state` has start_after_subscribers matched
        subscriptions (checked until it first has; from then on the clock runs)."""
        if self._held is None:
            return True
        have = self.state_pub.get_subscription_count()
        if have < self._held:
            return False
        self.get_logger().info(f"{have} subscriptions of state matched: clock started")
        self._held = None
        return True

    def _companion_not_ready(self):
        """What a lockstep companion's start_after_subscribers still waits for, or None."""
        for c in self.lockstep_companions:
            held = c.not_ready()
            if held is not None:
                return held
        return None

    def _on_clock(self, msg):
        if not self._subscribers_ready():
            return   # the first clock message after the hold sets the time offset
        target = msg.clock.sec + msg.clock.nanosec * 1e-9
        if self._time_offset is None:  # the first clock message after start or reset
            self._time_offset = target - self.sim.t
        # whole ticks up to the clock (a tick never straddles a clock message)
        n = int(math.floor((target - self._time_offset - self.sim.t) / self.period + 1e-9))
        for _ in range(max(0, n)):
            self._tick()

    def _await_reply(self):
        """Lockstep with replies: take commands until the next tick's reply has come (up to
        lockstep_reply_timeout of wall time), then put it in force; False if it did not come."""
        gate = self._replies
        deadline = time.monotonic() + self._reply_timeout
        companions = self.lockstep_companions
        # a companion's input may still be on its way: it does not wake the wait
        wait_s = COMPANION_WAIT_S if companions else REPLY_WAIT_S
        self._intake.take()
        waited = False
        while not gate.ready():
            left = deadline - time.monotonic()
            if left <= 0.0:
                return False
            self._intake.wait(min(left, wait_s))   # wakes as a command comes
            for c in companions:   # nodes of this process: they answer in this thread
                c.poll()
            self._intake.take()
            waited = True
        if waited:   # what came with the reply (its torque reduction); a reply there at once
            self._intake.take()   # came with it: one pass takes torque_reduction after it
        gate.release()
        return True

    def _await_inputs(self, topics, counts):
        """Take commands until each topic of `topics` has had its count of `counts` taken
        (up to lockstep_input_timeout of wall time); None when they have, else ``(kind, message)``:
        ``step`` for a malformed request, ``lockstep_inputs`` for inputs that did not come."""
        topics, counts = list(topics), [int(c) for c in counts]
        if not topics and not counts:   # none named: the first tick takes what has come
            return None
        if len(topics) != len(counts):
            return "step", (f"awaited_topics: {len(topics)} names for {len(counts)} "
                            f"awaited_counts; give one count per topic")
        unknown = [t for t in topics if t not in self._tallies]
        if unknown:
            return "step", (f"awaited_topics: {unknown[0]!r} is not a command topic of "
                            f"gearbox_sim (one of {', '.join(self._tallies)})")

        def short():   # (topic, taken, count) of what has not all come, to this node or
            # to a companion subscribing it
            mine = [(t, self._tallies[t].taken, c) for t, c in zip(topics, counts)
                    if self._tallies[t].taken < c]
            theirs = [(f"{t} (a composed node's subscription)", comp.taken[t], c)
                      for comp in self.lockstep_companions
                      for t, c in zip(topics, counts)
                      if t in comp.taken and comp.taken[t] < c]
            return mine + theirs

        def take():
            for comp in self.lockstep_companions:
                comp.poll()
            self._intake.take()
        timeout = self.get_parameter("lockstep_input_timeout").value
        deadline = time.monotonic() + timeout
        take()
        while short():
            left = deadline - time.monotonic()
            if left <= 0.0:
                topic, taken, count = short()[0]
                return "lockstep_inputs", (f"awaited_counts: {count} messages on {topic} "
                                           f"awaited, {taken} taken within {timeout:g} s "
                                           f"(lockstep_input_timeout)")
            self._intake.wait(min(left, REPLY_WAIT_S))
            take()
        return None

    def _on_step(self, request, response):
        stop = bad = None
        try:
            stop = step_stop(request)
        except ValueError as exc:
            bad = str(exc)
        if request.ticks < 1:
            response.success, response.message = False, f"ticks: {request.ticks} must be >= 1"
            self._reject("step", response.message)
        elif bad is not None:
            response.success, response.message = False, bad
            self._reject("step", bad)
        elif not self._subscribers_ready():
            response.success = False
            response.message = (f"not started: state has {self.state_pub.get_subscription_count()}"
                                f" of the {self._held} matched subscriptions that "
                                f"start_after_subscribers asks for; call again")
        elif (held := self._companion_not_ready()) is not None:
            response.success, response.message = False, f"not started: {held}; call again"
        elif (missing := self._await_inputs(request.awaited_topics,
                                            request.awaited_counts)) is not None:
            response.success, response.message = False, missing[1]
            if missing[0] == "step":   # a malformed request
                self._reject("step", missing[1])
            else:
                self._warn("lockstep_inputs", missing[1])
        else:
            response.success, response.message = True, ""
            read = self._condition_values if stop is not None else None
            for k in range(1, request.ticks + 1):
                if self._replies is not None and not self._await_reply():
                    response.success = False
                    response.message = (f"no reply from the controller to the state at t = "
                                        f"{self._replies.due():.6f} s within "
                                        f"{self._reply_timeout:g} s (lockstep_reply_timeout)")
                    self._warn("lockstep_reply", response.message)
                    break
                self._tick(take=self._replies is None)   # the wait for the reply took them
                response.ticks = k
                if read is not None and stop.due(k) and stop.holds(read(self._last_state)):
                    break   # the state the client waits for (stop_when)
        self._flush_states()   # every state of the call published before the answer
        response.sim_time = self.sim.t + (self._time_offset or 0.0)
        response.rejected_commands = self._commands_rejected
        response.first_rejected_command = self._first_rejected
        return response

    # ---- messages --------------------------------------------------------------------------
    def _publish_diagnostics(self):
        st = DiagnosticStatus(name="gearbox_sim: loop", hardware_id=self.gearbox.name)
        s = self._stats.snapshot()
        now = time.monotonic()
        ages = {k: (now - v[0]) for k, v in self._cmd_time.items() if v is not None}
        timeout = self.get_parameter("command_timeout").value
        stale = [k for k, a in ages.items() if a > timeout]
        st.level = DiagnosticStatus.OK
        msgs = []
        if s["overruns"]:
            st.level = DiagnosticStatus.WARN
            msgs.append(f"{s['overruns']} deadline overruns")
        if stale:
            st.level = DiagnosticStatus.WARN
            msgs.append("stale commands: " + ", ".join(stale))
        if self._rejected:
            msgs.append(f"{sum(self._rejected.values())} commands rejected")
        # command publishers not matched in two reports in a row (not a discovery under way)
        unmatched = self._intake.unmatched()
        lasting = {t: n for t, n in unmatched.items() if t in self._unmatched}
        self._unmatched = unmatched
        if lasting:
            st.level = DiagnosticStatus.WARN
            text = ", ".join(f"{t} ({n})" for t, n in sorted(lasting.items()))
            msgs.append(f"command publishers not matched (incompatible QoS?): {text}")
            self._warn("unmatched_publisher", f"publishers of {text} do not match the node's "
                       f"subscriptions (reliable, keep-last {COMMAND_QOS.depth}): their "
                       f"commands do not arrive")
        st.message = "; ".join(msgs) or "ok"
        values = {"clock_mode": self.clock_mode, "sim_time_s": f"{self.sim.t:.6f}",
                  "ticks": str(self._ticks), "gear": str(self.sim.gear),
                  "achieved_rate_hz": f"{s['rate']:.2f}",
                  "step_compute_us_mean": f"{s['compute_mean'] * 1e6:.1f}",
                  "step_compute_us_max": f"{s['compute_max'] * 1e6:.1f}",
                  "period_jitter_us_p50": f"{s['late_p50'] * 1e6:.1f}",
                  "period_jitter_us_p99": f"{s['late_p99'] * 1e6:.1f}",
                  "wake_late_us_max": f"{s['late_max'] * 1e6:.1f}",
                  "publish_lateness_us_p50_run": f"{s['run_p50'] * 1e6:.0f}",
                  "publish_lateness_us_p99_run": f"{s['run_p99'] * 1e6:.0f}",
                  "publish_lateness_us_max_run": f"{s['run_max'] * 1e6:.0f}",
                  "wake_lateness_us_p99_run": f"{s['run_wake_p99'] * 1e6:.0f}",
                  "tick_compute_us_p50_run": f"{s['run_compute_p50'] * 1e6:.0f}",
                  "tick_compute_us_p99_run": f"{s['run_compute_p99'] * 1e6:.0f}",
                  "deadline_overruns": str(s["overruns"]),
                  "loop_collections": str(s["collections"]),
                  "loop_collection_us_max": f"{s['collect_max'] * 1e6:.0f}",
                  "rejected_commands": str(sum(self._rejected.values())),
                  "commands_rejected": str(self._commands_rejected),
                  "first_rejected_command": self._first_rejected,
                  "cpu_latency_request": self._cpu_latency.status(),
                  "loop_scheduling": (self._loop.scheduling() if self._loop is not None
                                      else "no loop")}
        if self._state_thread is not None:
            pub = self._state_thread.stats()
            values.update(state_publisher=self._state_thread.kind,
                          states_queued=str(pub["queued"]),
                          states_queued_max=str(pub["max_queued"]),
                          states_waited=str(pub["waited"]), states_failed=str(pub["failed"]),
                          publish_call_us_max_run=f"{pub['call_max_s'] * 1e6:.0f}",
                          state_queue_wait_us_max_run=f"{pub['wait_max_s'] * 1e6:.0f}")
            if pub["waited"]:
                st.level = DiagnosticStatus.WARN
                msgs.append(f"the middleware ran {pub['max_queued']} states behind: the loop "
                            f"waited {pub['waited']} times for it")
            if pub["failed"]:
                st.level = DiagnosticStatus.WARN
                msgs.append(f"{pub['failed']} states refused by the middleware")
            st.message = "; ".join(msgs) or "ok"
        values.update(self._faults.diagnostics(self.sim.faults, self._deliveries))
        if self.sim.faults.active:
            msgs.append("faults injected: " + ", ".join(self.sim.faults.labels))
            st.message = "; ".join(msgs)
        values.update({f"rejected_{k}": str(v) for k, v in sorted(self._rejected.items())})
        values.update({f"command_age_s_{k}": f"{a:.3f}" for k, a in ages.items()})
        for topic, tally in self._tallies.items():
            if tally.taken:
                values[f"commands_taken_{topic}"] = str(tally.taken)
                values[f"commands_dropped_{topic}"] = str(tally.dropped)
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def run_inline(self, executor):
        """Serve the callbacks and tick in this thread (``executor: inline``, realtime mode);
        other clock modes just spin."""
        if self._loop is None:
            return executor.spin()
        return self._loop.run_inline(lambda timeout: executor.spin_once(timeout_sec=timeout))

    def destroy_node(self):
        if self._loop is not None:
            self._loop.stop()
        if self._state_thread is not None:
            self._state_thread.close()
        self._intake.destroy()
        self._cpu_latency.release()
        trace, self._trace = self._trace, None
        if trace is not None:
            trace.close()
        return super().destroy_node()


#: Kinds of a refusal that answer a service request, not a topic's command.
SERVICE_REJECTIONS = ("set_gear", "step", "inject_fault", "clear_faults")


def usage():
    """What ``gearbox_sim --help`` prints: how to start it, and its parameters."""
    from .gearbox_params import PARAMETERS
    lines = ["usage: gearbox_sim [--ros-args [-r __ns:=NS] [-p NAME:=VALUE ...] "
             "[--params-file FILE]]", "",
             "The gearbox model as a ROS 2 node (docs/node.md). Parameters:"]
    lines += [f"  {p.name} (default {p.default!r}): {p.description}" for p in PARAMETERS]
    return "\n".join(lines)


def main(args=None):
    """Entry point of ``gearbox_sim``."""
    exit_if_help(sys.argv[1:] if args is None else args[1:], usage())
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    run_node(GearboxSimNode, args)


if __name__ == "__main__":
    main()
