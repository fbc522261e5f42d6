"""A falsification search file: the plant, the controller, the requirements, the inputs a
search may choose and the optimiser (docs/falsify.md).

```yaml
name: car_at
plant: zf_8hp70_car
controller: {example: zf_8hp70_car}       # any kind the test bench takes
duration: 30.0                            # [s] of each drive
initial: {gear: 1, engine_speed: 78.5}     # a case's initial values
requirements:
  - {stl: "G[0,20](vehicle_speed < 40)", name: AT1}
inputs:
  pedal: {points: 7, min: 0.0, max: 1.0}                  # piecewise constant, 7 values
  brake: {points: 3, min: 0.0, max: 0.3, min_spacing: 5.0} # jumps at least 5 s apart
  grade: {min: -0.05, max: 0.08}
optimizer: {kind: cmaes}                 # cmaes, tpe or random
budget: 300
```

A search's point is a vector in the unit cube, one coordinate a dimension
(:attr:`Search.dimensions`); :meth:`Search.case` makes the drive of a point as a test
bench case (initial values, steps, the requirements as its expectations).
"""
import math
from dataclasses import dataclass, field

from ..model.validate import ConfigError, load_yaml_file, mapping, number
from ..testbench.suite_file import parse_controller, suite_from_dict

KINDS = ("cmaes", "tpe", "random")
SIGNALS = ("pedal", "brake")
SHAPES = ("piecewise_constant", "piecewise_linear")
GRID_S = 0.01          # [s] the bench applies steps at 10 ms boundaries
LINEAR_STEP_S = 0.05   # [s] a piecewise-linear signal as steps this far apart
TOP_KEYS = ("name", "plant", "controller", "node", "controller_params", "duration", "initial",
            "requirements", "inputs", "optimizer", "budget", "batch", "lockstep_delay_ticks")


@dataclass
class Dimension:
    """One coordinate of a point: what it sets, its range (a category's: the choices)."""

    name: str
    lo: float = 0.0
    hi: float = 1.0
    choices: tuple = ()

    def value(self, u):
        """The input's value at unit coordinate `u` (0..1)."""
        u = min(1.0, max(0.0, float(u)))
        if self.choices:
            return self.choices[min(len(self.choices) - 1, int(u * len(self.choices)))]
        return self.lo + u * (self.hi - self.lo)


@dataclass
class Signal:
    """A driver's input over the drive: ``points`` values at uniform times, or at free jump
    times at least ``min_spacing`` apart; held (constant) or ramped (linear) between them."""

    name: str
    points: int
    lo: float
    hi: float
    shape: str = "piecewise_constant"
    min_spacing: float = 0.0

    @property
    def free_times(self):
        return self.min_spacing > 0.0 and self.points > 1


@dataclass
class Search:
    """A search file, checked (see the module's docstring)."""

    name: str
    suite: dict                      # the suite's keys but its cases (plant, controller, ...)
    duration: float
    initial: dict
    requirements: list               # the expectations' mappings, each with a name
    signals: list = field(default_factory=list)
    constants: dict = field(default_factory=dict)   # grade, atf_temperature -> Dimension
    fault: dict = None               # choice (a Dimension, or None: one fault), alternatives:
    #                                  each a kind, target, value, at (numbers or Dimensions)
    controller_params: dict = field(default_factory=dict)   # name -> Dimension
    optimizer: dict = field(default_factory=dict)
    budget: int = 300
    batch: int = 8
    path: str = ""

    @property
    def dimensions(self):
        """Every coordinate of a point, in order."""
        out = []
        for s in self.signals:
            out += [Dimension(f"{s.name}_{k}", s.lo, s.hi) for k in range(s.points)]
            if s.free_times:
                out += [Dimension(f"{s.name}_gap_{k}") for k in range(1, s.points)]
        out += list(self.constants.values())
        if self.fault is not None:
            if self.fault["choice"] is not None:
                out.append(self.fault["choice"])
            out += [d for f in self.fault["alternatives"]
                    for d in (f["target"], f["value"], f["at"]) if isinstance(d, Dimension)]
        out += list(self.controller_params.values())
        return out

    @property
    def requirement_names(self):
        return [r["name"] for r in self.requirements]

    def inputs(self, x):
        """{dimension name: the input's value} of point `x` (unit coordinates)."""
        return {d.name: d.value(u) for d, u in zip(self.dimensions, x)}

    def signal_steps(self, values):
        """{time [s]: {signal: value}} of the driver's signals, times on the 10 ms grid."""
        changes = {}
        for s in self.signals:
            times = self._times(s, values)
            levels = [values[f"{s.name}_{k}"] for k in range(s.points)]
            if s.shape == "piecewise_linear":
                times, levels = _ramped(times, levels, self.duration)
            for t, v in zip(times, levels):
                changes.setdefault(_grid(t), {})[s.name] = v
        return changes

    def _times(self, s, values):
        if not s.free_times:
            return [k * self.duration / s.points for k in range(s.points)]
        slack = self.duration - (s.points - 1) * s.min_spacing
        t, out = 0.0, [0.0]
        for k in range(1, s.points):
            t += s.min_spacing + values[f"{s.name}_gap_{k}"] * slack / (s.points - 1)
            out.append(t)
        return out

    def case(self, x, name="drive"):
        """The drive of point `x` as a suite case's mapping (initial, duration, steps, the
        requirements as its expectations) and the example controller's parameters."""
        values = self.inputs(x)
        initial = dict(self.initial)
        if "atf_temperature" in self.constants:
            initial["atf_temperature"] = values["atf_temperature"]
        changes = self.signal_steps(values)
        if "grade" in self.constants:
            changes.setdefault(0.0, {})["grade"] = values["grade"]
        fault_at = None
        if self.fault is not None:
            choice = self.fault["choice"]
            f = self.fault["alternatives"][values[choice.name] if choice is not None else 0]
            fault = {"kind": f["kind"]}
            for key in ("target", "value"):
                if f.get(key) is not None:
                    fault[key] = values[f[key].name] if isinstance(f[key], Dimension) else f[key]
            if f.get("for") is not None:
                fault["for"] = f["for"]
            fault_at = _grid(values[f["at"].name] if isinstance(f["at"], Dimension) else f["at"])
            changes.setdefault(fault_at, {})
        times = sorted(t for t in changes if t < self.duration)
        steps = []
        for k, t in enumerate(times):   # a step an action, the last of a time waits
            here = [{key: v} for key, v in changes[t].items()]
            if t == fault_at:
                here.append({"fault": fault})
            if k + 1 < len(times):
                here[-1]["wait"] = round(times[k + 1] - t, 6)
            steps += here
        case = {"name": name, "duration": self.duration, "initial": initial,
                "steps": steps, "expect": [dict(r) for r in self.requirements]}
        params = {k: values[d.name] for k, d in self.controller_params.items()}
        return case, params

    def suite_of(self, cases, params):
        """A test suite's mapping of `cases` (from :meth:`case`) with the search's plant,
        controller and node."""
        out = dict(self.suite)
        if params:
            out["controller_params"] = {**out.get("controller_params", {}), **params}
        out["cases"] = cases
        return out


