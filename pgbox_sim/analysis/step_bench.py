"""Benchmark of the model core (``pgbox-sim bench``).

On one scenario (default: the 3->4 upshift) at its fixed step, in one process:

* the cost of each model step [us]: median, p99 and the worst step (events included);
* the real-time factor of the offline loop with CSV output (load, run, write);
* scipy solve_ivp BDF at rtol 1e-6 with the same lock logic and no step limit (the analogue
  of the paper's ode15s): its wall time over the fixed-step run's;
* both runs scored against the reference.
"""
import time
from pathlib import Path
import tempfile

import numpy as np

from ..model.run import run_scenario
from ..model.run_csv import read_run_csv
from ..model.scenario import load_scenario
from ..model.simulator import GearboxSimulator
from .bdf import run_bdf
from .scoring import score

REPEATS = 5  # runs of each timed loop; the median is reported


def step_costs(scenario, compiled=True):
    """Wall time of each model step [us] over one run of `scenario` (array, length n_steps);
    `compiled` False: every step by the Python path (the compiled kernel set aside)."""
    sim = GearboxSimulator(scenario.gearbox, scenario.dt)
    if not compiled:
        sim._kernel = None
    n = scenario.n_steps
    rows = scenario.pressures.at(scenario.dt * np.arange(n + 1)).tolist()
    sim.reset(scenario.gear, scenario.input_speed, output_speed=scenario.output_speed,
              shaft_torque=scenario.shaft_torque, pressures=rows[0],
              input_torque=scenario.input_torque, load_torque=scenario.load_torque)
    cost = np.empty(n)
    clock, step = time.perf_counter_ns, sim.step
    in_cmd, load = scenario.input_torque, scenario.load_torque
    for k in range(1, n + 1):
        t0 = clock()
        step(rows[k], in_cmd, load)
        cost[k - 1] = clock() - t0
    return cost / 1e3


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run_bench(scenario_path, ref_path, print_fn=print):
    """Run the benchmark; return the dict of figures (also printed, last line key=value)."""
    scenario = load_scenario(scenario_path)
    sim_time = scenario.n_steps * scenario.dt
    ref = read_run_csv(ref_path)
    costs = np.concatenate([step_costs(scenario) for _ in range(REPEATS)])
    print_fn(f"scenario {scenario_path}: {scenario.n_steps} steps of {scenario.dt * 1e3:g} ms")
    print_fn(f"model step [us]: median {np.median(costs):.2f}  p99 {np.percentile(costs, 99):.2f}"
             f"  max {costs.max():.1f}  (over {REPEATS} runs, events included)")

    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "run.csv"

        def offline():
            run_scenario(load_scenario(scenario_path)).write_csv(csv)
        walls_csv = [_timed(offline)[0] for _ in range(REPEATS)]
    rtf = sim_time / float(np.median(walls_csv))
    print_fn(f"offline loop with CSV (load + run + write): {np.median(walls_csv) * 1e3:.1f} ms "
             f"for {sim_time:g} s simulated: {rtf:.0f}x real time")

    fixed = [_timed(lambda: run_scenario(scenario)) for _ in range(REPEATS)]
    wall_fixed = float(np.median([w for w, _ in fixed]))
    result = fixed[0][1]
    wall_bdf, bdf = _timed(lambda: run_bdf(scenario, rtol=1e-6))
    ratio = wall_bdf / wall_fixed
    print_fn(f"fixed-step run {wall_fixed * 1e3:.1f} ms; solve_ivp BDF rtol 1e-6 "
             f"{wall_bdf * 1e3:.1f} ms: BDF/fixed = {ratio:.1f}")
    s_fixed = score(ref, result.as_columns())
    s_bdf = score(ref, bdf.as_columns())
    print_fn(f"fixed step vs reference: {s_fixed.summary()}")
    print_fn(f"BDF        vs reference: {s_bdf.summary()}")
    figures = dict(step_us_median=np.median(costs), step_us_p99=np.percentile(costs, 99),
                   step_us_max=costs.max(), rtf=rtf, bdf_wall_ratio=ratio,
                   speed_err_pct=s_fixed.speed_err_pct,
                   lock_err_ms=abs(s_fixed.worst_transition_ms), passed=s_fixed.passed)
    print_fn(" ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                      for k, v in figures.items() if k != "passed"))
    return figures
