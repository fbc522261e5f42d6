"""The test bench as a pytest plugin (registered by the package, entry point ``pytest11``):
``pytest SUITE.yaml`` (and ``colcon test``, ``--junitxml``) collects each case of a suite file
as a test item, with its verdicts as the failure's message.

A YAML file is a suite when its top level has ``plant``, ``controller`` and ``cases``; other
YAML files are left alone. A suite file that does not check out fails its collection with the
one line ``pgbox-sim test`` prints.
"""
import pytest
import yaml

SUITE_MARKERS = ("plant", "controller", "cases")
#: The results of the cases run, by suite, for the reports of --pgbox-out at the session's end.
RESULTS = pytest.StashKey[dict]()


class CaseFailed(Exception):
    """A case whose expectations did not all hold, or that could not run."""


def _is_suite(path):
    try:
        with open(path) as f:
            data = yaml.load(f, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and all(k in data for k in SUITE_MARKERS)


def pytest_addoption(parser):
    """``--pgbox-offline``: the suites' example controller in process, no ROS (as
    ``pgbox-sim test --offline``); ``--pgbox-out DIR``: each suite's ``report.md`` with a PNG
    a case, its ``junit.xml`` and (ROS runs) the bags, in ``DIR/<suite name>/``, as
    ``pgbox-sim test --out`` writes them; ``--pgbox-controller YAML``: the suites' cases
    against another controller, as ``pgbox-sim test --controller``."""
    parser.addoption("--pgbox-offline", action="store_true", default=False,
                     help="pgbox_sim suites: run the example controller in process, no ROS")
    parser.addoption("--pgbox-out", default=None, metavar="DIR",
                     help="pgbox_sim suites: write each suite's report.md, its PNGs, "
                          "junit.xml and bags to DIR/<suite name>/")
    parser.addoption("--pgbox-controller", default=None, metavar="YAML",
                     help="pgbox_sim suites: run the cases against this controller, given as "
                          "a suite's controller key: '{python: \"my_tcu:MyTcu\"}'")


def _out_dir(config, suite):
    """``DIR/<suite name>`` of ``--pgbox-out DIR``, or None."""
    from pathlib import Path
    out = config.getoption("pgbox_out", default=None)
    return Path(out) / suite.name if out else None


def pytest_sessionfinish(session):
    """The reports of the suites whose cases ran, where ``--pgbox-out`` asks for them."""
    from .suite_reports import write_junit, write_report
    for suite, results in session.config.stash.get(RESULTS, {}).values():
        out = _out_dir(session.config, suite)
        order = {c.name: k for k, c in enumerate(suite.cases)}
        results = sorted(results, key=lambda r: order[r.case.name])
        out.mkdir(parents=True, exist_ok=True)
        write_junit(results, suite, out / "junit.xml")
        write_report(results, suite, out)


def pytest_collect_file(parent, file_path):
    """Collect suite files given to pytest (or found under its paths)."""
    if file_path.suffix in (".yaml", ".yml") and _is_suite(file_path):
        return SuiteFile.from_parent(parent, path=file_path)
    return None


class SuiteFile(pytest.File):
    """One suite file: its cases."""

    def collect(self):
        from ..model.validate import ConfigError
        from .suite_file import load_suite
        try:
            suite = load_suite(self.path,
                               self.config.getoption("pgbox_controller", default=None))
        except ConfigError as exc:
            raise self.CollectError(f"pgbox-sim test: {exc}") from None
        if self.config.getoption("pgbox_offline", default=False):
            suite.offline = True
        for case in suite.cases:
            item = CaseItem.from_parent(self, name=case.name)
            item.suite, item.case = suite, case
            if case.requirement:
                item.user_properties.append(("requirement", case.requirement))
            yield item


class CaseItem(pytest.Item):
    """One case: runs it, fails with the failed expectations."""

    suite = case = None

    def runtest(self):
        from .suite_run import run_one
        out = _out_dir(self.config, self.suite)
        bag_dir = out / "bags" / self.case.name if out is not None else None
        result = run_one(self.suite, self.case, bag_dir)
        if out is not None:   # for the reports at the session's end
            kept = self.config.stash.setdefault(RESULTS, {})
            kept.setdefault(id(self.suite), (self.suite, []))[1].append(result)
        self.user_properties.append(("simulated_s", f"{result.sim_s:.3f}"))
        for v in result.verdicts:   # as junit.xml of pgbox-sim test has them
            self.user_properties.append((f"robustness.{v.expectation.label}",
                                         repr(float(v.robustness))))
        if result.status == "error":
            raise CaseFailed(f"could not run: {result.error}")
        if result.status == "failed":
            raise CaseFailed("\n".join(f"{v.expectation.where} {v.expectation.text}: "
                                       f"{v.message} (robustness {v.robustness:+.6g})"
                                       for v in result.failed_expectations))

    def repr_failure(self, excinfo):
        if isinstance(excinfo.value, CaseFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.path, 0, f"case {self.name}"
