"""The parameters of ``gearbox_sim``: names, defaults, units and ranges in one table, and the
checks of a change made while the node runs (config/params/gearbox_sim.yaml lists the same)."""
from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from ..model.gearbox_file import default_gearbox_path


@dataclass(frozen=True)
class Parameter:
    """One parameter: default value (its type is the parameter's), description, range."""

    name: str
    default: object
    description: str
    lo: object = None
    hi: object = None

    def descriptor(self):
        """The ROS ``ParameterDescriptor`` (with the range, where there is one)."""
        d = ParameterDescriptor(description=self.description)
        if self.lo is not None and isinstance(self.default, int):
            d.integer_range = [IntegerRange(from_value=self.lo, to_value=self.hi, step=1)]
        elif self.lo is not None:
            d.floating_point_range = [FloatingPointRange(from_value=self.lo, to_value=self.hi,
                                                         step=0.0)]
        return d


PARAMETERS = (
    Parameter("gearbox_config", str(default_gearbox_path()),
              "gearbox file, or the name of a bundled box (zf_8hp70); empty: six_speed, the paper's box"),
    Parameter("rate_hz", 1000.0, "tick rate [Hz]", 1.0, 10000.0),
    Parameter("substeps", 1, "model steps per tick", 1, 100),
    Parameter("clock_mode", "realtime", "realtime | sim_time | lockstep"),
    Parameter("lockstep_reply_timeout", 0.0, "lockstep: each tick waits up to this long [s of "
              "wall time] for the controller's reply to an earlier state (its clutch_pressures "
              "stamped with that state's stamp) and applies it then: the same run on any "
              "machine (pgbox_sim.node.lockstep_replies); 0: commands apply as they arrive",
              0.0, 3600.0),
    Parameter("lockstep_input_timeout", 10.0, "lockstep: the longest wait [s of wall time] "
              "of a ~/step call for the inputs it names (awaited_topics) before its first "
              "tick; the call then answers success false naming them", 0.001, 3600.0),
    Parameter("lockstep_delay_ticks", 1, "lockstep with lockstep_reply_timeout: the reply to "
              "state k is applied at tick k + this (a rig's fixed latency)", 1, 1000),
    Parameter("initial_gear", 3, "gear id at start/reset: 1..n, 0 neutral, -1 reverse (-2 R2 ..), "
              "64.. the variant gears of the table (pgbox-sim info)", -9, 127),
    Parameter("initial_input_speed", 150.0, "input speed at start [rad/s]", -1000.0, 1000.0),
    Parameter("initial_engine_speed", -1.0, "engine speed at start behind an open converter "
              "[rad/s]; < 0: the input's", -1.0, 1000.0),
    Parameter("initial_brake", 0.0, "service brake at start 0..1 (a vehicle section)", 0.0, 1.0),
    Parameter("initial_atf_temperature", -1000.0, "ATF and plate temperature at start/reset "
              "[degC] (a thermal section); below -273.15: the file's initial_temperature",
              -1000.0, 500.0),
    Parameter("initial_output_speed", 0.0, "output speed at start where the gear leaves it free "
              "(neutral) [rad/s]", -1000.0, 1000.0),
    Parameter("holding_pressure", 1.0e6, "pressure of the gear's clutches at start/reset/"
              "set_gear [Pa]", 0.0, 1.0e8),
    Parameter("load_torque", 4000.0, "load torque until commanded [N*m]", -1e6, 1e6),
    Parameter("input_torque_mode", "auto", "auto: characteristic until an input_torque command "
              "arrives; characteristic; command"),
    Parameter("command_timeout", 0.5, "age after which a command is stale [s]", 0.001, 3600.0),
    Parameter("stale_command_policy", "hold", "hold: keep the last commands when stale "
              "(flagged in diagnostics); release: drain every clutch to 0 Pa"),
    Parameter("realtime_priority", 50, "SCHED_FIFO priority of the loop thread, where the "
              "OS allows it (a warning and normal scheduling where not); dropped to normal "
              "scheduling for 5 s after 50 ticks in a row began late; 0: normal scheduling",
              0, 99),
    Parameter("cpu_dma_latency_us", 0, "realtime mode: while the node runs, hold this bound "
              "on the CPUs' wake-up latency from idle [us] (/dev/cpu_dma_latency, where the OS "
              "lets the node open it; a warning where not): idle CPUs poll instead of halting, so "
              "the loop wakes on time with warm caches; -1: leave the idle states alone",
              -1, 100000),
    Parameter("start_after_subscribers", 0, "hold the clock at its start until `state` has this "
              "many matched subscriptions (a recorder, the controller), so that they get the run "
              "from its first state; lockstep: ~/step answers not started, sim_time: /clock is "
              "ignored until then; 0: start at once", 0, 1000),
    Parameter("executor", "single_threaded", "single_threaded (rclpy's, Python) | events "
              "(rclpy's EventsExecutor, C++) | inline (realtime mode: the loop serves the "
              "callbacks while it waits for each deadline, one thread)"),
    Parameter("spin_wait_us", 0, "realtime mode: sleep until this long before each deadline, "
              "then busy-wait to it [us]; 0: sleep only. Trades a CPU core for wake-up jitter",
              0, 100000),
    Parameter("publish_serialized", True, "publish the state as its CDR bytes packed in place "
              "(checked at start against rclpy's serialization) instead of building a message "
              "object each tick"),
    Parameter("gc_every_ticks", 1000, "realtime mode: the collector is off in the loop; it "
              "runs after every this many ticks' publish, outside the tick's work (0: Python's "
              "own thresholds)", 0, 1000000),
    Parameter("publish_thread", True, "realtime mode: the state's bytes go to the middleware "
              "from a thread of their own, outside the GIL, so that a write the middleware "
              "holds up (50 readers joining: up to 370 ms measured) does not stop the loop; "
              "false: the loop thread publishes"),
    Parameter("loop_trace", "", "file of the node's own record of each tick (the state's stamp, "
              "when its work began, when it was published; monotonic clock), a ring of the "
              "newest 600 000 ticks readable while the node runs (pgbox_sim.node.loop_trace); "
              "empty: none"),
)

