"""``pg.run_suite``: a test-bench suite run from Python, its verdicts handed back as a table
(docs/python.md)."""
import math
from pathlib import Path

from ..testbench.suite_file import load_suite
from ..testbench.suite_run import run_suite as run_cases


class SuiteRun:
    """The results of a suite: ``suite`` (as read), ``results`` (a
    :class:`~pgbox_sim.testbench.suite_run.CaseResult` a case, in the suite's order)."""

    def __init__(self, suite, results):
        self.suite, self.results = suite, results

    @property
    def passed(self):
        """True when every case passed."""
        return all(r.status == "passed" for r in self.results)

    def to_pandas(self):
        """One row an expectation: ``case``, ``status`` (of the case), ``expectation`` (as
        written), ``passed``, ``time`` [s] of the first violation, ``value`` there, ``worst``
        over the window, ``limit``, ``robustness`` (the signed margin, in the expectation's
        unit: docs/testing.md), ``label`` (its name, else ``expect[k]``), ``gear`` and
        ``phase`` then, ``message``; a case that could not run is one row with its error."""
        import pandas as pd
        rows = []
        for r in self.results:
            for v in r.verdicts:
                rows.append({"case": r.case.name, "status": r.status,
                             "expectation": v.expectation.text, "passed": v.passed,
                             "time": v.time, "value": v.value, "worst": v.worst,
                             "limit": v.limit, "robustness": v.robustness,
                             "label": v.expectation.label, "gear": v.gear, "phase": v.phase,
                             "message": v.message})
            if not r.verdicts:
                rows.append({"case": r.case.name, "status": r.status, "expectation": "",
                             "passed": False, "time": math.nan, "value": math.nan,
                             "worst": math.nan, "limit": "", "robustness": math.nan,
                             "label": "", "gear": None, "phase": "", "message": r.error})
        return pd.DataFrame(rows)

    def __repr__(self):
        counts = {s: sum(r.status == s for r in self.results)
                  for s in ("passed", "failed", "error")}
        return (f"SuiteRun({self.suite.name!r}: {counts['passed']} passed, {counts['failed']} "
                f"failed, {counts['error']} errors)")


def run_suite(path, offline=False, jobs=1, cases=None, controller=None, out=None):
    """Run the suite file `path` as ``pgbox-sim test`` does, and hand its results back.

    Parameters
    ----------
    path : str or Path
        A suite file (docs/testing.md).
    offline : bool
        The example controller in this process, without ROS (as ``--offline``).
    jobs : int
        Cases run at once, in worker processes.
    cases : list of str
        Only these cases (default: all).
    controller : dict or str
        Another controller instead of the suite's, as its ``controller`` key
        (``{"example": "zf_8hp70_car_miscalibrated"}``), as ``--controller``.
    out : str or Path
        Where to write ``junit.xml``, ``report.md`` with its PNGs and, in ROS runs, the bags
        (default: nothing written, the bags of a ROS run removed).

    Returns
    -------
    SuiteRun

    Raises
    ------
    pgbox_sim.model.validate.ConfigError
        On a bad suite file (naming the field), or a case name the suite does not have.
    """
    from ..model.validate import ConfigError
    suite = load_suite(Path(path), controller)
    if offline:
        suite.offline = True
    names = list(cases) if cases else None
    unknown = [n for n in names or () if n not in {c.name for c in suite.cases}]
    if unknown:
        raise ConfigError(f"cases: {unknown[0]!r} is not a case of {path} "
                          f"({', '.join(c.name for c in suite.cases)})")
    bags = Path(out) / "bags" if out is not None else None
    results = run_cases(suite, names, jobs, bags=bags)
    if out is not None:
        from ..testbench.suite_reports import write_junit, write_report
        Path(out).mkdir(parents=True, exist_ok=True)
        write_junit(results, suite, Path(out) / "junit.xml")
        write_report(results, suite, out)
    return SuiteRun(suite, results)
