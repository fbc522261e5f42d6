"""The node's own record of what it published and when: a ring of ticks in a memory-mapped
file (parameter ``loop_trace``), readable by another process while the node runs and after it
was killed.

Each tick writes one row: the state's stamp [s]; the monotonic times [s] its work began, its
commands were taken, the model had stepped and the state was built, and the state was handed
to the middleware (so a long tick says which part was long). ``time.monotonic`` and
``time.perf_counter`` read ``CLOCK_MONOTONIC`` on Linux, so the times compare with a probe's
arrival times in another process on the same machine. A probe that saw a gap can tell from the
trace whether the node stopped publishing (a gap in the published times) or the probe stopped
receiving (the published times run on).

File layout: a header of two little-endian int64 (capacity in rows, rows written so far), then
`capacity` rows of five float64; row ``i % capacity`` holds tick ``i``. Writing a row costs
a few hundred nanoseconds and allocates nothing.
"""
from pathlib import Path

import numpy as np

HEADER = 2            # int64 words before the rows
COLUMNS = ("stamp_s", "work_start_s", "taken_s", "stepped_s", "published_s")
DEFAULT_TICKS = 600_000   # ten minutes at 1 kHz; 24 MB


class LoopTrace:
    """The writer, held by the node.

    Parameters
    ----------
    path : str or Path
        The file to create (replaced if it exists).
    capacity : int
        Rows kept: the newest `capacity` ticks.
    """

    def __init__(self, path, capacity=DEFAULT_TICKS):
        if capacity < 1:
            raise ValueError(f"loop trace capacity: {capacity} must be >= 1")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        size = 8 * (HEADER + capacity * len(COLUMNS))
        with open(self.path, "wb") as f:
            f.truncate(size)
        self._map = np.memmap(self.path, dtype=np.float64, mode="r+", shape=(size // 8,))
        self._head = self._map[:HEADER].view(np.int64)
        self._rows = self._map[HEADER:].reshape(capacity, len(COLUMNS))
        self._head[0] = capacity
        self._head[1] = 0
        self.capacity = capacity
        self._n = 0

    def record(self, stamp_s, work_start_s, taken_s, stepped_s, published_s):
        """One tick's row (the count is written after the row, so a reader never sees a row
        half written as the newest)."""
        self._rows[self._n % self.capacity] = (stamp_s, work_start_s, taken_s, stepped_s,
                                               published_s)
        self._n += 1
        self._head[1] = self._n

    def close(self):
        """Flush to the file and let go of the mapping."""
        self._map.flush()
        del self._rows, self._head, self._map


def read_trace(path):
    """The rows of a trace file, oldest first (dict of arrays named as :data:`COLUMNS`).

    Raises
    ------
    ValueError
        If the file is not a loop trace (too short for its header or its capacity).
    """
    raw = np.fromfile(path, dtype=np.float64)
    if raw.size < HEADER:
        raise ValueError(f"{path}: not a loop trace (shorter than its header)")
    capacity, n = (int(v) for v in raw[:HEADER].view(np.int64))
    if capacity < 1 or raw.size < HEADER + capacity * len(COLUMNS):
        raise ValueError(f"{path}: not a loop trace (capacity {capacity}, {raw.size} words)")
    rows = raw[HEADER:HEADER + capacity * len(COLUMNS)].reshape(capacity, len(COLUMNS))
    if n > capacity:   # the ring has wrapped: oldest first
        k = n % capacity
        rows = np.concatenate([rows[k:], rows[:k]])
    else:
        rows = rows[:n]
    return {c: rows[:, j].copy() for j, c in enumerate(COLUMNS)}


def longest_gap(times, since=-np.inf, until=np.inf):
    """The longest interval between consecutive `times` inside [since, until] [s], and where it
    began; (0.0, nan) with fewer than two."""
    t = np.asarray(times)
    t = t[(t >= since) & (t <= until)]
    if t.size < 2:
        return 0.0, float("nan")
    d = np.diff(t)
    k = int(np.argmax(d))
    return float(d[k]), float(t[k])
