"""The real-time clock of ``gearbox_sim``: a thread that runs one tick per period on absolute
deadlines and records how late each one was (:class:`~pgbox_sim.node.loop_timing.LoopStats`).

A late tick is counted and run at once; time is never stretched. The thread lowers its timer
slack to 1 ns, freezes the long-lived objects out of the collector's way, and asks for
SCHED_FIFO where a priority is given (a warning and normal scheduling where the OS refuses).
It can keep the collector out of the ticks: off, and run by the loop after a tick has
published (``gc_every``).

A SCHED_FIFO thread that never sleeps starves every normal thread of its core. When the ticks
outgrow the period (measured: 50 readers joining the state stream made the writes that long)
the middleware's own threads then stop, their acknowledgements lag and the writer's history
grows. So the loop watches itself: after :data:`FIFO_BUSY_TICKS` ticks in a row that began
late, without a sleep between them, it drops to normal scheduling (a warning, counted), and
asks for SCHED_FIFO again :data:`FIFO_RETRY_S` later.
"""
import ctypes
import gc
import os
import threading
import time

PR_SET_TIMERSLACK = 29  # prctl(2): the thread's sleeps end on time, not up to 50 us late
GC_GENERATION = 0       # the loop's collections: the youngest generation (a full one costs ms)
HOLD_POLL_S = 0.01      # [s] between checks of the start condition while the clock is held
FIFO_BUSY_TICKS = 50    # late ticks in a row (no sleep between) after which FIFO is given up
FIFO_RETRY_S = 5.0      # [s] of normal scheduling before SCHED_FIFO is asked for again


