"""The STL monitor's cost (pgbox_sim/analysis/stl.py) on the ARCH-COMP AT formulas: a 30 s
drive at 1 kHz (30001 samples of speed, rpm and gear), each formula's robustness signal
computed whole, the least wall time of ``--repeat`` runs, against issue 37's 50 ms for AT6abc.

    python -m benchmarks.analysis.bench_stl [--repeat N] [--rate-hz 1000]
"""
import argparse
import time

import numpy as np

from pgbox_sim.analysis import stl

GOAL_MS = 50.0   # AT6abc on a 30 s trace at 1 kHz
FORMULAS = {
    "AT1": "G[0,20](speed < 120)",
    "AT2": "G[0,10](rpm < 4750)",
    "AT51": "G[0,30]((gear != 1 and F[0.001,0.1] gear == 1) -> F[0.001,0.1] G[0,2.5] gear == 1)",
    "AT6a": "G[0,30](rpm < 3000) -> G[0,4](speed < 35)",
    "AT6abc": "(G[0,30](rpm < 3000) -> G[0,4](speed < 35)) and "
              "(G[0,30](rpm < 3000) -> G[0,8](speed < 50)) and "
              "(G[0,30](rpm < 3000) -> G[0,20](speed < 65))",
}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench_stl", description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--rate-hz", type=float, default=1000.0)
    args = ap.parse_args(argv)
    dt = 1.0 / args.rate_hz
    n = int(round(30.0 / dt)) + 1
    rng = np.random.default_rng(0)
    t = np.arange(n) * dt
    signals = {"speed": 60.0 + 40.0 * np.sin(t / 4.0) + rng.normal(0.0, 1.0, n),
               "rpm": 3200.0 + 1800.0 * np.sin(t / 3.0) + rng.normal(0.0, 100.0, n),
               "gear": np.clip(np.round(2.5 + 1.6 * np.sin(t / 1.7)), 1, 4)}
    print(f"{n} samples ({args.rate_hz:g} Hz, 30 s), least of {args.repeat} runs:")
    for name, text in FORMULAS.items():
        formula = stl.parse(text)
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            stl.robustness(formula, signals, dt)
            best = min(best, time.perf_counter() - t0)
        goal = f" (goal {GOAL_MS:g} ms: {'met' if best * 1e3 <= GOAL_MS else 'MISSED'})" \
            if name == "AT6abc" else ""
        print(f"  {name:7s} {best * 1e3:7.2f} ms{goal}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
