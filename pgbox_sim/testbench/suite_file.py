"""Test-suite files of the controller test bench (``pgbox-sim test SUITE.yaml``,
docs/testing.md): reading and checking them.

Every failure raises :class:`~pgbox_sim.model.validate.ConfigError` naming the field as a
dotted path (``cases[1].expect[2].within``) and the value, which the CLI prints as one line
and exits 2 on.
"""
import difflib
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..analysis import stl
from ..control.demo_script import _script_from_dict
from ..control.shift_quality import METRICS
from ..model.config_files import config_path
from ..model.faults import fault_from_dict
from ..model.powertrain import load_powertrain
from ..model.validate import ConfigError, load_yaml_file, mapping, number
from .rejections import BUILT_IN
from .verdicts import state_fields

CONTROLLER_KINDS = ("example", "command", "external", "python")
EXPECTATION_KINDS = ("always", "never", "within", "shifts", "stl")
MODES = ("lockstep", "realtime")
SELECTORS = ("all", "upshifts", "downshifts", "power_on", "power_off")
#: Conditions ``never`` takes by name (docs/testing.md defines each).
NAMED_CONDITIONS = ("shift_failed", "shift_refused", "tie_up", "flare", "command_timeout",
                    "command_rejected")
#: The levels a ``diagnostic`` expectation takes (diagnostic_msgs/DiagnosticStatus's).
DIAGNOSTIC_LEVELS = ("OK", "WARN", "ERROR", "STALE")
#: Per-shift metrics ``shifts`` expectations limit (the sweep's names, plus energy_<element>).
SHIFT_METRICS = (*METRICS, "energy_total")
SUITE_KEYS = ("name", "plant", "node", "controller", "mode", "cases", "lockstep_delay_ticks",
              "offline", "start_timeout", "controller_params", "compose",
              "allow_rejected_commands")
CASE_KEYS = ("name", "requirement", "initial", "duration", "steps", "expect", "replay")


@dataclass
class Expectation:
    """One expectation of a case (its mapping as written, checked, and where it stands)."""

    kind: str                     # always, never, within, shifts, stl
    where: str                    # its dotted path in the file, for messages
    spec: dict = field(default_factory=dict)    # checked, in the form the verdicts read
    written: dict = field(default_factory=dict)  # as the file has it
    name: str = ""                # the requirement's id, where the file gives one

    @property
    def label(self):
        """Its name, else its place in the case (``expect[2]``): the key of its robustness
        in junit.xml (``robustness.<label>``) and the tables."""
        return self.name or self.where.rsplit(".", 1)[-1]

    @property
    def text(self):
        """The expectation as written, on one line."""
        def one(v):
            if isinstance(v, dict):
                return "{" + ", ".join(f"{k}: {one(x)}" for k, x in v.items()) + "}"
            return f"{v:g}" if isinstance(v, float) else str(v)
        return one(self.written)


@dataclass
class Case:
    """One test case."""

    name: str
    requirement: str
    initial: dict
    duration: float               # [s] simulated
    steps: list                   # control.demo_script.Step
    expect: list                  # Expectation


@dataclass
class Suite:
    """A suite: the plant, the node's parameters, the controller under test, the cases."""

    name: str
    plant: str
    powertrain: object
    node: dict
    controller: tuple             # (kind, value)
    mode: str
    cases: list
    lockstep_delay_ticks: int = 1
    path: str = ""
    controller_override: object = None   # what replaced the file's controller (None: none)
    offline: bool = False         # the example controller in the bench's process, no ROS
    start_timeout: float = 60.0   # [s] wall: gearbox_sim and a ROS controller up and matched
    controller_params: dict = field(default_factory=dict)   # the example's, over its set
    compose: bool = True          # lockstep: the example node in gearbox_sim's process


def load_suite(path, controller=None):
    """Read and check a suite file; a :class:`Suite`. `controller` (a mapping as the file's
    ``controller`` key, or its YAML text) replaces the file's controller under test.

    Raises
    ------
    ConfigError
        Naming the file, the field and the value.
    """
    base = Path(path).resolve().parent
    suite = load_yaml_file(path, "test suite", lambda data: suite_from_dict(data, base))
    suite.path = str(path)
    if controller is not None:
        if isinstance(controller, str):
            try:
                controller = yaml.safe_load(controller)
            except yaml.YAMLError as exc:
                raise ConfigError(f"--controller: {controller!r}: not YAML ({exc})") from None
        suite.controller = parse_controller(controller, "--controller")
        suite.controller_override = controller
    return suite


