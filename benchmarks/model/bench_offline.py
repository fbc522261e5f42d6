"""Speed of the offline CLI as a whole process (part of ``make bench``).

    python -m benchmarks.model.bench_offline [--repeats N] [--no-bdf-cycle]

Every figure is the median of N fresh processes, all in one run, so that they share the
machine's state:

* the floor: the interpreter starting and importing numpy, which every run of the CLI pays
  before it does anything;
* the CLI's start-up: ``pgbox-sim run`` of a scenario one step long, with its CSV;
* ``pgbox-sim run`` with CSV on the paper's 3->4 shift (1.5 s) and on the 60 s shift cycle
  (``config/scenarios/six_speed/shift_cycle_60s.yaml``, 40 shifts), with the compiled step and
  with the Python path (``PGBOX_STEP_KERNEL=python``), and the same runs with
  ``--solver bdf`` (solve_ivp BDF, rtol 1e-6, no step limit, the same lock logic);
* in-process: the model step's median (events included) and both solvers' run times.

The last line checks the targets of issue 12: step median <= 3 us; the CLI with CSV >= 100x
real time as a whole process, on the 60 s run (a 1.5 s run cannot be: the interpreter
importing numpy takes longer than 15 ms, and the line says how long); the fixed step >= 5x
faster than BDF on the 3->4 shift, the solvers against each other in one process (as whole
processes both pay the same start-up, and the line gives that ratio too); start-up under 1 s.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pgbox_sim.model.config_files import config_path
from pgbox_sim.model.run import run_scenario
from pgbox_sim.model.scenario import load_scenario
from pgbox_sim.analysis.bdf import run_bdf
from pgbox_sim.analysis.step_bench import REPEATS, step_costs

SHIFT = config_path("scenarios", "six_speed") / "upshift_3_4.yaml"
CYCLE = config_path("scenarios", "six_speed") / "shift_cycle_60s.yaml"
TARGETS = {"step_us": 3.0, "cli_rtf": 100.0, "bdf_ratio": 5.0, "startup_s": 1.0}


def _cli():
    """The command that runs the CLI: the installed script beside this interpreter, as a
    user runs it, else the module."""
    script = Path(sys.executable).parent / "pgbox-sim"
    return [str(script)] if script.exists() else [sys.executable, "-m", "pgbox_sim.cli.main"]


def user_env(**extra):
    """The environment a user runs the CLI in: this one, with Python's bytecode cache allowed
    (a PYTHONDONTWRITEBYTECODE left in the environment makes every process compile the
    package's sources again, about 30 ms here)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra)
    return env


def process_s(args, repeats, env=None):
    """Median wall time [s] of `repeats` fresh processes running `args` (in :func:`user_env`
    unless `env` is given)."""
    env = user_env() if env is None else env
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        proc = subprocess.run(args, capture_output=True, text=True, env=env)
        walls.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    return float(np.median(walls))


def one_step_scenario(folder):
    """The 3->4 shift cut to one step, written into `folder`: the CLI's start-up run."""
    text = SHIFT.read_text().replace("duration: 1.5", "duration: 0.001")
    path = Path(folder) / "one_step.yaml"
    path.write_text(text)
    return path


def measure(repeats=REPEATS, bdf_cycle=True, print_fn=print):
    """Run every measurement; return the figures (dict) after printing them."""
    cli = _cli()
    python_env = user_env(PGBOX_STEP_KERNEL="python")
    fig = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "run.csv")
        fig["floor_s"] = process_s([sys.executable, "-c", "import numpy"], repeats)
        fig["startup_s"] = process_s(cli + ["run", str(one_step_scenario(tmp)), "--out", out],
                                     repeats)
        for name, path in (("shift", SHIFT), ("cycle", CYCLE)):
            run = cli + ["run", str(path), "--out", out]
            fig[f"{name}_s"] = process_s(run, repeats)
            fig[f"{name}_python_s"] = process_s(run, repeats, env=python_env)
            if name == "shift" or bdf_cycle:
                fig[f"{name}_bdf_s"] = process_s(run + ["--solver", "bdf"],
                                                 1 if name == "cycle" else repeats)
    shift = load_scenario(SHIFT)
    fig["step_us"] = float(np.median(np.concatenate([step_costs(shift) for _ in range(repeats)])))
    fig["step_python_us"] = float(np.median(np.concatenate(
        [step_costs(shift, compiled=False) for _ in range(repeats)])))
    fig["fixed_in_ms"] = 1e3 * _median_wall(lambda: run_scenario(shift), repeats)
    fig["bdf_in_ms"] = 1e3 * _median_wall(lambda: run_bdf(shift, rtol=1e-6), 3)

    t_shift, t_cycle = shift.duration, load_scenario(CYCLE).duration
    print_fn(f"floor (python -c 'import numpy'): {fig['floor_s']:.3f} s; "
             f"CLI start-up (a one-step run with CSV): {fig['startup_s']:.3f} s")
    for name, t_sim in (("shift", t_shift), ("cycle", t_cycle)):
        line = (f"{'3->4 shift' if name == 'shift' else '60 s cycle'} ({t_sim:g} s) with CSV, "
                f"whole process: compiled {fig[f'{name}_s']:.3f} s "
                f"({t_sim / fig[f'{name}_s']:.0f}x real time), Python path "
                f"{fig[f'{name}_python_s']:.3f} s ({t_sim / fig[f'{name}_python_s']:.0f}x)")
        if f"{name}_bdf_s" in fig:
            line += (f", BDF {fig[f'{name}_bdf_s']:.3f} s "
                     f"(BDF/fixed {fig[f'{name}_bdf_s'] / fig[f'{name}_s']:.1f})")
        print_fn(line)
    print_fn(f"in-process, 3->4: step median {fig['step_us']:.2f} us (Python path "
             f"{fig['step_python_us']:.2f} us); run {fig['fixed_in_ms']:.1f}"
             f" ms against BDF {fig['bdf_in_ms']:.1f} ms "
             f"(BDF/fixed {fig['bdf_in_ms'] / fig['fixed_in_ms']:.1f})")
    fig["cli_rtf"] = t_cycle / fig["cycle_s"]
    fig["bdf_ratio"] = fig["shift_bdf_s"] / fig["shift_s"]
    fig["bdf_ratio_in"] = fig["bdf_in_ms"] / fig["fixed_in_ms"]
    floor_rtf = t_shift / fig["floor_s"]
    checks = [
        ("step", fig["step_us"] <= TARGETS["step_us"], f"{fig['step_us']:.2f} us <= 3", ""),
        ("CLI with CSV, whole process, 60 s run", fig["cli_rtf"] >= TARGETS["cli_rtf"],
         f"{fig['cli_rtf']:.0f}x >= 100x",
         f" (the 1.5 s shift: {t_shift / fig['shift_s']:.0f}x; the interpreter importing numpy "
         f"alone allows it {floor_rtf:.0f}x)"),
        ("BDF/fixed on the 3->4", fig["bdf_ratio_in"] >= TARGETS["bdf_ratio"],
         f"{fig['bdf_ratio_in']:.1f} >= 5",
         f" (as whole processes {fig['bdf_ratio']:.1f}: both pay the start-up, BDF scipy's "
         f"import too; on the 60 s run {fig.get('cycle_bdf_s', float('nan')) / fig['cycle_s']:.1f})"),
        ("start-up", fig["startup_s"] < TARGETS["startup_s"], f"{fig['startup_s']:.2f} s < 1", "")]
    print_fn("targets: " + "; ".join(f"{name} {text} {'met' if ok else 'MISSED'}{aside}"
                                     for name, ok, text, aside in checks))
    return fig


def _median_wall(fn, repeats):
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=REPEATS, help="processes per figure")
    ap.add_argument("--no-bdf-cycle", action="store_true",
                    help="skip BDF on the 60 s cycle (it takes several seconds)")
    args = ap.parse_args(argv)
    measure(args.repeats, bdf_cycle=not args.no_bdf_cycle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
