"""``pgbox-sim``: offline runs, plots, scoring and the benchmark.

    pgbox-sim run SCENARIO.yaml --out RUN.csv [--plot RUN.png] [--events EVENTS.csv]
    pgbox-sim plot BAG_OR_CSV --out RUN.png
    pgbox-sim quality BAG_OR_CSV [--gearbox GEARBOX.yaml]
    pgbox-sim score REF.csv RUN.csv
    pgbox-sim bench [--scenario S.yaml --ref REF.csv]
    pgbox-sim info GEARBOX.yaml [--json]

Bad input exits with status 2 and one line naming the field and the value.
"""
import argparse
import sys
from pathlib import Path

from ..model.config_files import SOURCE_TREE
from ..model.validate import ConfigError

DEFAULT_BENCH = SOURCE_TREE / "test" / "data" / "upshift_3_4.yaml"
PROGRESS_MIN_STEPS = 20000  # runs at least this long report progress on stderr


def _run(args):
    from ..model.gearbox_file import load_gearbox
    from ..model.run import run_scenario
    from ..model.scenario import load_scenario
    gearbox = load_gearbox(args.gearbox) if args.gearbox else None
    scenario = load_scenario(args.scenario, gearbox=gearbox)
    progress = None
    if scenario.n_steps >= PROGRESS_MIN_STEPS:
        def progress(done, total):
            print(f"  {100 * done // total:3d}% ({done}/{total} steps)", file=sys.stderr)
    if args.solver == "bdf":   # the variable-step comparison (analysis/bdf.py), same lock logic
        from ..analysis.bdf import run_bdf
        result = run_bdf(scenario, rtol=args.rtol)
    else:
        result = run_scenario(scenario, progress=progress)
    _write(result.write_csv, args.out)
    if args.events:
        _write(result.write_events, args.events)
    if args.plot:
        from ..analysis.plotting import plot_run
        pressures = {c: result.pressures[:, i] for i, c in enumerate(scenario.gearbox.clutch_names)
                     if result.pressures[:, i].any()}
        _write(lambda p: plot_run(result.as_columns(), p, title=Path(args.scenario).stem,
                                  pressures=pressures, gearbox=scenario.gearbox), args.plot)
    for t, clutch, kind, torque, cap in result.events:
        print(f"  t={t:.6f} s  {clutch} {kind:6s} torque {torque:9.1f} N*m  capacity {cap:9.1f} N*m")
    print(f"wrote {args.out}: {scenario.n_steps + 1} rows, {len(result.events)} lock/unlock events")
    return 0


def _write(writer, path):
    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        writer(path)
    except OSError as exc:
        raise ConfigError(f"cannot write {path}: {exc.strerror}") from None


def _load_run(path, namespace=None):
    """A run from a rosbag2 directory or a run CSV: the bag reader's dict (``stream``, and for
    a bag ``requests``, ``quality``, ``topic``)."""
    path = Path(path)
    if path.is_dir():
        from ..recording.bag import read_run
        try:
            return read_run(path, namespace=namespace)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    from ..model.run_csv import read_run_csv
    try:
        return dict(stream=read_run_csv(path), requests=None, quality=[], topic=None,
                    gearbox=None)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"{path}: neither a rosbag2 directory nor a run CSV ({exc})") from None


def _run_gearbox(run, spec):
    """The gearbox of a run: `spec` (--gearbox) if given, else the bundled box the run names
    (a bag's frame id) or whose elements it has; None if none fits."""
    from ..model.gearbox_file import load_gearbox
    from ..model.powertrain import gearbox_of_run
    from ..model.run_csv import clutch_names
    if spec:
        return load_gearbox(spec)
    stream = run["stream"]
    n_inertias = sum(1 for c in stream if c.startswith("omega_"))
    return gearbox_of_run(clutch_names(stream), n_inertias, run.get("gearbox"))