def _limits(value, where):
    """``{min: a, max: b}`` (either or both) as floats."""
    if not isinstance(value, dict) or not value or set(value) - {"min", "max"}:
        raise ConfigError(f"{where}: expected a mapping with min and/or max, got {value!r}")
    out = {k: number(v, f"{where}.{k}") for k, v in value.items()}
    if "min" in out and "max" in out and out["min"] > out["max"]:
        raise ConfigError(f"{where}: min {out['min']:g} is above max {out['max']:g}")
    return out


def _window(spec, where, out):
    for key in ("from", "to"):
        if key in spec:
            out[key] = number(spec[key], f"{where}.{key}")
    if "from" in out and "to" in out and out["from"] > out["to"]:
        raise ConfigError(f"{where}: from {out['from']:g} is after to {out['to']:g}")


def _nearest(name, known):
    """' (nearest: a, b)' of the names of `known` closest to `name`, or '' where none is."""
    close = difflib.get_close_matches(str(name), list(dict.fromkeys(known)), n=3, cutoff=0.6)
    return f" (nearest: {', '.join(close)})" if close else ""


def _state_field(name, where, box):
    """`name` if it is a state field of the plant with gearbox `box`, else a ConfigError
    naming `where` and the nearest field names."""
    known = state_fields(box)
    if name not in known:
        raise ConfigError(f"{where}: {name!r} is not a state field of {box.name}"
                          f"{_nearest(name, known)}")
    return name


def _unknown_key(extra, where, allowed):
    """A ConfigError naming the first key of `extra` as a key of `where` and the nearest of
    `allowed`."""
    key = sorted(map(str, extra))[0]
    return ConfigError(f"{where}.{key}: not a key here ({', '.join(allowed)})"
                       f"{_nearest(key, allowed)}")