#: Fixed at start: a change needs a restart of the node.
FIXED = ("gearbox_config", "rate_hz", "substeps", "clock_mode", "executor",
         "lockstep_reply_timeout", "lockstep_input_timeout", "lockstep_delay_ticks",
         "publish_serialized", "gc_every_ticks", "cpu_dma_latency_us", "loop_trace", "publish_thread")
#: Read on every tick: the node keeps their values in a cache updated on accepted changes.
LIVE = ("stale_command_policy", "command_timeout", "input_torque_mode")
#: Parameters with a fixed set of values.
CHOICES = {
    "clock_mode": ("realtime", "sim_time", "lockstep"),
    "input_torque_mode": ("auto", "characteristic", "command"),
    "stale_command_policy": ("hold", "release"),
    "executor": ("single_threaded", "events", "inline"),
}


def default(name):
    """The default value of parameter `name`."""
    return next(p.default for p in PARAMETERS if p.name == name)


def declare(node):
    """Declare every parameter of :data:`PARAMETERS` on `node`."""
    for prm in PARAMETERS:
        node.declare_parameter(prm.name, prm.default, prm.descriptor())


def refusal(name, value, started):
    """Why setting parameter `name` to `value` is refused, or None if it may be set.

    Parameters
    ----------
    name : str
    value : object
    started : bool
        Whether the node has started (fixed parameters may be set only before).
    """
    if name in FIXED and started:
        return f"{name} is fixed at start; restart the node"
    choices = CHOICES.get(name)
    if choices is not None and value not in choices:
        return f"{name}: expected {', '.join(choices[:-1])} or {choices[-1]}, got {value!r}"
    return None