class RealtimeLoop:
    """Call `tick` once per `period_s` on absolute deadlines, in a thread of its own.

    Parameters
    ----------
    period_s : float
        Tick period [s].
    tick : callable
        ``tick() -> compute time [s]``: one period of work (step the model, publish).
    stats : LoopStats
        Receives the lateness and compute time of every tick.
    ready : callable, optional
        ``ready() -> bool``; the clock starts when it first returns True (a held start).
    alive : callable, optional
        ``alive() -> bool``; the loop ends when it returns False (e.g. ``rclpy.ok``).
    logger : object, optional
        With ``info`` and ``warning`` methods (a ROS logger).
    priority : int
        SCHED_FIFO priority of the thread; 0 for normal scheduling.
    spin_wait_s : float
        Sleep until this long before each deadline, then busy-wait to it [s]; 0: sleep only.
    gc_every : int
        The collector is switched off while the loop runs and run by the loop after every
        `gc_every` ticks, once the tick has published (timed into `stats`); 0 leaves it to
        Python's thresholds, which can start a collection in the middle of a tick.
    on_failure : callable, optional
        ``on_failure(exc)``, called in the loop's thread when `tick` raises while the loop is
        not ending; the loop then ends. None: the exception ends the thread.
    """

    def __init__(self, period_s, tick, stats, ready=lambda: True, alive=lambda: True,
                 logger=None, priority=0, spin_wait_s=0.0, gc_every=0, on_failure=None):
        self.period_s, self.tick, self.stats = period_s, tick, stats
        self.on_failure = on_failure
        self.ready, self.alive, self.logger = ready, alive, logger
        self.priority, self.spin_wait_s = priority, spin_wait_s
        self.gc_every, self._ticks = gc_every, 0
        self.fifo = False          # whether the thread runs SCHED_FIFO now
        self.demotions = 0         # times it dropped to normal scheduling, running behind
        self._busy, self._retry_at = 0, None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="realtime_loop", daemon=True)

    def start(self):
        """Start the thread."""
        self._thread.start()

    def stop(self, timeout=2.0):
        """Ask the thread to end and wait for it (at most `timeout` [s])."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout)

    @property
    def stopping(self):
        """Whether :meth:`stop` has been called."""
        return self._stop.is_set()

    def run_inline(self, spin_once):
        """Run the loop in the calling thread, serving callbacks with ``spin_once(timeout)``
        (an executor's) while it waits for each deadline: one thread for everything, no GIL
        handed between an executor thread and the loop."""
        self._prepare()
        while not self.ready():
            if self._stop.is_set() or not self.alive():
                return
            spin_once(HOLD_POLL_S)
        period = self.period_s
        start = time.perf_counter()
        k = 0
        while not self._stop.is_set() and self.alive():
            k += 1
            deadline = start + k * period
            slept = False
            while True:
                left = deadline - time.perf_counter()
                if left <= 0.0:
                    break
                slept = True
                spin_once(left)   # at most one callback, or the wait runs out at the deadline
            self._watch(slept)
            if not self._tick_at(deadline):
                return

    def _tick_at(self, deadline):
        """One tick due at `deadline`, its lateness (publish time behind the deadline) and
        work recorded; False when the loop is ending (the context went away under it)."""
        try:
            compute = self.tick()
        except Exception as exc:  # noqa: BLE001 - the context goes away under us at shutdown
            if self._stop.is_set() or not self.alive():
                return False
            if self.on_failure is None:
                raise
            self._stop.set()
            self.on_failure(exc)
            return False
        self.stats.record(time.perf_counter() - deadline, compute, self.period_s)
        self._ticks += 1
        if self.gc_every and self._ticks % self.gc_every == 0:
            t0 = time.perf_counter()
            gc.collect(GC_GENERATION)
            self.stats.record_collection(time.perf_counter() - t0)
        return True

    def _prepare(self):
        self._set_priority()
        set_timer_slack(1)
        gc.collect()
        gc.freeze()  # long-lived objects out of the collector's way
        if self.gc_every:
            gc.disable()   # from now on only the loop collects, between ticks

    def _run(self):
        self._prepare()
        while not self.ready():
            if self._stop.wait(HOLD_POLL_S) or not self.alive():
                return
        period, spin_s = self.period_s, self.spin_wait_s
        start = time.perf_counter()
        k = 0
        while not self._stop.is_set() and self.alive():
            k += 1
            deadline = start + k * period
            now = time.perf_counter()
            slept = deadline > now
            if deadline - spin_s > now:  # sleep, releasing the GIL to the executor
                time.sleep(deadline - spin_s - now)
            while time.perf_counter() < deadline:  # spin_wait_s > 0: the last stretch,
                pass  # busy (the core stays warm); the GIL still goes to the executor thread
            self._watch(slept)
            if not self._tick_at(deadline):
                return

    def _watch(self, slept):
        """The FIFO guard, once per tick: `slept` is whether the loop waited for this tick's
        deadline (False: it began late, straight after the last one)."""
        if not self.fifo:
            if self._retry_at is not None and time.monotonic() >= self._retry_at:
                self._retry_at = None
                self._set_priority(again=True)
            return
        self._busy = 0 if slept else self._busy + 1
        if self._busy >= FIFO_BUSY_TICKS:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            self.fifo, self._busy = False, 0
            self.demotions += 1
            self._retry_at = time.monotonic() + FIFO_RETRY_S
            self._log("warning", f"loop thread: {FIFO_BUSY_TICKS} ticks in a row began late: "
                                 f"normal scheduling for {FIFO_RETRY_S:g} s, so that the "
                                 f"middleware's threads run (demotion {self.demotions})")

    def scheduling(self):
        """The loop thread's scheduling now, for diagnostics."""
        now = f"SCHED_FIFO {self.priority}" if self.fifo else "normal"
        return now + (f" ({self.demotions} demotions)" if self.demotions else "")

    def _set_priority(self, again=False):
        if self.priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            self.fifo = True
            if not again:
                self._log("info", f"loop thread: SCHED_FIFO priority {self.priority}")
        except (PermissionError, OSError, AttributeError) as exc:
            self._log("warning", f"SCHED_FIFO priority {self.priority} refused ({exc}); "
                                 "running with normal scheduling")

    def _log(self, level, text):
        # one call line per severity: rclpy's logger refuses a call site whose severity
        # changes between calls
        if self.logger is None:
            return
        if level == "info":
            self.logger.info(text)
        else:
            self.logger.warning(text)


def set_timer_slack(ns):
    """Timer slack of the calling thread [ns] (Linux; elsewhere nothing happens)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0)
    except (OSError, AttributeError):
        pass
