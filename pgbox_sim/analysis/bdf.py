"""A variable-step comparison run: scipy ``solve_ivp`` BDF with the same lock logic.

The analogue of the paper's MATLAB ode15s run, for the benchmark: BDF (variable order, no step
limit) integrates each mode between events; lock (slip reaching zero), unlock (reaction reaching
the capacity) and re-arming (slip leaving the eps band) are located by solve_ivp's event
functions and handed to :meth:`GearboxSimulator.jump_to`, the mode logic of the fixed-step model.
Output is sampled every ``scenario.dt`` from the dense output.
"""
import numpy as np
from scipy.integrate import solve_ivp

from ..model.run import RunResult
from ..model.run_csv import csv_columns
from ..model.simulator import GearboxSimulator
from ..model.validate import ConfigError

MAX_SEGMENTS = 10000  # mode changes in one run before giving up


def _events(sim, pressure_at):
    """Event functions of the current mode: (functions, kinds [(kind, clutch)])."""
    gb = sim.gearbox
    fns, kinds = [], []
    armed, dirs = sim.armed, sim.directions
    mode = sim.mode
    eps = gb.friction.slip_threshold
    for i in mode.free:
        g = gb.G[i]
        if armed[i]:
            def crossing(t, x, g=g):
                return g @ x[:-1]
            crossing.terminal, crossing.direction = True, -dirs[i]
            fns.append(crossing)
            kinds.append(("zero", i))
        else:
            def leave(t, x, g=g):
                return abs(g @ x[:-1]) - eps
            leave.terminal, leave.direction = True, 1.0
            fns.append(leave)
            kinds.append(("arm", i))
    for i in mode.locked:
        cap = gb.c_F[i] * gb.friction.mu_static
        free = gb.free_direction[i]

        def overload(t, x, i=i, cap=cap, free=free):
            p = pressure_at(t)
            if free:   # a one-way clutch: its reaction takes the free side's sign
                return sim.reactions(x, p)[i] * free
            return abs(sim.reactions(x, p)[i]) - cap * p[i]
        overload.terminal, overload.direction = True, 1.0
        fns.append(overload)
        kinds.append(("unlock", i))
    return fns, kinds


def run_bdf(scenario, rtol=1e-6, atol=1e-6):
    """Run `scenario` with solve_ivp BDF and located events.

    Parameters
    ----------
    scenario : Scenario
    rtol, atol : float
        Tolerances of solve_ivp (atol on speeds [rad/s] and the shaft torque [N*m]).

    Returns
    -------
    RunResult
        Sampled every ``scenario.dt``; same columns as the fixed-step run.
    """
    gb = scenario.gearbox
    if scenario.input_torque_table is not None:
        raise ConfigError("input_torque: the BDF comparison run takes a constant or "
                          "characteristic input torque, not a table")
    sched = scenario.pressures
    n = scenario.n_steps
    grid = scenario.dt * np.arange(n + 1)
    t_end = grid[-1]

    def pressure_at(t):
        return sched.at(t)[0].tolist()

    sim = GearboxSimulator(gb, scenario.dt)
    sim.reset(scenario.gear, scenario.input_speed, output_speed=scenario.output_speed,
              shaft_torque=scenario.shaft_torque, pressures=pressure_at(0.0),
              input_torque=scenario.input_torque, load_torque=scenario.load_torque)
    cols = csv_columns(gb)
    data = np.empty((n + 1, len(cols)))
    t, x = 0.0, sim.state
    k = 0  # next grid sample to fill
    for _ in range(MAX_SEGMENTS):
        fns, kinds = _events(sim, pressure_at)
        sol = solve_ivp(lambda tt, xx: sim.derivative(xx, pressure_at(tt)), (t, t_end), x,
                        method="BDF", rtol=rtol, atol=atol, events=fns, dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"BDF failed at t = {sol.t[-1]:.6f} s: {sol.message}")
        hit = [(ev[0], j) for j, ev in enumerate(sol.t_events) if ev.size]
        t_stop = min(hit)[0] if hit else t_end
        # samples before the event belong to this mode; a sample at the event, to the next
        while k <= n and (grid[k] < t_stop - 1e-12 or (not hit and grid[k] <= t_end)):
            sim.set_state(grid[k], sol.sol(grid[k]), pressure_at(grid[k]))
            data[k] = sim.row()
            k += 1
        if not hit:
            break
        x = sol.sol(t_stop)
        now = [kinds[j] for tj, j in hit if abs(tj - t_stop) < 1e-12]
        sim.jump_to(t_stop, x, pressure_at(t_stop),
                    candidates=[i for kind, i in now if kind == "zero"],
                    arm=[i for kind, i in now if kind == "arm"],
                    breakaway=[i for kind, i in now if kind == "unlock"])
        t, x = t_stop, sim.state
    else:
        raise RuntimeError(f"BDF run: more than {MAX_SEGMENTS} mode changes")
    data[:, 0] = grid
    return RunResult(columns=cols, data=data, pressures=sched.at(grid), events=list(sim.events),
                     gearbox=gb)