def _grid(t):
    return round(round(float(t) / GRID_S) * GRID_S, 6)


def _ramped(times, levels, duration):
    """A piecewise-linear signal through (times, levels) as steps LINEAR_STEP_S apart."""
    out_t, out_v = [], []
    n = int(round(duration / LINEAR_STEP_S))
    for k in range(n):
        t = k * LINEAR_STEP_S
        j = max(i for i, ti in enumerate(times) if ti <= t + 1e-12)
        if j + 1 < len(times):
            a = (t - times[j]) / (times[j + 1] - times[j])
            v = levels[j] + a * (levels[j + 1] - levels[j])
        else:
            v = levels[j]
        out_t.append(t)
        out_v.append(v)
    return out_t, out_v


def _range(value, where, lo=-math.inf, hi=math.inf):
    """A ``{min, max}`` range as (lo, hi)."""
    d = mapping(value, where, required=("min", "max"))
    a, b = number(d["min"], f"{where}.min"), number(d["max"], f"{where}.max")
    if not lo <= a <= b <= hi:
        raise ConfigError(f"{where}: [{a:g}, {b:g}] must be an interval within "
                          f"[{lo:g}, {hi:g}], min <= max")
    return a, b


def _signal(name, value, duration, where):
    d = mapping(value, where, required=("points", "min", "max"),
                optional=("shape", "min_spacing"))
    points = d["points"]
    if isinstance(points, bool) or not isinstance(points, int) or not 1 <= points <= 100:
        raise ConfigError(f"{where}.points: {points!r}: expected a whole number 1..100")
    lo, hi = _range({"min": d["min"], "max": d["max"]}, where, 0.0, 1.0)
    shape = d.get("shape", "piecewise_constant")
    if shape not in SHAPES:
        raise ConfigError(f"{where}.shape: {shape!r}: expected one of {', '.join(SHAPES)}")
    spacing = number(d.get("min_spacing", 0.0), f"{where}.min_spacing")
    if spacing < 0.0 or (points - 1) * spacing > duration:
        raise ConfigError(f"{where}.min_spacing: {spacing:g} s: {points} points at least that "
                          f"far apart do not fit in the drive's {duration:g} s")
    return Signal(name, points, lo, hi, shape, spacing)


def _fault(value, duration, where, prefix):
    """One fault the search may inject: its kind; its target, value and onset each fixed or
    a dimension (``<prefix>target``, ``<prefix>value``, ``<prefix>at``)."""
    f = mapping(value, where, required=("kind", "at"), optional=("target", "value", "for"))
    out = {"kind": f["kind"], "for": f.get("for")}
    target = f.get("target")
    out["target"] = Dimension(f"{prefix}target", choices=tuple(target)) \
        if isinstance(target, list) else target
    v = f.get("value")
    out["value"] = Dimension(f"{prefix}value", *_range(v, f"{where}.value")) \
        if isinstance(v, dict) else v
    at = f["at"]
    out["at"] = Dimension(f"{prefix}at", *_range(at, f"{where}.at", 0.0, duration)) \
        if isinstance(at, dict) else number(at, f"{where}.at")
    return out