def _plot(args):
    from ..control.shift_quality import find_shifts
    from ..analysis.plotting import plot_run
    run = _load_run(args.run, args.namespace)
    title = Path(args.run).name + (f" ({run['topic']})" if run["topic"] else "")
    shifts = run["requests"]
    gearbox = _run_gearbox(run, None)
    if not shifts and gearbox is not None:   # no recorded requests: the lock-state changes
        shifts = find_shifts(run["stream"], gearbox)
    _write(lambda p: plot_run(run["stream"], p, title=title, shifts=shifts, gearbox=gearbox),
           args.out)
    print(f"wrote {args.out}")
    return 0


def _quality(args):
    from ..control.shift_quality import format_table, shift_reports
    from ..model.run_csv import clutch_names
    run = _load_run(args.run, args.namespace)
    stream = run["stream"]
    gearbox = _run_gearbox(run, args.gearbox)
    if gearbox is None:
        raise ConfigError(f"{args.run}: elements {clutch_names(stream)} are those of no bundled "
                          "gearbox; pass --gearbox GEARBOX.yaml")
    missing = [c for c in clutch_names(stream) if c not in gearbox.clutch_names]
    if missing:
        raise ConfigError(f"{args.run}: clutches {missing} are not in the gearbox "
                          f"{gearbox.name}; pass the run's --gearbox")
    clutches = list(gearbox.clutch_names)
    source = "the recorded gear requests" if run["requests"] else "the lock-state changes"
    reports = shift_reports(stream, gearbox, requests=run["requests"] or None)
    print(f"shift quality of {args.run}, computed from the state stream (shifts from {source}):")
    print("\n".join(format_table(reports, clutches)) if reports else "  no shifts found")
    if run["quality"]:
        from ..recording.bag import quality_from_msg
        print(f"\nshift quality published live during the run ({len(run['quality'])} reports):")
        print("\n".join(format_table([quality_from_msg(m) for m in run["quality"]], clutches)))
    return 0


def _score(args):
    from ..model.run_csv import read_run_csv
    from ..analysis.scoring import score
    try:
        ref, sim = read_run_csv(args.ref), read_run_csv(args.run)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(str(exc)) from None
    result = score(ref, sim)
    print(result.summary())
    return 0 if result.passed else 1


def _bench(args):
    from ..analysis.step_bench import run_bench
    ref = args.ref or str(Path(args.scenario).with_suffix("")) + ".ref.csv"
    if not Path(ref).is_file():
        raise ConfigError(f"--ref: reference {ref} not found")
    figures = run_bench(args.scenario, ref)
    return 0 if figures["passed"] else 1


def _info(args):
    import json

    from ..model.powertrain import load_powertrain
    from ..analysis.gearbox_info import format_info, info
    gearbox = load_powertrain(args.gearbox).gearbox   # a powertrain's: its parts' members too
    if args.json:
        print(json.dumps(info(gearbox), indent=1))
    else:
        print("\n".join(format_info(gearbox)))
    return 0


def _bag_repair(args):
    from ..recording.bag_repair import RepairError, repair
    try:
        done = repair(args.bag)
    except RepairError as exc:
        raise ConfigError(str(exc)) from None
    total = sum(done["messages"].values())
    print(f"{args.bag}: {total} messages recovered ("
          + ", ".join(f"{k} {v}" for k, v in done["messages"].items())
          + f"); the unfinished file kept as {done['moved']}")
    return 0


def _sweep(args):
    from ..sweeps.sweep_file import load_sweep
    from ..sweeps.sweep_run import run_sweep
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: must be >= 1")
    sweep = load_sweep(args.sweep)
    done = run_sweep(sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                     serial=args.serial, progress=not args.quiet, sweep_file=args.sweep)
    rate = done["ran"] / done["seconds"] if done["seconds"] > 0 and done["ran"] else 0.0
    print(f"{sweep.name}: {done['cases']} cases ({done['skipped']} done before, {done['ran']} "
          f"run in {done['seconds']:.1f} s, {rate:.1f} cases/s on {done['workers']} worker"
          f"{'s' if done['workers'] != 1 else ''}; {done['errors']} with an error); "
          f"{done['rows']} rows in {Path(args.out) / 'results.parquet'}")
    return 0


