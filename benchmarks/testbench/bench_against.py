"""The offline suites of this checkout against another's, as a ratio measured in one run: each
case run in turn by two worker processes, one importing this checkout's pgbox_sim and one the
baseline's, case after case and round after round, so that both meet the same moods of a VM
whose host preempts it and whose clock wanders; per case and side the least CPU time of the
rounds counts.

    git clone . /tmp/before && git -C /tmp/before checkout MAIN && \\
        (cd /tmp/before && python setup.py build_ext --inplace)
    python -m benchmarks.testbench.bench_against /tmp/before [SUITE.yaml ...] [--rounds N]

Prints each suite's x real time a core on both sides and the speed-up (baseline CPU over
this checkout's); with several suites, the total. The suites default to the bundled release
suite, the thermal suite and the release suite on the car with its driveline
(``SUITE.yaml@PLANT`` runs a suite's cases on another plant). A worker runs
its checkout's own ``run_case`` (``pgbox_sim.testbench``; ``pgbox_sim.tools`` before the move)
on that checkout's copy of the suite file.
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: (suite file, the plant it runs on: None for the file's own)
SUITES = (("config/tests/zf_8hp70_car.yaml", None),
          ("config/tests/zf_8hp70_car_thermal.yaml", None),
          ("config/tests/zf_8hp70_car.yaml", "zf_8hp70_car_driveline"))

#: The worker: reads ``SUITE CASE PLANT`` lines (tab-separated; PLANT empty: the suite's),
#: runs the case, answers with its CPU time and the time it simulated (JSON), one line each;
#: imports pgbox_sim from its PYTHONPATH.
WORKER = r"""
import dataclasses, json, sys, time
from pgbox_sim.model.powertrain import load_powertrain
try:
    from pgbox_sim.testbench.suite_file import load_suite
    from pgbox_sim.testbench.suite_offline import run_case
except ImportError:
    from pgbox_sim.tools.suite_file import load_suite
    from pgbox_sim.tools.suite_offline import run_case
import pgbox_sim
suites = {}
print(json.dumps({"ready": pgbox_sim.__file__}), flush=True)
for line in sys.stdin:
    path, name, plant = line.rstrip("\n").split("\t")
    suite = suites.get((path, plant))
    if suite is None:
        suite = load_suite(path)
        if plant:
            suite = dataclasses.replace(suite, plant=plant, powertrain=load_powertrain(plant))
        suites[(path, plant)] = suite
    case = next(c for c in suite.cases if c.name == name)
    cpu0 = time.process_time()
    record = run_case(suite, case)
    cpu = time.process_time() - cpu0
    print(json.dumps({"cpu": cpu, "sim": float(record["t"][-1] - record["t"][0])}), flush=True)
"""


class Worker:
    """A process that runs cases with the pgbox_sim of `checkout`."""

    def __init__(self, checkout):
        self.checkout = Path(checkout).resolve()
        env = dict(os.environ, PYTHONPATH=str(self.checkout))
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER], cwd=self.checkout,
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)
        ready = json.loads(self.proc.stdout.readline())["ready"]
        if not Path(ready).resolve().is_relative_to(self.checkout):
            raise SystemExit(f"bench_against: the worker for {self.checkout} imported "
                             f"pgbox_sim from {ready}")

    def run(self, suite, case, plant=None):
        """(CPU [s], simulated [s]) of `case` of `suite` (a path relative to the checkout), on
        `plant` (None: the suite's)."""
        self.proc.stdin.write(f"{self.checkout / suite}\t{case}\t{plant or ''}\n")
        self.proc.stdin.flush()
        answer = json.loads(self.proc.stdout.readline())
        return answer["cpu"], answer["sim"]

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def case_names(suite):
    """The case names of `suite` (a path relative to this checkout)."""
    from pgbox_sim.testbench.suite_file import load_suite
    return [c.name for c in load_suite(ROOT / suite).cases]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_against", description=__doc__.split("\n\n")[0])
    ap.add_argument("baseline", help="the other checkout (its C kernel built in place)")
    ap.add_argument("suites", nargs="*", default=[f"{s}@{p}" if p else s for s, p in SUITES],
                    help="suite files, relative to the checkouts' roots (SUITE@PLANT: on that "
                         "plant)")
    ap.add_argument("--rounds", type=int, default=3, help="runs of each case on each side; "
                    "the least CPU time counts (default 3)")
    args = ap.parse_args(argv)
    base = Path(args.baseline)
    runs = [tuple(s.split("@", 1)) if "@" in s else (s, None) for s in args.suites]
    missing = [s for s, _ in runs if not (base / s).is_file() or not (ROOT / s).is_file()]
    if not base.is_dir() or missing or args.rounds < 1:
        why = (f"{base}: no such checkout" if not base.is_dir() else
               f"{missing[0]}: not in both checkouts" if missing else
               f"--rounds {args.rounds}: must be >= 1")
        print(f"bench_against: {why}", file=sys.stderr)
        return 2
    here, there = Worker(ROOT), Worker(base)
    total = {"here": 0.0, "there": 0.0, "sim": 0.0}
    try:
        for suite, plant in runs:
            best = {}
            names = case_names(suite)
            for _ in range(args.rounds):
                for name in names:
                    for side, worker in (("here", here), ("there", there)):
                        cpu, sim = worker.run(suite, name, plant)
                        key = (side, name)
                        best[key] = min(best.get(key, cpu), cpu)
                        best[("sim", name)] = sim
            cpu_here = sum(best[("here", n)] for n in names)
            cpu_there = sum(best[("there", n)] for n in names)
            sim = sum(best[("sim", n)] for n in names)
            total["here"] += cpu_here
            total["there"] += cpu_there
            total["sim"] += sim
            print(f"{suite}{' on ' + plant if plant else ''}: {len(names)} cases, {sim:.1f} s simulated: "
                  f"{sim / cpu_here:.1f}x real time a core here, {sim / cpu_there:.1f}x in "
                  f"{base}: {cpu_there / cpu_here:.2f}x as fast (least of {args.rounds} "
                  f"rounds a case)", flush=True)
    finally:
        here.close()
        there.close()
    if len(runs) > 1:
        print(f"all: {total['sim']:.1f} s simulated: {total['sim'] / total['here']:.1f}x here, "
              f"{total['sim'] / total['there']:.1f}x in {base}: "
              f"{total['there'] / total['here']:.2f}x as fast")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