def _expectation(spec, where, n_steps, box):
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: expected a mapping, got {spec!r}")
    written, label = dict(spec), spec.get("name", "")
    if not isinstance(label, str) or (not label and "name" in spec):
        raise ConfigError(f"{where}.name: {label!r}: expected a name (a requirement's id)")
    spec = {k: v for k, v in spec.items() if k != "name"}
    kinds = [k for k in EXPECTATION_KINDS if k in spec]
    if len(kinds) != 1:
        raise ConfigError(f"{where}: give exactly one of {', '.join(EXPECTATION_KINDS)} "
                          f"(got {sorted(spec)})")
    kind = kinds[0]
    out = {kind: spec[kind]}
    if kind == "stl":
        if set(spec) - {"stl"}:
            raise _unknown_key(set(spec) - {"stl"}, where, ("stl", "name"))
        text = spec["stl"]
        if not isinstance(text, str) or not text.strip():
            raise ConfigError(f"{where}.stl: {text!r}: expected a formula, such as "
                              f"\"G[0,20](vehicle_speed < 53.6)\"")
        try:
            out["formula"] = stl.parse(text, state_fields(box))
        except stl.FormulaError as exc:
            raise ConfigError(f"{where}.stl: {text!r}: {exc}") from None
    elif kind == "always":
        field_name = spec["always"]
        if not isinstance(field_name, str) or not field_name:
            raise ConfigError(f"{where}.always: expected a state field name, got {field_name!r}")
        extra = set(spec) - {"always", "min", "max", "from", "to"}
        if extra:
            raise _unknown_key(extra, where, ("always", "min", "max", "from", "to"))
        _state_field(field_name, f"{where}.always", box)
        if "min" not in spec and "max" not in spec:
            raise ConfigError(f"{where}: always {field_name} needs min and/or max")
        out.update(_limits({k: spec[k] for k in ("min", "max") if k in spec}, where))
        _window(spec, where, out)
    elif kind == "never":
        name = spec["never"]
        extra = set(spec) - {"never", "min", "max", "from", "to"}
        if extra:
            raise _unknown_key(extra, where, ("never", "min", "max", "from", "to"))
        if not isinstance(name, str):
            raise ConfigError(f"{where}.never: expected a condition name, got {name!r}")
        if "min" in spec or "max" in spec:
            _state_field(name, f"{where}.never", box)
            out.update(_limits({k: spec[k] for k in ("min", "max") if k in spec}, where))
        elif name not in NAMED_CONDITIONS:
            hint = ("; a field needs min or max" if name in state_fields(box)
                    else _nearest(name, NAMED_CONDITIONS))
            raise ConfigError(f"{where}.never: {name!r} is not a named condition "
                              f"({', '.join(NAMED_CONDITIONS)}){hint}")
        _window(spec, where, out)
    elif kind == "within":
        out["within"] = number(spec["within"], f"{where}.within")
        if out["within"] <= 0.0:
            raise ConfigError(f"{where}.within: {out['within']:g} must be > 0 [s]")
        if "after_step" in spec:
            k = spec["after_step"]
            if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n_steps:
                raise ConfigError(f"{where}.after_step: {k!r} is not the index of a step "
                                  f"(0..{n_steps - 1})")
            out["after_step"] = k
        conditions = {k: v for k, v in spec.items() if k not in ("within", "after_step")}
        keys = ("gear", "occurs", "diagnostic")
        for key in conditions:   # a key that is neither a condition nor a field: a typo
            if key not in keys and key not in state_fields(box):
                raise ConfigError(f"{where}.{key}: not a key of within (within, after_step, "
                                  f"{', '.join(keys)}) nor a state field of {box.name}"
                                  f"{_nearest(key, (*keys, 'after_step', *state_fields(box)))}")
        if len(conditions) != 1:
            raise ConfigError(f"{where}: within takes one condition (gear: N, occurs: a named "
                              f"condition, diagnostic: {{level, code}}, or a field with "
                              f"min/max), got {sorted(conditions)}")
        (name, value), = conditions.items()
        if name == "diagnostic":
            mapping(value, f"{where}.diagnostic", optional=("level", "code"))
            level = value.get("level")
            if level is not None and level not in DIAGNOSTIC_LEVELS:
                raise ConfigError(f"{where}.diagnostic.level: {level!r}: expected one of "
                                  f"{', '.join(DIAGNOSTIC_LEVELS)}")
            out["diagnostic"] = {k: str(v) for k, v in value.items()}
        elif name == "occurs":
            if value not in NAMED_CONDITIONS:
                raise ConfigError(f"{where}.occurs: {value!r} is not a named condition "
                                  f"({', '.join(NAMED_CONDITIONS)})")
            out["occurs"] = value
        elif name == "gear":
            if isinstance(value, bool) or not isinstance(value, int) or value not in box.gears:
                raise ConfigError(f"{where}.gear: {value!r} is not a gear of {box.name}")
            out["gear"] = value
        else:
            out["field"] = name
            out.update(_limits(value, f"{where}.{name}"))
    else:
        sel = spec["shifts"]
        if sel not in SELECTORS and not (isinstance(sel, str) and "->" in sel):
            raise ConfigError(f"{where}.shifts: {sel!r}: expected one of "
                              f"{', '.join(SELECTORS)} or a pair such as \"3->4\"")
        if isinstance(sel, str) and "->" in sel:
            parts = sel.split("->")
            if len(parts) != 2 or None in (box.gear_by_label(p) for p in parts):
                raise ConfigError(f"{where}.shifts: {sel!r} is not a shift between two gears "
                                  f"of {box.name}")
        metrics = {k: v for k, v in spec.items() if k != "shifts"}
        if not metrics:
            raise ConfigError(f"{where}: shifts needs a metric with min/max (shift_time, ...)")
        known = set(SHIFT_METRICS) | {f"energy_{c}" for c in box.clutch_names}
        for name, value in metrics.items():
            if name not in known:
                raise ConfigError(f"{where}.{name}: not a key of shifts nor a shift metric "
                                  f"({', '.join(sorted(known))}){_nearest(name, known)}")
            out[name] = _limits(value, f"{where}.{name}")
    return Expectation(kind, where, out, written, label)


