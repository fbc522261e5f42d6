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
``load_torque``; publishes ``state`` every tick and ``/diagnostics`` at about 1 Hz.
"""
import gc
import math
import os
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from pgbox_msgs.msg import ClutchPressures, GearboxState, TorqueCommand
from pgbox_msgs.srv import SetGear, Step

from . import commands
from .gearbox import default_gearbox_path, load_gearbox
from .integrator import GearboxSimulator
from .loop_timing import LoopStats
from .node_main import run_node
from .stamps import seconds, set_stamp
from .validate import ConfigError

# State stream: reliable, so `ros2 bag record` and a reliable controller get every state, with
# a deep queue (1 s at 1 kHz) so a briefly slow subscriber does not lose samples.
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# Commands: reliable, and only the newest matters (a queue of stale set-points is useless).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)
WARN_THROTTLE_S = 1.0  # at most one warning per kind of rejection per second
LIVE_PARAMETERS = ("stale_command_policy", "command_timeout", "input_torque_mode")
PR_SET_TIMERSLACK = 29     # prctl(2): the loop thread's sleeps end on time, not up to 50 us late
GIL_SWITCH_INTERVAL_S = 1e-4  # the loop thread gets the GIL back soon after it wakes


def _descriptor(text, lo=None, hi=None, integer=False):
    d = ParameterDescriptor(description=text)
    if lo is not None and integer:
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    elif lo is not None:
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    return d


class GearboxSimNode(Node):
    """The node; see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("gearbox_sim", **kwargs)
        p = self.declare_parameter
        p("gearbox_config", str(default_gearbox_path()),
          _descriptor("gearbox YAML file (empty: the installed six_speed.yaml)"))
        p("rate_hz", 1000.0, _descriptor("tick rate [Hz]", 1.0, 10000.0))
        p("substeps", 1, _descriptor("model steps per tick", 1, 100, integer=True))
        p("clock_mode", "realtime", _descriptor("realtime | sim_time | lockstep"))
        p("initial_gear", 3, _descriptor("gear at start/reset: 1..6, 0 neutral, -1 reverse",
                                         -1, 20, integer=True))
        p("initial_input_speed", 150.0, _descriptor("input speed at start [rad/s]",
                                                    -1000.0, 1000.0))
        p("initial_output_speed", 0.0, _descriptor("output speed at start where the gear "
                                                   "leaves it free (neutral) [rad/s]",
                                                   -1000.0, 1000.0))
        p("holding_pressure", 1.0e6, _descriptor("pressure of the gear's clutches at start/"
                                                 "reset/set_gear [Pa]", 0.0, 1.0e8))
        p("load_torque", 4000.0, _descriptor("load torque until commanded [N*m]", -1e6, 1e6))
        p("input_torque_mode", "auto", _descriptor(
            "auto: characteristic until an input_torque command arrives; characteristic; command"))
        p("command_timeout", 0.5, _descriptor("age after which a command is stale [s]",
                                              0.001, 3600.0))
        p("stale_command_policy", "hold", _descriptor(
            "hold: keep the last commands when stale (flagged in diagnostics); "
            "release: drain every clutch to 0 Pa"))
        p("realtime_priority", 0, _descriptor("SCHED_FIFO priority of the loop thread "
                                              "(0: normal scheduling)", 0, 99, integer=True))
        p("start_after_subscribers", 0, _descriptor(
            "hold the clock at its start until `state` has this many matched subscriptions (a "
            "recorder, the controller), so that they get the run from its first state; "
            "lockstep: ~/step answers not started, sim_time: /clock is ignored until then; "
            "0: start at once", 0, 1000, integer=True))
        p("spin_wait_us", 0, _descriptor("realtime mode: sleep until this long before each "
                                         "deadline, then busy-wait to it [us]; 0: sleep only. "
                                         "Trades a CPU core for wake-up jitter",
                                         0, 100000, integer=True))
        # parameters read on every tick, kept here (get_parameter costs microseconds)
        self._live = {n: self.get_parameter(n).value for n in LIVE_PARAMETERS}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        config = self.get_parameter("gearbox_config").value or str(default_gearbox_path())
        try:
            self.gearbox = load_gearbox(config)
        except ConfigError as exc:
            raise SystemExit(f"gearbox_sim: {exc}") from None
        self.rate_hz = self.get_parameter("rate_hz").value
        self.substeps = self.get_parameter("substeps").value
        self.period = 1.0 / self.rate_hz
        self.sim = GearboxSimulator(self.gearbox, self.period / self.substeps)
        self._lock = threading.Lock()
        self._rejected = {}
        self._last_warn = {}
        self._cmd_time = {"clutch_pressures": None, "input_torque": None, "load_torque": None}
        self._stats = LoopStats()
        self.clock_mode = self.get_parameter("clock_mode").value
        self._reset_model(self.get_parameter("initial_gear").value,
                          self.get_parameter("initial_input_speed").value,
                          self.get_parameter("initial_output_speed").value)

        self.state_pub = self.create_publisher(GearboxState, "state", STATE_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(ClutchPressures, "clutch_pressures", self._on_pressures,
                                 COMMAND_QOS)
        self.create_subscription(TorqueCommand, "input_torque", self._on_input_torque,
                                 COMMAND_QOS)
        self.create_subscription(TorqueCommand, "load_torque", self._on_load_torque, COMMAND_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetGear, "~/set_gear", self._on_set_gear)
        self._msg = self._state_template()
        mode = self.clock_mode
        self._stop = threading.Event()
        held = self.get_parameter("start_after_subscribers").value
        self._held = held if held > 0 else None   # subscriptions to wait for, None: none
        if self._held:
            self.get_logger().info(f"clock held until {held} subscriptions of state match")
        if mode == "realtime":
            self._thread = threading.Thread(target=self._realtime_loop, daemon=True)
            self._thread.start()
        elif mode == "sim_time":
            self.create_subscription(Clock, "/clock", self._on_clock, QoSProfile(depth=100))
        elif mode == "lockstep":
            self.create_service(Step, "~/step", self._on_step)
        else:
            raise SystemExit(f"gearbox_sim: clock_mode: expected realtime, sim_time or "
                             f"lockstep, got {mode!r}")
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(
            f"{self.gearbox.name}: {self.rate_hz:g} Hz x {self.substeps} substeps, "
            f"clock {mode}, gear {self.sim.gear}, config {config}")

    # ---- parameters ------------------------------------------------------------------------
    def _on_set_parameters(self, params):
        fixed = {"gearbox_config", "rate_hz", "substeps", "clock_mode"}
        for prm in params:
            if prm.name in fixed and hasattr(self, "sim"):
                return SetParametersResult(successful=False,
                                           reason=f"{prm.name} is fixed at start; restart the node")
            if prm.name == "input_torque_mode" and prm.value not in ("auto", "characteristic",
                                                                     "command"):
                return SetParametersResult(successful=False, reason=f"input_torque_mode: "
                                           f"expected auto, characteristic or command, got {prm.value!r}")
            if prm.name == "stale_command_policy" and prm.value not in ("hold", "release"):
                return SetParametersResult(successful=False, reason=f"stale_command_policy: "
                                           f"expected hold or release, got {prm.value!r}")
            if prm.name == "clock_mode" and prm.value not in ("realtime", "sim_time", "lockstep"):
                return SetParametersResult(successful=False, reason=f"clock_mode: expected "
                                           f"realtime, sim_time or lockstep, got {prm.value!r}")
        for prm in params:   # all accepted: the loop sees the new values from its next tick
            if prm.name in LIVE_PARAMETERS:
                self._live[prm.name] = prm.value
        return SetParametersResult(successful=True)

    # ---- model state -----------------------------------------------------------------------
    def _reset_model(self, gear, input_speed, output_speed):
        """(Re)start the model in `gear`; raises ConfigError if it does not fit."""
        hold = self.get_parameter("holding_pressure").value
        closed = self.gearbox.gears.get(gear)
        if closed is None:
            raise ConfigError(f"gear {gear} is not in the gear table")
        pressures = [hold if i in closed else 0.0 for i in range(self.gearbox.n_clutches)]
        free_output = self.gearbox.rigid_speed_basis(closed).shape[1] > 1
        sim = GearboxSimulator(self.gearbox, self.sim.dt, modes=self.sim.modes)
        sim.reset(gear, input_speed, output_speed=output_speed if free_output else None,
                  pressures=pressures, load_torque=self.get_parameter("load_torque").value)
        with self._lock:
            self.sim = sim
            self._time_offset = None if self.clock_mode == "sim_time" else 0.0
            self._pressures = pressures
            self._input_cmd = None
            self._load = self.get_parameter("load_torque").value
            self._ticks = 0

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
    def _reject(self, kind, message):
        self._rejected[kind] = self._rejected.get(kind, 0) + 1
        now = time.monotonic()
        if now - self._last_warn.get(kind, -math.inf) >= WARN_THROTTLE_S:
            self._last_warn[kind] = now
            self.get_logger().warning(f"rejected command ({kind}, {self._rejected[kind]} so far): "
                                      f"{message}; keeping the last valid command")

    def _on_pressures(self, msg):
        try:
            with self._lock:
                self._pressures = commands.clutch_pressures(
                    self.gearbox.clutch_names, msg.name, msg.pressure, self._pressures)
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
        with self._lock:
            if topic == "input_torque":
                self._input_cmd = value
            else:
                self._load = value
            self._cmd_time[topic] = (time.monotonic(), seconds(msg.header))
        return value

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
    def _tick(self):
        """Advance one period in fixed steps and publish; returns the compute time [s]."""
        t0 = time.perf_counter()
        with self._lock:
            pressures, in_cmd, load = self._inputs()
            sim = self.sim
            for _ in range(self.substeps):
                sim.step(pressures, in_cmd, load)
            self._ticks += 1
            msg = self._fill_state(sim)
        self.state_pub.publish(msg)
        return time.perf_counter() - t0

    def _realtime_loop(self):
        self._set_realtime_priority()
        _set_timer_slack(1)
        gc.collect()
        gc.freeze()  # long-lived objects out of the collector's way
        period = self.period
        spin_s = self.get_parameter("spin_wait_us").value * 1e-6
        while not self._subscribers_ready():
            if self._stop.wait(0.01) or not rclpy.ok():
                return
        start = time.perf_counter()
        k = 0
        while not self._stop.is_set() and rclpy.ok():
            k += 1
            deadline = start + k * period
            now = time.perf_counter()
            if deadline - spin_s > now:  # sleep, releasing the GIL to the executor
                time.sleep(deadline - spin_s - now)
            while time.perf_counter() < deadline:  # spin_wait_us > 0: the last stretch,
                pass  # busy (the core stays warm); the GIL still goes to the executor thread
            try:
                compute = self._tick()
            except Exception:  # noqa: BLE001 - the context goes away under us at shutdown
                if self._stop.is_set() or not rclpy.ok():
                    return
                raise
            # lateness: publish time behind the deadline; compute: the tick's work
            self._stats.record(time.perf_counter() - deadline, compute, period)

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

    def _on_step(self, request, response):
        if request.ticks < 1:
            response.success, response.message = False, f"ticks: {request.ticks} must be >= 1"
            self._reject("step", response.message)
        elif not self._subscribers_ready():
            response.success = False
            response.message = (f"not started: state has {self.state_pub.get_subscription_count()}"
                                f" of the {self._held} matched subscriptions that "
                                f"start_after_subscribers asks for; call again")
        else:
            for _ in range(request.ticks):
                self._tick()
            response.success, response.message = True, ""
        response.sim_time = self.sim.t + (self._time_offset or 0.0)
        return response

    def _set_realtime_priority(self):
        prio = self.get_parameter("realtime_priority").value
        if prio <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            self.get_logger().info(f"loop thread: SCHED_FIFO priority {prio}")
        except (PermissionError, OSError, AttributeError) as exc:
            self.get_logger().warning(f"SCHED_FIFO priority {prio} refused ({exc}); "
                                      "running with normal scheduling")

    # ---- messages --------------------------------------------------------------------------
    def _state_template(self):
        msg = GearboxState()
        msg.header.frame_id = self.gearbox.name
        msg.inertia_name = list(self.gearbox.inertia_names)
        msg.clutch_name = list(self.gearbox.clutch_names)
        return msg

    def _fill_state(self, sim):
        msg = GearboxState()
        set_stamp(msg.header, sim.t + (self._time_offset or 0.0))
        msg.header.frame_id = self._msg.header.frame_id
        msg.inertia_name = self._msg.inertia_name
        msg.clutch_name = self._msg.clutch_name
        msg.speed = sim.speeds
        msg.clutch_slip = sim.slips
        msg.clutch_torque = sim.torques
        msg.clutch_capacity = sim.capacities
        msg.clutch_pressure = sim.pressures
        msg.clutch_locked = sim.locked
        msg.shaft_torque = sim.shaft_torque
        msg.input_torque = sim.input_torque
        msg.load_torque = sim.load_torque
        gear = sim.gear
        msg.gear = GearboxState.GEAR_NONE if gear is None else gear
        return msg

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
                  "rejected_commands": str(sum(self._rejected.values()))}
        values.update({f"rejected_{k}": str(v) for k, v in sorted(self._rejected.items())})
        values.update({f"command_age_s_{k}": f"{a:.3f}" for k, a in ages.items()})
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)

    def destroy_node(self):
        self._stop.set()
        thread = getattr(self, "_thread", None)
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        return super().destroy_node()


def _set_timer_slack(ns):
    """Timer slack of the calling thread [ns] (Linux; elsewhere nothing happens)."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def main(args=None):
    """Entry point of ``gearbox_sim``."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    run_node(GearboxSimNode, args)


if __name__ == "__main__":
    main()
