"""Scale figures of ``pgbox-sim sweep``: cases per second on 1 and 2 local Dask workers against
the same cases in one process, the scheduler's overhead per case, and an estimate of a
10 000-case campaign on 32 workers.

    python -m benchmarks.sweeps.bench_sweep [--sweep config/sweeps/zf_8hp70_standard.yaml]

Each run starts from an empty directory (nothing to resume). The serial run gives the cases'
own time (``seconds`` in the table); a run on N workers takes at best that over N, the rest
is the cluster's start and the scheduler's work per case.
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

from pgbox_sim.model.config_files import SOURCE_TREE
from pgbox_sim.sweeps.sweep_file import load_sweep
from pgbox_sim.sweeps.sweep_run import RESULTS, run_sweep

DEFAULT = SOURCE_TREE / "config" / "sweeps" / "zf_8hp70_standard.yaml"
CAMPAIGN_CASES, CAMPAIGN_WORKERS = 10_000, 32


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sweep", default=str(DEFAULT))
    ap.add_argument("--max-workers", type=int, default=2)
    args = ap.parse_args(argv)
    import pandas as pd
    sweep = load_sweep(args.sweep)
    runs = {}
    for label, kw in [("serial", dict(serial=True))] + [
            (f"{n} worker{'s' if n > 1 else ''}", dict(workers=n))
            for n in range(1, args.max_workers + 1)]:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            done = run_sweep(sweep, tmp, progress=False, **kw)
            wall = time.perf_counter() - t0
            case_s = pd.read_parquet(Path(tmp) / RESULTS).drop_duplicates("key")["seconds"]
        runs[label] = dict(wall=wall, run=done["seconds"], n=done["ran"], case_s=case_s.sum(),
                           errors=done["errors"])
        print(f"{label:>10}: {done['ran']} cases in {wall:.1f} s with start-up "
              f"({done['seconds']:.1f} s running): {done['ran'] / wall:.2f} cases/s; "
              f"the cases' own time {case_s.sum():.1f} s (mean {case_s.mean() * 1e3:.0f} ms); "
              f"{done['errors']} errors", flush=True)
    one, two = runs.get("1 worker"), runs.get("2 workers")
    n = runs["serial"]["n"]
    mean = runs["serial"]["case_s"] / n
    overhead = (one["run"] - one["case_s"]) / n if one else float("nan")
    speedup = one["wall"] / two["wall"] if one and two else float("nan")
    speedup_run = one["run"] / two["run"] if one and two else float("nan")
    campaign = CAMPAIGN_CASES * (mean + max(overhead, 0.0)) / CAMPAIGN_WORKERS
    print(f"speed-up 2 workers / 1: {speedup:.2f}x with the cluster's start, {speedup_run:.2f}x "
          f"running; scheduler overhead {overhead * 1e3:.1f} ms per case; estimate of "
          f"{CAMPAIGN_CASES} cases on {CAMPAIGN_WORKERS} workers: {campaign / 60:.1f} min "
          f"({mean * 1e3:.0f} ms a case + the overhead, over {CAMPAIGN_WORKERS} workers, "
          "assuming as fast a core each)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
