"""``pgbox-sim sweep-report DIR``: a sweep's results as a table in the terminal and PNG maps.

The table: cases and shifts, how many passed, which limits failed how often, the errors, and
per shift (gear pair) the spread of each metric. The plots (``DIR/report/``): for two factors
(``--x``, ``--y``; by default the first two numeric ones), heatmaps of the mean shift time,
output-torque deviation, jerk and clutch energy over the grid of their values, and the
pass/fail map (the fraction of shifts passing in each cell).
"""
from pathlib import Path

import numpy as np

from ..model.validate import ConfigError
from .sweep_run import RESULTS

HEATMAPS = {"shift_time": "shift time [s]", "torque_dev_peak": "output torque deviation [N*m]",
            "jerk_peak": "output jerk peak [rad/s^3]", "energy_total": "clutch energy [J]"}
RESERVED = {"key", "shift", "from_gear", "to_gear", "request_time", "completed", "status",
            "error", "failing", "passed", "seconds", "shift_time", "torque_dev_peak",
            "torque_dev_rms", "jerk_peak", "flare", "energy_total"}
GRID_BINS = 8   # a sampled factor (Latin hypercube, random) is binned to this many levels


def read_results(out_dir):
    """The results table of a sweep directory (pandas DataFrame)."""
    import pandas as pd
    path = Path(out_dir) / RESULTS
    if not path.is_file():
        raise ConfigError(f"{out_dir}: no {RESULTS} (run pgbox-sim sweep first)")
    return pd.read_parquet(path)


def factor_columns(df):
    """The factor columns of a results table (the dotted paths of the sweep file)."""
    return [c for c in df.columns if c not in RESERVED and not c.startswith("energy_")]


def summary_lines(df):
    """The summary table as text lines."""
    lines = []
    cases = df["key"].nunique()
    errors = df[df["status"] == "error"]
    scored = df[df["status"] != "error"]
    lines.append(f"{cases} cases, {len(scored)} shifts scored, {int(scored['passed'].sum())} "
                 f"passed, {len(scored) - int(scored['passed'].sum())} failed, "
                 f"{errors['key'].nunique()} cases with an error")
    failing = {}
    for text in scored["failing"].fillna(""):
        for name in filter(None, text.split(",")):
            failing[name] = failing.get(name, 0) + 1
    if failing:
        lines.append("failing limits: " + ", ".join(f"{k} {v}" for k, v in
                                                    sorted(failing.items(), key=lambda x: -x[1])))
    for msg, n in errors["error"].value_counts().head(5).items():
        lines.append(f"error ({n}x): {msg}")
    if len(scored):
        lines.append("")
        lines.append(f"{'shift':>7} {'n':>5} {'pass':>5}  " + "  ".join(
            f"{m + ' min/med/max':>34}" for m in ("shift_time", "torque_dev_peak", "jerk_peak",
                                                  "energy_total")))
        for (a, b), g in scored.groupby(["from_gear", "to_gear"]):
            cells = []
            for m in ("shift_time", "torque_dev_peak", "jerk_peak", "energy_total"):
                v = g[m].to_numpy(float)
                v = v[np.isfinite(v)]
                cells.append(f"{v.min():10.4g} {np.median(v):10.4g} {v.max():10.4g}"
                             if v.size else f"{'-':>32}")
                cells[-1] = f"{cells[-1]:>34}"
            label = f"{'?' if a == -128 else a}->{b}"
            lines.append(f"{label:>7} {len(g):5d} {int(g['passed'].sum()):5d}  " + "  ".join(cells))
    return lines


def _levels(values):
    """The grid levels of a factor column: its values, binned where it has too many."""
    v = np.asarray(values)
    if v.dtype.kind not in "fiu":
        levels = sorted(set(map(str, v)))
        return np.array([levels.index(str(x)) for x in v]), levels
    uniq = np.unique(v)
    if uniq.size <= GRID_BINS * 2:
        return np.searchsorted(uniq, v), [f"{x:.4g}" for x in uniq]
    edges = np.linspace(v.min(), v.max(), GRID_BINS + 1)
    idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, GRID_BINS - 1)
    return idx, [f"{(edges[i] + edges[i + 1]) / 2:.4g}" for i in range(GRID_BINS)]


def heatmaps(df, out_dir, x=None, y=None):
    """Write the heatmaps and the pass/fail map over factors `x` and `y`; returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    factors = factor_columns(df)
    numeric = [c for c in factors if df[c].dtype.kind in "fiu"] + \
        [c for c in factors if df[c].dtype.kind not in "fiu"]
    x = x or (numeric[0] if numeric else None)
    y = y or next((c for c in numeric if c != x), None)
    for axis, name in (("--x", x), ("--y", y)):
        if name is None or name not in df.columns:
            raise ConfigError(f"sweep-report {axis}: {name!r} is not a factor of the sweep "
                              f"({', '.join(factors) or 'none'}); the maps need two")
    scored = df[df["status"] != "error"]
    xi, xl = _levels(scored[x])
    yi, yl = _levels(scored[y])
    folder = Path(out_dir) / "report"
    folder.mkdir(exist_ok=True)
    written = []
    maps = dict(HEATMAPS, passed="fraction of shifts passing")
    for metric, title in maps.items():
        grid = np.full((len(yl), len(xl)), np.nan)
        values = scored[metric].to_numpy(float)
        for j in range(len(yl)):
            for i in range(len(xl)):
                cell = values[(xi == i) & (yi == j)]
                cell = cell[np.isfinite(cell)]
                if cell.size:
                    grid[j, i] = cell.mean()
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        cmap = "RdYlGn" if metric == "passed" else "viridis"
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap,
                       vmin=0.0 if metric == "passed" else None,
                       vmax=1.0 if metric == "passed" else None)
        ax.set_xticks(range(len(xl)), xl, rotation=45, ha="right")
        ax.set_yticks(range(len(yl)), yl)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(f"{title}, mean over the other factors")
        fig.colorbar(im, ax=ax)
        fig.tight_layout()
        path = folder / f"{'pass_fail' if metric == 'passed' else metric}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written
