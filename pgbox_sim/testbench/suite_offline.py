"""A test case run without ROS: the plant of the suite and the controller as a Python object
in one loop, in lockstep (the controller's reply to state k is applied at tick
k + ``lockstep_delay_ticks``), deterministic to the last digit.

The controller is the example one (``controller: {example: PARAMS}``, the class
:class:`~pgbox_sim.control.shift_control.ShiftController` with the parameter set
``config/params/PARAMS/shift_controller.yaml`` over the defaults) or a class of the user's
(``controller: {python: module:Class}``), built and driven as a sweep's
(:mod:`~pgbox_sim.sweeps.sweep_case`): ``request(gear)``, ``on_state(...) -> pressures``, and
optionally ``torque_reduction``, ``phase`` and an ``on_event`` callback it calls with shift
events (``ShiftEvent``: ``t, kind, from_gear, to_gear, message``).
"""
import collections
import copy
import functools
import math
from pathlib import Path

import yaml

from ..control.demo_script import ScriptRunner
from ..control.diagnosis import DIAGNOSIS_PREFIX, DiagnosisParams
from ..control.shift_plan import ShiftParams
from ..control.shift_quality import shift_reports
from ..control.shift_schedule import load_schedule, schedule_path
from ..control.temperature import temperature_params
from ..model.config_files import config_path
from ..model.fault_injection import Deliveries
from ..model.modes import ModeTable
from ..model.powertrain_sim import PowertrainSimulator
from ..model.validate import ABSOLUTE_ZERO, ConfigError
from .case_record import CaseRecord, NonFiniteState
from ..node.commands import CommandError
from ..node.commands import torque_reduction as check_reduction
from .controller_contract import ContractError, PressureReply, check_class, event_fields
from .rejections import Rejections

#: The node's defaults for what a case does not set (gearbox_sim's parameters).
NODE_DEFAULTS = {"rate_hz": 1000.0, "initial_gear": 3, "initial_input_speed": 150.0,
                 "initial_engine_speed": -1.0, "initial_brake": 0.0,
                 "initial_atf_temperature": -1000.0,
                 "initial_output_speed": 0.0, "holding_pressure": 1.0e6, "load_torque": 4000.0}


class CaseRunError(RuntimeError):
    """A case that could not run (an error, not a failure)."""


def example_values(name, overrides=None):
    """The example controller's parameters of set `name` (``config/params/NAME/
    shift_controller.yaml`` over the defaults, a suite's ``controller_params`` over both), as
    the node would have them."""
    base = _parameters(config_path("params", "shift_controller.yaml"))
    path = config_path("params", name, "shift_controller.yaml")
    if not path.is_file():
        raise ConfigError(f"controller.example: {name!r}: no config/params/{name}/"
                          f"shift_controller.yaml")
    return {**base, **_parameters(path), **(overrides or {})}


def _parameters(path):
    """The ``ros__parameters`` of a node's parameter file, read once a process for each
    version of the file (its modification time and size): every case of a suite asks."""
    stat = path.stat()   # (a copy: the values may be lists)
    return copy.deepcopy(dict(_read_parameters(str(path), stat.st_mtime_ns, stat.st_size)))


@functools.lru_cache(maxsize=32)
def _read_parameters(path, mtime_ns, size):
    data = yaml.safe_load(Path(path).read_text()) or {}
    return tuple(next(iter(data.values()), {}).get("ros__parameters", {}).items())


def example_params(name, overrides=None):
    """(ShiftParams, schedule or None) of the example controller's parameter set `name`."""
    return _shift_params(example_values(name, overrides))


def _shift_params(values):
    """(ShiftParams, schedule or None) of the example controller's parameter `values`."""
    spec = values.get("shift_schedule", "")
    fields = set(ShiftParams.__dataclass_fields__)
    params = ShiftParams(**{k: float(v) for k, v in values.items() if k in fields})
    return params, (load_schedule(schedule_path(spec)) if spec else None)


def _diagnosis_params(values):
    """The DiagnosisParams of the example controller's parameter `values` (its
    ``diagnosis_*`` parameters over the defaults)."""
    return DiagnosisParams(**{f: float(values[DIAGNOSIS_PREFIX + f])
                              for f in DiagnosisParams.__dataclass_fields__
                              if DIAGNOSIS_PREFIX + f in values})


def controller_label(suite):
    """How messages name the suite's controller: ``controller.python my_tcu:RampShift``."""
    kind, value = suite.controller
    return f"controller {type(value).__name__}" if kind == "object" else \
        f"controller.{kind} {value}"


