"""``shift_controller``: an example transmission controller for gearbox_sim, as a ROS 2 node.

Subscribes ``state`` (GearboxState) and ``gear_request`` (GearRequest); publishes
``clutch_pressures`` (ClutchPressures: on every state during a shift, at
``keepalive_rate_hz`` of simulated time when idle, holding the current gear), ``shift_status``
(ShiftStatus: accepted / refused with the reason / phase / done / failed) and ``shift_quality``
(ShiftQuality, one per shift). With ``reply_every_state`` it answers every state (lockstep
co-simulation: step, wait for the answer stamped with that state's time, step again). It
reacts to each state as it arrives, so it works the same with gearbox_sim in realtime,
sim_time or lockstep mode. The shift logic is
:mod:`pgbox_sim.control.shift_plan`; every :class:`~pgbox_sim.control.shift_plan.ShiftParams` field is a
parameter (changes apply from the next request on).
"""
import math
import sys
import time
from dataclasses import fields, replace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile

from pgbox_msgs.msg import (ClutchPressures, DriverInput, GearboxState, GearRequest, ShiftQuality,
                            ShiftStatus, SpeedSensors, TorqueCommand)

from ..control.diagnosis import DIAGNOSIS_PREFIX, DiagnosisParams
from ..control.shift_control import ShiftController, ShiftEvent
from ..control.shift_plan import ShiftParams
from ..control.shift_quality import FEEL_METRICS, LiveShiftMeter
from ..control.shift_schedule import load_schedule, schedule_path
from ..control.temperature import (TABLE_FIELDS, TEMPERATURE_PREFIX, TemperatureParams,
                                   temperature_params)
from ..model.gearbox_file import default_gearbox_path
from ..model.powertrain import load_powertrain
from ..model.validate import ConfigError
from ..node.command_intake import CommandIntake
from ..node.node_main import exit_if_help, run_node
from ..node.polled import hand_back, polled_subscription, take_one, wait_for_messages
from ..node.qos import COMMAND_QOS, EVENT_QOS, STATE_QOS
from ..node.stamps import seconds, set_stamp
from ..node.state_wire import CdrLayout, FixedLayoutReader, LayoutError

#: the state subscription's QoS while the states are handed over (hand_states)
HANDED_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                              reliability=STATE_QOS.reliability, durability=STATE_QOS.durability)
REPLY_ROUTE_S = 0.1   # [s] wall: composed, a reply's subscriptions counted this often
SERVICE_EVERY_S = 0.02   # [s] polled: the executor's timer and services are served this often
INPUTS_PER_POLL = 1000   # requests, driver inputs, sensor readings taken per poll, at most
FAULT_STATUS = "shift_controller: fault code"   # the name of a fault code's diagnostic status
_UNITS = {"pressure": "Pa", "level": "Pa", "time": "s", "timeout": "s", "slip_gain": "Pa/(rad/s)",
          "slip_integral_gain": "Pa/rad", "speed": "rad/s"}


def _unit(name):
    return next((u for k, u in _UNITS.items() if name.endswith(k) or k in name), "")


class PressureMessages:
    """The node's ``clutch_pressures`` replies, packed as CDR bytes (their names fixed, the
    stamp and the pressures packed: ``node/state_wire.py``) where they are what rclpy
    serializes, else as messages."""

    VARIABLE = ("header.stamp.sec", "header.stamp.nanosec", "pressure")

    def __init__(self, names):
        self.names = list(names)
        probe = [1.5e6 + 0.25 * k for k in range(len(self.names))]
        msg = self._object(12, 345, probe)
        try:
            layout = CdrLayout(msg, self.VARIABLE if self.names else self.VARIABLE[:2])
        except LayoutError:
            layout = None
        self._layout = layout if layout is not None and layout.check(
            msg, self._values(12, 345, probe)) else None

    def _object(self, sec, nanosec, pressures):
        msg = ClutchPressures(name=self.names, pressure=pressures)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        return msg

    def _values(self, sec, nanosec, pressures):
        return {"header.stamp.sec": sec, "header.stamp.nanosec": nanosec, "pressure": pressures}

    def message(self, sec, nanosec, pressures):
        """What to publish: the bytes of the message stamped `sec`, `nanosec` with
        `pressures` [Pa] in the names' order (or the message)."""
        if self._layout is None:
            return self._object(sec, nanosec, pressures)
        return self._layout.pack(self._values(sec, nanosec, pressures))


