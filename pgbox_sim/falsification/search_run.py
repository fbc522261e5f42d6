"""A falsification search run: points proposed by the optimiser, each drive run by the test bench
on Dask workers, the requirement's robustness told back, until a drive breaks it or the budget
is spent.

``pgbox-sim falsify SEARCH.yaml --out DIR [--budget N] [--seed S] [--runs R]
[--requirement NAME] [--workers N | --scheduler ADDRESS | --serial]``

- One search a requirement and a run: run r has seed S + r; a search stops at its first
  falsification (a robustness below 0) or at the budget.
- Every evaluation is a row of ``DIR/evaluations.parquet``: the run, its seed, the requirement
  searched, the evaluation's index, the point (``x_<k>``, unit coordinates), the inputs it
  makes (by dimension name), every requirement's robustness (``robustness.<name>``), the
  case's status and error, the wall time and the worker.
- The first falsifying drive of each requirement is ``DIR/counterexample_<name>.yaml``: a test
  suite with that drive as its one case, which ``pgbox-sim test`` replays: it fails with the
  same robustness (validation by re-simulation); the search replays it itself and says so in
  ``DIR/report.md``, with the convergence (the best robustness over the evaluations) and the
  counterexample's plot.
"""
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

from ..testbench.suite_file import suite_from_dict
from ..testbench.suite_run import run_one
from .optimizers import make_optimizer

EVALUATIONS = "evaluations.parquet"


def _drive_suite(search, x, name="drive"):
    case, params = search.case(x, name)
    data = search.suite_of([case], params)
    if search.suite["controller"].get("example") is not None:
        data.setdefault("offline", True)   # the example controller in the worker's process
    return data


def evaluate(search, x):
    """Run the drive of point `x`; a row: every verdict's robustness by its label, the case's
    status and error, the wall time and the worker."""
    t0 = time.perf_counter()
    suite = suite_from_dict(_drive_suite(search, x))
    suite.path = search.path   # a python: controller's module is looked for beside the file
    result = run_one(suite, suite.cases[0])
    row = {f"robustness.{v.expectation.label}": float(v.robustness) for v in result.verdicts}
    row.update(status=result.status, error=result.error,
               wall_s=time.perf_counter() - t0, worker=_worker())
    return row


def _worker():
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"local:{os.getpid()}"


class Evaluator:
    """Where drives run: in this process (``serial``), or on a Dask cluster (local worker
    processes, or a scheduler's), results in the order the points were given."""

    def __init__(self, workers=None, scheduler=None, serial=False):
        self.client = self.cluster = None
        if not serial:
            from ..sweeps.sweep_run import dask_client
            self.client, self.cluster = dask_client(workers or os.cpu_count() or 1, scheduler)

    def map(self, search, points):
        if self.client is None:
            return [evaluate(search, x) for x in points]
        futures = self.client.map(evaluate, [search] * len(points), points, pure=False)
        return self.client.gather(futures)

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def search_one(search, requirement, seed, evaluator, budget, run=0, progress=None):
    """One seeded search of `requirement`: the rows of its evaluations, in order."""
    dims = search.dimensions
    opt = make_optimizer(search.optimizer, len(dims), seed, search.batch)
    rows, best = [], math.inf
    key = f"robustness.{requirement}"
    while len(rows) < budget:
        asked = opt.ask()
        points = asked[:budget - len(rows)]   # the budget's last batch may be cut
        results = evaluator.map(search, points)
        values = []
        for x, res in zip(points, results):
            rho = res.get(key, math.nan)
            values.append(rho if rho == rho else math.inf)   # an error: no measure, no lead
            row = {"run": run, "seed": seed, "optimizer": search.optimizer["kind"],
                   "requirement": requirement, "evaluation": len(rows) + 1,
                   **{f"x_{k}": float(u) for k, u in enumerate(x)},
                   **{d: v for d, v in search.inputs(x).items()}, **res}
            row["falsified"] = bool(rho < 0.0)
            rows.append(row)
            best = min(best, values[-1])
        if progress is not None:
            progress(len(points), best)
        if any(r["falsified"] for r in rows[-len(points):]):
            break
        if len(points) == len(asked):   # (a cut batch ends the search: nothing to tell)
            opt.tell(points, values)
    return rows


def counterexample(search, row, requirement):
    """The suite mapping that replays the drive of `row` (a falsifying evaluation)."""
    x = [row[f"x_{k}"] for k in range(len(search.dimensions))]
    data = _drive_suite(search, x, name=f"counterexample_{requirement}")
    data["name"] = f"{search.name}_counterexample_{requirement}"
    case = data["cases"][0]
    case["requirement"] = (f"{requirement}: falsified by run {row['run']} (seed {row['seed']}), "
                           f"evaluation {row['evaluation']}, robustness "
                           f"{row[f'robustness.{requirement}']!r}")
    return data