def make_controller(suite, on_event):
    """The controller under test, for an offline run."""
    kind, value = suite.controller
    gb = suite.powertrain.gearbox
    if kind == "example":
        from ..control.shift_control import ShiftController
        values = example_values(value, suite.controller_params)   # the set read once
        params, schedule = _shift_params(values)
        return ShiftController(gb, params, on_event=on_event, schedule=schedule,
                               diagnosis=_diagnosis_params(values),
                               temperature=temperature_params(values))
    if kind in ("python", "object"):   # a class named in the suite, or an object (the API)
        from ..control.controller_class import ControllerClassError, make_controller as build
        try:
            if kind == "python":
                search = [Path(suite.path).parent] if suite.path else []
                ctl = build(value, gb, {}, field="controller.python",
                            search=[*search, Path.cwd()])
            else:
                ctl = value
            check_class(ctl, controller_label(suite))
        except (ControllerClassError, ContractError) as exc:
            raise CaseRunError(str(exc)) from None
        ctl.on_event = on_event   # the function it calls with its events (docs/testing.md)
        return ctl
    raise CaseRunError(f"controller.{kind}: runs as a ROS 2 node; this runner takes example "
                       f"and python controllers")


def tick_script(runner, step_times, t, input_speed, output_speed, vehicle_speed, gear):
    """The script's actions for the state at `t` [s] (:class:`ScriptRunner.tick`), noting in
    `step_times` when each step was applied (a request: when it was sent)."""
    before = runner.index
    actions = runner.tick(t, input_speed, output_speed, vehicle_speed, gear)
    last = runner.index if actions and actions[-1][0] == "request" else runner.index - 1
    for i in range(before, last + 1):
        if i < len(step_times) and step_times[i] is None:
            step_times[i] = t
    return actions


def _node_value(suite, case, name):
    short = name[len("initial_"):] if name.startswith("initial_") else None
    if short is not None and short in case.initial:
        return case.initial[short]
    return suite.node.get(name, NODE_DEFAULTS[name])


