"""Offline runs of a scenario: the fixed-step simulation sampled every step."""
from dataclasses import dataclass

import numpy as np

from .run_csv import csv_columns
from .simulator import GearboxSimulator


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
        """Write the CSV contract (header line, one row per step)."""
        np.savetxt(path, self.data, delimiter=",", header=",".join(self.columns), comments="",
                   fmt="%.12g")

    def write_events(self, path):
        """Write the located lock/unlock events like the reference ``*.events.csv``."""
        with open(path, "w") as f:
            f.write("t,clutch,event,torque,capacity,note\n")
            for t, clutch, kind, torque, cap in self.events:
                f.write(f"{t:.12g},{clutch},{kind},{torque:.10g},{cap:.10g},\n")


def state_row(sim):
    """One CSV row (list of float) of the simulator's current state."""
    return ([sim.t] + sim.speeds + sim.slips + sim.torques
            + [1.0 if v else 0.0 for v in sim.locked]
            + [sim.shaft_torque, sim.input_torque, sim.load_torque])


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
    gb = scenario.gearbox
    sim = GearboxSimulator(gb, scenario.dt)
    n = scenario.n_steps
    times = scenario.dt * np.arange(n + 1)
    pressures = scenario.pressures.at(times)
    p_rows = pressures.tolist()
    sim.reset(scenario.gear, scenario.input_speed, output_speed=scenario.output_speed,
              shaft_torque=scenario.shaft_torque, pressures=p_rows[0],
              input_torque=scenario.input_torque, load_torque=scenario.load_torque)
    cols = csv_columns(gb)
    data = np.empty((n + 1, len(cols)))
    data[0] = state_row(sim)
    every = max(1, n // 10)
    step, load = sim.step, scenario.load_torque
    torque = scenario.input_torque_at(times)
    in_cmd = [None] * (n + 1) if torque is None else torque.tolist()
    for k in range(1, n + 1):
        step(p_rows[k], in_cmd[k], load)
        data[k] = state_row(sim)
        if progress is not None and k % every == 0:
            progress(k, n)
    data[:, 0] = times  # exact grid (the model keeps t = t0 + k*dt too)
    return RunResult(columns=cols, data=data, pressures=pressures, events=list(sim.events),
                     gearbox=gb)
