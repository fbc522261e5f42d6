"""Sweep files: a base case, the factors varied over it, and the pass/fail limits, expanded
into the cases of a design of experiments. No ROS here.

A sweep file (docs/sweeps.md)::

    name: upshift_friction
    gearbox: zf_8hp70                # a gearbox or powertrain file, or a bundled name
    case:                            # the base case: closed loop with a gear-request script
      kind: closed_loop              # or: scenario (a pressure-profile scenario file)
      shift: "3->4"                  # start in 3rd, ask for 4th at request_time
      request_time: 0.05             # [s]
      input_speed: 150.0             # [rad/s] at the start
      load_torque: 1500.0            # [N*m] (a box without a vehicle)
      duration: 1.5                  # [s]
      controller: pgbox_sim.control.shift_control:ShiftController   # or module:Class
      params: {fill_pressure: 1.0e5} # the controller's parameters
    factors:
      design: full_factorial         # or latin_hypercube, random (with samples, seed)
      variables:
        gearbox.friction.mu_static: [0.12, 0.14, 0.16]
        controller.torque_phase_pressure: {range: [3.0e5, 4.0e5, 3]}
        case.shift: ["2->3", "3->4"]
    limits:                          # a shift passes when every limit holds
      shift_time: {max: 0.8}         # [s]
      jerk_peak: {max: 400.0}        # [rad/s^3]

A factor's path starts with what it changes: ``gearbox.`` the gearbox file's mapping (list
items by their ``name``: ``gearbox.clutches.C.c_F``), ``powertrain.`` the powertrain file's
sections (``powertrain.hydraulics.defaults.spring_pressure``), ``controller.`` a controller
parameter, ``case.`` a field of the case, ``case.fault.`` a key of the case's fault
(``case.fault: {kind, target, value, at, for}``, docs/faults.md): ``case.fault.at`` sweeps a
fault's onset through a shift, ``case.fault.kind`` one fault against another.
"""
import copy
import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control.shift_quality import METRICS as SHIFT_METRICS
from ..model.faults import FIELDS as FAULT_FIELDS
from ..model.gearbox_file import gearbox_path
from ..model.powertrain import POWERTRAIN_SECTIONS
from ..model.validate import ConfigError, load_yaml_file, mapping, name, number, sequence

CASE_KINDS = ("closed_loop", "scenario")
DESIGNS = ("full_factorial", "latin_hypercube", "random")
TARGETS = ("gearbox", "powertrain", "controller", "case")
DEFAULT_CONTROLLER = "pgbox_sim.control.shift_control:ShiftController"
CASE_FIELDS = {"kind": None, "shift": None, "requests": None, "request_time": 0.05,
               "initial_gear": None, "input_speed": 150.0, "engine_speed": None,
               "load_torque": 1500.0, "pedal": 0.3, "duration": 1.5, "dt": 1e-3, "every": 1,
               "controller": DEFAULT_CONTROLLER, "params": None, "scenario": None,
               "fault": None}
#: Metrics a limit can name (per shift): ShiftQuality's, and each clutch's energy.
METRICS = (*SHIFT_METRICS, "energy_total")


@dataclass
class Sweep:
    """A read sweep file: see the module docstring."""

    name: str
    box: dict                     # the gearbox file's mapping
    sections: dict                # the powertrain file's sections (engine, hydraulics, ...)
    case: dict                    # the base case, every field filled in
    design: str
    variables: dict               # path -> list of values, or (low, high) for sampled designs
    samples: int = 0
    seed: int = 0
    limits: dict = field(default_factory=dict)   # metric -> {"min"/"max": value}
    base_dir: Path = Path(".")

    def cases(self):
        """The factor values of every case, in design order (list of dict path -> value)."""
        paths = list(self.variables)
        if not paths:
            return [{}]
        if self.design == "full_factorial":
            return [dict(zip(paths, combo))
                    for combo in itertools.product(*(self.variables[p] for p in paths))]
        rng = np.random.default_rng(self.seed)
        n = self.samples
        if self.design == "latin_hypercube":
            # one sample in each of n equal strata per factor, the strata paired at random
            u = (np.argsort(rng.random((len(paths), n)), axis=1) + rng.random((len(paths), n))) / n
        else:
            u = rng.random((len(paths), n))
        out = []
        for k in range(n):
            case = {}
            for j, p in enumerate(paths):
                spec = self.variables[p]
                if isinstance(spec, tuple):       # (low, high): a continuous factor
                    case[p] = float(spec[0] + u[j, k] * (spec[1] - spec[0]))
                else:                             # listed levels: one of them, evenly
                    case[p] = spec[min(int(u[j, k] * len(spec)), len(spec) - 1)]
            out.append(case)
        return out