def run_case(suite, case):
    """Run `case` of `suite` offline; its record (see :mod:`~pgbox_sim.testbench.verdicts`).

    Raises
    ------
    CaseRunError
        If the case cannot run (a controller that cannot be built, a non-finite state).
    """
    pt = suite.powertrain
    gb = pt.gearbox
    dt = 1.0 / float(_node_value(suite, case, "rate_hz"))
    sim = PowertrainSimulator(pt, dt, modes=ModeTable(gb, dt, eager=False))
    gear = int(_node_value(suite, case, "initial_gear"))
    hold = float(_node_value(suite, case, "holding_pressure"))
    free = gb.free_direction
    setpoints = [hold if i in gb.gears[gear] and not free[i] else 0.0
                 for i in range(gb.n_clutches)]
    if pt.vehicle is not None:
        sim.set_inputs(brake=float(_node_value(suite, case, "initial_brake")))
    engine = float(_node_value(suite, case, "initial_engine_speed"))
    atf = float(_node_value(suite, case, "initial_atf_temperature"))
    free_output = gb.rigid_speed_basis(gb.gears[gear]).shape[1] > 1
    sim.reset(gear, float(_node_value(suite, case, "initial_input_speed")),
              output_speed=float(_node_value(suite, case, "initial_output_speed"))
              if free_output else None,
              engine_speed=engine if engine >= 0.0 and pt.converter else None,
              setpoints=setpoints, load_torque=float(_node_value(suite, case, "load_torque")),
              atf_temperature=atf if atf > ABSOLUTE_ZERO and pt.thermal else None)
    runner = ScriptRunner(case.steps, 0.0)
    events, requests, diagnostics = [], [], []
    quiet = -math.inf   # [s] the script acts on no state before it (quiet_until)

    def on_event(ev):
        nonlocal quiet
        t, kind, from_gear, to_gear, message, request_time, level, code = event_fields(
            ev, where)
        if kind == "fault":   # a fault code of the controller's diagnosis
            diagnostics.append((t, level or "ERROR", code, message))
            return
        events.append((t, kind, from_gear, to_gear, message))
        if kind == "accepted":
            requests.append((request_time if request_time is not None else t,
                             from_gear, to_gear))
        runner.on_status(kind, to_gear, message)
        quiet = -math.inf   # the script may act at once

    where = controller_label(suite)
    ctl = make_controller(suite, on_event)
    reply_reader = PressureReply(gb, where)
    rejections = Rejections()
    load = None if pt.vehicle is not None else float(_node_value(suite, case, "load_torque"))
    in_cmd = None
    i_in, i_out = gb.input_index, gb.output_index
    box = sim.sim   # the gearbox model: the outputs the plant passes on, read without a hop
    i_body = pt.body_index   # the body's speed, as the node's states carry it
    vehicle = pt.vehicle
    plant = pt.has_parts and pt.vehicle is not None and pt.engine is not None
    replies = collections.deque([None] * (suite.lockstep_delay_ticks - 1))
    step_times = [None] * len(case.steps)
    phases, fault_log = [], []
    deliveries = Deliveries(sim.faults)
    sensed = bool(sim.sensors) and hasattr(ctl, "on_sensors")
    atf_sensed = sim.atf_sensor is not None and hasattr(ctl, "on_atf_temperature")
    pressures = setpoints
    n = int(round(case.duration / dt))
    states = CaseRecord(sim, n + 1)

    def record_state():
        states.take()
        phases.append(str(getattr(ctl, "phase", "") or ""))
        if sim.faults.active or (fault_log and fault_log[-1][1]):
            labels = sim.faults.labels
            if not fault_log or fault_log[-1][1] != labels:
                fault_log.append((sim.t, labels))

    def set_pressures(p):
        nonlocal pressures
        if isinstance(p, dict):   # a mapping's elements change, the others keep theirs
            pressures = list(pressures)
            for i, value in p.items():
                pressures[i] = value
        else:
            pressures = list(p)

    try:
        record_state()
        for _ in range(n):
            t, w, gear = box.t, box.speeds, box.gear   # each read once a tick
            if deliveries.pending:
                deliveries.due(t)
            v = vehicle.speed(w[i_body]) if vehicle is not None else None
            # before quiet_until the script's tick returns nothing and changes nothing; a
            # status it acts on comes while it waits on the controller, ticked every state
            if t >= quiet:
                actions = tick_script(runner, step_times, t, w[i_in], w[i_out], v, gear)
                quiet = runner.quiet_until()
            else:
                actions = ()
            for kind, value in actions:
                if kind == "request":
                    ctl.request(int(value))
                elif kind == "fault":
                    sim.faults.inject(value, t)
                elif kind == "clear_faults":
                    sim.faults.clear()
                elif kind in ("pedal", "brake", "grade"):
                    deliveries.send("road_grade" if kind == "grade" else "driver_input", t,
                                    sim.set_inputs, **{kind: value})
                elif kind == "load":
                    load = value
                elif kind == "input_torque":
                    in_cmd = value
            if plant:
                reply = ctl.on_state(t, gear, w[i_in], w[i_out], box.slips, box.locked,
                                     vehicle_speed=v, pedal=sim.pedal,
                                     engine_torque=box.input_torque)
            else:
                reply = ctl.on_state(t, gear, w[i_in], w[i_out], box.slips, box.locked)
            try:
                reply = reply_reader.read(reply, t)
            except CommandError as exc:   # refused as gearbox_sim refuses it, counted
                rejections.add(t, "clutch_pressures", str(exc))
                reply = None
            reduction = getattr(ctl, "torque_reduction", None)
            if reduction is not None and not 0.0 <= reduction < math.inf:
                try:
                    check_reduction(reduction)
                except CommandError as exc:
                    rejections.add(t, "torque_reduction", str(exc))
                    reduction = None
            replies.append((reply, reduction))
            applied = replies.popleft()
            if applied is not None:
                p, reduction = applied
                if p is not None:
                    deliveries.send("clutch_pressures", t, set_pressures, p)
                if plant and reduction is not None:
                    deliveries.send("torque_reduction", t, sim.set_inputs,
                                    torque_reduction=reduction)
            sim.step(pressures, in_cmd, load)
            if sensed and sim.sensors_read:
                ctl.on_sensors(sim.t, {n: s.reading for n, s in sim.sensors.items()})
                if atf_sensed:
                    ctl.on_atf_temperature(sim.t, sim.atf_sensor.reading)
            record_state()
        record = states.columns()
    except (NonFiniteState, ContractError) as exc:
        raise CaseRunError(str(exc)) from None
    record["engine_torque"] = record["input_torque"]
    record["rejected_commands"] = rejections
    record.update(phase=phases, events=events, step_times=step_times, gearbox=gb,
                  faults=fault_log, diagnostics=diagnostics,
                  shifts=shift_reports(record, gb, requests) if requests else [])
    return record
