"""What the anti-shuffle gives: the demo's drive (config/demos/zf_8hp70_car.yaml) on the car with
its driveline, offline against the example controller, three ways: the rigid car's calibration
(the lock-up released in every shift), the driveline's with the lock-up held through upshifts
but the damping off, and the driveline's as it is (the damping on).

    python -m benchmarks.testbench.bench_feel [--table]

Prints, per calibration, the shift feel of each power-on upshift from 3rd on (where the lock-up
is closed: the damping acts there) and their medians; ``--table`` the whole shift tables.
Deterministic: the same numbers on any machine.
"""
import argparse

import numpy as np
import yaml

from pgbox_sim.control.demo_script import demo_path
from pgbox_sim.control.shift_quality import format_table
from pgbox_sim.testbench.suite_file import suite_from_dict
from pgbox_sim.testbench.suite_offline import run_case
from pgbox_sim.testbench.verdicts import power_on, shift_direction

PLANT = "zf_8hp70_car_driveline"
#: (label, parameter set, parameters over it)
CALIBRATIONS = (("the rigid car's calibration", "zf_8hp70_car", {}),
                ("lock-up held, anti-shuffle off", PLANT, {"anti_shuffle_gain": 0.0}),
                ("lock-up held, anti-shuffle on", PLANT, {}))
SHOWN = ("shift_time", "accel_peak_to_peak", "jerk_vehicle_peak", "vdv", "shuffle_amplitude")


def demo_drive(params, extra, duration=45.0):
    """The demo's drive as a case record (its first `duration` [s]), the controller's set
    `params` with `extra` over it."""
    demo = yaml.safe_load(demo_path("zf_8hp70_car").read_text())
    node = demo["gearbox_sim"]
    initial = {k[len("initial_"):]: v for k, v in node.items() if k.startswith("initial_")}
    steps = [{k: v for k, v in step.items() if k != "note"} for step in demo["steps"]]
    suite = suite_from_dict({
        "name": "bench_feel", "plant": PLANT, "controller": {"example": params},
        "controller_params": extra,
        "node": {k: v for k, v in node.items()
                 if not k.startswith("initial_") and k != "gearbox_config"},
        "cases": [{"name": "demo_drive", "initial": initial, "duration": duration,
                   "steps": steps, "expect": [{"never": "shift_failed"}]}]})
    return run_case(suite, suite.cases[0]), suite.powertrain.gearbox


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="print each whole shift table")
    args = ap.parse_args(argv)
    medians = []
    for label, params, extra in CALIBRATIONS:
        record, gb = demo_drive(params, extra)
        shifts = record["shifts"]
        if args.table:
            print(f"\n{label}:")
            print("\n".join(format_table(shifts, [c for c in gb.clutch_names if c != "BRAKE"])))
        chosen = [s for s in shifts if shift_direction(s, gb) == "up" and s.from_gear >= 3
                  and power_on(record, s, gb)]
        print(f"\n{label}: {len(chosen)} power-on upshifts from 3rd on")
        for s in chosen:
            print(f"  {s.label:>6} at {s.request_time:6.2f} s: "
                  + ", ".join(f"{m} {getattr(s, m):.3f}" for m in SHOWN))
        med = {m: float(np.median([getattr(s, m) for s in chosen])) for m in SHOWN}
        medians.append((label, med))
        print("  median: " + ", ".join(f"{m} {v:.3f}" for m, v in med.items()))
    base = medians[1][1]["shuffle_amplitude"]
    print(f"\nshuffle amplitude, median of the power-on upshifts from 3rd on: "
          + "; ".join(f"{label} {m['shuffle_amplitude']:.3f} m/s^2" for label, m in medians)
          + f" (the damping: {medians[2][1]['shuffle_amplitude'] / base:.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
