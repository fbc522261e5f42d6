"""One case of a sweep, run where a Dask worker runs it: build the plant from the case's
mappings, run it (closed loop with a controller, or a pressure-profile scenario), score each
shift against the limits. No ROS: a worker needs the model and control packages only.

A controller class of the user's (``case.controller: module:Class``) is built as
``Class(gearbox, params)`` (the gearbox, and the ``params`` mapping of the case with the
``controller.`` factors applied) and driven like the example controller:

- ``request(gear)``: a gear request at the current state;
- ``on_state(t, gear, input_speed, output_speed, slips, locked, **plant) -> pressures``: the
  pressures [Pa] of every element after the state at `t` [s], or None to keep the last ones
  (`gear` None in a shift; `plant`: ``vehicle_speed``, ``pedal``, ``engine_torque`` with a
  vehicle and an engine);
- optional ``torque_reduction`` [N*m]: asked of the engine after each answer.
"""
import math
import time
import traceback

import numpy as np

from ..control.controller_class import ControllerClassError
from ..control.controller_class import make_controller as build_controller
from ..control.shift_plan import ShiftParams
from ..control.shift_quality import METRICS as SHIFT_METRICS
from ..control.shift_quality import WHERE_APPLICABLE, shift_reports
from ..model.faults import fault_from_dict
from ..model.modes import ModeTable
from ..model.powertrain import powertrain_from_dict
from ..model.powertrain_sim import PowertrainSimulator
from ..model.run_csv import csv_columns
from ..model.validate import ConfigError

RESULT_METRICS = SHIFT_METRICS   # every ShiftQuality metric, a column each


class CaseError(RuntimeError):
    """A case that cannot be scored: a non-finite state, a controller that failed."""


def make_controller(spec, gearbox, params):
    """The controller of a case (:func:`~pgbox_sim.control.controller_class.make_controller`),
    its errors a :class:`CaseError`."""
    try:
        return build_controller(spec, gearbox, params)
    except ControllerClassError as exc:
        raise CaseError(str(exc)) from None


def _requests(case, gearbox):
    """(initial gear, [(time, gear)]) of a closed-loop case."""
    if case["shift"] is not None:
        parts = str(case["shift"]).split("->")
        gears = [gearbox.gear_by_label(x) for x in parts]
        if len(parts) != 2 or None in gears:
            raise CaseError(f"case.shift: {case['shift']!r} is not a shift between two gears "
                            f"of {gearbox.name} (such as \"3->4\")")
        a, b = gears
        first = case["initial_gear"] if case["initial_gear"] is not None else a
        return first, [(float(case["request_time"]), b)]
    reqs = [(float(t), int(g)) for t, g in case["requests"]]
    first = case["initial_gear"]
    if first is None:
        raise CaseError("case.initial_gear: a request script needs the gear to start in")
    return first, reqs


def run_closed_loop_case(spec):
    """Run a closed-loop case: ``(stream, requests [(t, from, to)], gearbox)``."""
    case = spec["case"]
    pt = powertrain_from_dict({**spec["box"], **spec["sections"]})
    gb = pt.gearbox
    first, script = _requests(case, gb)
    ctl = make_controller(case["controller"], gb, spec["params"])
    # a case visits a few modes: each built when first entered, not all 2**n at the start
    sim = PowertrainSimulator(pt, float(case["dt"]),
                              modes=ModeTable(gb, float(case["dt"]), eager=False))
    free = gb.free_direction
    hold = float(spec["params"].get("holding_pressure", ShiftParams.holding_pressure))
    setpoints = [hold if i in gb.gears[first] and not free[i] else 0.0
                 for i in range(gb.n_clutches)]
    if pt.engine is not None:
        sim.set_inputs(pedal=float(case["pedal"]))
    engine = case["engine_speed"]
    sim.reset(first, float(case["input_speed"]), setpoints=setpoints,
              engine_speed=float(engine) if engine is not None and pt.converter else None,
              load_torque=float(case["load_torque"]))
    if case.get("fault"):
        try:
            sim.faults.inject(fault_from_dict(case["fault"], pt, "case.fault"), 0.0)
        except ConfigError as exc:
            raise CaseError(str(exc)) from None
    load = None if pt.vehicle is not None else float(case["load_torque"])
    i_in, i_out = gb.input_index, gb.output_index
    plant = pt.has_parts and pt.vehicle is not None and pt.engine is not None
    every = int(case["every"])
    n = int(round(float(case["duration"]) / sim.dt))
    pending = sorted(script)
    feel = pt.vehicle is not None   # the body's acceleration, for the shift-feel metrics

    def state_row():
        row = sim.sim.row()
        if feel:
            row += [sim.acceleration, sim.driveline_outputs()[1]]
        return row
    requests, rows = [], [state_row()]
    pressures = setpoints
    for k in range(n):
        if k % every == 0:
            w = sim.speeds
            extra = dict(vehicle_speed=sim.vehicle_speed, pedal=sim.pedal,
                         engine_torque=sim.input_torque) if plant else {}
            while pending and pending[0][0] <= sim.t + 1e-12:
                _, gear = pending.pop(0)
                ctl.on_state(sim.t, sim.gear, w[i_in], w[i_out], sim.slips, sim.locked, **extra)
                requests.append((sim.t, sim.gear, gear))
                ctl.request(gear)
            p = ctl.on_state(sim.t, sim.gear, w[i_in], w[i_out], sim.slips, sim.locked, **extra)
            if p is not None:
                pressures = list(p)
            if plant and hasattr(ctl, "torque_reduction"):
                sim.set_inputs(torque_reduction=ctl.torque_reduction)
        sim.step(pressures, None, load)
        row = state_row()
        if not all(map(math.isfinite, row[:len(row) - feel])):   # (no driveline: NaN torque)
            raise CaseError(f"non-finite state at t = {sim.t:.4f} s")
        rows.append(row)
    data = np.array(rows)
    names = csv_columns(gb) + (["vehicle_acceleration", "half_shaft_torque"] if feel else [])
    stream = {c: data[:, j] for j, c in enumerate(names)}
    return stream, requests, gb


