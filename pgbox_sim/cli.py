"""``pgbox-sim``: offline runs, plots, scoring and the benchmark.

    pgbox-sim run SCENARIO.yaml --out RUN.csv [--plot RUN.png] [--events EVENTS.csv]
    pgbox-sim plot RUN.csv --out RUN.png
    pgbox-sim score REF.csv RUN.csv
    pgbox-sim bench [--scenario S.yaml --ref REF.csv]

Bad input exits with status 2 and one line naming the field and the value.
"""
import argparse
import sys
from pathlib import Path

from .validate import ConfigError

REPO = Path(__file__).resolve().parent.parent
DEFAULT_BENCH = REPO / "test" / "data" / "upshift_3_4.yaml"
PROGRESS_MIN_STEPS = 20000  # runs at least this long report progress on stderr


def _run(args):
    from .gearbox import load_gearbox
    from .run import run_scenario
    from .scenario import load_scenario
    gearbox = load_gearbox(args.gearbox) if args.gearbox else None
    scenario = load_scenario(args.scenario, gearbox=gearbox)
    progress = None
    if scenario.n_steps >= PROGRESS_MIN_STEPS:
        def progress(done, total):
            print(f"  {100 * done // total:3d}% ({done}/{total} steps)", file=sys.stderr)
    result = run_scenario(scenario, progress=progress)
    _write(result.write_csv, args.out)
    if args.events:
        _write(result.write_events, args.events)
    if args.plot:
        from .plotting import plot_run
        from .scoring import result_columns
        pressures = {c: result.pressures[:, i] for i, c in enumerate(scenario.gearbox.clutch_names)
                     if result.pressures[:, i].any()}
        _write(lambda p: plot_run(result_columns(result), p, title=Path(args.scenario).stem,
                                  pressures=pressures), args.plot)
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


def _plot(args):
    from .plotting import plot_run
    from .scoring import read_run_csv
    try:
        cols = read_run_csv(args.run)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"{args.run}: not a run CSV ({exc})") from None
    _write(lambda p: plot_run(cols, p, title=Path(args.run).stem), args.out)
    print(f"wrote {args.out}")
    return 0


def _score(args):
    from .scoring import read_run_csv, score
    try:
        ref, sim = read_run_csv(args.ref), read_run_csv(args.run)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(str(exc)) from None
    result = score(ref, sim)
    print(result.summary())
    return 0 if result.passed else 1


def _bench(args):
    from .bench import run_bench
    ref = args.ref or str(Path(args.scenario).with_suffix("")) + ".ref.csv"
    if not Path(ref).is_file():
        raise ConfigError(f"--ref: reference {ref} not found")
    figures = run_bench(args.scenario, ref)
    return 0 if figures["passed"] else 1


def build_parser():
    """The argparse parser of ``pgbox-sim``."""
    ap = argparse.ArgumentParser(prog="pgbox-sim", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="simulate a scenario offline and write the CSV")
    r.add_argument("scenario", help="scenario YAML (MODEL.md section 6)")
    r.add_argument("--out", required=True, help="CSV to write")
    r.add_argument("--plot", help="PNG plot to write")
    r.add_argument("--events", help="CSV of the located lock/unlock events")
    r.add_argument("--gearbox", help="gearbox YAML (default: the scenario's or six_speed)")
    r.set_defaults(func=_run)
    p = sub.add_parser("plot", help="plot a run CSV")
    p.add_argument("run")
    p.add_argument("--out", required=True)
    p.set_defaults(func=_plot)
    s = sub.add_parser("score", help="score a run against a reference (compare.py limits)")
    s.add_argument("ref")
    s.add_argument("run")
    s.set_defaults(func=_score)
    b = sub.add_parser("bench", help="benchmark the model core")
    b.add_argument("--scenario", default=str(DEFAULT_BENCH))
    b.add_argument("--ref", help="reference CSV (default: SCENARIO with .ref.csv)")
    b.set_defaults(func=_bench)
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
