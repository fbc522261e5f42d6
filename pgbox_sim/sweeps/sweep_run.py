"""A sweep's cases run on Dask, each result kept as it comes, the table in Parquet.

``pgbox-sim sweep SWEEP.yaml --out DIR [--workers N | --scheduler ADDRESS | --serial]``

- By default a local cluster of worker processes (one thread each: the model is Python and
  holds the interpreter), ``--scheduler`` an existing cluster (its workers need pgbox_sim
  installed; no ROS), ``--serial`` this process alone.
- Each case's rows go to ``DIR/cases/<key>.parquet`` as soon as the case ends, written to a
  temporary name and renamed, so a sweep killed in the middle loses only the cases that were
  running; a rerun skips every case whose key (a hash of its full input) has a file. Local
  workers take the cases in batches and write each case's file themselves (they share the
  file system); the workers of an existing cluster run one case a task and the client writes.
- At the end ``DIR/results.parquet`` holds the rows of this sweep's cases (one per case and
  shift: the factors, the metrics, ``status``, ``error``, ``failing``), and
  ``DIR/sweep.yaml`` a copy of the sweep file.
"""
import logging
import os
import shutil
import sys
import time
from pathlib import Path

from .sweep_case import error_row, run_case
from .sweep_file import case_input, case_key

CASES_DIR = "cases"
RESULTS = "results.parquet"


def case_specs(sweep):
    """Every case of `sweep` as the plain input a worker runs, with its key."""
    specs = []
    for values in sweep.cases():
        spec = case_input(sweep, values)
        spec["key"] = case_key(spec)
        specs.append(spec)
    return specs


def _write_case(out_dir, key, rows):
    import pyarrow as pa
    import pyarrow.parquet as pq
    folder = out_dir / CASES_DIR
    tmp = folder / f".{key}.{os.getpid()}.tmp"
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    tmp.replace(folder / f"{key}.parquet")   # atomic: a file is there whole or not at all


