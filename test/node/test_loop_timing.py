"""Loop timing statistics (no ROS): the fixed-memory lateness histogram and LoopStats."""
import numpy as np
from pgbox_sim.node.loop_timing import HIST_BIN_S, WORK_BIN_S, LatenessHistogram, LoopStats


def test_histogram_percentiles_match_numpy_within_one_bin():
    rng = np.random.default_rng(3)
    late = np.concatenate([rng.exponential(300e-6, 20000), rng.uniform(5e-3, 80e-3, 150)])
    hist = LatenessHistogram()
    for x in late:
        hist.add(float(x))
    assert hist.n == late.size and hist.max == late.max()
    for q in (50, 90, 99, 99.9):
        exact = np.percentile(late, q, method="inverted_cdf")
        assert exact <= hist.percentile(q) <= exact + HIST_BIN_S


def test_the_tick_work_is_kept_to_one_microsecond():
    """The run's tick-work percentiles come from 1 us bins (a 10 us bin would report a median
    of 51 us as 60, against a 60 us target)."""
    rng = np.random.default_rng(5)
    work = 40e-6 + rng.gamma(3.0, 5e-6, 5000)
    stats = LoopStats()
    for w in work:
        stats.record(float(w) + 200e-6, float(w), 1e-3)
    snap = stats.snapshot()
    for q, key in ((50, "run_compute_p50"), (99, "run_compute_p99")):
        exact = np.percentile(work, q, method="inverted_cdf")
        assert exact <= snap[key] <= exact + WORK_BIN_S, (q, exact, snap[key])


def test_histogram_clamps_negative_and_huge_values():
    hist = LatenessHistogram()
    hist.add(-1e-3)
    hist.add(5.0)  # beyond the last bin: counted there, max exact
    assert hist.n == 2 and hist.max == 5.0 and hist.percentile(100) == 5.0
    assert hist.percentile(50) == HIST_BIN_S


def test_loop_stats_counts_overruns_and_keeps_run_figures_across_windows():
    stats = LoopStats()
    for late in (0.1e-3, 0.2e-3, 2.5e-3, 0.3e-3):
        stats.record(late, 50e-6, 1e-3)
    first = stats.snapshot()
    assert first["overruns"] == 1 and first["late_max"] == 2.5e-3 and first["run_n"] == 4
    stats.record(0.1e-3, 50e-6, 1e-3)
    second = stats.snapshot()
    assert second["late_max"] == 0.1e-3  # the window restarted
    assert second["run_max"] == 2.5e-3 and second["run_n"] == 5 and second["overruns"] == 1


def test_lateness_splits_into_wake_up_and_tick_work():
    stats = LoopStats()
    for k in range(100):
        stats.record(late_s=300e-6 + k * 1e-6, compute_s=100e-6, period_s=1e-3)
    s = stats.snapshot()
    assert abs(s["run_compute_p50"] - 100e-6) <= 10e-6 and abs(s["run_compute_p99"] - 100e-6) <= 10e-6
    assert abs(s["run_wake_p99"] - 298e-6) <= 10e-6   # publish lateness minus the work
