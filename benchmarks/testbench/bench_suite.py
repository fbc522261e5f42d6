"""Benchmark of the test bench offline: a suite's cases run in this process against the
controller as a Python class, one after the other; simulated time over the CPU time they took
(a figure a loaded machine changes less than wall time) and over the wall time, against the
goal of issue 19 (50x with two jobs: 25x a core).

``python -m benchmarks.testbench.bench_suite [SUITE.yaml] [--case NAME ...] [--repeat N]``
(default: every case of the bundled release suite, once). With ``--repeat`` each case runs N
times and the least CPU time of its runs counts (on a VM whose host preempts it, the least is
the figure that varies least from run to run).
"""
import argparse
import sys
import time

from pgbox_sim.model.config_files import config_path
from pgbox_sim.testbench.suite_file import load_suite
from pgbox_sim.testbench.suite_offline import run_case

GOAL_PER_CORE = 25.0   # x real time: issue 19's 50x with --jobs 2 on two cores


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_suite", description=__doc__.split("\n\n")[0])
    ap.add_argument("suite", nargs="?", default=str(config_path("tests", "zf_8hp70_car.yaml")))
    ap.add_argument("--case", action="append", help="only this case (repeatable)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each case; the least CPU "
                    "time counts (default 1)")
    args = ap.parse_args(argv)
    suite = load_suite(args.suite)
    cases = [c for c in suite.cases if not args.case or c.name in args.case]
    unknown = sorted(set(args.case or ()) - {c.name for c in cases})
    if unknown or args.repeat < 1:
        why = f"--case {unknown[0]}: no such case" if unknown else \
            f"--repeat {args.repeat}: must be >= 1"
        print(f"bench_suite: {why}", file=sys.stderr)
        return 2
    cpu = wall = simulated = 0.0
    for case in cases:
        best = None
        for _ in range(args.repeat):
            cpu0, wall0 = time.process_time(), time.perf_counter()
            record = run_case(suite, case)
            took = (time.process_time() - cpu0, time.perf_counter() - wall0)
            best = took if best is None or took[0] < best[0] else best
        cpu, wall = cpu + best[0], wall + best[1]
        simulated += float(record["t"][-1] - record["t"][0])
    least = f" (the least of {args.repeat} runs each)" if args.repeat > 1 else ""
    print(f"{suite.name}: {len(cases)} cases, {simulated:.1f} s simulated in "
          f"{cpu:.1f} s of CPU{least} ({simulated / cpu:.1f}x real time a core; goal "
          f"{GOAL_PER_CORE:g}x) and {wall:.1f} s of wall time ({simulated / wall:.1f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
