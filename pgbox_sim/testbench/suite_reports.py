"""The reports of a test-bench run: ``junit.xml`` (one testcase per case, read by Jenkins,
GitLab and ``colcon test-result``), ``report.md`` (cases by verdict, the failed expectations,
a PNG per case with each violation marked on the time axis)."""
import math
import xml.etree.ElementTree as ET
from pathlib import Path

#: The columns a case keeps for its plot (what the PNG shows), and per element the actual and
#: commanded pressures and the slips.
PLOT_COLUMNS = ("t", "gear", "engine_speed", "turbine_speed", "vehicle_speed",
                "vehicle_acceleration")
PLOT_PREFIXES = ("pressure_", "pressure_command_", "slip_")
#: At most this many states of a case are kept for its plot (every k-th one).
PLOT_POINTS = 4000
#: [s] a neutral reading between two gears shorter than this is a shift passing through the
#: locked set of neutral (on the 8HP70, 1->2 holds A and B alone for a moment), not neutral.
NEUTRAL_IN_A_SHIFT_S = 1.0


def plot_data(record):
    """What a case's plot needs of its `record`: the columns (every k-th state, at most
    :data:`PLOT_POINTS`), the controller's events and the faults' windows."""
    import numpy as np
    n = len(record["t"])
    every = max(1, -(-n // PLOT_POINTS))
    keep = [c for c in record if c in PLOT_COLUMNS or (c.startswith(PLOT_PREFIXES) and
                                                      isinstance(record[c], np.ndarray))]
    out = {c: np.asarray(record[c])[::every] for c in keep}
    out["events"] = [(e[0], e[1]) for e in record.get("events", ())]
    out["faults"] = list(record.get("faults", ()))
    return out


def display_gear(t, gear):
    """The gear line of a plot: the old gear held until the new one locks (no gear between
    them is NaN in the record), and a neutral reading inside a shift (shorter than
    :data:`NEUTRAL_IN_A_SHIFT_S`, between two other gears) held as the old gear too."""
    import numpy as np
    g = np.array(gear, dtype=float)
    for k in range(1, len(g)):   # hold the gear before through NaN
        if np.isnan(g[k]):
            g[k] = g[k - 1]
    k = 0
    while k < len(g):
        if g[k] == 0.0 and k > 0 and g[k - 1] != 0.0:
            end = k
            while end < len(g) and g[end] == 0.0:
                end += 1
            if end < len(g) and t[end - 1] - t[k] < NEUTRAL_IN_A_SHIFT_S:
                g[k:end] = g[k - 1]
            k = end
        else:
            k += 1
    return g


def fault_windows(faults, t_end):
    """[(start, end, labels)] of the faults in force: `faults` is the record's (t [s],
    labels) at each change."""
    out = []
    for k, (t0, labels) in enumerate(faults):
        if labels:
            t1 = faults[k + 1][0] if k + 1 < len(faults) else t_end
            out.append((float(t0), float(t1), ", ".join(labels)))
    return out


def shift_bands(events, t_end):
    """[(start, end)] of each shift: from its accepted event to its done or failed one."""
    bands, start = [], None
    for t, kind in events:
        if kind == "accepted":
            start = t
        elif kind in ("done", "failed") and start is not None:
            bands.append((start, t))
            start = None
    if start is not None:
        bands.append((start, t_end))
    return bands


def robustness_text(value):
    """A robustness as the reports print it: ``+12.3``, ``-0.5``, ``+inf``."""
    return "nan" if value != value else f"{value:+.6g}"


def _verdict_line(v):
    mark = "pass" if v.passed else "FAIL"
    where = ""
    if not v.passed and math.isfinite(v.time):
        gear = "between gears" if v.gear is None else f"gear {v.gear}"
        where = f" [{gear}{', ' + v.phase if v.phase else ''}]"
    return (f"{mark} {v.expectation.text}: {v.message}{where} "
            f"(robustness {robustness_text(v.robustness)})")


def write_junit(results, suite, path):
    """``junit.xml``: a testsuite of the suite's name, a testcase per case (classname the
    suite, name the case), ``failure`` naming each failed expectation, ``error`` for a case
    that could not run, the requirement and each expectation's robustness
    (``robustness.<name or expect[k]>``) as properties, every verdict in ``system-out``."""
    failures = sum(r.status == "failed" for r in results)
    errors = sum(r.status == "error" for r in results)
    ts = ET.Element("testsuite", name=suite.name, tests=str(len(results)),
                    failures=str(failures), errors=str(errors), skipped="0",
                    time=f"{sum(r.wall_s for r in results):.3f}")
    for r in results:
        tc = ET.SubElement(ts, "testcase", classname=suite.name, name=r.case.name,
                           time=f"{r.wall_s:.3f}")
        if r.case.requirement or r.verdicts:
            props = ET.SubElement(tc, "properties")
            if r.case.requirement:
                ET.SubElement(props, "property", name="requirement", value=r.case.requirement)
            for v in r.verdicts:   # each expectation's signed margin, by its name or place
                ET.SubElement(props, "property", name=f"robustness.{v.expectation.label}",
                              value=repr(float(v.robustness)))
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
    """A PNG of one case on one time axis: the gear (the old one held until the new one locks,
    each shift a band), engine and turbine speeds, vehicle speed and acceleration, each
    element's commanded (dashed) against actual pressure, and the slips; each fault's window
    shaded, each violation a red line at its time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    rec = result.plot
    t = rec["t"]
    t_end = float(t[-1]) if len(t) else 0.0
    elements = [c[len("pressure_command_"):] for c in rec if c.startswith("pressure_command_")]
    slips = [c for c in rec if c.startswith("slip_")]
    n = 3 + bool(elements) + bool(slips)
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.2 * n + 0.6), sharex=True)
    axes[0].step(t, display_gear(t, rec["gear"]), where="post", color="k")
    for a, b in shift_bands(rec.get("events", ()), t_end):
        axes[0].axvspan(a, b, color="tab:blue", alpha=0.15, lw=0)
    axes[0].set_ylabel("gear")
    for name in ("engine_speed", "turbine_speed"):
        if name in rec and np.isfinite(rec[name]).any():
            axes[1].plot(t, rec[name], label=name)
    axes[1].set_ylabel("[rad/s]")
    axes[1].legend(loc="upper right", fontsize=8)
    if "vehicle_speed" in rec and np.isfinite(rec["vehicle_speed"]).any():
        axes[2].plot(t, rec["vehicle_speed"], label="vehicle speed [m/s]")
        axes[2].plot(t, rec["vehicle_acceleration"], label="acceleration [m/s2]")
        axes[2].legend(loc="upper right", fontsize=8)
    k = 3
    if elements:
        ax = axes[k]
        for j, e in enumerate(elements):
            color = f"C{j % 10}"
            ax.plot(t, rec[f"pressure_command_{e}"] / 1e6, "--", color=color, lw=0.9)
            if f"pressure_{e}" in rec:
                ax.plot(t, rec[f"pressure_{e}"] / 1e6, color=color, lw=1.1, label=e)
        ax.set_ylabel("pressure [MPa]\n(-- commanded)")
        ax.legend(loc="upper right", fontsize=7, ncol=4)
        k += 1
    if slips:
        ax = axes[k]
        for j, c in enumerate(slips):
            ax.plot(t, rec[c], color=f"C{j % 10}", lw=1.0, label=c[len("slip_"):])
        ax.set_ylabel("slip [rad/s]")
        ax.legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1].set_xlabel("t [s]")
    for a, b, labels in fault_windows(rec.get("faults", ()), t_end):
        for ax in axes:
            ax.axvspan(a, b, color="tab:orange", alpha=0.2, lw=0)
        axes[0].annotate(labels, (a, axes[0].get_ylim()[0]), color="tab:orange", fontsize=7,
                         va="bottom")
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