def _levels(path, spec, design):
    where = f"factors.variables.{path}"
    if isinstance(spec, list):
        return sequence(spec, where, min_len=1)
    if isinstance(spec, dict) and "range" in spec:
        mapping(spec, where, required=("range",))
        lo, hi, n = sequence(spec["range"], f"{where}.range", min_len=3)[:3]
        if not isinstance(n, int) or n < 1:
            raise ConfigError(f"{where}.range: the count {n!r} must be an integer >= 1")
        return list(np.linspace(number(lo, f"{where}.range"), number(hi, f"{where}.range"), n))
    if isinstance(spec, dict) and ("low" in spec or "high" in spec):
        mapping(spec, where, required=("low", "high"))
        if design == "full_factorial":
            raise ConfigError(f"{where}: low/high needs a sampled design (latin_hypercube or "
                              f"random); full_factorial takes a list or a range")
        lo, hi = number(spec["low"], f"{where}.low"), number(spec["high"], f"{where}.high")
        if not hi > lo:
            raise ConfigError(f"{where}: high {hi:g} must be above low {lo:g}")
        return (lo, hi)
    raise ConfigError(f"{where}: expected a list of values, {{range: [low, high, count]}} or "
                      f"{{low: .., high: ..}}, got {spec!r}")


def _check_path(path):
    target = path.split(".", 1)[0]
    if target not in TARGETS or "." not in path:
        raise ConfigError(f"factors.variables: {path!r} must start with one of "
                          f"{', '.join(t + '.' for t in TARGETS)}")
    if target == "case" and path.split(".", 1)[1] not in CASE_FIELDS:
        rest = path.split(".", 1)[1]
        if rest.startswith("fault.") and rest.split(".", 1)[1] in FAULT_FIELDS:
            return   # a key of the case's fault: case.fault.at, case.fault.kind, ...
        raise ConfigError(f"factors.variables: {path!r}: the case has no field "
                          f"{rest!r} ({', '.join(CASE_FIELDS)}, or fault.KEY: "
                          f"{', '.join(FAULT_FIELDS)})")


def _case(data, base_dir):
    case = dict(CASE_FIELDS)
    mapping(data, "case", optional=tuple(CASE_FIELDS))
    case.update(data)
    kind = case["kind"] = case["kind"] or "closed_loop"
    if kind not in CASE_KINDS:
        raise ConfigError(f"case.kind: expected {' or '.join(CASE_KINDS)}, got {kind!r}")
    if kind == "scenario":
        if not case["scenario"]:
            raise ConfigError("case.scenario: a scenario case needs the scenario file")
        case["scenario"] = str(Path(base_dir) / case["scenario"])
    elif case["shift"] is None and case["requests"] is None:
        raise ConfigError("case: a closed-loop case needs shift (\"3->4\") or requests "
                          "([[time, gear], ...])")
    if ":" not in str(case["controller"]):
        raise ConfigError(f"case.controller: expected module:Class, got {case['controller']!r}")
    case["params"] = dict(mapping(case["params"] or {}, "case.params",
                                  optional=tuple(case["params"] or {})))
    if case["fault"] is not None:   # checked against the plant when the case runs
        case["fault"] = dict(mapping(case["fault"], "case.fault", optional=FAULT_FIELDS))
    for key in ("input_speed", "load_torque", "pedal", "request_time"):
        number(case[key], f"case.{key}")
    if not number(case["duration"], "case.duration") > 0:
        raise ConfigError(f"case.duration: {case['duration']!r} must be > 0")
    if not number(case["dt"], "case.dt") > 0:
        raise ConfigError(f"case.dt: {case['dt']!r} must be > 0")
    return case


