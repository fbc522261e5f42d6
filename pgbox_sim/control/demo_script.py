"""The scripted drive of ``make demo`` (no ROS): steps from ``config/demos/<box>.yaml``, paced
on the simulated time and speeds of the state stream, so that the same script runs in real time
and in lockstep.
"""
import math
from dataclasses import dataclass, field

from ..model.config_files import config_path
from ..model.validate import ConfigError, load_yaml_file, number

DEFAULT_BOX = "six_speed"
RETRY_INTERVAL_S = 0.25  # [s] between repeats of a refused request with retry_for
STEP_FIELDS = ("gear", "load_torque", "input_torque", "pedal", "brake", "grade", "retry_for",
               "at_input_speed", "until_input_below", "at_output_speed", "until_output_below",
               "at_vehicle_speed", "until_vehicle_below", "until_gear", "wait", "note",
               "fault", "clear_faults")
ACTIONS = ("gear", "load_torque", "input_torque", "pedal", "brake", "grade", "fault",
           "clear_faults")
#: The step fields that are numbers.
_NUMBERS = STEP_FIELDS[1:STEP_FIELDS.index("note")]
#: The actions that are a value sent at once (all but a gear request), by field.
VALUE_ACTIONS = ("load_torque", "input_torque", "pedal", "brake", "grade")
#: what a step can wait on besides its time (:meth:`Step.ready`): speeds [rad/s], the car's
#: speed [m/s], the gear
CONDITIONS = ("at_input_speed", "until_input_below", "at_output_speed", "until_output_below",
              "at_vehicle_speed", "until_vehicle_below", "until_gear")


@dataclass
class Step:
    """One step: a gear request (``gear``), a load change (``load_torque`` [N*m]) or an input
    torque command (``input_torque`` [N*m], the engine's torque once the driver lifts off or
    steps on again), each when its conditions hold."""

    gear: int = None
    load_torque: float = None
    input_torque: float = None
    retry_for: float = 0.0  # [s] repeat a refused request for this long
    at_input_speed: float = None  # [rad/s] wait until the input is at least this fast
    until_input_below: float = None  # [rad/s] wait until the input is at most this fast
    at_output_speed: float = None  # [rad/s] wait until |output speed| is at least this
    pedal: float = None      # the driver's pedal 0..1 (a powertrain with an engine)
    brake: float = None      # the driver's brake 0..1 (a vehicle)
    grade: float = None      # the road's grade, rise over run (a vehicle)
    at_vehicle_speed: float = None   # [m/s] wait until the car is at least this fast
    until_vehicle_below: float = None  # [m/s] wait until the car is at most this fast
    until_gear: float = None  # wait until the box is in this gear
    wait: float = 0.0        # [s] of simulated time after the step before, first
    until_output_below: float = None  # [rad/s] wait until |output speed| is at most this
    note: str = ""
    # a fault to inject into the plant (a mapping as model/faults.py reads it; the test bench
    # checks it against its plant), or every fault cleared
    fault: object = None
    clear_faults: bool = False

    @property
    def action(self):
        """``(field, value)`` of a value action, ``("fault", fault)``, ``("clear_faults",
        True)`` or ``("gear", gear)``."""
        for name in VALUE_ACTIONS:
            if getattr(self, name) is not None:
                return name, float(getattr(self, name))
        if self.fault is not None:
            return "fault", self.fault
        if self.clear_faults:
            return "clear_faults", True
        return "gear", self.gear

    @property
    def conditional(self):
        """Whether the step waits on a speed or the gear as well as on its time."""
        return any(getattr(self, name) is not None for name in CONDITIONS)

    @property
    def conditions(self):
        """The step's conditions besides its time: ``{name: value}`` of :data:`CONDITIONS`."""
        return {name: getattr(self, name) for name in CONDITIONS
                if getattr(self, name) is not None}

    def ready(self, input_speed, output_speed, vehicle_speed=None, gear=None):
        """Whether the step's speed conditions hold (speeds [rad/s], vehicle [m/s]; None: not
        known yet)."""
        if self.at_vehicle_speed is not None and \
                (vehicle_speed is None or not vehicle_speed >= self.at_vehicle_speed):
            return False
        if self.until_vehicle_below is not None and \
                (vehicle_speed is None or not abs(vehicle_speed) <= self.until_vehicle_below):
            return False
        if self.until_gear is not None and gear != int(self.until_gear):
            return False
        if self.at_input_speed is not None and \
                (input_speed is None or input_speed < self.at_input_speed):
            return False
        if self.until_input_below is not None and \
                (input_speed is None or input_speed > self.until_input_below):
            return False
        if self.at_output_speed is not None and \
                (output_speed is None or abs(output_speed) < self.at_output_speed):
            return False
        if self.until_output_below is not None and \
                (output_speed is None or abs(output_speed) > self.until_output_below):
            return False
        return True