def _sweep_report(args):
    from ..sweeps.sweep_report import heatmaps, read_results, summary_lines
    df = read_results(args.dir)
    print("\n".join(summary_lines(df)))
    if not args.no_plots:
        for path in heatmaps(df, args.dir, args.x, args.y):
            print(f"wrote {path}")
    return 0


def _falsify(args):
    from ..falsification.search_file import load_search
    from ..falsification.search_run import run_search, summary
    search = load_search(args.search)
    unknown = [r for r in args.requirement or () if r not in search.requirement_names]
    if unknown:
        raise ConfigError(f"--requirement {unknown[0]}: not a requirement of {args.search} "
                          f"({', '.join(search.requirement_names)})")
    for key in ("budget", "runs"):
        value = getattr(args, key)
        if value is not None and value < 1:
            raise ConfigError(f"--{key} {value}: must be >= 1")
    found = run_search(search, args.out, budget=args.budget, seed=args.seed, runs=args.runs,
                       requirements=args.requirement, workers=args.workers,
                       scheduler=args.scheduler, serial=args.serial, progress=not args.quiet)
    falsified = 0
    for name, runs_rows in found.items():
        hit, n, mean, median = summary(runs_rows)
        falsified += hit
        print(f"{name}: falsified in {hit} of {n} runs" +
              (f", mean {mean:.1f} and median {median:.1f} evaluations; counterexample "
               f"{args.out}/counterexample_{name}.yaml" if hit else ""))
    print(f"{search.name}: evaluations in {args.out}/evaluations.parquet, report "
          f"{args.out}/report.md")
    return 1 if falsified else 0


def _test(args):
    from ..testbench.suite_run import main as run_tests
    return run_tests(args)