def _case(data, k, plant, names, base_dir, require_expectations=True):
    where, box = f"cases[{k}]", plant.gearbox
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {data!r}")
    unknown = set(data) - set(CASE_KEYS)
    if unknown:
        raise ConfigError(f"{where}: unknown key {sorted(unknown)[0]!r} "
                          f"(allowed: {', '.join(CASE_KEYS)})")
    name = data.get("name")
    if not isinstance(name, str) or not name.strip() or name in names:
        raise ConfigError(f"{where}.name: {name!r}: each case needs a name of its own")
    replay_end = None
    if "replay" in data:
        if "steps" in data:
            raise ConfigError(f"{where}: give steps or replay, not both")
        bag = data["replay"]
        if not isinstance(bag, str) or not bag:
            raise ConfigError(f"{where}.replay: {bag!r}: a rosbag2 directory")
        bag = Path(bag) if Path(bag).is_absolute() or base_dir is None else base_dir / bag
        from .suite_replay import replay_steps
        replayed, replay_end = replay_steps(bag, f"{where}.replay")
        data = dict(data, steps=replayed)
    duration = number(data.get("duration", replay_end), f"{where}.duration")
    if not duration > 0.0:
        raise ConfigError(f"{where}.duration: {duration:g} must be > 0 [s]")
    initial = data.get("initial", {})
    if not isinstance(initial, dict):
        raise ConfigError(f"{where}.initial: expected a mapping of initial_* values")
    if "gear" in initial and initial["gear"] not in box.gears:
        raise ConfigError(f"{where}.initial.gear: {initial['gear']!r} is not a gear of "
                          f"{box.name}")
    for key, value in initial.items():
        if key not in ("gear",):
            number(value, f"{where}.initial.{key}")
    try:
        steps = _script_from_dict({"steps": data.get("steps", [])}).steps
    except ConfigError as exc:
        raise ConfigError(f"{where}.{exc}") from None
    for j, step in enumerate(steps):   # a fault checked against the plant it is for
        if step.fault is not None:
            step.fault = fault_from_dict(step.fault, plant, f"{where}.steps[{j}].fault")
    expect = data.get("expect", [])
    if not isinstance(expect, list) or (require_expectations and not expect):
        raise ConfigError(f"{where}.expect: a case needs a list of expectations")
    return Case(name=name, requirement=str(data.get("requirement", "")), initial=dict(initial),
                duration=duration, steps=steps,
                expect=[_expectation(e, f"{where}.expect[{j}]", len(steps), box)
                        for j, e in enumerate(expect)])


#: [-] how far two initial speeds given in a gear that fixes their ratio may disagree with it
#: before they contradict each other (the bundled suites give them rounded to 0.1 rad/s)
SPEED_RATIO_TOLERANCE = 0.02


def initial_speeds(initial, plant, node, where):
    """A case's `initial` values with the speeds it leaves out filled in, for a plant with a
    vehicle: what it does not give follows from what it gives (the input speed from the output
    speed through the gear's ratio), and at rest when it gives neither (not the node's
    default input speed of 150 rad/s, which rolls a car at 3.5 m/s with its brake on).

    Raises
    ------
    ConfigError
        Where the input and output speeds given contradict the ratio of a gear that fixes it
        (by more than :data:`SPEED_RATIO_TOLERANCE`), naming both.
    """
    if plant.vehicle is None:
        return initial
    out = dict(initial)
    w_in = out.get("input_speed", node.get("initial_input_speed"))
    w_out = out.get("output_speed", node.get("initial_output_speed"))
    from .suite_offline import NODE_DEFAULTS
    gear = out.get("gear", node.get("initial_gear", NODE_DEFAULTS["initial_gear"]))
    ratio = plant.gearbox.ratio(gear) if gear in plant.gearbox.gears else None
    if w_in is None and w_out is None:
        out["input_speed"] = 0.0            # at rest
        if ratio is None:
            out["output_speed"] = 0.0
    elif w_in is None:
        out["input_speed"] = float(w_out) * ratio if ratio is not None else 0.0
    elif w_out is not None and ratio is not None:
        w_in, w_out = float(w_in), float(w_out)
        if abs(w_in - w_out * ratio) > SPEED_RATIO_TOLERANCE * max(abs(w_in), 1.0):
            raise ConfigError(f"{where}: input_speed {w_in:g} and output_speed {w_out:g} "
                              f"[rad/s] contradict each other in gear {gear} (ratio "
                              f"{ratio:.4g}: {w_out * ratio:.4g} expected); give one of them")
    return out


def parse_controller(ctl, where):
    """``(kind, value)`` of a ``controller`` mapping (one of :data:`CONTROLLER_KINDS`)."""
    if not isinstance(ctl, dict) or len(ctl) != 1 or next(iter(ctl)) not in CONTROLLER_KINDS:
        raise ConfigError(f"{where}: {ctl!r}: give exactly one of "
                          f"{', '.join(CONTROLLER_KINDS)}")
    (kind, value), = ctl.items()
    if kind == "command" and (not isinstance(value, list) or not value or
                              not all(isinstance(v, str) for v in value)):
        raise ConfigError(f"{where}.command: {value!r}: a command line as a list of strings")
    if kind != "command" and (not isinstance(value, str) or not value):
        raise ConfigError(f"{where}.{kind}: {value!r}: expected a name")
    if kind == "python" and ":" not in value:
        raise ConfigError(f"{where}.python: {value!r}: expected module:Class")
    if kind == "example":
        if not config_path("params", value, "shift_controller.yaml").is_file():
            raise ConfigError(f"{where}.example: {value!r}: no parameter set config/params/"
                              f"{value}/shift_controller.yaml")
    return kind, value