def sweep_from_dict(data, base_dir="."):
    """A :class:`Sweep` from a loaded sweep mapping; raises ConfigError naming the field."""
    mapping(data, "sweep", required=("gearbox", "case"),
            optional=("name", "factors", "limits"))
    spec = name(data["gearbox"], "gearbox")
    box_file = gearbox_path(spec, base_dir=base_dir)
    raw = load_yaml_file(box_file, "gearbox file", lambda d: d)
    if not isinstance(raw, dict):
        raise ConfigError(f"gearbox: {spec!r} is not a gearbox or powertrain file")
    if isinstance(raw.get("gearbox"), str):   # a powertrain file: its gearbox and its sections
        box = load_yaml_file(gearbox_path(raw["gearbox"], base_dir=box_file.parent),
                             "gearbox file", lambda d: d)
        sections = {k: raw[k] for k in POWERTRAIN_SECTIONS if k in raw}
        box = {**box, "name": raw.get("name", box.get("name"))}
    else:
        box = {k: v for k, v in raw.items() if k not in POWERTRAIN_SECTIONS}
        sections = {k: raw[k] for k in POWERTRAIN_SECTIONS if k in raw}
    case = _case(data["case"], base_dir)
    factors = mapping(data.get("factors") or {}, "factors",
                      optional=("design", "variables", "samples", "seed"))
    design = factors.get("design", "full_factorial")
    if design not in DESIGNS:
        raise ConfigError(f"factors.design: expected {', '.join(DESIGNS)}, got {design!r}")
    samples = factors.get("samples", 0)
    if design != "full_factorial" and (not isinstance(samples, int) or samples < 1):
        raise ConfigError(f"factors.samples: {design} needs a number of samples >= 1, got "
                          f"{samples!r}")
    seed = factors.get("seed", 0)
    if not isinstance(seed, int):
        raise ConfigError(f"factors.seed: expected an integer, got {seed!r}")
    variables = {}
    for path, spec in mapping(factors.get("variables") or {}, "factors.variables",
                              optional=tuple(factors.get("variables") or {})).items():
        _check_path(str(path))
        variables[str(path)] = _levels(str(path), spec, design)
    limits = {}
    for metric, limit in mapping(data.get("limits") or {}, "limits",
                                 optional=tuple(data.get("limits") or {})).items():
        if metric not in METRICS and not str(metric).startswith("energy_"):
            raise ConfigError(f"limits: {metric!r} is not a metric ({', '.join(METRICS)}, "
                              f"energy_<clutch>)")
        mapping(limit, f"limits.{metric}", optional=("min", "max"))
        if not limit:
            raise ConfigError(f"limits.{metric}: give min, max or both")
        limits[str(metric)] = {k: number(v, f"limits.{metric}.{k}") for k, v in limit.items()}
    sweep = Sweep(str(data.get("name", Path(str(spec)).stem)), box, sections, case, design,
                  variables, samples, seed, limits, Path(base_dir))
    for values in sweep.cases()[:1]:   # every path must land somewhere: tried on the first
        case_input(sweep, values)
    return sweep


def load_sweep(path):
    """Read sweep file `path` (ConfigError names the file and the field)."""
    path = Path(path)
    return load_yaml_file(path, "sweep file", lambda d: sweep_from_dict(d, base_dir=path.parent))


def set_path(target, path, value, where):
    """Set dotted `path` in nested mapping `target` (in place): dict keys, list items by
    their ``name`` or by index; the last key must exist already."""
    keys = path.split(".")
    node = target
    for k, key in enumerate(keys):
        last = k == len(keys) - 1
        if isinstance(node, dict):
            if key not in node:
                raise ConfigError(f"factors.variables: {where}: no {key!r} in "
                                  f"{'.'.join(keys[:k]) or 'the file'} "
                                  f"(it has {', '.join(map(str, node))})")
            if last:
                node[key] = value
            else:
                node = node[key]
        elif isinstance(node, list):
            index = next((i for i, item in enumerate(node)
                          if isinstance(item, dict) and item.get("name") == key), None)
            if index is None and key.isdigit() and int(key) < len(node):
                index = int(key)
            if index is None:
                raise ConfigError(f"factors.variables: {where}: no item named {key!r} in "
                                  f"{'.'.join(keys[:k])}")
            if last:
                node[index] = value
            else:
                node = node[index]
        else:
            raise ConfigError(f"factors.variables: {where}: {'.'.join(keys[:k])} is a value, "
                              f"not a section")


def case_input(sweep, values):
    """The full input of one case (plain data, picklable): the gearbox and powertrain
    mappings, the case and the controller's parameters, with the factor `values` applied."""
    box, sections = copy.deepcopy(sweep.box), copy.deepcopy(sweep.sections)
    case = copy.deepcopy(sweep.case)
    params = dict(case.pop("params"))
    for path, value in values.items():
        value = value.item() if isinstance(value, np.generic) else value
        target, rest = path.split(".", 1)
        if target == "gearbox":
            set_path(box, rest, value, path)
        elif target == "powertrain":
            set_path(sections, rest, value, path)
        elif target == "controller":
            params[rest] = value
        elif rest.startswith("fault."):
            case["fault"] = dict(case["fault"] or {}, **{rest.split(".", 1)[1]: value})
        else:
            case[rest] = value
    return {"box": box, "sections": sections, "case": case, "params": params,
            "limits": sweep.limits, "factors": {p: (v.item() if isinstance(v, np.generic)
                                                    else v) for p, v in values.items()}}


def case_key(spec):
    """A hash of a case's full input (the key that makes a sweep resumable)."""
    import hashlib
    import json
    text = json.dumps({k: spec[k] for k in ("box", "sections", "case", "params", "limits")},
                      sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:20]