@dataclass
class DemoScript:
    """A demo script: node parameters, the dwell after each shift [s] and the steps."""

    gearbox_sim: dict = field(default_factory=dict)
    shift_controller: dict = field(default_factory=dict)
    shift_controller_params: str = None   # a parameter file of config/params/<name>/
    dwell: float = 0.5
    steps: list = field(default_factory=list)

    @property
    def gearbox(self):
        """The gearbox the script drives (gearbox_sim's ``gearbox_config``), by name or path."""
        return self.gearbox_sim.get("gearbox_config") or DEFAULT_BOX


def demo_path(box=None):
    """The bundled demo script of gearbox `box` (default: the paper's six-speed)."""
    return config_path("demos", f"{box or DEFAULT_BOX}.yaml")


def demo_boxes():
    """Names of the boxes with a bundled demo script."""
    return sorted(p.stem for p in config_path("demos").glob("*.yaml"))


def load_demo(path=None):
    """Read and check a demo script (default: the paper's box); a :class:`DemoScript`."""
    return load_yaml_file(path or demo_path(), "demo script", _script_from_dict)


def _script_from_dict(data):
    if not isinstance(data, dict) or not isinstance(data.get("steps"), list):
        raise ConfigError("expected a mapping with a list `steps`")
    unknown = set(data) - {"gearbox_sim", "shift_controller", "shift_controller_params", "dwell",
                           "steps"}
    if unknown:
        raise ConfigError(f"unknown key {sorted(unknown)[0]!r} (allowed: gearbox_sim, "
                          "shift_controller, shift_controller_params, dwell, steps)")
    params_file = data.get("shift_controller_params")
    if params_file is not None and \
            not config_path("params", str(params_file), "shift_controller.yaml").is_file():
        raise ConfigError(f"shift_controller_params: no config/params/{params_file}/"
                          "shift_controller.yaml")
    for section in ("gearbox_sim", "shift_controller"):
        if not isinstance(data.get(section, {}), dict):
            raise ConfigError(f"{section}: expected a mapping of node parameters")
    steps = []
    for k, item in enumerate(data["steps"]):
        if not isinstance(item, dict) or sum(a in item for a in ACTIONS) != 1:
            raise ConfigError(f"steps[{k}]: give exactly one of {', '.join(ACTIONS)}")
        unknown = set(item) - set(STEP_FIELDS)
        if unknown:
            raise ConfigError(f"steps[{k}]: unknown field {sorted(unknown)[0]!r}")
        if "gear" in item and (isinstance(item["gear"], bool) or not isinstance(item["gear"], int)):
            raise ConfigError(f"steps[{k}].gear: expected an integer, got {item['gear']!r}")
        if "fault" in item and not isinstance(item["fault"], dict):
            raise ConfigError(f"steps[{k}].fault: expected a mapping {{kind, target, value, "
                              f"at, for}}, got {item['fault']!r}")
        if "clear_faults" in item and item["clear_faults"] is not True:
            raise ConfigError(f"steps[{k}].clear_faults: expected true, got "
                              f"{item['clear_faults']!r}")
        values = {n: (None if item.get(n) is None else number(item[n], f"steps[{k}].{n}"))
                  for n in _NUMBERS}
        values["retry_for"] = values["retry_for"] or 0.0
        values["wait"] = values["wait"] or 0.0
        steps.append(Step(gear=item.get("gear"), note=item.get("note", ""),
                          fault=item.get("fault"), clear_faults=bool(item.get("clear_faults")),
                          **values))
    return DemoScript(gearbox_sim=dict(data.get("gearbox_sim", {})),
                      shift_controller=dict(data.get("shift_controller", {})),
                      shift_controller_params=params_file,
                      dwell=float(data.get("dwell", 0.5)), steps=steps)


