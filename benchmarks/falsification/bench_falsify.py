"""Falsification measured as ARCH-COMP measures it: per requirement and optimiser, R seeded
runs with a budget each; the runs that falsified, and the mean and median number of
simulations to the first falsification of those that did.

    python -m benchmarks.falsification.bench_falsify config/falsify/zf_8hp70_car.yaml \\
        [--requirement AT1 ...] [--optimizers cmaes,tpe,random] [--runs 10] [--budget 1500] \\
        [--workers 2] [--out out/bench_falsify]

Prints a Markdown table (the one docs/measured.md keeps) and writes each search's
evaluations and report to OUT/<optimizer>/.
"""
import argparse
import dataclasses
import math
import time

from pgbox_sim.falsification.search_file import load_search
from pgbox_sim.falsification.search_run import run_search, summary


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_falsify", description=__doc__.split("\n\n")[0])
    ap.add_argument("search")
    ap.add_argument("--requirement", action="append")
    ap.add_argument("--optimizers", default="cmaes,tpe,random")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--budget", type=int, default=1500)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default="out/bench_falsify")
    args = ap.parse_args(argv)
    search = load_search(args.search)
    names = args.requirement or search.requirement_names
    rows = []
    for kind in args.optimizers.split(","):
        s = dataclasses.replace(search, optimizer={"kind": kind})
        t0 = time.perf_counter()
        found = run_search(s, f"{args.out}/{kind}", budget=args.budget, runs=args.runs,
                           requirements=names, workers=args.workers, progress=False)
        wall = time.perf_counter() - t0
        for name in names:
            hit, n, mean, median = summary(found[name])
            rows.append((name, kind, hit, n, mean, median, wall))
            print(f"{name} {kind}: {hit}/{n}, mean {mean:.1f}, median {median:.1f} "
                  f"({wall:.0f} s for the optimiser's searches)", flush=True)
    print(f"\n| requirement | optimizer | falsified runs | mean simulations | median "
          f"simulations |\n|---|---|---|---|---|")
    for name, kind, hit, n, mean, median, _ in rows:
        fmt = (lambda v: "-" if math.isnan(v) else f"{v:.1f}")
        print(f"| {name} | {kind} | {hit}/{n} | {fmt(mean)} | {fmt(median)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