def run_search(search, out, budget=None, seed=0, runs=1, requirements=None, workers=None,
               scheduler=None, serial=False, progress=True):
    """The whole search: `runs` seeded searches of each requirement; writes DIR's
    evaluations, counterexamples and report. Returns {requirement: [rows of each run]}."""
    import yaml
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    budget = budget or search.budget
    names = requirements or search.requirement_names
    evaluator = Evaluator(workers, scheduler, serial)
    found, all_rows = {}, []
    try:
        from tqdm import tqdm
        for name in names:
            found[name] = []
            for r in range(runs):
                with tqdm(total=budget, desc=f"{name} run {r}", unit="drive",
                          disable=not progress) as bar:
                    def tick(n, best, bar=bar):
                        bar.update(n)
                        bar.set_postfix_str(f"best robustness {best:.4g}")
                    rows = search_one(search, name, seed + r, evaluator, budget, r, tick)
                found[name].append(rows)
                all_rows += rows
                _write_rows(all_rows, out / EVALUATIONS)
    finally:
        evaluator.close()
    replays = {}
    for name, runs_rows in found.items():
        first = next((f for f in map(first_falsified, runs_rows) if f is not None), None)
        if first is None:
            continue
        data = counterexample(search, first, name)
        path = out / f"counterexample_{name}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        replays[name] = _replay(path, name, first, out, search.path)
    _write_report(search, found, replays, out)
    return found


def _write_rows(rows, path):
    import pyarrow as pa
    import pyarrow.parquet as pq
    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    tmp.replace(path)


def _replay(path, name, row, out, search_path):
    """The counterexample run again from its file, as ``pgbox-sim test`` runs it: (its
    robustness, the search's, whether they agree to 1e-9), its plot in DIR."""
    from ..testbench.suite_file import load_suite
    from ..testbench.suite_reports import plot_case
    suite = load_suite(path)
    if search_path:   # a python: controller's module, beside the search file
        suite.path = str(Path(search_path).parent / Path(path).name)
    result = run_one(suite, suite.cases[0])
    got = next((v.robustness for v in result.verdicts if v.expectation.label == name), math.nan)
    want = row[f"robustness.{name}"]
    if result.plot is not None:
        plot_case(result, out / f"counterexample_{name}.png")
    return got, want, abs(got - want) <= 1e-9


def _convergence(name, runs_rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for rows in runs_rows:
        rho = [r[f"robustness.{name}"] for r in rows]
        rho = np.minimum.accumulate(np.where(np.isnan(rho), np.inf, rho))
        ax.step(np.arange(1, len(rho) + 1), rho, where="post",
                label=f"run {rows[0]['run']} (seed {rows[0]['seed']})" if rows else None)
    ax.axhline(0.0, color="red", lw=0.8)
    ax.set_xlabel("evaluation")
    ax.set_ylabel(f"best robustness of {name}")
    ax.grid(True, alpha=0.3)
    if len(runs_rows) <= 10:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def first_falsified(rows):
    """The first evaluation of a run that broke its requirement, or None (a batch's later
    evaluations ran beside it: they are in the table, not in the count)."""
    return next((r for r in rows if r["falsified"]), None)


def summary(runs_rows):
    """(falsified runs, runs, mean and median evaluations to the first falsification of the
    falsified runs), as ARCH-COMP counts simulations."""
    hits = [f["evaluation"] for f in map(first_falsified, runs_rows) if f is not None]
    if not hits:
        return 0, len(runs_rows), math.nan, math.nan
    return len(hits), len(runs_rows), statistics.mean(hits), statistics.median(hits)


def _write_report(search, found, replays, out):
    lines = [f"# Falsification: {search.name}", "",
             f"Plant `{search.suite['plant']}`, controller `{search.suite['controller']}`, "
             f"optimizer `{search.optimizer['kind']}`, {len(search.dimensions)} dimensions "
             f"({', '.join(d.name for d in search.dimensions)}).", "",
             "| requirement | falsified runs | mean evaluations | median evaluations | "
             "best robustness |", "|---|---|---|---|---|"]
    for name, runs_rows in found.items():
        hit, n, mean, median = summary(runs_rows)
        best = min((r[f"robustness.{name}"] for rows in runs_rows for r in rows
                    if r[f"robustness.{name}"] == r[f"robustness.{name}"]), default=math.nan)
        lines.append(f"| {name} | {hit}/{n} | {mean:.1f} | {median:.1f} | {best:+.6g} |")
    for name, runs_rows in found.items():
        _convergence(name, runs_rows, out / f"convergence_{name}.png")
        lines += ["", f"## {name}", "", f"![convergence](convergence_{name}.png)", ""]
        for rows in runs_rows:
            hit = first_falsified(rows)
            state = (f"falsified at evaluation {hit['evaluation']}" if hit is not None
                     else f"not falsified in {len(rows)} evaluations")
            lines.append(f"- run {rows[0]['run'] if rows else '?'} (seed "
                         f"{rows[0]['seed'] if rows else '?'}): {state}")
        if name in replays:
            got, want, same = replays[name]
            lines += ["", f"Counterexample: `counterexample_{name}.yaml` (`pgbox-sim test "
                          f"counterexample_{name}.yaml --out DIR`); replayed: robustness "
                          f"{got!r} against the search's {want!r}: "
                          f"{'the same to 1e-9' if same else 'DIFFERENT'}.", "",
                      f"![counterexample](counterexample_{name}.png)"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