class ScriptRunner:
    """Feeds the script to a controller: call :meth:`tick` with each new state time [s] and
    :meth:`on_status` with each shift-status event; each returns the actions to take now:
    ``("request", gear)``, ``("load", torque)``, ``("input_torque", torque)``, ``("pedal",
    0..1)``, ``("brake", 0..1)``, ``("grade", rise over run)``, ``("fault", fault)`` or
    ``("clear_faults", True)``."""

    def __init__(self, steps, dwell):
        self.steps, self.dwell = list(steps), dwell
        self.index = 0
        self.wait = None          # None, "reply", "shift", ("until", t)
        self.wait_kind = None     # after ("until", t): "retry" the request or go to the "next" step
        self.first_request = None
        self.outcomes = []        # (step, kind, message)
        self._t = 0.0
        self._since = 0.0         # [s] when the current step became current

    @property
    def finished(self):
        return self.index >= len(self.steps)

    @property
    def step(self):
        return None if self.finished else self.steps[self.index]

    def tick(self, t, input_speed=None, output_speed=None, vehicle_speed=None, gear=None):
        """Actions for the state at `t` [s] with input and output speeds [rad/s], the vehicle
        speed [m/s] and the gear, where known."""
        self._t = t
        actions = []
        while not self.finished:
            if isinstance(self.wait, tuple):
                if t < self.wait[1]:
                    break
                self.wait = None
                if self.wait_kind == "retry":
                    actions.append(("request", self.step.gear))
                    self.wait = "reply"
                    break
                self._next(t)
                continue
            if self.wait is not None:
                break
            step = self.step
            if t < self._since + step.wait - 1e-9 or \
                    not step.ready(input_speed, output_speed, vehicle_speed, gear):
                break   # a shift point or a speed to reach first
            kind, value = step.action
            if kind in ("fault", "clear_faults"):
                actions.append((kind, value))
                self.outcomes.append((step, kind, "faults cleared" if kind == "clear_faults"
                                      else f"fault {getattr(value, 'label', value)}"))
                self._next(t)
                continue
            if kind != "gear":
                name = "load" if kind == "load_torque" else kind
                actions.append((name, value))
                self.outcomes.append((step, name, f"{kind.replace('_', ' ')} {value:g}"))
                self._next(t)
                continue
            actions.append(("request", int(step.gear)))
            self.first_request = t
            self.wait = "reply"
            break
        return actions

    def quiet_until(self):
        """The earliest time [s] at which :meth:`tick` can return an action, unless a status
        event comes first: it returns none for any state before it. ``inf`` when the script
        is done; the time of the last tick when the next action waits on a speed, the gear
        or the controller's answer (it may come at the next state)."""
        if self.finished:
            return math.inf
        if isinstance(self.wait, tuple):
            return self.wait[1]
        if self.wait is not None or self.step.conditional:
            return self._t
        return self._since + self.step.wait - 1e-9

    def awaited_step(self):
        """The step whose speed or gear conditions alone the script waits on (its time has
        come, no answer or shift pending), or None: until the first state at which they hold
        (:meth:`Step.ready`) :meth:`tick` returns nothing and no status event changes what
        it will do."""
        if self.finished or self.wait is not None or not self.step.conditional:
            return None
        if self._t < self._since + self.step.wait - 1e-9:
            return None
        return self.step

    def _next(self, t):
        self.index += 1
        self._since = t

    def on_status(self, kind, to_gear, message):
        if self.finished or self.step.gear is None or to_gear != self.step.gear:
            return
        if kind == "accepted" and self.wait == "reply":
            self.wait = "shift"
        elif kind == "refused" and self.wait == "reply":
            if self._t - self.first_request + RETRY_INTERVAL_S <= self.step.retry_for:
                self.outcomes.append((self.step, "refused", message))
                self.wait, self.wait_kind = ("until", self._t + RETRY_INTERVAL_S), "retry"
            else:
                self.outcomes.append((self.step, "refused", message))
                self.wait, self.wait_kind = ("until", self._t), "next"
        elif kind in ("done", "failed") and self.wait == "shift":
            self.outcomes.append((self.step, kind, message))
            self.wait, self.wait_kind = ("until", self._t + self.dwell), "next"