def run_scenario_case(spec):
    """Run a pressure-profile scenario case on the case's gearbox (its shifts found from the
    stream): ``(stream, requests, gearbox)``."""
    from ..model.run import run_scenario
    from ..model.scenario import load_scenario
    pt = powertrain_from_dict({**spec["box"], **spec["sections"]})
    result = run_scenario(load_scenario(spec["case"]["scenario"], gearbox=pt.gearbox))
    stream = result.as_columns()
    if not np.all(np.isfinite(result.data)):
        raise CaseError("non-finite state in the scenario's run")
    return stream, None, pt.gearbox


def score(report, limits, clutches):
    """One result row of a shift: its metrics, and the names of the limits it fails."""
    row = {"from_gear": -128 if report.from_gear is None else int(report.from_gear),
           "to_gear": int(report.to_gear), "request_time": float(report.request_time),
           "completed": report.completed}
    for m in RESULT_METRICS:
        row[m] = float(getattr(report, m))
    energy = {f"energy_{c}": float(report.clutch_energy.get(c, 0.0)) for c in clutches}
    row.update(energy)
    row["energy_total"] = float(sum(energy.values()))
    failing = [] if report.completed else ["completed"]
    for metric, limit in limits.items():
        value = row.get(metric, math.nan)
        if value != value and metric in WHERE_APPLICABLE:   # does not apply to this shift
            continue
        if not math.isfinite(value) or ("max" in limit and value > limit["max"]) or \
                ("min" in limit and value < limit["min"]):
            failing.append(metric)
    row["failing"] = ",".join(dict.fromkeys(failing))
    row["passed"] = not failing
    return row


def error_row(spec, message):
    """The row of a case that could not be scored (its key, factors and the message)."""
    return {"key": spec["key"], **spec["factors"], "shift": 0, "status": "error",
            "passed": False, "completed": False, "failing": "error", "error": message}


def run_case(spec):
    """Run one case and score it; never raises: a case that fails is a row with its error.

    Parameters
    ----------
    spec : dict
        :func:`~pgbox_sim.sweeps.sweep_file.case_input` of the case, with ``key``.

    Returns
    -------
    list of dict
        One row per shift (``shift`` 0, 1, ..): ``key``, the factors, ``status`` (ok,
        failed: a shift not completed or a limit missed, error), ``error``, the metrics, the
        failing limits by name, ``seconds`` (the case's run time).
    """
    t0 = time.perf_counter()
    base = {"key": spec["key"], **spec["factors"]}
    try:
        if spec["case"]["kind"] == "scenario":
            stream, requests, gb = run_scenario_case(spec)
        else:
            stream, requests, gb = run_closed_loop_case(spec)
        reports = shift_reports(stream, gb, requests)
        if not reports:
            raise CaseError("no shift in the run")
        rows = []
        for k, report in enumerate(reports):
            row = {**base, "shift": k, **score(report, spec["limits"], gb.clutch_names)}
            row.update(status="ok" if row["passed"] else "failed", error="")
            rows.append(row)
    except Exception as exc:  # noqa: BLE001 - any failure of a case is its result
        where = traceback.extract_tb(exc.__traceback__)[-1]
        rows = [error_row(spec, f"{type(exc).__name__}: {exc} "
                                f"({where.filename.rsplit('/', 1)[-1]}:{where.lineno})")]
    took = time.perf_counter() - t0
    for row in rows:
        row["seconds"] = took
    return rows