class ShiftControllerNode(Node):
    """The node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("shift_controller", **kwargs)
        self.declare_parameter("gearbox_config", str(default_gearbox_path()), ParameterDescriptor(
            description="gearbox file or bundled box name (zf_8hp70), as gearbox_sim (empty: six_speed, the paper's box)"))
        self.declare_parameter("keepalive_rate_hz", 50.0, ParameterDescriptor(
            description="pressure commands per simulated second when idle [Hz]"))
        self.declare_parameter("reply_every_state", False, ParameterDescriptor(
            description="command after every state, also when idle (for lockstep co-simulation)"))
        self.declare_parameter("start_after_subscribers", 0, ParameterDescriptor(
            description="composed with gearbox_sim in a lockstep container: its ~/step answers "
                        "'not started' until shift_status and /diagnostics each have this "
                        "many matched subscriptions (what a writer has matched is seen only "
                        "in its own process); 0: no wait",
            read_only=True))
        self.declare_parameter("executor", "polled", ParameterDescriptor(
            description="polled: the node's own loop waits on its four subscriptions and "
                        "takes each message (a fraction of the CPU per state); "
                        "single_threaded: rclpy's executor wakes for each message",
            read_only=True))
        self.declare_parameter("shift_schedule", "", ParameterDescriptor(
            description="shift schedule file or bundled name (config/schedules/); empty: gear "
                        "requests only"))
        for f in fields(ShiftParams):
            self.declare_parameter(f.name, float(f.default), ParameterDescriptor(
                description=f"shift logic: {f.name} [{_unit(f.name)}]"))
        for f in fields(DiagnosisParams):   # fixed at start
            self.declare_parameter(DIAGNOSIS_PREFIX + f.name, float(f.default),
                                   ParameterDescriptor(description=f"diagnosis: {f.name} "
                                                       f"(control/diagnosis.py)", read_only=True))
        for f in fields(TemperatureParams):   # fixed at start
            described = ParameterDescriptor(description=f"temperature: {f.name} "
                                            f"(control/temperature.py)", read_only=True)
            if f.name in TABLE_FIELDS:   # a table's column: a list of numbers, none by default
                self.declare_parameter(TEMPERATURE_PREFIX + f.name, Parameter.Type.DOUBLE_ARRAY,
                                       described)
            else:
                self.declare_parameter(TEMPERATURE_PREFIX + f.name, float(f.default), described)
        try:
            self.gearbox = load_powertrain(self.get_parameter("gearbox_config").value
                                           or str(default_gearbox_path())).gearbox
            self.params = ShiftParams(**{f.name: float(self.get_parameter(f.name).value)
                                         for f in fields(ShiftParams)})
            spec = self.get_parameter("shift_schedule").value
            schedule = load_schedule(schedule_path(spec)) if spec else None
        except ConfigError as exc:
            raise SystemExit(f"shift_controller: {exc}") from None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        try:
            diagnosis = DiagnosisParams(**{f.name: float(self.get_parameter(
                DIAGNOSIS_PREFIX + f.name).value) for f in fields(DiagnosisParams)})
        except (TypeError, ValueError) as exc:
            raise SystemExit(f"shift_controller: diagnosis parameters: {exc}") from None
        try:
            temperature = temperature_params({
                TEMPERATURE_PREFIX + f.name: self._given(TEMPERATURE_PREFIX + f.name)
                for f in fields(TemperatureParams)})
        except ConfigError as exc:
            raise SystemExit(f"shift_controller: {exc}") from None
        self.ctl = ShiftController(self.gearbox, self.params, on_event=self._on_event,
                                   schedule=schedule, diagnosis=diagnosis,
                                   temperature=temperature)
        self._pedal = None   # the driver's pedal, from driver_input (for the schedule)
        self._reduction_sent = 0.0
        self.meter = LiveShiftMeter(self.gearbox)
        self._last_keepalive = -math.inf
        self._phase = "idle"
        # read on every state: kept here, updated when a change is accepted
        self._reply_every_state = self.get_parameter("reply_every_state").value
        self._keepalive_period = 1.0 / self.get_parameter("keepalive_rate_hz").value  # [s]
        self._names = list(self.gearbox.clutch_names)
        # the elements it commands: the friction ones (one-way clutches take no pressure)
        self._commanded = self.gearbox.commanded_elements
        self._commanded_names = [self._names[i] for i in self._commanded]
        self.rejected_states = 0
        self.rejected_inputs = 0   # requests, driver inputs, readings that held no message
        # composed with gearbox_sim in one process (controller_node/lockstep_container.py): its states
        # handed over (hand_states, on_handed_state) rather than taken from the state
        # subscription, and the replies handed to reply_sink(topic, data) while gearbox_sim's
        # subscription is their only one (a reply is published as before once another node
        # subscribes)
        self.states_handed = False
        self.reply_sink = None
        self._reply_routes = {}   # topic -> (monotonic [s] counted, handed over)
        self._held_for = int(self.get_parameter("start_after_subscribers").value)
        # the clutch names of the states read by the reader's layout whose shape was checked
        # (FixedLayoutReader: a layout's strings are one object, its lengths fixed)
        self._checked_names = None
        self._pressures = PressureMessages(self._commanded_names)
        # messages taken on the driver's topics since the start (a lockstep container awaits
        # what a ~/step call names on them before the call's first tick)
        self.taken = {"gear_request": 0, "driver_input": 0}
        self._warned = {}   # field or topic -> monotonic time of its last warning [s]
        self.pressure_pub = self.create_publisher(ClutchPressures, "clutch_pressures", COMMAND_QOS)
        self.status_pub = self.create_publisher(ShiftStatus, "shift_status", EVENT_QOS)
        self.quality_pub = self.create_publisher(ShiftQuality, "shift_quality", EVENT_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.reduction_pub = self.create_publisher(TorqueCommand, "torque_reduction", COMMAND_QOS)
        self.create_timer(1.0, self._publish_diagnostics)
        kind = self.get_parameter("executor").value
        if kind not in ("polled", "single_threaded"):
            raise SystemExit(f"shift_controller: executor: expected polled or single_threaded, "
                             f"got {kind!r}")
        # polled: the node's own loop (run_inline) takes its messages; the executor serves
        # only the timer, the services and the parameters
        self.executor_kind = "inline" if kind == "polled" else "single_threaded"
        # polled: every message taken as bytes, the states read by one unpack (rclpy's
        # conversion cost twice as much, docs/measured.md), the inputs by gearbox_sim's own
        # command intake (an empty take of a typed subscription allocates a message: 2-4x a
        # raw one)
        self._state_reader = FixedLayoutReader(GearboxState)
        if kind == "single_threaded":
            subscribe_input = subscribe_state = self.create_subscription
        else:
            self._intake = CommandIntake(self, INPUTS_PER_POLL, refresh_s=0.0)
            subscribe_input = self._subscribe_input
            subscribe_state = (lambda t, name, cb, qos: polled_subscription(
                self, t, name, qos, callback=cb, raw=True))
        # in the order a pass of the loop takes them: what the driver asked, then the state
        self._polled = [
            subscribe_input(GearRequest, "gear_request", self._on_request, COMMAND_QOS),
            subscribe_input(DriverInput, "driver_input", self._on_driver_input, COMMAND_QOS),
            subscribe_state(GearboxState, "state", self._on_state, STATE_QOS),
            # the speed sensors, for the diagnosis's plausibility
            subscribe_input(SpeedSensors, "sensors", self._on_sensors, STATE_QOS)]
        self.get_logger().info(f"shift controller for {self.gearbox.name}: gears "
                               f"{', '.join(self.gearbox.label(g) for g in sorted(self.gearbox.gears))}")

    def _on_set_parameters(self, params):
        names = {f.name for f in fields(ShiftParams)}
        changes = {p.name: p.value for p in params if p.name in names}
        for p in params:
            if p.name in ("gearbox_config", "shift_schedule"):
                return SetParametersResult(
                    successful=False, reason=f"{p.name} is fixed at start; restart the node")
            if p.name == "keepalive_rate_hz" and not (isinstance(p.value, float) and p.value > 0):
                return SetParametersResult(
                    successful=False, reason=f"keepalive_rate_hz: expected > 0, got {p.value!r}")
        if changes:
            try:
                if any(not isinstance(v, (int, float)) or isinstance(v, bool)
                       for v in changes.values()):
                    raise ConfigError(f"shift parameters must be numbers, got {changes!r}")
                self.params = replace(self.params, **{k: float(v) for k, v in changes.items()})
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.ctl.params = self.params  # from the next shift on
        for p in params:
            if p.name == "reply_every_state":
                self._reply_every_state = bool(p.value)
            elif p.name == "keepalive_rate_hz":
                self._keepalive_period = 1.0 / p.value
        return SetParametersResult(successful=True)

    def run_inline(self, executor):
        """The polled loop: wait on the four subscriptions only, take the requests, the
        driver's inputs and the sensors' readings, then one state, and so on while there are
        states; the executor's
        timer and services between (every SERVICE_EVERY_S). Taking each state this way costs
        a fraction of rclpy's executor waking for it (docs/measured.md)."""
        context = self.context
        next_service = 0.0
        while context.ok():
            wait_for_messages(self._polled, context, SERVICE_EVERY_S)
            self.poll_queued()
            now = time.monotonic()
            if now >= next_service:
                next_service = now + SERVICE_EVERY_S
                executor.spin_once(timeout_sec=0.0)

    def poll_queued(self):
        """Take what has come on the polled subscriptions and handle it: the requests, the
        driver's inputs and the sensors' readings, then one state, and so on while there are
        states (what :meth:`run_inline` does each time it wakes; a lockstep container calls
        it for each tick, :mod:`~pgbox_sim.controller_node.lockstep_container`). Returns the number of
        states handled."""
        states = self._polled[2]
        n = 0
        self._take_inputs()
        if self.states_handed:   # they come by on_handed_state, not from the middleware
            return 0
        got = take_one(states)
        while got is not None:
            self._on_state(self._state_reader.read(got[0]))
            n += 1
            got = take_one(states)
            if got is not None:   # what came before the next state (none: nothing to order)
                self._take_inputs()
        return n

    def unmatched_writers(self):
        """What shift_status and /diagnostics still lack of the start_after_subscribers
        matched subscriptions each, or None once they have them (from then on, always)."""
        if self._held_for <= 0:
            return None
        for pub in (self.status_pub, self.diag_pub):
            have = pub.get_subscription_count()
            if have < self._held_for:
                return (f"{pub.topic_name} of {self.get_fully_qualified_name()} has {have} of "
                        f"the {self._held_for} matched subscriptions its "
                        f"start_after_subscribers asks for")
        self._held_for = 0
        return None

    def hand_states(self):
        """From now on the states come by :meth:`on_handed_state` (a lockstep container's
        gearbox_sim hands each over). The state subscription stays in the graph, with a
        queue of one: its copies are not taken, and Fast DDS inserts each sample into a
        reader's queue in order, so a deep queue left full made every publish of the state
        cost up to 15x more (``python -m benchmarks.node.bench_state_queue``)."""
        if self.states_handed:
            return
        self.states_handed = True
        if self.executor_kind != "inline":
            return
        old = self._polled[2]
        self._polled[2] = polled_subscription(
            self, GearboxState, old.topic_name, HANDED_STATE_QOS, callback=old.callback,
            raw=True)
        hand_back(self, [old])
        self.destroy_subscription(old)

    def on_handed_state(self, data):
        """A state handed over by gearbox_sim in this process (the bytes it published, or
        the message): handled as a taken one, after what came before it."""
        self._take_inputs()
        self._on_state(self._state_reader.read(data) if isinstance(data, (bytes, bytearray))
                       else data)

    def _reply(self, pub, topic, data):
        """Send a reply on `pub` (`topic` relative): handed to reply_sink while the one
        subscription is gearbox_sim's in this process, else published. The subscriptions
        are counted every REPLY_ROUTE_S of wall time (a count costs as much as the
        hand-over; a node that has just subscribed gets the replies from then on)."""
        sink = self.reply_sink
        if sink is not None:
            now = time.monotonic()
            route = self._reply_routes.get(topic)
            if route is None or now - route[0] >= REPLY_ROUTE_S:
                route = self._reply_routes[topic] = (now, pub.get_subscription_count() <= 1)
            if route[1]:
                sink(topic, data)
                return
        pub.publish(data)

    def _subscribe_input(self, msg_type, topic, callback, qos):
        """A polled input of the intake: each message to `callback(msg)`; one that holds no
        whole message is counted and warned about (once a second per topic), and ignored."""
        def malformed(exc, info):
            self.rejected_inputs += 1
            self._warn_once_a_second(sub.topic_name, f"{sub.topic_name}: message ignored: "
                                     f"{exc} ({self.rejected_inputs} inputs ignored so far)")
        sub = self._intake.subscribe(msg_type, topic, lambda msg, info: callback(msg), qos,
                                     malformed)
        return sub

    def _take_inputs(self):
        """Take and handle the requests, the driver's inputs and the sensors' readings."""
        self._intake.take()

    def _warn_once_a_second(self, key, text):
        """A warning, at most one a second per `key`."""
        now = time.monotonic()
        if now - self._warned.get(key, -math.inf) >= 1.0:
            self._warned[key] = now
            self.get_logger().warning(text)

    def destroy_node(self):
        if self.executor_kind == "inline":
            hand_back(self, self._polled)
        return super().destroy_node()

    def _on_request(self, msg):
        self.taken["gear_request"] += 1
        self.ctl.request(int(msg.gear))

    def _on_event(self, ev):
        """Each controller event: logged, published on shift_status; an accepted shift opens
        the quality meter's window; a fault code goes to /diagnostics at once."""
        if ev.kind == "fault":
            self.get_logger().error(ev.message)
            self._publish_fault(ev)
            return
        if ev.kind == "refused":
            self.get_logger().warning(
                f"gear request {self.gearbox.label(ev.to_gear)} refused: {ev.message}")
        elif ev.kind == "failed":
            self.get_logger().warning(ev.message)
        else:
            self.get_logger().info(ev.message)
        if ev.kind == "accepted":
            unfinished = self.meter.request(ev.t, ev.from_gear, ev.to_gear)
            if unfinished is not None:
                self._publish_quality(unfinished, ev.t)
        self._publish_status(ev)

    def _on_driver_input(self, msg):
        self.taken["driver_input"] += 1
        if math.isfinite(msg.pedal) and 0.0 <= msg.pedal <= 1.0:
            self._pedal = float(msg.pedal)

    def _state_problem(self, msg):
        """Why a state message cannot be used (another gearbox, bad values), or None."""
        names = msg.clutch_name
        if names is not self._checked_names:   # (the same object: the same layout, checked)
            why = self._shape_problem(msg)
            if why is not None:
                return why
            if isinstance(names, tuple):   # a layout's constant: its lengths are fixed too
                self._checked_names = names
        for field in ("speed", "clutch_slip", "clutch_torque"):
            values = getattr(msg, field)
            if math.isfinite(sum(values)):   # any NaN or infinity makes the sum one
                continue
            bad = [v for v in values if not math.isfinite(v)]
            if bad:   # (none: finite values whose sum overflowed)
                return f"state.{field} holds {bad[0]}"
        if not math.isfinite(msg.load_torque):
            return f"state.load_torque is {msg.load_torque}"
        return None

    def _shape_problem(self, msg):
        """Why the names or lengths of a state are not the gearbox's, or None."""
        if list(msg.clutch_name) != self._names:
            return (f"state.clutch_name {list(msg.clutch_name)} is not the config's "
                    f"{self._names} (gearbox_config {self.gearbox.name})")
        n_w, n_c = len(self.gearbox.inertia_names), len(self._names)
        for field, n in (("speed", n_w), ("clutch_slip", n_c), ("clutch_torque", n_c),
                         ("clutch_locked", n_c)):
            if len(getattr(msg, field)) != n:
                return f"state.{field} has {len(getattr(msg, field))} values, expected {n}"
        return None

    def _on_state(self, msg):
        why = self._state_problem(msg)
        if why is not None:
            self.rejected_states += 1
            # one warning per second and field, each field heard
            self._warn_once_a_second(why.split()[0], f"state ignored: {why} "
                                     f"({self.rejected_states} ignored so far)")
            return
        t = seconds(msg.header)
        gear = None if msg.gear == GearboxState.GEAR_NONE else int(msg.gear)
        w = msg.speed
        report = self.meter.add(t, w, msg.clutch_slip, msg.clutch_torque, msg.clutch_locked,
                                msg.load_torque, gear, msg.vehicle_acceleration,
                                msg.half_shaft_torque)
        p = self.ctl.on_state(t, gear, w[self.gearbox.input_index],
                              w[self.gearbox.output_index], msg.clutch_slip, msg.clutch_locked,
                              vehicle_speed=msg.vehicle_speed, pedal=self._pedal,
                              engine_torque=msg.engine_torque)
        if self.ctl.torque_reduction != self._reduction_sent:
            self._reduction_sent = self.ctl.torque_reduction
            cmd = TorqueCommand(torque=float(self._reduction_sent))
            stamp = msg.header.stamp   # a message's, or the reader's attribute object
            cmd.header.stamp.sec, cmd.header.stamp.nanosec = stamp.sec, stamp.nanosec
            self._reply(self.reduction_pub, "torque_reduction", cmd)
        if self.ctl.phase != self._phase:
            self._phase = self.ctl.phase
            if self._phase != "idle":
                s = self.ctl.shift
                self._publish_status(ShiftEvent(t, "phase", s.from_gear, s.to_gear,
                                                f"{s.label}: {self._phase} phase", s.t0))
        if report is not None:
            self._publish_quality(report, t)
        if p is None:
            return
        idle = self.ctl.phase == "idle" and not self._reply_every_state
        if idle and t - self._last_keepalive < self._keepalive_period:
            return
        self._last_keepalive = t
        stamp = msg.header.stamp   # the state this command answers
        self._reply(self.pressure_pub, "clutch_pressures", self._pressures.message(
            stamp.sec, stamp.nanosec, [float(p[i]) for i in self._commanded]))

    def _publish_fault(self, ev):
        """A fault code of the diagnosis: level ERROR (WARN: CLUTCH_HOT), the code, its reason and reaction in the
        values, and the state time it was set at (``t_s``: the test bench's clock)."""
        code, _, text = ev.message.partition(": ")
        reason, _, reaction = text.partition("; ")
        level = DiagnosticStatus.WARN if ev.level == "WARN" else DiagnosticStatus.ERROR
        st = DiagnosticStatus(name=FAULT_STATUS, hardware_id=self.gearbox.name, level=level,
                              message=ev.message)
        st.values = [KeyValue(key=k, value=v) for k, v in (
            ("code", ev.code or code), ("reason", reason), ("reaction", reaction),
            ("t_s", f"{ev.t:.6f}"))]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def _given(self, name):
        """A declared parameter's value, or None where it has none (a list not given)."""
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            return None

    def _on_sensors(self, msg):
        readings = {n: v for n, v in (("engine", msg.engine_speed), ("turbine",
                                                                     msg.turbine_speed),
                                      ("output", msg.output_speed)) if math.isfinite(v)}
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if readings:
            self.ctl.on_sensors(t, readings)
        if math.isfinite(msg.atf_temperature):
            self.ctl.on_atf_temperature(t, msg.atf_temperature)

    def _publish_diagnostics(self):
        counts = self.ctl.counts
        st = DiagnosticStatus(name="shift_controller", hardware_id=self.gearbox.name)
        st.level = DiagnosticStatus.WARN if self.rejected_states or counts["failed"] else \
            DiagnosticStatus.OK
        st.message = (f"{self.rejected_states} states ignored" if self.rejected_states
                      else f"{counts['failed']} shifts failed" if counts["failed"] else "ok")
        codes = self.ctl.diagnosis.codes
        if codes:
            st.level = DiagnosticStatus.ERROR
            st.message = "fault codes: " + ", ".join(c.code for c in codes)
        values = dict(phase=self.ctl.phase, gear=str(self.ctl.gear),
                      rejected_states=str(self.rejected_states),
                      rejected_inputs=str(self.rejected_inputs),
                      fault_codes=", ".join(c.code for c in codes) or "none",
                      **{f"requests_{k}": str(v) for k, v in counts.items()})
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def _publish_status(self, ev):
        msg = ShiftStatus(event=ev.kind, phase=self.ctl.phase, message=ev.message)
        msg.from_gear = GearboxState.GEAR_NONE if ev.from_gear is None else int(ev.from_gear)
        msg.to_gear = max(-128, min(127, int(ev.to_gear)))
        msg.request_time = float(ev.request_time) if ev.request_time is not None else math.nan
        set_stamp(msg.header, ev.t)
        self.status_pub.publish(msg)

    def _publish_quality(self, q, t):
        msg = ShiftQuality(completed=q.completed, shift_time=q.shift_time,
                           request_time=q.request_time,
                           clutch_name=self._names,
                           clutch_energy=[float(q.clutch_energy.get(c, math.nan))
                                          for c in self._names],
                           output_torque_dev_peak=q.torque_dev_peak,
                           output_torque_dev_rms=q.torque_dev_rms,
                           output_jerk_peak=q.jerk_peak, input_speed_flare=q.flare,
                           **{name: float(getattr(q, name)) for name in FEEL_METRICS})
        msg.from_gear = GearboxState.GEAR_NONE if q.from_gear is None else int(q.from_gear)
        msg.to_gear = int(q.to_gear)
        set_stamp(msg.header, t)
        self.quality_pub.publish(msg)
        self.get_logger().info(
            f"shift {q.label}: {q.shift_time:.3f} s, energy "
            f"{sum(q.clutch_energy.values()):.0f} J, torque dev peak {q.torque_dev_peak:.0f} N*m, "
            f"flare {q.flare:.1f} rad/s")


USAGE = """
usage: shift_controller [--ros-args [-r __ns:=NS] [-p NAME:=VALUE ...] [--params-file FILE]]

The example transmission controller as a ROS 2 node, for gearbox_sim under the same namespace
(docs/controller.md): a parameter file per plant in config/params/<plant>/shift_controller.yaml.
"""


def main(args=None):
    """Entry point of ``shift_controller``."""
    exit_if_help(sys.argv[1:] if args is None else args[1:], USAGE)
    run_node(ShiftControllerNode, args)


if __name__ == "__main__":
    main()
