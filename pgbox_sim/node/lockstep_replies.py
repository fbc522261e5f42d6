"""Lockstep with a controller in the loop: each tick waits for the controller's reply to an
earlier state and applies it then, so that a run is the same on any machine.

With ``lockstep_reply_timeout`` > 0, the reply to state k (its ``clutch_pressures``, and a
``torque_reduction`` sent with it, stamped with state k's stamp) is applied at tick
k + ``lockstep_delay_ticks``, not when it happens to arrive: a fixed latency, as a HIL rig's.
Replies that come early are held; a tick whose reply has not come waits for it, up to the
timeout of wall time, and the ``~/step`` call then answers with what was missing.
"""
import collections

STAMP_TOL_S = 1e-9   # [s] two stamps are the same state's


class ReplyGate:
    """Replies held by the stamp of the state they answer, released `delay` ticks later.

    Parameters
    ----------
    delay : int
        Ticks from a state to the tick that applies its reply (>= 1).
    """

    def __init__(self, delay):
        self.delay = int(delay)
        self._states = collections.deque(maxlen=self.delay)   # stamps of the newest states
        self._held = collections.deque()   # (stamp, apply) in arrival order
        self._newest = -float("inf")       # the newest reply stamp seen [s]

    def offer(self, stamp, apply, answers=True):
        """A reply stamped `stamp` [s] arrived; `apply()` puts it in force when it is due.
        `answers`: it is the reply a tick waits for (the pressures); False for what comes
        with it (a torque reduction, sent before the pressures: it must not let the tick go
        before they have come)."""
        self._held.append((stamp, apply))
        if answers:
            self._newest = max(self._newest, stamp)

    def published(self, stamp):
        """State `stamp` [s] was published: its reply is due `delay` ticks from now."""
        self._states.append(stamp)

    def due(self):
        """The stamp [s] of the state whose reply the next tick needs, or None (none yet:
        fewer than `delay` states published)."""
        if len(self._states) < self.delay:
            return None
        return self._states[0]

    def ready(self):
        """Whether the next tick's reply has come (or none is needed)."""
        due = self.due()
        return due is None or self._newest >= due - STAMP_TOL_S

    def release(self):
        """Put in force every held reply to the due state or an older one, in arrival order;
        returns how many."""
        due = self.due()
        if due is None:
            return 0
        n = 0
        while self._held and self._held[0][0] <= due + STAMP_TOL_S:
            self._held.popleft()[1]()
            n += 1
        return n

    def reset(self):
        """Forget the states and the held replies (the model was reset)."""
        self._states.clear()
        self._held.clear()
        self._newest = -float("inf")