def _dask_options(parser):
    """Where a sweep's or a search's drives run (``--workers``, ``--scheduler`` or
    ``--serial``), and ``--quiet``."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local Dask worker processes (default: "
                                                   "cores)")
    where.add_argument("--scheduler", help="address of a running Dask scheduler")
    where.add_argument("--serial", action="store_true", help="in this process, no Dask")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def build_parser():
    """The argparse parser of ``pgbox-sim``."""
    ap = argparse.ArgumentParser(prog="pgbox-sim", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="simulate a scenario offline and write the CSV")
    r.add_argument("scenario", help="scenario YAML (docs/model.md section 6)")
    r.add_argument("--out", required=True, help="CSV to write")
    r.add_argument("--plot", help="PNG plot to write")
    r.add_argument("--events", help="CSV of the located lock/unlock events")
    r.add_argument("--gearbox", help="gearbox YAML (default: the scenario's or six_speed)")
    r.add_argument("--solver", choices=("fixed", "bdf"), default="fixed",
                   help="fixed: the model's fixed step (default); bdf: scipy solve_ivp BDF with "
                        "no step limit and the same lock logic, for comparison")
    r.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance of --solver bdf")
    r.set_defaults(func=_run)
    p = sub.add_parser("plot", help="plot a run: speeds, slips, torques, pressures, locks")
    p.add_argument("run", help="rosbag2 directory (pgbox-record, ros2 bag record) or run CSV")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--namespace", help="namespace of the gearbox topics in a bag "
                                       "(default: the first GearboxState topic)")
    p.set_defaults(func=_plot)
    q = sub.add_parser("quality", help="shift-quality table of a run (bag or CSV)")
    q.add_argument("run", help="rosbag2 directory or run CSV")
    q.add_argument("--gearbox", help="gearbox YAML of the run (default: the bundled box the run "
                                     "names or whose elements it has)")
    q.add_argument("--namespace", help="namespace of the gearbox topics in a bag")
    q.set_defaults(func=_quality)
    s = sub.add_parser("score", help="score a run against a reference (compare.py limits)")
    s.add_argument("ref")
    s.add_argument("run")
    s.set_defaults(func=_score)
    b = sub.add_parser("bench", help="benchmark the model core")
    b.add_argument("--scenario", default=str(DEFAULT_BENCH))
    b.add_argument("--ref", help="reference CSV (default: SCENARIO with .ref.csv)")
    b.set_defaults(func=_bench)
    i = sub.add_parser("info", help="gear ratios, steps, shift matrix, static torques, slips")
    i.add_argument("gearbox", help="gearbox YAML, or a bundled box by name (zf_8hp70)")
    i.add_argument("--json", action="store_true", help="the same as JSON")
    i.set_defaults(func=_info)
    f = sub.add_parser("bag-repair", help="make a bag whole that a killed recorder left "
                                          "unfinished (no metadata.yaml)")
    f.add_argument("bag", help="the bag directory")
    f.set_defaults(func=_bag_repair)
    w = sub.add_parser("sweep", help="run a sweep file's cases (Dask) into a Parquet table")
    w.add_argument("sweep", help="sweep YAML (docs/sweeps.md)")
    w.add_argument("--out", required=True, help="results directory (a rerun resumes it)")
    _dask_options(w)
    w.set_defaults(func=_sweep)
    rr = sub.add_parser("sweep-report", help="summary table and heatmaps of a sweep's results")
    rr.add_argument("dir", help="the sweep's --out directory")
    rr.add_argument("--x", help="factor on the maps' x axis (default: the first)")
    rr.add_argument("--y", help="factor on the maps' y axis (default: the second)")
    rr.add_argument("--no-plots", action="store_true", help="the table only")
    rr.set_defaults(func=_sweep_report)
    fz = sub.add_parser("falsify", help="search for the drive that breaks a requirement "
                                        "(Dask; docs/falsify.md)")
    fz.add_argument("search", help="search YAML (docs/falsify.md)")
    fz.add_argument("--out", required=True, help="directory of the evaluations and reports")
    fz.add_argument("--budget", type=int, default=None,
                    help="evaluations a search may take (default: the file's, else 300)")
    fz.add_argument("--seed", type=int, default=0, help="the first run's seed (run r: S + r)")
    fz.add_argument("--runs", type=int, default=1, help="seeded runs of each search")
    fz.add_argument("--requirement", action="append", metavar="NAME",
                    help="search only this requirement (repeat for more)")
    _dask_options(fz)
    fz.set_defaults(func=_falsify)
    t = sub.add_parser("test", help="run a test suite's cases against a controller, with "
                                    "verdicts, junit.xml and report.md (docs/testing.md)")
    t.add_argument("suite", help="test suite YAML")
    t.add_argument("--out", required=True, help="directory of the reports")
    t.add_argument("--case", action="append", metavar="NAME", help="run only this case "
                                                                  "(repeat for more)")
    t.add_argument("--jobs", type=int, default=1, help="cases run at once (worker processes)")
    t.add_argument("--controller", metavar="YAML", default=None,
                   help="the controller under test instead of the suite's, as the suite's "
                        "controller key: '{example: zf_8hp70_car_miscalibrated}', "
                        "'{python: my_pkg.tcu:MyTcu}' (the next version against the same cases)")
    t.add_argument("--realtime", action="store_true",
                   help="run gearbox_sim on its own clock, as on a rig (default: lockstep)")
    t.add_argument("--offline", action="store_true",
                   help="run the example controller in this process, without ROS")
    t.add_argument("--no-compose", action="store_true",
                   help="lockstep: run the example controller node as a process of its own "
                        "(default: composed with gearbox_sim in one process)")
    t.add_argument("--keep-bags", choices=("all", "failed", "none"), default="all",
                   help="which cases' rosbag2 to keep in DIR/bags (ROS runs)")
    t.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run an offline suite's cases on this Dask scheduler's workers")
    t.set_defaults(func=_test)
    return ap


def main(argv=None):
    """Entry point; returns the exit status (2 on bad input)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"pgbox-sim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
