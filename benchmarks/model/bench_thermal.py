"""What the temperatures cost the car's step: the 8HP70 car stepped in 2nd at part load with
and without its thermal section, alternately, in one process, CPU time per step.

    python -m benchmarks.model.bench_thermal [--steps N] [--rounds K]

Prints each round's medians and the ratio (the figure of docs/measured.md): a ratio in one run,
so that a loaded machine changes both sides alike.
"""
import argparse
import statistics
import time

import yaml

from pgbox_sim.model.config_files import config_path
from pgbox_sim.model.powertrain import powertrain_from_dict
from pgbox_sim.model.powertrain_sim import PowertrainSimulator


def car(thermal):
    """The bundled car, with or without its thermal section (and the ATF sensor on it)."""
    path = config_path("powertrains", "zf_8hp70_car.yaml")
    data = yaml.safe_load(path.read_text())
    if not thermal:
        del data["thermal"]
        data["sensors"].pop("atf_temperature", None)
    return powertrain_from_dict(data, base_dir=path.parent)


def step_cost(powertrain, steps):
    """CPU time per step [us] of `powertrain` held in 2nd at 30 % pedal."""
    gb = powertrain.gearbox
    hold = [1.6e6 if c in ("A", "B", "E") else 0.0 for c in gb.clutch_names]
    ps = PowertrainSimulator(powertrain, 1e-3)
    ps.reset(2, 200.0, output_speed=200.0 / gb.ratio(2), setpoints=hold)
    ps.set_inputs(pedal=0.3)
    t0 = time.process_time()
    for _ in range(steps):
        ps.step(hold)
    return (time.process_time() - t0) / steps * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    plants = car(False), car(True)
    ratios = []
    for k in range(args.rounds):
        bare, hot = (step_cost(p, args.steps) for p in plants)
        ratios.append(hot / bare)
        print(f"round {k + 1}: without {bare:.1f} us, with temperatures {hot:.1f} us a step: "
              f"{hot / bare:.2f}x")
    print(f"median ratio {statistics.median(ratios):.2f}x over {args.rounds} rounds")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
