"""The scripted drive of ``make demo`` (no ROS): steps from config/demo.yaml, paced on the
simulated time of the state stream, so that the same script runs in real time and in lockstep.
"""
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..model.config_files import config_path
from ..model.validate import ConfigError

DEFAULT_DEMO = config_path("demo.yaml")
RETRY_INTERVAL_S = 0.25  # [s] between repeats of a refused request with retry_for


@dataclass
class Step:
    """One step: a gear request (``gear``) or a load change (``load_torque`` [N*m])."""

    gear: int = None
    load_torque: float = None
    retry_for: float = 0.0  # [s] repeat a refused request for this long
    at_input_speed: float = None  # [rad/s] request only once the input is at least this fast
    note: str = ""


def load_demo(path=None):
    """Read the demo script: ``(gearbox_sim parameters, dwell [s], [Step])``."""
    path = Path(path or DEFAULT_DEMO)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("steps"), list):
        raise ConfigError(f"{path}: expected a mapping with a list `steps`")
    steps = []
    for k, item in enumerate(data["steps"]):
        if not isinstance(item, dict) or ("gear" in item) == ("load_torque" in item):
            raise ConfigError(f"{path}: steps[{k}]: give exactly one of gear, load_torque")
        unknown = set(item) - {"gear", "load_torque", "retry_for", "at_input_speed", "note"}
        if unknown:
            raise ConfigError(f"{path}: steps[{k}]: unknown field {sorted(unknown)[0]!r}")
        for name in ("load_torque", "retry_for", "at_input_speed"):
            value = item.get(name)
            if value is not None and (isinstance(value, bool) or
                                      not isinstance(value, (int, float))):
                raise ConfigError(f"{path}: steps[{k}].{name}: expected a number, got {value!r}")
        if "gear" in item and (isinstance(item["gear"], bool) or not isinstance(item["gear"], int)):
            raise ConfigError(f"{path}: steps[{k}].gear: expected an integer, got {item['gear']!r}")
        speed = item.get("at_input_speed")
        steps.append(Step(gear=item.get("gear"), load_torque=item.get("load_torque"),
                          retry_for=float(item.get("retry_for", 0.0)),
                          at_input_speed=None if speed is None else float(speed),
                          note=item.get("note", "")))
    return dict(data.get("gearbox_sim", {})), float(data.get("dwell", 0.5)), steps


class ScriptRunner:
    """Feeds the script to a controller: call :meth:`tick` with each new state time [s] and
    :meth:`on_status` with each shift-status event; each returns the actions to take now:
    ``("request", gear)`` or ``("load", torque)``."""

    def __init__(self, steps, dwell):
        self.steps, self.dwell = list(steps), dwell
        self.index = 0
        self.wait = None          # None, "reply", "shift", ("until", t)
        self.wait_kind = None     # after ("until", t): "retry" the request or go to the "next" step
        self.first_request = None
        self.outcomes = []        # (step, kind, message)
        self._t = 0.0

    @property
    def finished(self):
        return self.index >= len(self.steps)

    @property
    def step(self):
        return None if self.finished else self.steps[self.index]

    def tick(self, t, input_speed=None):
        """Actions for the state at `t` [s] with input speed `input_speed` [rad/s]."""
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
                self.index += 1
                continue
            if self.wait is not None:
                break
            step = self.step
            if step.load_torque is not None:
                actions.append(("load", float(step.load_torque)))
                self.outcomes.append((step, "load", f"load torque {step.load_torque:g} N*m"))
                self.index += 1
                continue
            if step.at_input_speed is not None and \
                    (input_speed is None or input_speed < step.at_input_speed):
                break   # a shift point: wait for the input to get there
            actions.append(("request", int(step.gear)))
            self.first_request = t
            self.wait = "reply"
            break
        return actions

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
