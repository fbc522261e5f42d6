"""``pgbox-sim test SUITE.yaml``: run a suite's cases against the controller under test, give
each expectation its verdict, write the reports (docs/testing.md).

    pgbox-sim test SUITE.yaml --out DIR [--case NAME ...] [--jobs N] [--realtime] [--offline]
        [--no-compose] [--controller YAML] [--keep-bags all|failed|none]

Exit status 0 when every case passed, 1 when some failed or could not run (an *error*: the
controller did not start, a non-finite state), 2 for a bad suite file (one line naming the
field and the value).
"""
import math
import multiprocessing
import os
import shutil
import sys
import tempfile
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from ..model.validate import ConfigError
from .suite_file import load_suite
from .suite_offline import CaseRunError, run_case
from .suite_reports import plot_data, robustness_text, write_junit, write_report
from .verdicts import evaluate


@dataclass
class CaseResult:
    """What a case came to."""

    case: object
    status: str                   # passed, failed, error
    verdicts: list = field(default_factory=list)
    error: str = ""
    wall_s: float = 0.0           # [s] of wall time
    sim_s: float = 0.0            # [s] simulated
    plot: dict = None             # plot_data of the record (None: it did not run)
    faults: list = field(default_factory=list)   # (t [s], labels in force) at each change
    diagnostics: list = field(default_factory=list)   # (t [s], level, code, message) reported

    @property
    def failed_expectations(self):
        """The failed verdicts."""
        return [v for v in self.verdicts if not v.passed]


def runs_on_ros(suite):
    """Whether the suite's cases run against a ROS 2 node: ``command:`` and ``external:``
    always, ``example:`` unless the suite is run offline (``--offline``), ``python:`` never."""
    kind = suite.controller[0]
    return kind in ("command", "external") or (kind == "example" and not suite.offline)