def suite_from_dict(data, base_dir=None, require_expectations=True):
    """A :class:`Suite` from the file's mapping (see :func:`load_suite`); `base_dir`: where
    a case's ``replay`` bag is looked for when its path is relative (the suite file's
    directory)."""
    if not isinstance(data, dict):
        raise ConfigError("expected a mapping")
    unknown = set(data) - set(SUITE_KEYS)
    if unknown:
        raise ConfigError(f"unknown key {sorted(unknown)[0]!r} (allowed: {', '.join(SUITE_KEYS)})")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"name: {name!r}: a suite needs a name")
    plant = data.get("plant")
    if not isinstance(plant, str):
        raise ConfigError(f"plant: {plant!r}: a gearbox or powertrain file, or a bundled name")
    try:
        powertrain = load_powertrain(plant)
    except ConfigError as exc:
        raise ConfigError(f"plant: {exc}") from None
    node = data.get("node", {})
    if not isinstance(node, dict):
        raise ConfigError(f"node: expected a mapping of gearbox_sim parameters, got {node!r}")
    kind, value = parse_controller(data.get("controller"), "controller")
    mode = data.get("mode", "lockstep")
    if mode not in MODES:
        raise ConfigError(f"mode: {mode!r}: expected lockstep or realtime")
    delay = data.get("lockstep_delay_ticks", 1)
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 1:
        raise ConfigError(f"lockstep_delay_ticks: {delay!r}: an integer >= 1 (the reply to "
                          f"state k is applied at tick k + delay)")
    start_timeout = number(data.get("start_timeout", 60.0), "start_timeout")
    if not start_timeout > 0.0:
        raise ConfigError(f"start_timeout: {start_timeout:g} must be > 0 [s]")
    offline = data.get("offline", False)
    if not isinstance(offline, bool):
        raise ConfigError(f"offline: {offline!r}: expected true or false")
    compose = data.get("compose", True)
    if not isinstance(compose, bool):
        raise ConfigError(f"compose: {compose!r}: expected true or false")
    allow_rejected = data.get("allow_rejected_commands", False)
    if not isinstance(allow_rejected, bool):
        raise ConfigError(f"allow_rejected_commands: {allow_rejected!r}: expected true or false")
    extra = _controller_params(data.get("controller_params", {}), kind, value)
    cases = data.get("cases")
    if not isinstance(cases, list) or not cases:
        raise ConfigError("cases: a suite needs a list of cases")
    parsed, names = [], set()
    for k, c in enumerate(cases):
        parsed.append(_case(c, k, powertrain, names, base_dir, require_expectations))
        parsed[-1].initial = initial_speeds(parsed[-1].initial, powertrain, node,
                                            f"cases[{k}].initial")
        written = [e.spec.get("never") for e in parsed[-1].expect if e.kind == "never"]
        if not allow_rejected and "command_rejected" not in written:   # built in: every case
            parsed[-1].expect.append(_expectation(dict(BUILT_IN), f"cases[{k}].built_in", 0,
                                                  powertrain.gearbox))
        names.add(parsed[-1].name)
    return Suite(name=name, plant=plant, powertrain=powertrain, node=dict(node),
                 controller=(kind, value), mode=mode, cases=parsed,
                 lockstep_delay_ticks=delay, offline=offline, start_timeout=start_timeout,
                 controller_params=extra, compose=compose)


def _controller_params(extra, kind, value):
    """A suite's ``controller_params``: parameters of the example controller over its set's
    (each a number the set has: a calibration's variant without a set of its own)."""
    if not isinstance(extra, dict):
        raise ConfigError(f"controller_params: {extra!r}: expected a mapping of the example "
                          f"controller's parameters")
    if extra and kind != "example":
        raise ConfigError(f"controller_params: given for a {kind} controller; they are the "
                          f"example controller's (set yours in its command or class)")
    if not extra:
        return {}
    from .suite_offline import example_values
    known = example_values(value)
    for name, v in extra.items():
        if name not in known:
            raise ConfigError(f"controller_params.{name}: not a parameter of the example "
                              f"controller (config/params/shift_controller.yaml lists them)")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v:
            raise ConfigError(f"controller_params.{name}: {v!r}: expected a number")
    return {k: float(v) for k, v in extra.items()}