def search_from_dict(data, path=""):
    """A :class:`Search` from the file's mapping.

    Raises
    ------
    ConfigError
        Naming the field and the value.
    """
    d = mapping(data, "search", required=("plant", "controller", "duration", "requirements",
                                          "inputs"), optional=TOP_KEYS)
    duration = number(d["duration"], "duration")
    if not 0.0 < duration <= 3600.0:
        raise ConfigError(f"duration: {duration:g}: expected (0, 3600] s")
    parse_controller(d["controller"], "controller")
    reqs = d["requirements"]
    if not isinstance(reqs, list) or not reqs:
        raise ConfigError("requirements: expected a list of expectations (stl: ..., always: "
                          "...), each with a name")
    names = set()
    for k, r in enumerate(reqs):
        if not isinstance(r, dict) or not isinstance(r.get("name"), str) or not r["name"]:
            raise ConfigError(f"requirements[{k}]: {r!r}: each requirement needs a name")
        if r["name"] in names:
            raise ConfigError(f"requirements[{k}].name: {r['name']!r} is given twice")
        names.add(r["name"])
    inputs = mapping(d["inputs"], "inputs",
                     optional=(*SIGNALS, "grade", "atf_temperature", "fault", "controller"))
    signals = [_signal(n, inputs[n], duration, f"inputs.{n}") for n in SIGNALS if n in inputs]
    constants = {}
    if "grade" in inputs:
        constants["grade"] = Dimension("grade", *_range(inputs["grade"], "inputs.grade", -1, 1))
    if "atf_temperature" in inputs:
        constants["atf_temperature"] = Dimension(
            "atf_temperature", *_range(inputs["atf_temperature"], "inputs.atf_temperature",
                                       -60.0, 200.0))
    fault = None
    if "fault" in inputs:
        given = inputs["fault"]
        if isinstance(given, list):   # alternatives: the search chooses one, then its own
            if not given:
                raise ConfigError("inputs.fault: an empty list; give a fault or a list of them")
            fault = {"choice": Dimension("fault_choice", choices=tuple(range(len(given)))),
                     "alternatives": [_fault(f, duration, f"inputs.fault[{k}]", f"fault{k}_")
                                      for k, f in enumerate(given)]}
        else:
            fault = {"choice": None, "alternatives": [_fault(given, duration, "inputs.fault",
                                                             "fault_")]}
    params = {}
    for name, value in (inputs.get("controller") or {}).items():
        params[name] = Dimension(f"controller.{name}",
                                 *_range(value, f"inputs.controller.{name}"))
    opt = mapping(d.get("optimizer", {"kind": "cmaes"}), "optimizer",
                  optional=("kind", "sigma", "population", "startup"))
    if opt.get("kind", "cmaes") not in KINDS:
        raise ConfigError(f"optimizer.kind: {opt.get('kind')!r}: expected one of "
                          f"{', '.join(KINDS)}")
    budget, batch = d.get("budget", 300), d.get("batch", 8)
    for key, v in (("budget", budget), ("batch", batch)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{key}: {v!r}: expected a whole number >= 1")
    suite = {k: d[k] for k in ("plant", "controller", "node", "controller_params",
                               "lockstep_delay_ticks") if k in d}
    suite["name"] = d.get("name", "falsify")
    search = Search(name=d.get("name", "falsify"), suite=suite, duration=duration,
                    initial=dict(d.get("initial") or {}), requirements=[dict(r) for r in reqs],
                    signals=signals, constants=constants, fault=fault,
                    controller_params=params, optimizer={"kind": "cmaes", **opt},
                    budget=budget, batch=batch, path=str(path))
    if not search.dimensions:
        raise ConfigError("inputs: nothing for the search to choose (pedal, brake, grade, "
                          "atf_temperature, fault, controller)")
    # the drive of the cube's centre (with each fault of a list) must make a suite the bench
    # takes: every field, fault and requirement is checked here, named by its place in the file
    dims = search.dimensions
    choices = len(fault["alternatives"]) if fault is not None and fault["choice"] else 1
    for k in range(choices):
        x = [(k + 0.5) / choices if d.name == "fault_choice" else 0.5 for d in dims]
        case, params = search.case(x)
        try:
            suite_from_dict(search.suite_of([case], params))
        except ConfigError as exc:
            where = f"inputs.fault[{k}]" if choices > 1 else "inputs.fault"
            raise ConfigError(str(exc).replace("cases[0].expect", "requirements")
                              .replace(f"cases[0].steps[{_fault_step(case)}].fault", where)
                              .replace("cases[0].", "")) from None
    return search


def _fault_step(case):
    """The index of the fault's step in a drive's steps (-1: none)."""
    return next((k for k, s in enumerate(case["steps"]) if "fault" in s), -1)


def load_search(path):
    """Read and check a search file; a :class:`Search`."""
    return load_yaml_file(path, "search", lambda data: search_from_dict(data, path))