def run_one(suite, case, bag_dir=None):
    """Run one case and judge it; never raises (a case that cannot run is an error). A ROS
    run leaves the case's rosbag2 in `bag_dir` (default: a temporary directory, removed)."""
    t0 = time.perf_counter()
    try:
        if runs_on_ros(suite):
            from .suite_ros import run_case_ros
            realtime = suite.mode == "realtime"
            if bag_dir is None:
                with tempfile.TemporaryDirectory(prefix="pgbox_case_") as tmp:
                    record = run_case_ros(suite, case, Path(tmp) / "bag", realtime)
            else:
                shutil.rmtree(bag_dir, ignore_errors=True)
                shutil.rmtree(f"{bag_dir}_logs", ignore_errors=True)
                record = run_case_ros(suite, case, bag_dir, realtime)
        else:
            record = run_case(suite, case)
    except (CaseRunError, ConfigError) as exc:
        return CaseResult(case, "error", error=str(exc), wall_s=time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a controller of the user's may raise anything
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return CaseResult(case, "error", error=f"{type(exc).__name__}: {exc} "
                                               f"({Path(where.filename).name}:{where.lineno})",
                          wall_s=time.perf_counter() - t0)
    gb = suite.powertrain.gearbox
    verdicts = [evaluate(e, record, gb) for e in case.expect]
    status = "passed" if all(v.passed for v in verdicts) else "failed"
    plot = plot_data(record)
    return CaseResult(case, status, verdicts, wall_s=time.perf_counter() - t0,
                      sim_s=float(record["t"][-1] - record["t"][0]), plot=plot,
                      faults=list(record.get("faults", [])),
                      diagnostics=list(record.get("diagnostics", [])))


#: The suites a worker runs, by (path, options): loaded once a worker, or (a forked worker)
#: the parent's own.
_SUITES = {}


def _suite_key(path, options):
    return str(path), repr(sorted(options.items()))


def _run_by_name(path, name, options, bag_dir):
    key = _suite_key(path, options)
    suite = _SUITES.get(key)
    if suite is None:
        suite = _SUITES[key] = load_suite(path, options.get("controller"))
        suite.offline = options.get("offline", suite.offline)
        suite.mode = options.get("mode", suite.mode)
        suite.compose = options.get("compose", suite.compose)
    return run_one(suite, next(c for c in suite.cases if c.name == name), bag_dir)


def _forks():
    """Whether offline workers are forked from this process (POSIX but macOS, where fork is
    not safe with the system's libraries): they start at once, with the modules and the suite
    this process has loaded, instead of a new interpreter importing them."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def _own_domain(ids):
    """A worker's initializer: a ROS domain id of its own, so that parallel cases do not meet."""
    os.environ["ROS_DOMAIN_ID"] = str(ids.get())


def _bag_dir(bags, case):
    return None if bags is None else Path(bags) / case.name


def _keep(result, keep, bag_dir):
    """Remove a case's bag unless `keep` (all, failed, none) keeps it."""
    if bag_dir is not None and (keep == "none" or (keep == "failed" and
                                                   result.status == "passed")):
        shutil.rmtree(bag_dir, ignore_errors=True)
        shutil.rmtree(f"{bag_dir}_logs", ignore_errors=True)


def run_suite(suite, names=None, jobs=1, on_result=None, bags=None, keep="all",
              scheduler=None):
    """Run the cases of `suite` (all, or those named), `jobs` at once in worker processes,
    each with a ROS domain id of its own; results in the suite's order. `on_result(result)`
    is called as each one ends. A ROS run writes each case's rosbag2 to ``bags/<case>``
    (kept as `keep` says: all, failed, none). With `scheduler` (a Dask scheduler's address)
    an offline suite's cases run on that cluster's workers instead."""
    cases = [c for c in suite.cases if names is None or c.name in names]
    results = {}
    if scheduler:
        if runs_on_ros(suite):
            raise ConfigError(f"--scheduler {scheduler}: a cluster runs offline suites (the "
                              f"example controller with --offline, or a python: class); "
                              f"this suite's controller is a ROS 2 node")
        for r in _on_cluster(suite, cases, scheduler):
            results[r.case.name] = r
            if on_result:
                on_result(r)
    elif jobs <= 1 or len(cases) <= 1:
        for c in cases:
            results[c.name] = r = run_one(suite, c, _bag_dir(bags, c))
            _keep(r, keep, _bag_dir(bags, c))
            if on_result:
                on_result(r)
    else:
        options = dict(controller=suite.controller_override, offline=suite.offline,
                       mode=suite.mode, compose=suite.compose)
        if not runs_on_ros(suite) and _forks():
            # no ROS in the workers: forked from here, the suite already loaded
            _SUITES.clear()   # (a file loaded by an earlier run may have changed since)
            _SUITES[_suite_key(suite.path, options)] = suite
            pool_args = dict(mp_context=multiprocessing.get_context("fork"))
        else:   # a new interpreter each (no ROS state inherited), a domain id of its own
            base = int(os.environ.get("ROS_DOMAIN_ID", "0"))
            ids = multiprocessing.get_context("spawn").Manager().Queue()
            for k in range(jobs):
                ids.put((base + 1 + k) % 230)
            pool_args = dict(mp_context=multiprocessing.get_context("spawn"),
                             initializer=_own_domain, initargs=(ids,))
        with ProcessPoolExecutor(max_workers=jobs, **pool_args) as pool:
            # the longest first: the short ones fill in at the end (no job left running one
            # long case alone while the others are done)
            futures = {pool.submit(_run_by_name, suite.path, c.name, options,
                                   _bag_dir(bags, c)): c
                       for c in sorted(cases, key=lambda c: -c.duration)}
            for fut in as_completed(futures):
                r = fut.result()
                r.case = futures[fut]   # the parent's case object (same content)
                for v in r.verdicts:    # and its expectations
                    v.expectation = next(e for e in r.case.expect
                                         if e.where == v.expectation.where)
                results[r.case.name] = r
                _keep(r, keep, _bag_dir(bags, r.case))
                if on_result:
                    on_result(r)
    return [results[c.name] for c in cases]


def _on_cluster(suite, cases, scheduler):
    """The results of `cases` run on the Dask cluster of `scheduler`, as each ends (the
    longest first); each worker runs the bench's offline loop on the suite sent to it."""
    from distributed import Client, as_completed as done_in_turn
    with Client(scheduler) as client:
        order = sorted(cases, key=lambda c: -c.duration)
        futures = client.map(run_one, [suite] * len(order), order, pure=False)
        for fut in done_in_turn(futures):
            r = fut.result()
            r.case = next(c for c in cases if c.name == r.case.name)   # the parent's objects
            for v in r.verdicts:
                v.expectation = next(e for e in r.case.expect
                                     if e.where == v.expectation.where)
            yield r


def main(args):
    """``pgbox-sim test``: exit status 0, 1 or 2."""
    try:
        suite = load_suite(args.suite, args.controller)
    except ConfigError as exc:
        print(f"pgbox-sim test: {exc}", file=sys.stderr)
        return 2
    names = args.case or None
    unknown = [n for n in names or () if n not in {c.name for c in suite.cases}]
    if unknown:
        print(f"pgbox-sim test: --case {unknown[0]!r}: no such case in {args.suite} "
              f"({', '.join(c.name for c in suite.cases)})", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print(f"pgbox-sim test: --jobs {args.jobs}: must be >= 1", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.offline:
        suite.offline = True
    if args.realtime:
        suite.mode = "realtime"
    if args.no_compose:
        suite.compose = False
    from tqdm import tqdm
    tqdm.monitor_interval = 0   # no monitor thread: offline workers are forked from here
    n = len(names) if names else len(suite.cases)
    t0 = time.perf_counter()
    with tqdm(total=n, desc=suite.name, unit="case", file=sys.stderr,
              disable=not sys.stderr.isatty()) as bar:
        def report(r):
            tail = (f": {r.error}" if r.status == "error" else
                    "".join(f"\n    {v.expectation.where}: {v.message} (robustness "
                            f"{robustness_text(v.robustness)})" for v in r.failed_expectations))
            bar.write(f"{r.status.upper():7s} {r.case.name} ({r.sim_s:.1f} s simulated in "
                      f"{r.wall_s:.2f} s){tail}")
            bar.update(1)
        results = run_suite(suite, names, args.jobs, report, bags=out / "bags",
                            keep=args.keep_bags, scheduler=getattr(args, "scheduler", None))
    wall = time.perf_counter() - t0
    write_junit(results, suite, out / "junit.xml")
    write_report(results, suite, out)
    sim = sum(r.sim_s for r in results)
    counts = {s: sum(r.status == s for r in results) for s in ("passed", "failed", "error")}
    print(f"{suite.name}: {counts['passed']} passed, {counts['failed']} failed, "
          f"{counts['error']} errors; {sim:.1f} s simulated in {wall:.1f} s "
          f"({sim / wall if wall > 0 else math.inf:.1f}x real time); reports in {out}")
    return 0 if counts["passed"] == len(results) else 1