def _combine(out_dir, keys):
    """``results.parquet`` from the case files of `keys` (in case order)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    tables = [pq.read_table(out_dir / CASES_DIR / f"{k}.parquet") for k in keys
              if (out_dir / CASES_DIR / f"{k}.parquet").exists()]
    if not tables:
        return None
    table = pa.concat_tables(tables, promote_options="default")
    pq.write_table(table, out_dir / RESULTS)
    return table


#: Most cases in one task of a local worker: a task costs the scheduler, the worker's event loop
#: and the client several ms, a tenth of a case; batches keep it off each case (bench_sweep)
MAX_BATCH = 8


def batch_size(n_cases, n_workers):
    """Cases per task on a local cluster: large enough to spread the cost of a task, small
    enough that every worker gets about four batches (the last ones even out)."""
    return max(1, min(MAX_BATCH, n_cases // (4 * max(1, n_workers))))


def run_and_keep(specs, out_dir):
    """On a worker that shares the client's file system: run each case of `specs` and write
    its file as soon as it ends; returns whether each case ended in an error."""
    out_dir = Path(out_dir)
    failed = []
    for spec in specs:
        rows = run_case(spec)
        _write_case(out_dir, spec["key"], rows)
        failed.append(rows[0]["status"] == "error")
    return failed


# The workers' statistical profiler samples every thread's stack every 10 ms, holding the
# interpreter the case runs in: measured 30 % slower cases with it (bench_sweep). The event
# loop's watchdog tick (20 ms), memory monitor (100 ms) and system monitor (0.5 s) take the
# interpreter from the case as well; at 1 s, 1 s and 2 s the speed-up of 2 workers went from
# 1.80x to 1.84x (bench_sweep, one run each).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.worker.memory.monitor-interval": "1s",
                 "distributed.admin.system-monitor.interval": "2s"}


def dask_client(workers, scheduler):
    """(client, cluster): a client of the scheduler at `scheduler` (cluster None), else of a
    local cluster of `workers` processes, one thread each, configured as WORKER_CONFIG."""
    import dask
    from distributed import Client, LocalCluster
    if scheduler:   # its workers keep their own configuration
        return Client(scheduler), None
    with dask.config.set(WORKER_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _run_local(client, todo, out_dir, n_workers, batch, bar):
    """Batches of cases on local workers, each case's file written by its worker; a batch
    whose worker was lost: its cases without a file get an error row. Returns the errors."""
    from distributed import as_completed
    chunks = [todo[i:i + batch] for i in range(0, len(todo), batch)]
    futures = client.map(run_and_keep, chunks, [str(out_dir)] * len(chunks),
                         key=[f"cases-{c[0]['key']}-{len(c)}" for c in chunks], pure=False)
    by_key = {f.key: c for f, c in zip(futures, chunks)}
    errors = 0
    for future in as_completed(futures):
        chunk = by_key[future.key]
        try:
            errors += sum(future.result())
        except Exception as exc:  # noqa: BLE001 - a worker lost with its batch
            for spec in chunk:
                if not (out_dir / CASES_DIR / f"{spec['key']}.parquet").exists():
                    _write_case(out_dir, spec["key"],
                                [error_row(spec, f"{type(exc).__name__}: {exc}")])
                    errors += 1
        bar.update(len(chunk))
    return errors


def _run_remote(client, todo, out_dir, bar):
    """One case a task on an existing cluster (its workers may not see this file system):
    the rows come back and are written here. Returns the errors."""
    from distributed import as_completed
    futures = client.map(run_case, todo, key=[f"case-{s['key']}" for s in todo], pure=False)
    by_key = {f.key: s for f, s in zip(futures, todo)}
    errors = 0
    for future in as_completed(futures):
        spec = by_key[future.key]
        try:
            rows = future.result()
        except Exception as exc:  # noqa: BLE001 - a worker lost with its case
            rows = [error_row(spec, f"{type(exc).__name__}: {exc}")]
        errors += rows[0]["status"] == "error"
        _write_case(out_dir, spec["key"], rows)
        bar.update()
    return errors


def run_sweep(sweep, out_dir, workers=None, scheduler=None, serial=False, progress=True,
              sweep_file=None, batch=None):
    """Run every case of `sweep` not done yet in `out_dir`; returns a summary dict.

    Parameters
    ----------
    sweep : Sweep
    out_dir : str or Path
    workers : int, optional
        Local worker processes (default: the machine's cores).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    serial : bool
        Run in this process, one case after another (no Dask).
    progress : bool
        A progress bar with rate and ETA (tqdm, on stderr).
    sweep_file : Path, optional
        Copied into `out_dir` as ``sweep.yaml``.
    batch : int, optional
        Cases per task on a local cluster (default: :func:`batch_size`).

    Returns
    -------
    dict
        ``cases``, ``skipped`` (done before), ``ran``, ``errors``, ``seconds``, ``rows``,
        ``workers``.
    """
    from tqdm import tqdm
    out_dir = Path(out_dir).resolve()   # local workers write into it from their own cwd
    (out_dir / CASES_DIR).mkdir(parents=True, exist_ok=True)
    if sweep_file is not None:
        shutil.copyfile(sweep_file, out_dir / "sweep.yaml")
    specs = case_specs(sweep)
    keys = list(dict.fromkeys(s["key"] for s in specs))
    done = {p.stem for p in (out_dir / CASES_DIR).glob("*.parquet")}
    todo = list({s["key"]: s for s in specs if s["key"] not in done}.values())
    bar = tqdm(total=len(todo), unit="case", disable=not progress, file=sys.stderr,
               desc=sweep.name)
    errors, t0, n_workers = 0, time.perf_counter(), 1
    try:
        if serial or not todo:
            for spec in todo:
                rows = run_case(spec)
                errors += rows[0]["status"] == "error"
                _write_case(out_dir, spec["key"], rows)
                bar.update()
        else:
            client, cluster = dask_client(workers or os.cpu_count(), scheduler)
            try:
                n_workers = len(client.scheduler_info()["workers"])
                if cluster is not None:
                    errors = _run_local(client, todo, out_dir, n_workers,
                                        batch or batch_size(len(todo), n_workers), bar)
                else:
                    errors = _run_remote(client, todo, out_dir, bar)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        bar.close()
    seconds = time.perf_counter() - t0
    table = _combine(out_dir, keys)
    return dict(cases=len(keys), skipped=len(keys) - len(todo), ran=len(todo), errors=errors,
                seconds=seconds, rows=0 if table is None else table.num_rows, workers=n_workers)
