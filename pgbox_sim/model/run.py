"""Offline runs of a scenario: the fixed-step simulation sampled every step."""
from dataclasses import dataclass

import numpy as np

from .modes import ModeTable
from .powertrain_sim import PowertrainSimulator
from .run_csv import csv_columns, plate_order, powertrain_columns
from .simulator import GearboxSimulator

#: From this many values on, a CSV is written by polars: its import (about 0.15 s) pays for
#: itself. Measured once on the 60 s shift cycle's 1.8 million values: polars 80 ms, Python's
#: repr 0.6 s, numpy's savetxt 0.38 s; the whole-process effect is in benchmarks/model/bench_offline.py
POLARS_MIN_VALUES = 1_000_000


@dataclass
class RunResult:
    """Samples of a run: one row per step, columns of :func:`csv_columns`, plus pressures."""

    columns: list
    data: np.ndarray  # (n_rows, n_columns)
    pressures: np.ndarray  # (n_rows, nc) [Pa]
    events: list  # (t, clutch, 'lock'|'unlock', torque, capacity)
    gearbox: object

    def column(self, name):
        """One column by its CSV name."""
        return self.data[:, self.columns.index(name)]

    def as_columns(self):
        """``{column: array}``, the form that scoring, metrics and plots take."""
        return {c: self.data[:, i] for i, c in enumerate(self.columns)}

    def write_csv(self, path):
        """Write the CSV contract (header line, one row per step); each value as the shortest
        text that reads back as the same double."""
        write_table_csv(path, self.columns, self.data)

    def write_events(self, path):
        """Write the located lock/unlock events like the reference ``*.events.csv``."""
        with open(path, "w") as f:
            f.write("t,clutch,event,torque,capacity,note\n")
            for t, clutch, kind, torque, cap in self.events:
                f.write(f"{t:.12g},{clutch},{kind},{torque:.10g},{cap:.10g},\n")


def write_table_csv(path, columns, data):
    """Write `data` (2-D float array) under the header `columns` as CSV, every value in the
    shortest form that reads back exactly (Python's ``repr`` of a float; polars writes the
    same numbers for large tables, in the same or an equivalent exponent notation)."""
    if data.size >= POLARS_MIN_VALUES:
        try:
            import polars
        except ImportError:
            polars = None
        if polars is not None:
            polars.from_numpy(data, schema=list(columns)).write_csv(path)
            return
    with open(path, "w") as f:
        f.write(",".join(columns) + "\n")
        f.writelines(",".join(map(repr, row)) + "\n" for row in data.tolist())


def run_scenario(scenario, progress=None):
    """Simulate `scenario` at its fixed step.

    Parameters
    ----------
    scenario : Scenario
    progress : callable, optional
        Called as ``progress(done_steps, total_steps)`` about every 10% of the run.

    Returns
    -------
    RunResult
    """
    if scenario.powertrain is not None and (scenario.powertrain.has_parts or scenario.faults):
        return run_powertrain(scenario, progress)
    gb = scenario.gearbox
    # offline: each mode's matrices built when the run first enters it
    sim = GearboxSimulator(gb, scenario.dt, modes=ModeTable(gb, scenario.dt, eager=False))
    n = scenario.n_steps
    times = scenario.dt * np.arange(n + 1)
    pressures = scenario.pressures.at(times)
    sim.reset(scenario.gear, scenario.input_speed, output_speed=scenario.output_speed,
              shaft_torque=scenario.shaft_torque, pressures=pressures[0].tolist(),
              input_torque=scenario.input_torque, load_torque=scenario.load_torque)
    cols = csv_columns(gb)
    data = np.empty((n + 1, len(cols)))
    sim.write_row(data[0])
    torque = scenario.input_torque_at(times)
    in_cmd = np.full(n + 1, np.nan) if torque is None else np.asarray(torque, dtype=float)
    every = max(1, n // 10)
    for start in range(1, n + 1, every):
        stop = min(n + 1, start + every)
        sim.run_rows(pressures, in_cmd, scenario.load_torque, data, start, stop)
        if progress is not None:
            progress(stop - 1, n)
    data[:, 0] = times  # exact grid (the model keeps t = t0 + k*dt too)
    return RunResult(columns=cols, data=data, pressures=pressures, events=list(sim.events),
                     gearbox=gb)


def run_powertrain(scenario, progress=None):
    """Simulate a scenario on a powertrain with parts (engine, converter, hydraulics, vehicle),
    or one with faults (docs/faults.md; injected at the start, each acting from its ``at``):
    the scenario's pressures are the setpoints, its pedal, brake, grade and torque-reduction
    tables the inputs. The columns: those of the gearbox, then :func:`powertrain_columns`
    (none for a gearbox alone)."""
    pt, gb = scenario.powertrain, scenario.gearbox
    ps = PowertrainSimulator(pt, scenario.dt, modes=ModeTable(gb, scenario.dt, eager=False))
    n = scenario.n_steps
    times = scenario.dt * np.arange(n + 1)
    setpoints = scenario.pressures.at(times)
    rows = setpoints.tolist()
    inputs = {k: (scenario.input_at(k, times).tolist() if scenario.input_at(k, times) is not None
                  else None) for k in ("pedal", "brake", "grade", "torque_reduction")}

    def apply(k):
        ps.set_inputs(**{name: values[k] for name, values in inputs.items()
                         if values is not None})
    apply(0)
    ps.reset(scenario.gear, scenario.input_speed, output_speed=scenario.output_speed,
             engine_speed=scenario.engine_speed, setpoints=rows[0],
             input_torque=scenario.input_torque, load_torque=scenario.load_torque,
             tcc_locked=scenario.tcc_locked, atf_temperature=scenario.atf_temperature)
    for fault in scenario.faults:
        ps.faults.inject(fault, 0.0)
    actuated = sorted(gb.clutch_index(c) for c in pt.actuators)
    plates = [gb.clutch_index(c) for c in plate_order(pt)] if pt.thermal is not None else None
    cols = csv_columns(gb) + powertrain_columns(pt)
    data = np.empty((n + 1, len(cols)))

    def row():
        sim = ps.sim
        if not pt.has_parts:   # a gearbox alone, with faults
            return sim.row()
        t_pump, t_turbine = (sim.external_torques + [0.0, 0.0])[:2] if pt.converter else (0.0, 0.0)
        pressures = ps.pressures
        return (sim.row()
                + [ps.engine_speed, ps.turbine_speed, ps.vehicle_speed, ps.acceleration,
                   t_pump, t_turbine, ps.pedal, ps.brake, ps.grade,
                   ps.engine.reduction_request if ps.engine is not None else 0.0,
                   *ps.driveline_outputs()]
                + [ps.setpoints[i] for i in actuated] + [pressures[i] for i in actuated]
                + [ps.fill[i] for i in actuated]
                + ([] if plates is None else [ps.atf_temperature] + [
                    temps[i] for temps in (ps.clutch_temperatures,) for i in plates]))
    data[0] = row()
    torque = scenario.input_torque_at(times)
    in_cmd = [None] * (n + 1) if torque is None or pt.engine is not None and \
        scenario.input_torque_table is None and scenario.input_torque is None else torque.tolist()
    every = max(1, n // 10)
    for k in range(1, n + 1):
        apply(k)
        ps.step(rows[k], in_cmd[k], scenario.load_torque)
        data[k] = row()
        if progress is not None and k % every == 0:
            progress(k, n)
    data[:, 0] = times
    return RunResult(columns=cols, data=data, pressures=np.array([r for r in rows]),
                     events=list(ps.events), gearbox=gb)
