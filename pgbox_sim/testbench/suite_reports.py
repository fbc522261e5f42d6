"""The reports of a test-bench run: ``junit.xml`` (one testcase per case, read by Jenkins,
GitLab and ``colcon test-result``), ``report.md`` (cases by verdict, the failed expectations,
a PNG per case with each violation marked on the time axis)."""
import math
import xml.etree.ElementTree as ET
from pathlib import Path

#: The columns a case keeps for its plot (what the PNG shows).
PLOT_COLUMNS = ("t", "gear", "engine_speed", "turbine_speed", "vehicle_speed",
                "vehicle_acceleration")


def _verdict_line(v):
    mark = "pass" if v.passed else "FAIL"
    where = ""
    if not v.passed and math.isfinite(v.time):
        gear = "between gears" if v.gear is None else f"gear {v.gear}"
        where = f" [{gear}{', ' + v.phase if v.phase else ''}]"
    return f"{mark} {v.expectation.text}: {v.message}{where}"


def write_junit(results, suite, path):
    """``junit.xml``: a testsuite of the suite's name, a testcase per case (classname the
    suite, name the case), ``failure`` naming each failed expectation, ``error`` for a case
    that could not run, the requirement as a property, every verdict in ``system-out``."""
    failures = sum(r.status == "failed" for r in results)
    errors = sum(r.status == "error" for r in results)
    ts = ET.Element("testsuite", name=suite.name, tests=str(len(results)),
                    failures=str(failures), errors=str(errors), skipped="0",
                    time=f"{sum(r.wall_s for r in results):.3f}")
    for r in results:
        tc = ET.SubElement(ts, "testcase", classname=suite.name, name=r.case.name,
                           time=f"{r.wall_s:.3f}")
        if r.case.requirement:
            props = ET.SubElement(tc, "properties")
            ET.SubElement(props, "property", name="requirement", value=r.case.requirement)
        if r.status == "error":
            ET.SubElement(tc, "error", message=r.error, type="CaseError").text = r.error
        failed = [v for v in r.verdicts if not v.passed]
        if failed:
            el = ET.SubElement(tc, "failure", type="ExpectationFailed",
                               message="; ".join(f"{v.expectation.where} {v.expectation.text}: "
                                                 f"{v.message}" for v in failed))
            el.text = "\n".join(_verdict_line(v) for v in failed)
        ET.SubElement(tc, "system-out").text = "\n".join(
            ([f"requirement: {r.case.requirement}"] if r.case.requirement else [])
            + [_verdict_line(v) for v in r.verdicts])
    root = ET.Element("testsuites", name=suite.name, tests=str(len(results)),
                      failures=str(failures), errors=str(errors))
    root.append(ts)
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def plot_case(result, path):
    """A PNG of one case: gear, speeds, vehicle speed and acceleration on one time axis, each
    violation a red line at its time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rec = result.plot
    t = rec["t"]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    axes[0].step(t, rec["gear"], where="post", color="k")
    axes[0].set_ylabel("gear")
    for name in ("engine_speed", "turbine_speed"):
        if name in rec:
            axes[1].plot(t, rec[name], label=name)
    axes[1].set_ylabel("[rad/s]")
    axes[1].legend(loc="upper right", fontsize=8)
    if "vehicle_speed" in rec:
        axes[2].plot(t, rec["vehicle_speed"], label="vehicle speed [m/s]")
        axes[2].plot(t, rec["vehicle_acceleration"], label="acceleration [m/s2]")
        axes[2].legend(loc="upper right", fontsize=8)
    axes[2].set_xlabel("t [s]")
    for v in result.verdicts:
        if not v.passed and math.isfinite(v.time):
            for ax in axes:
                ax.axvline(v.time, color="r", lw=1.0)
            axes[0].annotate(v.expectation.where.split(".")[-1], (v.time, axes[0].get_ylim()[1]),
                             color="r", fontsize=7, rotation=90, va="top")
    fig.suptitle(f"{result.case.name}: {result.status}")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def write_report(results, suite, out):
    """``report.md`` in `out`, with a PNG per case that ran."""
    out = Path(out)
    lines = [f"# Test suite {suite.name}", "", f"Plant `{suite.plant}`, controller "
             f"`{suite.controller[0]}: {suite.controller[1]}`, mode {suite.mode}.", ""]
    counts = {s: sum(r.status == s for r in results) for s in ("passed", "failed", "error")}
    lines += [f"{counts['passed']} passed, {counts['failed']} failed, {counts['error']} "
              f"errors of {len(results)} cases.", "",
              "| case | requirement | verdict | failed expectations | sim [s] | wall [s] |",
              "|---|---|---|---|---|---|"]
    order = {"error": 0, "failed": 1, "passed": 2}
    for r in sorted(results, key=lambda r: order[r.status]):
        failed = [v.expectation.where.split(".", 1)[-1] for v in r.verdicts if not v.passed]
        lines.append(f"| {r.case.name} | {r.case.requirement} | {r.status} | "
                     f"{', '.join(failed) or r.error} | {r.sim_s:.1f} | {r.wall_s:.2f} |")
    for r in results:
        lines += ["", f"## {r.case.name}: {r.status}", ""]
        if r.status == "error":
            lines.append(f"Could not run: {r.error}")
            continue
        lines += [f"- {_verdict_line(v)}" for v in r.verdicts]
        if r.plot is not None:
            png = out / f"{r.case.name}.png"
            plot_case(r, png)
            lines += ["", f"![{r.case.name}]({png.name})"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
