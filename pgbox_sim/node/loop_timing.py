"""Timing statistics of a fixed-rate loop, and the machine's own floor for such a loop.

No ROS here: the node keeps a :class:`LoopStats`, and the node benchmark measures
:func:`machine_floor` (the same loop with no ROS and no model) in the same run, so that the
node's figures can be read against what the machine allows.
"""
import math
import threading
import time

import numpy as np

HIST_BIN_S = 10e-6  # lateness histogram resolution [s]
HIST_BINS = 20000   # 0 .. 200 ms; later ticks go to the last bin (the max is kept exactly)
WORK_BIN_S = 1e-6   # the tick work's histogram resolution [s]: 0 .. 20 ms in HIST_BINS bins
WINDOW_TICKS = 20000  # ticks kept per diagnostics window (older ones of a longer window drop)


class LatenessHistogram:
    """Fixed-memory histogram of lateness [s] with exact count and maximum.

    Constant memory however long the node runs; percentiles to within one bin (`bin_s`,
    10 us by default; the last of HIST_BINS bins holds everything beyond).
    """

    def __init__(self, bin_s=HIST_BIN_S):
        self.bin_s = bin_s
        self.counts = [0] * HIST_BINS
        self.n = 0
        self.max = 0.0

    def add(self, late_s):
        """Record one lateness [s] (negative values count as 0)."""
        i = int(late_s / self.bin_s) if late_s > 0.0 else 0
        self.counts[i if i < HIST_BINS else HIST_BINS - 1] += 1
        self.n += 1
        if late_s > self.max:
            self.max = late_s

    def percentile(self, q):
        """Upper edge [s] of the bin holding the q-th percentile (0 < q <= 100), at most the
        maximum; 0 if empty. The exact (inverted-CDF) percentile lies within one bin below."""
        if self.n == 0:
            return 0.0
        rank = math.ceil(q / 100.0 * self.n)
        cum = np.cumsum(self.counts)
        i = int(np.searchsorted(cum, rank))
        if i >= HIST_BINS - 1:  # the overflow bin: only the maximum is known
            return self.max
        return min((i + 1) * self.bin_s, self.max)


class LoopStats:
    """Timing of a real-time loop: per diagnostics window and over the whole run.

    Thread-safe: the loop thread records, the diagnostics timer takes snapshots. Recording
    allocates nothing: the window's ticks go into preallocated arrays, the run's into
    fixed histograms.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._late, self._compute = np.zeros(WINDOW_TICKS), np.zeros(WINDOW_TICKS)
        self._n = 0          # ticks recorded in this window
        self._overruns = 0
        self.collections, self.collect_max = 0, 0.0   # the loop's own collector runs, [s]
        self._t0 = time.perf_counter()
        self.run = LatenessHistogram()          # publish behind the deadline
        self.run_wake = LatenessHistogram()     # start of the tick's work behind the deadline
        self.run_compute = LatenessHistogram(WORK_BIN_S)  # the tick's work, to 1 us

    def record(self, late_s, compute_s, period_s):
        """One tick: `late_s` is the publish time behind the tick's deadline [s], `compute_s`
        the tick's work [s]. A tick that finishes after the next deadline is an overrun."""
        with self._lock:
            i = self._n % WINDOW_TICKS
            self._late[i] = late_s
            self._compute[i] = compute_s
            self._n += 1
            self.run.add(late_s)
            self.run_wake.add(late_s - compute_s)
            self.run_compute.add(compute_s)
            if late_s > period_s:
                self._overruns += 1

    def record_collection(self, seconds):
        """One run of the collector by the loop [s], between ticks."""
        with self._lock:
            self.collections += 1
            self.collect_max = max(self.collect_max, seconds)

    def snapshot(self):
        """Figures of the window since the last snapshot, and of the run so far (dict, [s])."""
        with self._lock:
            kept = min(self._n, WINDOW_TICKS)
            late, compute = self._late[:kept].copy(), self._compute[:kept].copy()
            n, self._n = self._n, 0
            now = time.perf_counter()
            rate = n / (now - self._t0) if now > self._t0 else 0.0
            self._t0 = now
            out = dict(overruns=self._overruns, run_p50=self.run.percentile(50),
                       run_p99=self.run.percentile(99), run_max=self.run.max, run_n=self.run.n,
                       run_wake_p99=self.run_wake.percentile(99),
                       run_compute_p50=self.run_compute.percentile(50),
                       run_compute_p99=self.run_compute.percentile(99),
                       collections=self.collections, collect_max=self.collect_max)
        if late.size == 0:
            out.update(rate=0.0, compute_mean=0.0, compute_max=0.0, late_p50=0.0,
                       late_p99=0.0, late_max=0.0)
        else:
            out.update(rate=rate, compute_mean=compute.mean(), compute_max=compute.max(),
                       late_p50=np.percentile(late, 50), late_p99=np.percentile(late, 99),
                       late_max=late.max())
        return out


def machine_floor(seconds, rate_hz=1000.0, work_s=150e-6):
    """Run the node's loop shape with no ROS and no model: the machine's floor.

    Absolute deadlines, sleep until each, then `work_s` of busy Python work (about one tick of
    the node), then record the lateness like the node does. Also the longest gap seen by a
    plain busy loop: time the process was not running at all (host preemption of the VM, other
    load), which no user-space loop can hide.

    Parameters
    ----------
    seconds : float
        Duration of the loop part; the busy-loop part runs a quarter of that.
    rate_hz : float
        Loop rate [Hz].
    work_s : float
        Busy work per tick [s].

    Returns
    -------
    dict
        ``p50``, ``p99``, ``max`` lateness [s], ``overruns`` (ticks later than one period) and
        ``longest_gap`` [s] of the busy loop.
    """
    period = 1.0 / rate_hz
    hist = LatenessHistogram()
    overruns = 0
    start = time.perf_counter()
    for k in range(1, int(seconds * rate_hz) + 1):
        deadline = start + k * period
        now = time.perf_counter()
        if deadline > now:
            time.sleep(deadline - now)
        end_work = time.perf_counter() + work_s
        while time.perf_counter() < end_work:
            pass
        late = time.perf_counter() - deadline
        hist.add(late)
        overruns += late > period
    gap, last = 0.0, time.perf_counter()
    stop = last + seconds / 4.0
    while last < stop:
        now = time.perf_counter()
        gap = max(gap, now - last)
        last = now
    return dict(p50=hist.percentile(50), p99=hist.percentile(99), max=hist.max,
                overruns=overruns, longest_gap=gap)
